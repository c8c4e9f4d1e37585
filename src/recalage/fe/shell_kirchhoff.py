"""Discrete Kirchhoff bending (DKQ, DKT): thin-shell curvature operators linear in D.

The rotations beta = (beta_x, beta_y) = (theta_y, -theta_x) are interpolated quadratically (8-node
serendipity on the quadrilateral, 6-node on the triangle); the mid-side values are eliminated by
the discrete Kirchhoff constraints on each side (i, j) of length L and tangent s:
``w_s + beta_s = 0`` at the corners and at the mid-side with w cubic along the side, and
``beta_n`` linear along the side. This gives, at the mid-side,

    beta_k = -3/(2L) (w_j - w_i) s + (n n^T / 2 - s s^T / 4) (beta_i + beta_j)

(Batoz and Tahar, 1982; Batoz, Bathe and Ho, 1980). The elements have no transverse shear
strain: the section's S is not used. The map from nodal DOFs to curvatures is geometric only, so
the stiffness stays exactly linear in the entries of D (and B).
"""

from __future__ import annotations

import numpy as np


def _beta_rows(n_dof: int, node: int) -> np.ndarray:
    """(2, n_dof): beta_x = theta_y, beta_y = -theta_x of a corner node."""
    r = np.zeros((2, n_dof))
    r[0, 6 * node + 4] = 1.0
    r[1, 6 * node + 3] = -1.0
    return r


def midside_rotations(xy: np.ndarray, edges) -> np.ndarray:
    """Mid-side rotations beta_k as maps of the nodal DOFs, shape (n_elem, n_edges, 2, 6 nn)."""
    n_e, nn = xy.shape[0], xy.shape[1]
    nd = 6 * nn
    out = np.zeros((n_e, len(edges), 2, nd))
    for k, (i, j) in enumerate(edges):
        d = xy[:, j] - xy[:, i]
        L = np.linalg.norm(d, axis=1)
        s = d / L[:, None]
        nrm = np.stack([s[:, 1], -s[:, 0]], axis=1)
        P = 0.5 * np.einsum("ea,eb->eab", nrm, nrm) - 0.25 * np.einsum("ea,eb->eab", s, s)
        bsum = _beta_rows(nd, i) + _beta_rows(nd, j)
        out[:, k] = np.einsum("eab,bd->ead", P, bsum)
        out[:, k, :, 6 * j + 2] += -1.5 * s / L[:, None]
        out[:, k, :, 6 * i + 2] += 1.5 * s / L[:, None]
    return out


def curvature(inv_j: np.ndarray, d_corner: np.ndarray, d_mid: np.ndarray, beta_mid: np.ndarray) -> np.ndarray:
    """Curvature operator at one point, shape (n_elem, 3, 6 nn).

    Parameters
    ----------
    inv_j : ndarray, shape (n_elem, 2, 2)
        Inverse Jacobian at the point (natural -> Cartesian derivatives).
    d_corner, d_mid : ndarray, shapes (2, nn), (2, n_edges)
        Natural derivatives of the quadratic corner and mid-side shape functions.
    beta_mid : ndarray, shape (n_elem, n_edges, 2, 6 nn)
    """
    nn = d_corner.shape[1]
    nd = 6 * nn
    dc = np.einsum("ekj,ja->eka", inv_j, d_corner)  # (n, 2, nn) d/dx, d/dy
    dm = np.einsum("ekj,jm->ekm", inv_j, d_mid)
    # beta derivatives: (n, 2 [d/dx, d/dy], 2 [beta_x, beta_y], nd)
    grad = np.zeros((inv_j.shape[0], 2, 2, nd))
    for a in range(nn):
        br = _beta_rows(nd, a)
        grad += dc[:, :, a, None, None] * br[None, None]
    grad += np.einsum("ekm,emcd->ekcd", dm, beta_mid)
    B = np.empty((inv_j.shape[0], 3, nd))
    B[:, 0] = grad[:, 0, 0]  # beta_x,x
    B[:, 1] = grad[:, 1, 1]  # beta_y,y
    B[:, 2] = grad[:, 1, 0] + grad[:, 0, 1]  # beta_x,y + beta_y,x
    return B
