"""Nastran's AUTOSPC on a built model: constrain the singular directions of each grid.

After the rigid links and SPCs are applied, the 3 x 3 stiffness block of each grid's translations
and of its rotations is examined (Nastran's grid point singularity processing). A block with
``d`` eigenvalues below ``eps`` times its largest is singular in ``d`` directions; the ``d``
components whose removal leaves the best-conditioned remaining block are fixed. A DOF with mass
but no stiffness is fixed too, as Nastran does.
"""

from __future__ import annotations

import dataclasses
import itertools
import logging

import numpy as np
import scipy.sparse as sp

from ..fe.dofs import DofMap
from ..model.model import Model, Piece

log = logging.getLogger(__name__)


def _choose(S: np.ndarray, d: int) -> np.ndarray:
    """Local indices (g, d) to fix in blocks S (g, s, s) with d singular directions each."""
    g, s, _ = S.shape
    best = np.zeros((g, d), dtype=np.int64)
    score = np.full(g, -np.inf)
    scale = np.abs(S).max(axis=(1, 2)).clip(1e-300)
    for drop in itertools.combinations(range(s), d):
        keep = [i for i in range(s) if i not in drop]
        if keep:
            sub = S[:, keep][:, :, keep]
            val = np.linalg.eigvalsh(sub)[:, 0] / scale
        else:
            val = np.zeros(g)
        better = val > score
        score[better] = val[better]
        best[better] = drop
    return best


def nodal_autospc(model: Model, eps: float = 1e-8) -> tuple[Model, np.ndarray]:
    """Remove the singular grid directions of a model's stiffness at its nominal parameters.

    Parameters
    ----------
    model : Model
    eps : float
        Relative eigenvalue threshold (Nastran's EPZERO is 1e-8).

    Returns
    -------
    model : Model
        Without the removed DOFs (or the same object when none is singular).
    fixed : ndarray, shape (k, 2)
        (grid id, component 1..6) of each removed DOF.
    """
    K = model.stiffness().tocsr()
    labels = model.dofmap.free_labels()
    key = labels[:, 0].astype(np.int64) * 2 + labels[:, 1] // 3
    order = np.argsort(key, kind="stable")
    ukey, start, count = np.unique(key[order], return_index=True, return_counts=True)
    drop: list[np.ndarray] = []
    for size in (1, 2, 3):
        sel = np.nonzero(count == size)[0]
        if sel.size == 0:
            continue
        G = order[start[sel][:, None] + np.arange(size)[None, :]]  # (g, size) free indices
        r = np.repeat(G, size, axis=1).ravel()
        c = np.tile(G, (1, size)).ravel()
        S = np.asarray(K[r, c]).reshape(-1, size, size)
        S = 0.5 * (S + S.transpose(0, 2, 1))
        ev = np.linalg.eigvalsh(S)
        top = ev[:, -1:].clip(0)
        nnull = np.sum(ev <= eps * top, axis=1)
        nnull[top[:, 0] <= 0] = size
        for d in range(1, size + 1):
            rows = np.nonzero(nnull == d)[0]
            if rows.size == 0:
                continue
            loc = np.tile(np.arange(size), (rows.size, 1)) if d == size else _choose(S[rows], d)
            drop.append(np.take_along_axis(G[rows], loc, axis=1).ravel())
    if not drop:
        return model, np.zeros((0, 2), dtype=np.int64)
    gone = np.unique(np.concatenate(drop))
    keep = np.setdiff1d(np.arange(model.n_dof), gone)
    fixed = np.column_stack([labels[gone, 0], labels[gone, 1] + 1]).astype(np.int64)
    log.info("AUTOSPC: %d singular DOF fixed (first: grid %d C%d)", len(gone), fixed[0, 0], fixed[0, 1])
    dm = model.dofmap
    dofmap = DofMap(dm.node_ids, dm.coords, dm.raw, dm.free[keep], sp.csr_matrix(dm.T[:, keep]))

    def cut(pieces):
        return tuple(Piece(p.name, p.substructure, p.matrix[keep][:, keep].tocsr(), p.stack) for p in pieces)

    out = dataclasses.replace(model, dofmap=dofmap, k_pieces=cut(model.k_pieces), m_pieces=cut(model.m_pieces))
    return out, fixed
