"""Springs: node to ground and node to node, one stiffness per component."""

from __future__ import annotations

import numpy as np

from ..errors import check_array
from .block import ElementBlock

_NAMES = ("T1", "T2", "T3", "R1", "R2", "R3")


def _pieces(stiffness: np.ndarray, pattern: np.ndarray, components) -> dict:
    n = stiffness.shape[0]
    out = {}
    for c in components:
        k = np.zeros((n,) + pattern.shape[1:])
        k[:] = pattern[c]
        out[_NAMES[c]] = k * stiffness[:, c, None, None]
    return out


def ground_springs(element_ids, nodes, stiffness, group, *, frame=None) -> ElementBlock:
    """Springs from nodes to the ground, with six components each.

    Parameters
    ----------
    element_ids : array_like, shape (n_elem,)
    nodes : array_like, shape (n_elem,)
    stiffness : array_like, shape (n_elem, 6)
        Rates for T1, T2, T3 [N/m] and R1, R2, R3 [N m/rad]; a zero component adds no DOF.
    group : str or array_like of str
    frame : ndarray, shape (3, 3), optional
        Rows are the spring axes in basic coordinates (default: basic axes).

    Returns
    -------
    ElementBlock
        One stiffness piece per non-zero component, named ``T1`` .. ``R3``.
    """
    kk = check_array("stiffness", stiffness, (None, 6), "fiu").astype(float)
    n = kk.shape[0]
    used = [c for c in range(6) if np.any(kk[:, c] != 0)]
    if frame is None:
        pattern = np.zeros((6, 6, 6))
        for c in range(6):
            pattern[c, c, c] = 1.0
        dofs = np.arange(6)
    else:
        R = np.asarray(frame, dtype=float)
        pattern = np.zeros((6, 6, 6))
        for c in range(6):
            a = R[c % 3] if c < 3 else R[c - 3]
            vec = np.zeros(6)
            vec[(0 if c < 3 else 3) : (3 if c < 3 else 6)] = a
            pattern[c] = np.outer(vec, vec)
        dofs = np.arange(6)
    keep = sorted({d for c in used for d in np.nonzero(np.any(pattern[c] != 0, axis=0))[0]})
    pattern = pattern[:, keep][:, :, keep]
    return ElementBlock(
        kind="spring1",
        element_ids=np.asarray(element_ids),
        nodes=np.asarray(nodes).reshape(n, 1),
        dof_node=np.zeros(len(keep), dtype=int),
        dof_comp=dofs[keep],
        k=_pieces(kk, pattern, used),
        m={},
        group=np.asarray(group, dtype=object),
    )


def node_springs(element_ids, nodes, stiffness, group) -> ElementBlock:
    """Springs between two nodes, per component in basic axes.

    Parameters
    ----------
    element_ids : array_like, shape (n_elem,)
    nodes : array_like, shape (n_elem, 2)
    stiffness : array_like, shape (n_elem, 6)
        Rates for T1..R3; a zero component adds no DOF.
    group : str or array_like of str

    Returns
    -------
    ElementBlock
        One stiffness piece per non-zero component.
    """
    kk = check_array("stiffness", stiffness, (None, 6), "fiu").astype(float)
    n = kk.shape[0]
    used = [c for c in range(6) if np.any(kk[:, c] != 0)]
    nd = 2 * len(used)
    pattern = np.zeros((6, nd, nd))
    for i, c in enumerate(used):
        a, b = i, len(used) + i
        pattern[c, a, a] = pattern[c, b, b] = 1.0
        pattern[c, a, b] = pattern[c, b, a] = -1.0
    return ElementBlock(
        kind="spring2",
        element_ids=np.asarray(element_ids),
        nodes=np.asarray(nodes).reshape(n, 2),
        dof_node=np.repeat([0, 1], len(used)),
        dof_comp=np.tile(np.asarray(used, dtype=int), 2),
        k=_pieces(kk, pattern, used),
        m={},
        group=np.asarray(group, dtype=object),
    )
