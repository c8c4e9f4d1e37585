"""Shell sections: lamination theory, rotations, validation (recalage.fe.materials)."""

import numpy as np
import pytest

from recalage.errors import InputError
from recalage.fe.materials import (OrthotropicMaterial, Ply, ShellSection, isotropic_section, laminate_matrices,
                                   laminate_section, orthotropic_section, rotate_q)

E, NU, RHO, T = 200e9, 0.3, 8000.0, 0.05
CFRP = OrthotropicMaterial(140e9, 10e9, 0.3, 5e9, 5e9, 3e9, 1600.0, "cfrp")


def test_isotropic_section_has_plate_stiffnesses():
    s = isotropic_section(E, NU, RHO, T, nsm=2.0)
    c = E / (1 - NU**2)
    np.testing.assert_allclose(s.A, c * T * np.array([[1, NU, 0], [NU, 1, 0], [0, 0, (1 - NU) / 2]]), rtol=1e-14)
    np.testing.assert_allclose(s.D, s.A * T**2 / 12, rtol=1e-14)
    np.testing.assert_allclose(s.S, np.eye(2) * 5 / 6 * E / (2 * (1 + NU)) * T, rtol=1e-14)
    assert np.all(s.B == 0)
    assert s.rho_t == pytest.approx(RHO * T + 2.0)
    assert s.rho_i == pytest.approx(RHO * T**3 / 12)
    assert s.rho_s == 0


def test_orthotropic_section_rotated_by_90_degrees_swaps_the_axes():
    s0 = orthotropic_section(140e9, 10e9, 0.3, 5e9, 6e9, 3e9, 1600, 0.01)
    s90 = orthotropic_section(140e9, 10e9, 0.3, 5e9, 6e9, 3e9, 1600, 0.01, angle=90)
    P = np.array([[0, 1, 0], [1, 0, 0], [0, 0, 1]])
    np.testing.assert_allclose(s90.A, P @ s0.A @ P, atol=1e-9 * np.abs(s0.A).max())
    np.testing.assert_allclose(s90.S, s0.S[::-1, ::-1], atol=1e-9 * np.abs(s0.S).max())


def test_rotated_lamina_keeps_its_invariants():
    Q = laminate_matrices([Ply(CFRP, 1.0)])["A"]
    for angle in (17.0, 45.0, -60.0):
        Qb = rotate_q(Q, angle)
        # U1 = (3 Q11 + 3 Q22 + 2 Q12 + 4 Q66) / 8 is invariant under rotation
        inv = lambda q: 3 * q[0, 0] + 3 * q[1, 1] + 2 * q[0, 1] + 4 * q[2, 2]
        assert inv(Qb) == pytest.approx(inv(Q), rel=1e-12)
        assert Qb[0, 2] != 0


def test_symmetric_laminate_has_no_coupling_and_unsymmetric_one_has():
    sym = laminate_section([Ply(CFRP, 0.001, a) for a in (0, 90, 90, 0)])
    assert np.abs(sym.B).max() < 1e-12 * np.abs(sym.A).max()
    uns = laminate_section([Ply(CFRP, 0.001, 0), Ply(CFRP, 0.001, 90)])
    # two-ply cross-ply: B11 = -B22, B12 = B66 = 0
    assert uns.B[0, 0] == pytest.approx(-uns.B[1, 1], rel=1e-12)
    assert abs(uns.B[0, 0]) > 1e-3 * np.sqrt(np.abs(uns.A).max() * np.abs(uns.D).max())
    assert abs(uns.B[0, 1]) < 1e-9 * abs(uns.B[0, 0])


def test_offset_laminate_has_first_mass_moment():
    s = laminate_section([Ply(CFRP, 0.002, 0)], z0=0.0)  # reference surface at the bottom
    assert s.rho_s == pytest.approx(1600 * 0.002**2 / 2)
    assert s.rho_i == pytest.approx(1600 * 0.002**3 / 3)
    assert s.B[0, 0] == pytest.approx(s.A[0, 0] * 0.002 / 2)


def test_sandwich_bending_stiffness_follows_the_parallel_axis_rule():
    skin = OrthotropicMaterial.isotropic(70e9, 0.3, 2700)
    core = OrthotropicMaterial(1e6, 1e6, 0.01, 1e6, 80e6, 40e6, 50)
    tf, tc = 0.5e-3, 20e-3
    s = laminate_section([Ply(skin, tf), Ply(core, tc), Ply(skin, tf)])
    d = (tc + tf) / 2
    q = 70e9 / (1 - 0.09)
    D_expected = 2 * q * (tf**3 / 12 + tf * d**2)
    assert s.D[0, 0] == pytest.approx(D_expected, rel=1e-3)
    # transverse shear dominated by the core
    assert s.S[0, 0] == pytest.approx(5 / 6 * (80e6 * tc + 2 * 70e9 / 2.6 * tf), rel=1e-9)


def test_laminate_matrices_take_complex_values_for_derivatives():
    plies = [Ply(CFRP, 0.001, a) for a in (0, 45, -45, 90)]
    h = 1e-20 * CFRP.E1
    mc = laminate_matrices(plies, values={"E1": CFRP.E1 + 1j * h})
    mp = laminate_matrices(plies, values={"E1": CFRP.E1 * (1 + 1e-6)})
    m0 = laminate_matrices(plies)
    fd = (mp["D"] - m0["D"]) / (CFRP.E1 * 1e-6)
    np.testing.assert_allclose(np.imag(mc["D"]) / h, fd, rtol=1e-4, atol=1e-8 * np.abs(fd).max())


@pytest.mark.parametrize("bad, message", [
    (dict(A=np.ones((3, 2))), "'A' has shape"),
    (dict(A=np.array([[1.0, 2, 0], [0, 1, 0], [0, 0, 1]])), "'A' is not symmetric"),
    (dict(D=-np.eye(3)), "'D' is not positive definite"),
    (dict(S=np.zeros((2, 2))), "'S' is not positive definite"),
    (dict(rho_t=-1.0), "non-negative"),
    (dict(B=np.eye(3) * 10.0), "not positive definite"),
])
def test_shell_section_rejects_bad_matrices(bad, message):
    good = dict(A=np.eye(3), B=np.zeros((3, 3)), D=np.eye(3), S=np.eye(2), rho_t=1.0, rho_i=1.0)
    good.update(bad)
    with pytest.raises(InputError, match=message):
        ShellSection(**good)


def test_materials_reject_unphysical_constants():
    with pytest.raises(InputError, match="nu12"):
        OrthotropicMaterial(10e9, 140e9, 0.5, 5e9, 5e9, 5e9)
    with pytest.raises(InputError, match="E2 must be positive"):
        OrthotropicMaterial(10e9, 0.0, 0.3, 5e9, 5e9, 5e9)
    with pytest.raises(InputError, match="thickness"):
        Ply(CFRP, -1.0)
    with pytest.raises(InputError, match="thickness"):
        isotropic_section(E, NU, RHO, 0.0)
