"""3D frame element: axial, torsion and bending in two planes (Euler-Bernoulli or Timoshenko).

Local axes follow Nastran's CBAR: x from end A to end B, the orientation vector v lies in the
local x-y plane, z = x cross v, y = z cross x. ``Iz`` resists bending in the x-y plane (plane 1),
``Iy`` bending in the x-z plane (plane 2).
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .block import ElementBlock


def local_axes(coords: np.ndarray, orientation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation matrices and lengths of frame elements.

    Parameters
    ----------
    coords : ndarray, shape (n_elem, 2, 3)
    orientation : ndarray, shape (n_elem, 3) or (3,)
        Vector in the local x-y plane.

    Returns
    -------
    R : ndarray, shape (n_elem, 3, 3)
        Rows are the local x, y, z axes in basic coordinates.
    L : ndarray, shape (n_elem,)
    """
    d = coords[:, 1] - coords[:, 0]
    L = np.linalg.norm(d, axis=1)
    if np.any(L <= 0):
        raise InputError(f"frame element {int(np.argmin(L))} (row) has zero length")
    ex = d / L[:, None]
    v = np.broadcast_to(np.asarray(orientation, dtype=float), ex.shape)
    ez = np.cross(ex, v)
    nz = np.linalg.norm(ez, axis=1)
    if np.any(nz < 1e-8 * np.linalg.norm(v, axis=1).clip(1e-300)):
        raise InputError(f"frame element {int(np.argmin(nz))} (row): orientation vector is parallel to its axis")
    ez /= nz[:, None]
    ey = np.cross(ez, ex)
    return np.stack([ex, ey, ez], axis=1), L


def _bending(n, L, EI, phi):
    """Bending stiffness in one plane, local DOF order (w1, th1, w2, th2), th = dw/dx."""
    c = EI / (L**3 * (1 + phi))
    k = np.zeros((n, 4, 4))
    k[:, 0, 0] = k[:, 2, 2] = 12 * c
    k[:, 0, 2] = k[:, 2, 0] = -12 * c
    k[:, 0, 1] = k[:, 1, 0] = k[:, 0, 3] = k[:, 3, 0] = 6 * L * c
    k[:, 2, 1] = k[:, 1, 2] = k[:, 2, 3] = k[:, 3, 2] = -6 * L * c
    k[:, 1, 1] = k[:, 3, 3] = (4 + phi) * L**2 * c
    k[:, 1, 3] = k[:, 3, 1] = (2 - phi) * L**2 * c
    return k


def _bending_mass(n, L, mu):
    base = np.array([[156, 22, 54, -13], [22, 4, 13, -3], [54, 13, 156, -22], [-13, -3, -22, 4]], float)
    Lm = np.stack([np.ones(n), L, np.ones(n), L], axis=1)
    return base[None] * (mu * L / 420)[:, None, None] * Lm[:, :, None] * Lm[:, None, :]


def _rotary_mass(n, L, rI):
    """Rotary inertia of the section in one plane, order (w1, th1, w2, th2).

    The section rotation is interpolated linearly between the nodal rotations (in a Timoshenko
    element they are not the slope of w), so the kinetic energy converges to int rho I psi_t^2.
    """
    m = np.zeros((n, 4, 4))
    m[:, 1, 1] = m[:, 3, 3] = rI * L / 3
    m[:, 1, 3] = m[:, 3, 1] = rI * L / 6
    return m


def frame3d(
    element_ids,
    nodes,
    coords,
    orientation,
    *,
    E,
    G,
    A,
    Iy,
    Iz,
    J,
    rho,
    group,
    timoshenko: bool = False,
    shear_factor_y: float | np.ndarray = 5 / 6,
    shear_factor_z: float | np.ndarray = 5 / 6,
    lumped: bool = False,
    nsm=0.0,
    rotary_inertia: bool | None = None,
) -> ElementBlock:
    """3D frame elements, 12 DOF, in basic coordinates.

    Parameters
    ----------
    element_ids : array_like, shape (n_elem,)
    nodes : array_like, shape (n_elem, 2)
    coords : ndarray, shape (n_elem, 2, 3)
        End coordinates [m].
    orientation : array_like, shape (n_elem, 3) or (3,)
        Orientation vector v (in the local x-y plane).
    E, G : float or array_like, shape (n_elem,)
        Young's and shear moduli [Pa].
    A, Iy, Iz, J : float or array_like
        Area [m^2], second moments [m^4] (Iz: bending in the local x-y plane), torsion constant [m^4].
    rho : float or array_like
        Density [kg/m^3].
    timoshenko : bool
        Add shear flexibility with shear areas ``k_y A`` and ``k_z A``.
    lumped : bool
        Lumped mass: rho A L / 2 on each translation and rho (Iy + Iz) L / 2 on the torsion
        rotation; bending rotations carry rho I L / 2 with rotary inertia, nothing otherwise.
    nsm : float or array_like
        Non-structural mass per length [kg/m].
    rotary_inertia : bool, optional
        Add the rotary inertia of the section in bending (rho Iz, rho Iy per length, rotation
        interpolated linearly). Default: with ``timoshenko``, as Timoshenko's theory has it.

    Returns
    -------
    ElementBlock
        Stiffness pieces ``axial``, ``torsion``, ``bending``; mass piece ``translation`` (with
        the torsional inertia). Every stiffness piece is proportional to E when G/E is fixed.
    """
    x = np.asarray(coords, dtype=float)
    n = x.shape[0]
    R, L = local_axes(x, orientation)
    E, G, A, Iy, Iz, J, rho, nsm = (
        np.broadcast_to(np.asarray(v, dtype=float), (n,)).copy() for v in (E, G, A, Iy, Iz, J, rho, nsm)
    )
    ky = np.broadcast_to(np.asarray(shear_factor_y, dtype=float), (n,))
    kz = np.broadcast_to(np.asarray(shear_factor_z, dtype=float), (n,))
    if timoshenko:
        with np.errstate(divide="ignore"):
            phi_y = np.where(G * A > 0, 12 * E * Iz / (G * ky * A * L**2), 0.0)  # bending in x-y (about z)
            phi_z = np.where(G * A > 0, 12 * E * Iy / (G * kz * A * L**2), 0.0)  # bending in x-z (about y)
    else:
        phi_y = phi_z = np.zeros(n)
    ka, kt, kb = _local_stiffness(L, E, G, A, Iy, Iz, J, phi_y, phi_z)
    with_rotary = timoshenko if rotary_inertia is None else bool(rotary_inertia)
    mt = _local_mass(L, rho, A, nsm, Iy, Iz, lumped=lumped, rotary=with_rotary)
    # to basic coordinates: T = blockdiag(R, R, R, R); k_basic = T^T k T
    T = np.zeros((n, 12, 12))
    for b in range(4):
        T[:, 3 * b : 3 * b + 3, 3 * b : 3 * b + 3] = R
    def rot(k):
        return np.einsum("eji,ejk,ekl->eil", T, k, T)
    return ElementBlock(
        kind="frame",
        element_ids=np.asarray(element_ids),
        nodes=np.asarray(nodes),
        dof_node=np.repeat([0, 1], 6),
        dof_comp=np.tile(np.arange(6), 2),
        k={"axial": rot(ka), "torsion": rot(kt), "bending": rot(kb)},
        m={"translation": rot(mt)},
        group=np.asarray(group, dtype=object),
        properties={"E": E, "rho": rho},
    )


#: local DOF order per node: u v w thx thy thz; bending in x-y uses (v, thz), in x-z (w, thy)
_IY = [1, 5, 7, 11]
_IZ = [2, 4, 8, 10]
_SZ = np.array([1, -1, 1, -1], float)   # thy = -dw/dx


def _local_stiffness(L, E, G, A, Iy, Iz, J, phi_y, phi_z):
    """Axial, torsion and bending stiffness stacks in local coordinates, each (n, 12, 12)."""
    n = L.shape[0]
    ka = np.zeros((n, 12, 12))
    kt = np.zeros((n, 12, 12))
    kb = np.zeros((n, 12, 12))
    a = E * A / L
    for i, j, s in ((0, 0, 1), (6, 6, 1), (0, 6, -1), (6, 0, -1)):
        ka[:, i, j] = s * a
    t = G * J / L
    for i, j, s in ((3, 3, 1), (9, 9, 1), (3, 9, -1), (9, 3, -1)):
        kt[:, i, j] = s * t
    kb[np.ix_(np.arange(n), _IY, _IY)] = _bending(n, L, E * Iz, phi_y)
    kz_ = _bending(n, L, E * Iy, phi_z)
    kb[np.ix_(np.arange(n), _IZ, _IZ)] = kz_ * _SZ[None, :, None] * _SZ[None, None, :]
    return ka, kt, kb


def _local_mass(L, rho, A, nsm, Iy, Iz, *, lumped: bool, rotary: bool):
    """Mass stack in local coordinates, (n, 12, 12): translation, torsion, optional rotary inertia."""
    n = L.shape[0]
    iy_, iz_, sz = _IY, _IZ, _SZ
    mu = rho * A + nsm
    mt = np.zeros((n, 12, 12))
    if lumped:
        for i in (0, 1, 2, 6, 7, 8):
            mt[:, i, i] = mu * L / 2
        for i in (3, 9):
            mt[:, i, i] = rho * (Iy + Iz) * L / 2
    else:
        for i, j, c in ((0, 0, 2), (6, 6, 2), (0, 6, 1), (6, 0, 1)):
            mt[:, i, j] = c * mu * L / 6
        Ip = rho * (Iy + Iz)
        for i, j, c in ((3, 3, 2), (9, 9, 2), (3, 9, 1), (9, 3, 1)):
            mt[:, i, j] = c * Ip * L / 6
        mt[np.ix_(np.arange(n), iy_, iy_)] = _bending_mass(n, L, mu)
        mt[np.ix_(np.arange(n), iz_, iz_)] = _bending_mass(n, L, mu) * sz[None, :, None] * sz[None, None, :]
    if rotary:
        if lumped:
            for i, rI in ((4, rho * Iy), (10, rho * Iy), (5, rho * Iz), (11, rho * Iz)):
                mt[:, i, i] += rI * L / 2
        else:
            mt[np.ix_(np.arange(n), iy_, iy_)] += _rotary_mass(n, L, rho * Iz)
            mt[np.ix_(np.arange(n), iz_, iz_)] += _rotary_mass(n, L, rho * Iy) * sz[None, :, None] * sz[None, None, :]
    return mt
