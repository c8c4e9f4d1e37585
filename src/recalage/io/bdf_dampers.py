"""Viscous dampers of a Nastran deck: CDAMP1 (PDAMP), CDAMP2, CBUSH (PBUSH B), CVISC (PVISC).

The dampers become the model's viscous damping C [N s/m] (:attr:`recalage.model.Model.c_pieces`,
family ``"C"``): one piece per substructure, with a factor parameter ``c_<substructure>`` (value 1,
bounds [0.1, 10] by default; localisable and correctable as the stiffness and mass factors). The
substructure of a damper is its property (``"PDAMP 5"``, ``"PVISC 6"``, ``"PBUSH 8"``, shared
with the CBUSH's stiffness), ``"CDAMP2"`` for CDAMP2 cards, or the caller's element set.

Nastran's conventions (MSC Quick Reference Guide):

- CDAMP1/CDAMP2: a scalar damper B between component C1 of G1 and C2 of G2 (or to ground), in
  the grids' displacement axes (CD), C = B [[1, -1], [-1, 1]];
- CVISC: a viscous rod between G1 and G2, CE along the axis on the translations and CR about it
  on the rotations (PVISC);
- CBUSH: B1..B6 of its PBUSH in the element axes, at the spring point S, like the stiffness K1..K6
  (:func:`recalage.io.bdf_elements.cbush_blocks`).

The damping matrices act on the model's free DOFs (``T^T C_raw T``): a damper on a constrained
DOF (SPC, AUTOSPC) loses that end, as Nastran's. A damper end on a DOF that carries no stiffness
or mass in the model is an error (the DOF does not exist in the model).
"""

from __future__ import annotations

import dataclasses
import logging

import numpy as np
import scipy.sparse as sp

from ..errors import InputError
from ..fe.block import ElementBlock
from ..fe.stack import ElementStack
from ..model.model import ElementTable, Model, Piece
from ..model.parameters import Parameter, Term
from .bdf_elements import Context, _finite, cbush_blocks, scalar_blocks
from .bdf_frames import rotate_block

log = logging.getLogger(__name__)

#: cards read by this module (CBUSH and PBUSH are read by :mod:`recalage.io.bdf_elements` too)
DAMPER_CARDS = ("CDAMP1", "CDAMP2", "PDAMP", "CVISC", "PVISC")


def cvisc_blocks(ctx: Context, cards: list) -> list[ElementBlock]:
    """Viscous rods CVISC (PVISC CE axial, CR torsional), in the grids' displacement axes."""
    if not cards:
        return []
    n = len(cards)
    eids, nodes, ce, cr, groups = np.empty(n, np.int64), np.empty((n, 2), np.int64), np.empty(n), np.empty(n), []
    for i, e in enumerate(cards):
        where = f"CVISC {e.eid}"
        p = e.pid_ref
        if p is None or p.type != "PVISC":
            raise InputError(f"{where}: property {e.pid} is not a PVISC", source=ctx.source)
        c_e, c_r = p.ce, 0.0 if p.cr is None else p.cr
        _finite(where, ctx.source, CE=c_e, CR=c_r)
        if c_e < 0 or c_r < 0:
            raise InputError(f"{where}: PVISC {p.pid} has a negative CE or CR ({c_e}, {c_r})", source=ctx.source)
        eids[i], nodes[i], ce[i], cr[i] = e.eid, e.nodes[:2], c_e, c_r
        groups.append(ctx.label(int(e.eid), f"PVISC {p.pid}"))
    ii = ctx.index(nodes, "CVISC")
    d = ctx.xyz[ii[:, 1]] - ctx.xyz[ii[:, 0]]
    L = np.linalg.norm(d, axis=1)
    if np.any(L == 0):
        raise InputError(f"CVISC {int(eids[np.argmin(L)])}: its grids coincide (no axis)", source=ctx.source)
    a = d / L[:, None]
    nn = np.einsum("ei,ej->eij", a, a)
    m = np.zeros((n, 12, 12))
    for off, c in ((0, ce), (3, cr)):
        blk = c[:, None, None] * nn
        for r, s, sign in ((0, 0, 1), (6, 6, 1), (0, 6, -1), (6, 0, -1)):
            m[:, off + r: off + r + 3, off + s: off + s + 3] = sign * blk
    pieces = {"B": m}
    blk = ElementBlock("CVISC", eids, nodes, np.repeat([0, 1], 6), np.tile(np.arange(6), 2), pieces, {},
                       np.array(groups, object), {"CE": ce, "CR": cr})
    return [rotate_block(blk, ctx.frames[ii])]


def damper_blocks(ctx: Context, by_type: dict, bdf) -> list[ElementBlock]:
    """All damper blocks of a deck (CDAMP1/2 and CVISC popped from ``by_type``; CBUSH B read in place)."""
    blocks = []
    blocks += scalar_blocks(ctx, by_type.pop("CDAMP1", []), "CDAMP1")
    blocks += scalar_blocks(ctx, by_type.pop("CDAMP2", []), "CDAMP2")
    blocks += cvisc_blocks(ctx, by_type.pop("CVISC", []))
    bushes = [e for e in by_type.get("CBUSH", []) if e.pid_ref is not None and e.pid_ref.type == "PBUSH"
              and any(x not in (None, 0, 0.0) for x in (getattr(e.pid_ref, "Bi", None) or []))]
    if bushes:
        blocks += cbush_blocks(ctx, bushes, bdf, values="B")
    return blocks


def attach_dampers(model: Model, blocks: list[ElementBlock], *, parameters: bool = True, lower: float = 0.1,
                   upper: float = 10.0, source: str = "") -> Model:
    """The model with the dampers of ``blocks`` as viscous damping pieces, one per substructure.

    Parameters
    ----------
    model : Model
        Built from the deck's other elements (constraints and AUTOSPC applied).
    blocks : list of ElementBlock
        From :func:`damper_blocks` (damping matrices in ``k``).
    parameters : bool
        A factor parameter ``c_<substructure>`` per damper substructure (otherwise the pieces
        keep their deck values).
    lower, upper : float
        Bounds of the factors.

    Returns
    -------
    Model
        With the dampers' substructures added to ``substructures`` (when new), their elements to
        the element table and their matrices (with element stacks) as ``c_pieces``.
    """
    if not blocks:
        return model
    dm = model.dofmap
    subs = list(model.substructures)
    et = model.elements
    ids, kinds, esub, enodes = ([et.ids], [et.kind], [et.substructure], list(et.nodes)) if et is not None else \
        ([], [], [], [])
    row0 = 0 if et is None else et.n
    groups: dict[str, list] = {}
    T = dm.T.tocsr()
    for b in blocks:
        for s in dict.fromkeys(str(g) for g in b.group):
            if s not in subs:
                subs.append(s)
        ni = dm.node_index(b.nodes.ravel()).reshape(b.nodes.shape)
        codes = 6 * ni[:, b.dof_node] + b.dof_comp[None, :]
        pos = np.clip(np.searchsorted(dm.raw, codes), 0, max(dm.n_raw - 1, 0))
        ok = dm.raw[pos] == codes
        if not np.all(ok):
            e, j = np.argwhere(~ok)[0]
            raise InputError(f"{b.kind} {int(b.element_ids[e])}: grid {int(b.nodes[e, b.dof_node[j]])} component "
                             f"{int(b.dof_comp[j]) + 1} carries no stiffness or mass in the model; a damper alone "
                             "cannot hold a DOF", source=source or None)
        rows = np.arange(row0, row0 + b.n_elem)
        row0 += b.n_elem
        ids.append(b.element_ids)
        kinds.append(np.full(b.n_elem, b.kind, dtype=object))
        esub.append(np.array([subs.index(str(g)) for g in b.group], dtype=np.int64))
        enodes += [r for r in b.nodes]
        mats = sum(b.k.values())
        for s in dict.fromkeys(str(g) for g in b.group):
            mask = np.array([str(g) == s for g in b.group])
            groups.setdefault(s, []).append(ElementStack(rows[mask], pos[mask], mats[mask]))
    table = ElementTable(np.concatenate(ids), np.concatenate(kinds), np.concatenate(esub), tuple(enodes))
    model = dataclasses.replace(model, substructures=tuple(subs), elements=table)
    n_raw = dm.n_raw
    params, terms, pieces = list(model.parameters), list(model.terms), list(model.c_pieces)
    names = {p.name for p in params}
    for s, stacks in groups.items():
        mine = []
        for k, st in enumerate(stacks):
            C = (T.T @ st.assemble(n_raw) @ T).tocsr()
            C = 0.5 * (C + C.T)
            C.eliminate_zeros()
            if C.nnz == 0:
                continue
            mine.append(len(pieces))
            pieces.append(Piece(f"{s}/damper/{k + 1}" if len(stacks) > 1 else f"{s}/damper", subs.index(s), C, st))
        if not mine:
            log.warning("%s: the dampers of '%s' act on constrained DOFs only; ignored", source, s)
            continue
        if parameters:
            pname = f"c_{s}"
            if pname in names:
                raise InputError(f"parameter '{pname}' exists already", source=source or None)
            names.add(pname)
            params.append(Parameter(pname, 1.0, lower, upper, "stiffness_factor", s, ""))
            terms.append(Term("C", np.array(mine), np.array([len(params) - 1])))
    return dataclasses.replace(model, parameters=tuple(params), terms=tuple(terms), c_pieces=tuple(pieces))
