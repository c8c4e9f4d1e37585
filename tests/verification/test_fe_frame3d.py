"""3D frame element: axial, torsion and two-plane bending frequencies against closed forms.

The bar's axis is oblique to the basic axes and the orientation vector is arbitrary, so the
local frame, the transformation to basic coordinates and the assignment of Iy / Iz to the
bending planes are all exercised. Modes are told apart by where their strain energy sits (the
model's ``axial``, ``torsion`` and ``bending`` pieces) and by the direction of the tip motion.
"""

import numpy as np
import pytest

from recalage.fe import frame3d, modes
from recalage.model import ModelBuilder

E, NU, RHO = 210e9, 0.3, 7850.0
G = E / (2 * (1 + NU))
L = 2.0
A, IY, IZ, J = 1.8e-3, 2.0e-7, 5.0e-7, 3.0e-7
AXIS = np.array([1.0, 2.0, 2.0]) / 3.0
ORIGIN = np.array([0.5, -0.3, 0.2])
V = np.array([0.3, -0.8, 0.5])
CANTILEVER_BETA_L = np.array([1.875104, 4.694091, 7.854757, 10.995541, 14.137168])


def local_y_z():
    ey = V - (V @ AXIS) * AXIS
    ey /= np.linalg.norm(ey)
    return ey, np.cross(AXIS, ey)


def oblique_cantilever(n_elem: int, *, lumped: bool = False):
    """Fixed-free bar along AXIS: node 0 clamped."""
    s = np.linspace(0.0, L, n_elem + 1)
    xyz = ORIGIN + s[:, None] * AXIS
    b = ModelBuilder("bar")
    b.add_nodes(np.arange(n_elem + 1), xyz)
    conn = np.column_stack([np.arange(n_elem), np.arange(1, n_elem + 1)])
    b.add_block(frame3d(np.arange(n_elem), conn, b.coordinates(conn), V, E=E, G=G, A=A, Iy=IY, Iz=IZ, J=J,
                        rho=RHO, group="bar", lumped=lumped))
    b.fix(0)
    return b.build(())


def classify(model, n_modes):
    """Frequencies [Hz] and family of each mode: axial, torsion, bending-y (local y), bending-z."""
    K, M = model.stiffness(), model.mass()
    r = modes(K, M, n_modes)
    phi = r.shapes
    energy = {p.name.rsplit("/", 1)[-1]: np.einsum("ij,ij->j", phi, p.matrix @ phi) for p in model.k_pieces}
    total = sum(energy.values())
    ey, ez = local_y_z()
    nodal = model.dofmap.nodal(phi)          # (n_nodes, 6, n_modes)
    tip = nodal[-1, :3, :]                   # tip translation
    fam = []
    for j in range(n_modes):
        frac = {k: v[j] / total[j] for k, v in energy.items()}
        kind = max(frac, key=frac.get)
        assert frac[kind] > 0.999, f"mode {j} is not a pure {kind} mode: {frac}"
        if kind == "bending":
            kind = "bending-y" if abs(tip[:, j] @ ey) > abs(tip[:, j] @ ez) else "bending-z"
            # the tip moves in the bending plane, perpendicular to the axis
            assert abs(tip[:, j] @ AXIS) < 1e-6 * np.linalg.norm(tip[:, j])
        fam.append(kind)
    return r.frequencies_hz, np.array(fam)


def closed_forms(n):
    k = np.arange(1, n + 1)
    return {
        "axial": (2 * k - 1) / (4 * L) * np.sqrt(E / RHO),
        "torsion": (2 * k - 1) / (4 * L) * np.sqrt(G * J / (RHO * (IY + IZ))),
        # local x-y plane (motion along local y) is resisted by Iz, x-z plane by Iy
        "bending-y": CANTILEVER_BETA_L[:n] ** 2 / (2 * np.pi * L**2) * np.sqrt(E * IZ / (RHO * A)),
        "bending-z": CANTILEVER_BETA_L[:n] ** 2 / (2 * np.pi * L**2) * np.sqrt(E * IY / (RHO * A)),
    }


@pytest.mark.parametrize("lumped", [False, True], ids=["consistent", "lumped"])
def test_oblique_frame_axial_torsion_and_bending_converge_to_closed_forms(lumped):
    n_take = 2
    ref = closed_forms(n_take)
    errors = {k: [] for k in ref}
    for n_elem in (8, 16, 32, 96):
        f, fam = classify(oblique_cantilever(n_elem, lumped=lumped), 26)
        for k, fr in ref.items():
            got = f[fam == k][:n_take]
            assert got.size == n_take, f"{k}: found {got.size} modes"
            errors[k].append(np.abs(got / fr - 1))
    for k, e in errors.items():
        e = np.array(e)
        assert np.all(np.diff(e, axis=0) < 0), f"{k} does not converge: {e}"
        assert np.all(e[-1] < 2e-4), f"{k}: {e[-1]}"


def test_bending_planes_follow_the_orientation_vector():
    """Iz resists motion along the local y axis (in the plane of v), Iy motion along local z."""
    f, fam = classify(oblique_cantilever(12), 6)
    ref = closed_forms(1)
    fy = f[fam == "bending-y"][0]
    fz = f[fam == "bending-z"][0]
    assert fy == pytest.approx(ref["bending-y"][0], rel=1e-4)
    assert fz == pytest.approx(ref["bending-z"][0], rel=1e-4)
    assert fy > fz  # Iz > Iy


# ---------------------------------------------------------------- Timoshenko: NAFEMS FV5
FV5_E, FV5_NU, FV5_RHO, FV5_L, FV5_SIDE = 200e9, 0.3, 8000.0, 10.0, 2.0
FV5_REF = np.array([42.65, 42.65, 71.20, 125.00, 148.15, 148.15, 213.61, 283.47, 283.47])


def fv5_frequencies(n_elem: int, *, timoshenko: bool = True, kappa: float = 0.85,
                    rotary_inertia: bool | None = None, n_modes: int = 9) -> np.ndarray:
    """NAFEMS FV5 deep simply supported beam (10 m, 2 x 2 m): end A u=v=w=thx=0, end B v=w=0."""
    g = FV5_E / (2 * (1 + FV5_NU))
    a = FV5_SIDE**2
    i = FV5_SIDE**4 / 12
    j = 0.1406 * FV5_SIDE**4  # St-Venant torsion constant of a square
    x = np.linspace(0.0, FV5_L, n_elem + 1)
    b = ModelBuilder("fv5")
    b.add_nodes(np.arange(n_elem + 1), np.column_stack([x, 0 * x, 0 * x]))
    conn = np.column_stack([np.arange(n_elem), np.arange(1, n_elem + 1)])
    b.add_block(frame3d(np.arange(n_elem), conn, b.coordinates(conn), [0.0, 1.0, 0.0], E=FV5_E, G=g, A=a, Iy=i,
                        Iz=i, J=j, rho=FV5_RHO, group="beam", timoshenko=timoshenko, shear_factor_y=kappa,
                        shear_factor_z=kappa, rotary_inertia=rotary_inertia))
    b.fix(0, (0, 1, 2, 3))
    b.fix(n_elem, (1, 2))
    m = b.build(())
    return modes(m.stiffness(), m.mass(), n_modes).frequencies_hz


def simply_supported_hz(n: int, kappa: float, *, shear: bool = True, rotary: bool = True) -> float:
    """Lowest root of the Timoshenko frequency equation, mode n (shear and rotary inertia optional).

    (kGA k^2 - rho A w^2)(E I k^2 + kGA - rho I w^2) - (kGA k)^2 = 0, k = n pi / L; without shear
    (kGA -> infinity) it reduces to Rayleigh's w^2 = E I k^4 / (rho A + rho I k^2).
    """
    a = FV5_SIDE**2
    i = FV5_SIDE**4 / 12
    k = n * np.pi / FV5_L
    ri = FV5_RHO * i if rotary else 0.0
    if not shear:
        w2 = FV5_E * i * k**4 / (FV5_RHO * a + ri * k**2)
    else:
        kga = kappa * FV5_E / (2 * (1 + FV5_NU)) * a
        c2 = FV5_RHO * a * ri
        c1 = -(kga * k**2 * ri + FV5_RHO * a * (FV5_E * i * k**2 + kga))
        c0 = kga * k**2 * FV5_E * i * k**2
        w2 = -c0 / c1 if ri == 0 else np.roots([c2, c1, c0]).real.min()
    return float(np.sqrt(w2) / (2 * np.pi))


def test_timoshenko_deep_beam_matches_nafems_fv5():
    f = fv5_frequencies(120)
    np.testing.assert_allclose(f, FV5_REF, rtol=5e-4)


@pytest.mark.parametrize("shear,rotary", [(True, True), (True, False), (False, True)],
                         ids=["timoshenko", "shear-only", "rayleigh"])
def test_deep_beam_bending_converges_to_its_closed_form(shear, rotary):
    kappa = 5 / 6
    ref = np.array([simply_supported_hz(n, kappa, shear=shear, rotary=rotary) for n in (1, 2, 3)])
    err = []
    for n_elem in (5, 10, 20, 160):
        f = fv5_frequencies(n_elem, kappa=kappa, timoshenko=shear, rotary_inertia=rotary, n_modes=12)
        double = np.nonzero(np.diff(f) < 1e-8 * f[1:])[0]  # bending modes come in pairs (square section)
        bending = f[double[:3]]
        err.append(np.abs(bending / ref - 1))
    err = np.array(err)
    assert np.all(np.diff(err, axis=0) < 0)
    assert np.all(err[-1] < 1e-4)


def test_euler_bernoulli_overestimates_the_deep_beam():
    """Without shear flexibility and rotary inertia, the deep beam is 6% too stiff in mode 1."""
    f = fv5_frequencies(40, timoshenko=False)
    eb = np.pi / (2 * FV5_L**2) * np.sqrt(FV5_E * FV5_SIDE**4 / 12 / (FV5_RHO * FV5_SIDE**2))
    assert f[0] == pytest.approx(eb, rel=1e-5)
    assert f[0] > 1.05 * FV5_REF[0]
