"""Shell sections: membrane, coupling, bending and transverse-shear stiffness, and mass per area.

A :class:`ShellSection` holds the resultant constitutive matrices of classical lamination theory
(first-order shear deformation), in the section's reference axes (x1 along the element's material
axis, x2 = n x x1, z along the element normal, positive up):

    [N]   [A  B] [eps0 ]          [Q_xz]       [gamma_xz]
    [M] = [B  D] [kappa]          [Q_yz] = S   [gamma_yz]

with membrane strains ``eps0 = (e_xx, e_yy, gamma_xy)`` (engineering shear), curvatures
``kappa = (k_xx, k_yy, 2 k_xy)`` defined so that the in-plane strain at height z is
``eps0 + z kappa``. Mass per area: ``rho_t`` (translation, includes the non-structural mass),
``rho_s`` (first moment, about the reference surface) and ``rho_i`` (rotary inertia).

Constructors follow Nastran: :func:`isotropic_section` (MAT1 + PSHELL), :func:`orthotropic_section`
(MAT8 + PSHELL, with the material angle THETA of the element card), :func:`laminate_section`
(PCOMP: plies bottom to top, each with a material, a thickness and an angle). Angles are in degrees,
measured from the reference axis x1 towards x2 (counter-clockwise about the normal).

Every function computing matrices accepts complex parameter values (complex-step derivatives).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from ..errors import InputError

SHEAR_FACTOR = 5.0 / 6.0  # Nastran PSHELL TS/T default 0.833333


# ---------------------------------------------------------------------------- materials
@dataclass(frozen=True)
class OrthotropicMaterial:
    """A plane-stress orthotropic lamina (Nastran MAT8).

    Attributes
    ----------
    E1, E2 : float
        Young's moduli along and across the fibres [Pa].
    nu12 : float
        Major Poisson ratio (strain in 2 from stress in 1); nu21 = nu12 E2 / E1.
    G12 : float
        In-plane shear modulus [Pa].
    G1z, G2z : float
        Transverse shear moduli in the 1-z and 2-z planes [Pa].
    rho : float
        Density [kg/m^3].
    name : str
    """

    E1: float
    E2: float
    nu12: float
    G12: float
    G1z: float
    G2z: float
    rho: float = 0.0
    name: str = ""

    def __post_init__(self):
        for attr in ("E1", "E2", "G12", "G1z", "G2z"):
            v = getattr(self, attr)
            if not np.isfinite(v) or v <= 0:
                raise InputError(f"material '{self.name}': {attr} must be positive and finite, got {v}")
        if not np.isfinite(self.rho) or self.rho < 0:
            raise InputError(f"material '{self.name}': rho must be non-negative, got {self.rho}")
        if not np.isfinite(self.nu12) or self.nu12**2 * self.E2 / self.E1 >= 1:
            raise InputError(f"material '{self.name}': nu12 = {self.nu12} makes the lamina not positive definite "
                             f"(need nu12^2 E2/E1 < 1)")

    @classmethod
    def isotropic(cls, E: float, nu: float, rho: float = 0.0, name: str = "") -> "OrthotropicMaterial":
        """An isotropic material (MAT1) as a special orthotropic one."""
        if not np.isfinite(E) or E <= 0:
            raise InputError(f"material '{name}': E must be positive and finite, got {E}")
        if not -1 < nu < 0.5:
            raise InputError(f"material '{name}': nu must be in (-1, 0.5), got {nu}")
        G = E / (2 * (1 + nu))
        return cls(E, E, nu, G, G, G, rho, name)


@dataclass(frozen=True)
class Ply:
    """One ply of a laminate (a PCOMP row).

    Attributes
    ----------
    material : OrthotropicMaterial
    thickness : float
        [m], positive.
    angle : float
        Fibre angle [deg] from the section's reference axis.
    """

    material: OrthotropicMaterial
    thickness: float
    angle: float = 0.0

    def __post_init__(self):
        if not np.isfinite(self.thickness) or self.thickness <= 0:
            raise InputError(f"ply of material '{self.material.name}': thickness must be positive, "
                             f"got {self.thickness}")
        if not np.isfinite(self.angle):
            raise InputError(f"ply of material '{self.material.name}': angle is not finite")


# ---------------------------------------------------------------------------- lamina matrices
def lamina_q(E1, E2, nu12, G12):
    """Reduced plane-stress stiffness of a lamina in its principal axes, shape (3, 3) [Pa]."""
    nu21 = nu12 * E2 / E1
    d = 1 - nu12 * nu21
    z = 0 * E1
    return np.array([[E1 / d, nu12 * E2 / d, z], [nu12 * E2 / d, E2 / d, z], [z, z, G12 + z]])


def rotate_q(Q, angle_deg: float):
    """In-plane stiffness of a lamina at ``angle_deg`` from the reference axis (Q-bar), shape (3, 3).

    With strains (e_xx, e_yy, gamma_xy), Qbar = T^T Q T where T maps reference-axis strains to
    lamina-axis strains.
    """
    T = strain_rotation(angle_deg)
    return T.T @ Q @ T


def strain_rotation(angle_deg) -> np.ndarray:
    """Engineering-strain transformation from reference axes to axes rotated by ``angle_deg``.

    Returns shape (3, 3), or (..., 3, 3) for an array of angles: ``eps' = T eps`` with
    eps = (e_xx, e_yy, gamma_xy).
    """
    a = np.deg2rad(np.asarray(angle_deg, dtype=float))
    c, s = np.cos(a), np.sin(a)
    T = np.empty(a.shape + (3, 3))
    T[..., 0, 0], T[..., 0, 1], T[..., 0, 2] = c * c, s * s, c * s
    T[..., 1, 0], T[..., 1, 1], T[..., 1, 2] = s * s, c * c, -c * s
    T[..., 2, 0], T[..., 2, 1], T[..., 2, 2] = -2 * c * s, 2 * c * s, c * c - s * s
    return T


def vector_rotation(angle_deg) -> np.ndarray:
    """Components of an in-plane vector in axes rotated by ``angle_deg``: shape (..., 2, 2)."""
    a = np.deg2rad(np.asarray(angle_deg, dtype=float))
    c, s = np.cos(a), np.sin(a)
    R = np.empty(a.shape + (2, 2))
    R[..., 0, 0], R[..., 0, 1], R[..., 1, 0], R[..., 1, 1] = c, s, -s, c
    return R


# ---------------------------------------------------------------------------- section
@dataclass(frozen=True)
class ShellSection:
    """Resultant stiffness and mass per area of a shell (reference surface at z = 0).

    Attributes
    ----------
    A : ndarray, shape (3, 3)
        Membrane stiffness [N/m].
    B : ndarray, shape (3, 3)
        Membrane-bending coupling [N].
    D : ndarray, shape (3, 3)
        Bending stiffness [N m].
    S : ndarray, shape (2, 2)
        Transverse shear stiffness, shear correction included [N/m]; (xz, yz).
    rho_t : float
        Translational mass per area [kg/m^2] (structural plus non-structural).
    rho_i : float
        Rotary inertia per area about the reference surface [kg] (rho t^3 / 12 for a plate).
    rho_s : float
        First mass moment per area about the reference surface [kg/m] (0 when symmetric).
    thickness : float, optional
        Total thickness [m] (for output and cross-checks).
    name : str
    info : dict
        Free-form description (e.g. ``{"E": ..., "nu": ...}`` for an isotropic section).
    """

    A: np.ndarray
    B: np.ndarray
    D: np.ndarray
    S: np.ndarray
    rho_t: float
    rho_i: float
    rho_s: float = 0.0
    thickness: float | None = None
    name: str = ""
    info: dict = field(default_factory=dict)

    def __post_init__(self):
        label = f"section '{self.name}'" if self.name else "section"
        mats = {}
        for attr, shape in (("A", (3, 3)), ("D", (3, 3)), ("S", (2, 2)), ("B", (3, 3))):
            a = np.asarray(getattr(self, attr))
            if a.shape != shape:
                raise InputError(f"{label}: array '{attr}' has shape {a.shape}, expected {shape}")
            if a.dtype.kind not in "fiu" or not np.all(np.isfinite(a)):
                raise InputError(f"{label}: array '{attr}' must be real and finite")
            a = np.array(a, dtype=float)
            scale = max(np.abs(a).max(), 1e-300)
            if attr == "B":  # coupling: compare with sqrt(|A| |D|), its natural scale
                scale = max(scale, np.sqrt(np.abs(mats["A"]).max() * np.abs(mats["D"]).max()))
            if np.abs(a - a.T).max() > 1e-9 * scale:
                raise InputError(f"{label}: array '{attr}' is not symmetric")
            a = 0.5 * (a + a.T)
            a.setflags(write=False)
            mats[attr] = a
            object.__setattr__(self, attr, a)
        full = np.block([[mats["A"], mats["B"]], [mats["B"], mats["D"]]])
        if np.linalg.eigvalsh(mats["A"]).min() <= 0:
            raise InputError(f"{label}: membrane stiffness 'A' is not positive definite")
        if np.linalg.eigvalsh(mats["D"]).min() <= 0:
            raise InputError(f"{label}: bending stiffness 'D' is not positive definite")
        if np.linalg.eigvalsh(mats["S"]).min() <= 0:
            raise InputError(f"{label}: transverse shear stiffness 'S' is not positive definite")
        # [[A, B], [B, D]] positive definite <=> D - B A^-1 B positive definite
        schur = mats["D"] - mats["B"] @ np.linalg.solve(mats["A"], mats["B"])
        if np.linalg.eigvalsh(0.5 * (schur + schur.T)).min() <= -1e-9 * np.abs(full).max():
            raise InputError(f"{label}: the stiffness [[A, B], [B, D]] is not positive definite")
        for attr in ("rho_t", "rho_i", "rho_s"):
            v = getattr(self, attr)
            if not np.isfinite(v):
                raise InputError(f"{label}: {attr} is not finite")
            object.__setattr__(self, attr, float(v))
        if self.rho_t < 0 or self.rho_i < 0:
            raise InputError(f"{label}: rho_t and rho_i must be non-negative (got {self.rho_t}, {self.rho_i})")
        if self.rho_s**2 > self.rho_t * self.rho_i * (1 + 1e-9):
            raise InputError(f"{label}: the section mass is not positive semi-definite (rho_s^2 > rho_t rho_i)")
        if self.thickness is not None and (not np.isfinite(self.thickness) or self.thickness <= 0):
            raise InputError(f"{label}: thickness must be positive, got {self.thickness}")

    def matrices(self) -> dict:
        """The four constitutive matrices by name: ``{"A", "B", "D", "S"}``."""
        return {"A": self.A, "B": self.B, "D": self.D, "S": self.S}


# ---------------------------------------------------------------------------- constructors
def laminate_matrices(plies: Sequence[Ply], *, z0=None, shear_factor=SHEAR_FACTOR, values=None) -> dict:
    """Classical lamination theory: A, B, D, S and the mass moments of a ply stack.

    Parameters
    ----------
    plies : sequence of Ply
        Bottom (most negative z) to top.
    z0 : float, optional
        z of the bottom surface [m]; default -t/2 (reference surface at mid-thickness).
    shear_factor : float
        Transverse shear correction k: S = k sum_k t_k Sbar_k.
    values : dict, optional
        Overrides for the parameters: keys ``"E1", "E2", "nu12", "G12", "G1z", "G2z", "rho"`` scale
        every ply's property by ``value / value_of_first_ply`` (so one ply material can be updated
        with complex values for derivatives), and ``"t"`` scales every ply thickness by
        ``t / t_total``. Used by the updating parameters.

    Returns
    -------
    dict with "A", "B", "D" (3, 3), "S" (2, 2), "rho_t", "rho_s", "rho_i", "t".
    """
    if not plies:
        raise InputError("a laminate needs at least one ply")
    values = {} if values is None else dict(values)
    first = plies[0].material
    t_nom = sum(p.thickness for p in plies)
    ts = values.get("t", t_nom) / t_nom
    props = ("E1", "E2", "nu12", "G12", "G1z", "G2z", "rho")
    scale = {}
    for k in props:
        base = getattr(first, k)
        if k not in values or (base == 0 and values[k] == 0):
            scale[k] = 1.0
        elif base == 0:
            raise InputError(f"laminate parameter '{k}': the first ply's value is 0, cannot scale it")
        else:
            scale[k] = values[k] / base
    thick = [p.thickness * ts for p in plies]
    t = sum(thick)
    zb = -t / 2 if z0 is None else z0 * ts
    A = B = D = S = 0
    rho_t = rho_s = rho_i = 0
    z = zb
    for p, h in zip(plies, thick):
        m = p.material
        q = lamina_q(m.E1 * scale["E1"], m.E2 * scale["E2"], m.nu12 * scale["nu12"], m.G12 * scale["G12"])
        qb = rotate_q(q, p.angle)
        R = vector_rotation(p.angle)
        zero = 0 * scale["G1z"]
        qs = np.array([[m.G1z * scale["G1z"], zero], [zero, m.G2z * scale["G2z"]]])
        qsb = R.T @ qs @ R
        z1 = z + h
        A = A + qb * (z1 - z)
        B = B + qb * (z1**2 - z**2) / 2
        D = D + qb * (z1**3 - z**3) / 3
        S = S + qsb * (z1 - z)
        r = m.rho * scale["rho"]
        rho_t = rho_t + r * (z1 - z)
        rho_s = rho_s + r * (z1**2 - z**2) / 2
        rho_i = rho_i + r * (z1**3 - z**3) / 3
        z = z1
    return {"A": A, "B": B, "D": D, "S": shear_factor * S, "rho_t": rho_t, "rho_s": rho_s, "rho_i": rho_i, "t": t}


def laminate_section(plies: Sequence[Ply], *, z0: float | None = None, nsm: float = 0.0,
                     shear_factor: float = SHEAR_FACTOR, name: str = "") -> ShellSection:
    """A laminate or sandwich (Nastran PCOMP, lamination theory).

    Parameters
    ----------
    plies : sequence of Ply
        Bottom to top; a sandwich core is a ply of a soft material.
    z0 : float, optional
        Bottom surface [m] relative to the reference surface; default -t/2.
    nsm : float
        Non-structural mass per area [kg/m^2].
    shear_factor : float
        Transverse shear correction applied to S (5/6 by default).
    name : str

    Returns
    -------
    ShellSection
    """
    if not np.isfinite(nsm) or nsm < 0:
        raise InputError(f"section '{name}': nsm must be non-negative, got {nsm}")
    m = laminate_matrices(plies, z0=z0, shear_factor=shear_factor)
    return ShellSection(m["A"], m["B"], m["D"], m["S"], m["rho_t"] + nsm, m["rho_i"], m["rho_s"], m["t"], name,
                        {"plies": tuple(plies), "z0": z0, "nsm": nsm, "shear_factor": shear_factor})


def orthotropic_section(E1: float, E2: float, nu12: float, G12: float, G1z: float, G2z: float, rho: float,
                        t: float, angle: float = 0.0, *, nsm: float = 0.0, shear_factor: float = SHEAR_FACTOR,
                        bending_ratio: float = 1.0, name: str = "") -> ShellSection:
    """A homogeneous orthotropic shell (Nastran MAT8 + PSHELL).

    Parameters
    ----------
    E1, E2, nu12, G12, G1z, G2z : float
        MAT8 moduli [Pa] and Poisson ratio.
    rho : float
        Density [kg/m^3].
    t : float
        Thickness [m].
    angle : float
        Material axis 1 [deg] from the element's material reference axis (THETA).
    nsm : float
        Non-structural mass per area [kg/m^2].
    shear_factor : float
        TS/T of PSHELL (5/6).
    bending_ratio : float
        12 I / T^3 of PSHELL (1 for a solid plate): scales D.
    """
    mat = OrthotropicMaterial(E1, E2, nu12, G12, G1z, G2z, rho, name)
    sec = laminate_section([Ply(mat, t, angle)], nsm=nsm, shear_factor=shear_factor, name=name)
    info = dict(sec.info, kind="orthotropic", bending_ratio=bending_ratio)
    return ShellSection(sec.A, sec.B, sec.D * bending_ratio, sec.S, sec.rho_t, sec.rho_i, sec.rho_s, t, name, info)


def isotropic_section(E: float, nu: float, rho: float, t: float, nsm: float = 0.0, *,
                      shear_factor: float = SHEAR_FACTOR, name: str = "") -> ShellSection:
    """A homogeneous isotropic shell (Nastran MAT1 + PSHELL).

    Parameters
    ----------
    E : float
        Young's modulus [Pa].
    nu : float
        Poisson ratio.
    rho : float
        Density [kg/m^3].
    t : float
        Thickness [m].
    nsm : float
        Non-structural mass per area [kg/m^2].
    shear_factor : float
        Transverse shear correction (5/6).

    Returns
    -------
    ShellSection
        With ``info = {"kind": "isotropic", "E", "nu", "rho", "t", "nsm"}``.
    """
    if not np.isfinite(t) or t <= 0:
        raise InputError(f"section '{name}': thickness must be positive, got {t}")
    if not np.isfinite(nsm) or nsm < 0:
        raise InputError(f"section '{name}': nsm must be non-negative, got {nsm}")
    mat = OrthotropicMaterial.isotropic(E, nu, rho, name)
    m = laminate_matrices([Ply(mat, t, 0.0)], shear_factor=shear_factor)
    # exact zeros where isotropy says so (A16, A26, B, ...)
    for k in ("A", "D"):
        m[k][0, 2] = m[k][2, 0] = m[k][1, 2] = m[k][2, 1] = 0.0
    return ShellSection(m["A"], np.zeros((3, 3)), m["D"], m["S"], m["rho_t"] + nsm, m["rho_i"], 0.0, t, name,
                        {"kind": "isotropic", "E": E, "nu": nu, "rho": rho, "t": t, "nsm": nsm,
                         "shear_factor": shear_factor})
