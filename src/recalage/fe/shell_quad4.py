"""Four-node flat shell (MITC4 bending and shear, drilling membrane), 24 DOF, basic coordinates.

- Membrane: bilinear displacements; the in-plane shear strain is sampled at the element centre
  (a B-bar form that removes parasitic shear in in-plane bending and keeps the element linear in
  the membrane stiffness A); drilling rotation by the Hughes-Brezzi penalty (2 x 2 points).
- Bending: bilinear rotations, curvatures at 2 x 2 Gauss points.
- Transverse shear: MITC4 (Bathe-Dvorkin) assumed covariant strains tied at the mid-sides, so the
  element does not lock when thin and keeps the shear flexibility of thick shells.
- Mass: consistent (bilinear, 2 x 2), or lumped.

Conventions (local frame, rotations, drilling) are those of :mod:`recalage.fe.shell`.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .block import ElementBlock
from .materials import ShellSection
from .shell import (DEFAULT_DRILLING, check_inputs, dof_transformation, frames, lumped_mass_pieces,
                    make_block, mass_pieces, section_properties, stiffness_pieces, to_material)

XI_NODES = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
_G = 1 / np.sqrt(3.0)
GAUSS_2X2 = np.array([[-_G, -_G], [_G, -_G], [_G, _G], [-_G, _G]])


def shape(xi: float, eta: float) -> tuple[np.ndarray, np.ndarray]:
    """Bilinear shape functions (4,) and their natural derivatives (2, 4) at (xi, eta)."""
    N = 0.25 * (1 + XI_NODES[:, 0] * xi) * (1 + XI_NODES[:, 1] * eta)
    dN = np.array([0.25 * XI_NODES[:, 0] * (1 + XI_NODES[:, 1] * eta),
                   0.25 * XI_NODES[:, 1] * (1 + XI_NODES[:, 0] * xi)])
    return N, dN


def _jacobian(xy: np.ndarray, dN: np.ndarray):
    J = np.einsum("ka,eaj->ekj", dN, xy)  # (n, 2, 2): [[x_xi, y_xi], [x_eta, y_eta]]
    det = J[:, 0, 0] * J[:, 1, 1] - J[:, 0, 1] * J[:, 1, 0]
    inv = np.empty_like(J)
    inv[:, 0, 0], inv[:, 1, 1] = J[:, 1, 1] / det, J[:, 0, 0] / det
    inv[:, 0, 1], inv[:, 1, 0] = -J[:, 0, 1] / det, -J[:, 1, 0] / det
    return J, det, inv


def _covariant_shear(xy: np.ndarray, xi: float, eta: float, direction: int) -> np.ndarray:
    """Covariant transverse shear gamma_xi (direction 0) or gamma_eta (1) at a point, (n, 24)."""
    N, dN = shape(xi, eta)
    J, _, _ = _jacobian(xy, dN)
    xd, yd = J[:, direction, 0], J[:, direction, 1]
    n_e = xy.shape[0]
    row = np.zeros((n_e, 24))
    for a in range(4):
        row[:, 6 * a + 2] = dN[direction, a]
        row[:, 6 * a + 4] = N[a] * xd  # beta_x = theta_y
        row[:, 6 * a + 3] = -N[a] * yd  # beta_y = -theta_x
    return row


def local_operators(xy: np.ndarray):
    """Strain operators of flat quadrilaterals in the element frame (local DOFs).

    Parameters
    ----------
    xy : ndarray, shape (n_elem, 4, 2)

    Returns
    -------
    Bm, Bk, Bs : ndarray, shapes (n_elem, 4, 3, 24), (n_elem, 4, 3, 24), (n_elem, 4, 2, 24)
        Membrane strain, curvature and transverse shear at the 2 x 2 Gauss points.
    bd : ndarray, shape (n_elem, 4, 24)
        Drilling residual theta_z - omega.
    Nt : ndarray, shape (n_elem, 4, 5, 24)
        Interpolation of (u, v, w, theta_x, theta_y).
    w : ndarray, shape (n_elem, 4)
        Gauss weight times det J [m^2].
    """
    n_e = xy.shape[0]
    _, dN0 = shape(0.0, 0.0)
    _, det0, inv0 = _jacobian(xy, dN0)
    dx0 = np.einsum("ekj,ja->eka", inv0, dN0)  # (n, 2, 4) at the centre
    gam = {  # tying points of MITC4
        "xi_m": _covariant_shear(xy, 0.0, -1.0, 0), "xi_p": _covariant_shear(xy, 0.0, 1.0, 0),
        "eta_m": _covariant_shear(xy, -1.0, 0.0, 1), "eta_p": _covariant_shear(xy, 1.0, 0.0, 1),
    }
    Bm = np.zeros((n_e, 4, 3, 24))
    Bk = np.zeros((n_e, 4, 3, 24))
    Bs = np.zeros((n_e, 4, 2, 24))
    bd = np.zeros((n_e, 4, 24))
    Nt = np.zeros((n_e, 4, 5, 24))
    w = np.zeros((n_e, 4))
    for g, (xi, eta) in enumerate(GAUSS_2X2):
        N, dN = shape(xi, eta)
        _, det, inv = _jacobian(xy, dN)
        if np.any(det <= 0):
            raise InputError(f"shell_quad4: element row {int(np.argmax(det <= 0))} is not convex or is "
                             "numbered inconsistently (det J <= 0)")
        w[:, g] = det
        dx = np.einsum("ekj,ja->eka", inv, dN)  # (n, 2, 4): d/dx, d/dy
        for a in range(4):
            u, v, wz, tx, ty, tz = (6 * a + i for i in range(6))
            Bm[:, g, 0, u] = dx[:, 0, a]
            Bm[:, g, 1, v] = dx[:, 1, a]
            Bm[:, g, 2, u] = dx0[:, 1, a]  # in-plane shear at the centre (B-bar)
            Bm[:, g, 2, v] = dx0[:, 0, a]
            Bk[:, g, 0, ty] = dx[:, 0, a]
            Bk[:, g, 1, tx] = -dx[:, 1, a]
            Bk[:, g, 2, ty] = dx[:, 1, a]
            Bk[:, g, 2, tx] = -dx[:, 0, a]
            bd[:, g, tz] = N[a]
            bd[:, g, v] = -0.5 * dx[:, 0, a]
            bd[:, g, u] = 0.5 * dx[:, 1, a]
            for i, dof in enumerate((u, v, wz, tx, ty)):
                Nt[:, g, i, dof] = N[a]
        cov = np.stack([0.5 * (1 - eta) * gam["xi_m"] + 0.5 * (1 + eta) * gam["xi_p"],
                        0.5 * (1 - xi) * gam["eta_m"] + 0.5 * (1 + xi) * gam["eta_p"]], axis=1)
        Bs[:, g] = np.einsum("ekj,ejd->ekd", inv, cov)  # [g_xz, g_yz] = J^-1 [g_xi, g_eta]
    return Bm, Bk, Bs, bd, Nt, w


def shell_quad4(element_ids, nodes, coords, section: ShellSection, group, *, lumped: bool = False,
                drilling: float = DEFAULT_DRILLING, material_axis=None, split: str = "entries") -> ElementBlock:
    """Four-node flat shell elements (MITC4), 6 DOF per node in basic coordinates.

    Parameters
    ----------
    element_ids : array_like, shape (n_elem,)
    nodes : array_like, shape (n_elem, 4)
        Node ids, numbered around the element (G1..G4, as CQUAD4).
    coords : ndarray, shape (n_elem, 4, 3)
        Node coordinates [m]; the element may be warped.
    section : ShellSection
        Section of every element of the call (its axes: material reference axis x1, see
        ``material_axis``).
    group : str or array_like of str, shape (n_elem,)
        Substructure labels.
    lumped : bool
        Lumped mass instead of consistent.
    drilling : float
        Drilling stiffness factor: penalty k_d = drilling * A66 on (theta_z - omega).
    material_axis : array_like, shape (3,) or (n_elem, 3), optional
        Direction of the section's x1 axis, projected onto each element (as Nastran's MCID);
        default the side G1-G2 (Nastran's THETA = 0).
    split : {"entries", "groups"}
        Stiffness pieces per non-zero constitutive entry (``"membrane:A11"``, ``"bending:D12"``,
        ``"shear:S11"``, ``"coupling:B11"``, ``"drill"``), or per family (``"membrane"``, ...).

    Returns
    -------
    ElementBlock
        kind ``"shell_quad4"``; mass pieces ``"translation"`` (rho_t), ``"rotation"`` (rho_i) and
        ``"offset"`` (rho_s, unsymmetric sections only). Properties: every entry of the section's
        matrices (``"A11"``, ...), ``"rho_t"``, ``"rho_i"``, ``"rho_s"``, ``"drilling"`` and, when
        known, ``"t"``, ``"E"``, ``"nu"``, ``"rho"``.
    """
    ids, nd, x = check_inputs("shell_quad4", element_ids, nodes, coords, section, 4)
    if not np.isfinite(drilling) or drilling < 0:
        raise InputError(f"shell_quad4: drilling factor must be >= 0, got {drilling}")
    R, xy, h, phi = frames(x, ids, material_axis)
    Bm, Bk, Bs, bd, Nt, w = local_operators(xy)
    G = dof_transformation(R, h)  # local projected DOFs = G @ basic DOFs
    Bm = to_material(np.matmul(Bm, G[:, None]), phi)
    Bk = to_material(np.matmul(Bk, G[:, None]), phi)
    Bs = to_material(np.matmul(Bs, G[:, None]), phi)
    bd = np.matmul(bd, G)
    k = stiffness_pieces(section, Bm, Bk, w, Bs, w, bd, w, drilling, split)
    if lumped:
        m = lumped_mass_pieces(section, R, w.sum(axis=1), 4)
    else:
        Nt = np.matmul(Nt, G[:, None])
        m = mass_pieces(section, Nt[:, :, 0], Nt[:, :, 1], Nt[:, :, 2], Nt[:, :, 3], Nt[:, :, 4], w)
    return make_block("shell_quad4", ids, nd, k, m, group, section_properties(section, len(ids), drilling), 4)
