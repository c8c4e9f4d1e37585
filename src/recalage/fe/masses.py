"""Point masses with rotary inertia and an optional offset (as Nastran's CONM2)."""

from __future__ import annotations

import numpy as np

from ..errors import check_array
from .block import ElementBlock


def skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrices, shape (..., 3, 3), of vectors (..., 3)."""
    v = np.asarray(v, dtype=float)
    s = np.zeros(v.shape[:-1] + (3, 3))
    s[..., 0, 1], s[..., 0, 2] = -v[..., 2], v[..., 1]
    s[..., 1, 0], s[..., 1, 2] = v[..., 2], -v[..., 0]
    s[..., 2, 0], s[..., 2, 1] = -v[..., 1], v[..., 0]
    return s


def point_masses(element_ids, nodes, mass, group, *, inertia=None, offset=None) -> ElementBlock:
    """Concentrated masses at nodes.

    Parameters
    ----------
    element_ids : array_like, shape (n_elem,)
    nodes : array_like, shape (n_elem,)
    mass : array_like, shape (n_elem,)
        Mass [kg].
    group : str or array_like of str
    inertia : array_like, shape (n_elem, 3, 3), optional
        Inertia tensor about the centre of gravity [kg m^2], basic axes.
    offset : array_like, shape (n_elem, 3), optional
        Position of the centre of gravity relative to the node [m].

    Returns
    -------
    ElementBlock
        One mass piece ``mass`` over the six DOF of each node (three when there is no inertia
        and no offset).
    """
    m = check_array("mass", mass, (None,), "fiu").astype(float)
    n = m.shape[0]
    rot = inertia is not None or offset is not None
    I = np.zeros((n, 3, 3)) if inertia is None else check_array("inertia", inertia, (n, 3, 3), "fiu")
    if not rot:
        mm = np.zeros((n, 3, 3))
        mm[:, [0, 1, 2], [0, 1, 2]] = m[:, None]
        comps = np.arange(3)
    else:
        e = np.zeros((n, 3)) if offset is None else check_array("offset", offset, (n, 3), "fiu")
        # u_cg = u + theta x e = u - skew(e) theta
        Tm = np.zeros((n, 6, 6))
        Tm[:, :3, :3] = np.eye(3)
        Tm[:, :3, 3:] = -skew(e)
        Tm[:, 3:, 3:] = np.eye(3)
        mc = np.zeros((n, 6, 6))
        mc[:, [0, 1, 2], [0, 1, 2]] = m[:, None]
        mc[:, 3:, 3:] = I
        mm = np.einsum("eji,ejk,ekl->eil", Tm, mc, Tm)
        comps = np.arange(6)
    return ElementBlock(
        kind="mass",
        element_ids=np.asarray(element_ids),
        nodes=np.asarray(nodes).reshape(n, 1),
        dof_node=np.zeros(len(comps), dtype=int),
        dof_comp=comps,
        k={},
        m={"mass": mm},
        group=np.asarray(group, dtype=object),
    )
