"""Planar Euler-Bernoulli beam along the x axis: transverse T2 displacement and R3 rotation."""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .block import ElementBlock


def beam2d(element_ids, nodes, coords, E, I, A, rho, group, *, lumped: bool = False) -> ElementBlock:
    """Hermite beam elements bending in the x-y plane (2 DOF per node: T2, R3).

    Parameters
    ----------
    element_ids : array_like, shape (n_elem,)
    nodes : array_like, shape (n_elem, 2)
        Node ids of the two ends.
    coords : ndarray, shape (n_elem, 2, 3)
        End coordinates [m]; the elements must lie along the x axis.
    E, I, A, rho : float or array_like, shape (n_elem,)
        Young's modulus [Pa], second moment of area [m^4], area [m^2], density [kg/m^3].
    group : str or array_like of str, shape (n_elem,)
    lumped : bool
        Lumped translational mass (rho A L / 2 per node) instead of the consistent mass.

    Returns
    -------
    ElementBlock
        Pieces ``k["bending"]`` and ``m["translation"]``.
    """
    x = np.asarray(coords, dtype=float)
    d = x[:, 1] - x[:, 0]
    L = np.linalg.norm(d, axis=1)
    if np.any(L <= 0):
        raise InputError(f"beam2d element {np.asarray(element_ids)[np.argmin(L)]} has zero length")
    if np.any(np.abs(d[:, 1:]) > 1e-9 * L[:, None]):
        raise InputError("beam2d elements must lie along the x axis (use the 3D frame element otherwise)")
    n = L.shape[0]
    E, I, A, rho = (np.broadcast_to(np.asarray(v, dtype=float), (n,)) for v in (E, I, A, rho))
    sgn = np.sign(d[:, 0])
    # DOF order: w1, th1, w2, th2 (rotation sign follows the element direction)
    c = E * I / L**3
    k = np.empty((n, 4, 4))
    k[:] = np.array([[12, 6, -12, 6], [6, 4, -6, 2], [-12, -6, 12, -6], [6, 2, -6, 4]], dtype=float)
    scale = np.array([1, 1, 1, 1], dtype=float)
    Lm = np.stack([np.ones(n), L, np.ones(n), L], axis=1)
    k *= c[:, None, None] * Lm[:, :, None] * Lm[:, None, :]
    if lumped:
        m = np.zeros((n, 4, 4))
        m[:, 0, 0] = m[:, 2, 2] = rho * A * L / 2
    else:
        m = np.empty((n, 4, 4))
        m[:] = np.array([[156, 22, 54, -13], [22, 4, 13, -3], [54, 13, 156, -22], [-13, -3, -22, 4]], float)
        m *= (rho * A * L / 420)[:, None, None] * Lm[:, :, None] * Lm[:, None, :]
    # an element pointing along -x: flip the rotation DOFs' sign
    flip = np.stack([np.ones(n), sgn, np.ones(n), sgn], axis=1) * scale
    k *= flip[:, :, None] * flip[:, None, :]
    m *= flip[:, :, None] * flip[:, None, :]
    return ElementBlock(
        kind="beam2d",
        element_ids=np.asarray(element_ids),
        nodes=np.asarray(nodes),
        dof_node=np.array([0, 0, 1, 1]),
        dof_comp=np.array([1, 5, 1, 5]),
        k={"bending": k},
        m={"translation": m},
        group=np.asarray(group, dtype=object),
        properties={"E": E.copy(), "rho": rho.copy()},
    )
