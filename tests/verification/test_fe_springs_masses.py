"""Springs, point masses (offset, rotary inertia) and rigid links against closed forms."""

import numpy as np
import pytest

from recalage.fe import frame3d, ground_springs, modes, node_springs, point_masses
from recalage.model import ModelBuilder


# ---------------------------------------------------------------- spring-mass chain
def chain_frequencies(n: int, k: float, m: float, *, first_to_ground: bool) -> np.ndarray:
    """Fixed-free chain of n equal masses along x, springs in T1."""
    b = ModelBuilder("chain")
    b.add_nodes(np.arange(n + 1), np.column_stack([np.arange(n + 1.0), np.zeros(n + 1), np.zeros(n + 1)]))
    stiff = np.zeros((n, 6))
    stiff[:, 0] = k
    if first_to_ground:
        # the first spring ties node 1 to the ground, the others join neighbours
        b.add_block(ground_springs([0], [1], stiff[:1], "ground"))
        conn = np.column_stack([np.arange(1, n), np.arange(2, n + 1)])
        b.add_block(node_springs(np.arange(1, n), conn, stiff[1:], "springs"))
    else:
        conn = np.column_stack([np.arange(n), np.arange(1, n + 1)])
        b.add_block(node_springs(np.arange(n), conn, stiff, "springs"))
        b.fix(0)
    b.add_block(point_masses(np.arange(n), np.arange(1, n + 1), np.full(n, m), "masses"))
    b.fix(np.arange(1, n + 1), (1, 2))  # the chain moves along x only
    model = b.build(())
    assert model.n_dof == n
    return modes(model.stiffness(), model.mass(), n).frequencies_hz


@pytest.mark.parametrize("first_to_ground", [False, True], ids=["fixed-node", "ground-spring"])
def test_spring_mass_chain_matches_closed_form(first_to_ground):
    n, k, m = 7, 3.0e4, 2.5
    j = np.arange(1, n + 1)
    omega = 2 * np.sqrt(k / m) * np.sin((2 * j - 1) * np.pi / (2 * (2 * n + 1)))
    f = chain_frequencies(n, k, m, first_to_ground=first_to_ground)
    np.testing.assert_allclose(f, omega / (2 * np.pi), rtol=1e-10)


# ---------------------------------------------------------------- point mass: offset, rotary inertia
def test_point_mass_with_offset_and_rotary_inertia_on_ground_springs():
    """One node on six ground springs; a CONM2-like mass offset by e along y.

    The offset couples T1 with R3 (u_cg,x = u1 - e th3) and T3 with R1 (u_cg,z = u3 + e th1); T2
    and R2 stay alone. Each coupled pair solves m I w^4 - (k_t (m e^2 + I) + k_r m) w^2 + k_t k_r = 0.
    """
    m, e = 12.0, 0.35
    inertia = np.diag([0.8, 1.3, 0.5])
    kk = np.array([4.0e5, 2.0e5, 3.0e5, 7.0e3, 5.0e3, 9.0e3])
    b = ModelBuilder("conm2")
    b.add_nodes([1], [[0.2, 0.1, -0.4]])
    b.add_block(ground_springs([1], [1], kk[None, :], "springs"))
    b.add_block(point_masses([1], [1], [m], "mass", inertia=inertia[None], offset=[[0.0, e, 0.0]]))
    model = b.build(())
    f = modes(model.stiffness(), model.mass(), 6, dense=True).frequencies_hz

    def pair(kt, kr, ii):
        return np.sqrt(np.roots([m * ii, -(kt * (m * e**2 + ii) + kr * m), kt * kr]).real)

    w = np.concatenate([pair(kk[0], kk[5], inertia[2, 2]), pair(kk[2], kk[3], inertia[0, 0]),
                        [np.sqrt(kk[1] / m), np.sqrt(kk[4] / inertia[1, 1])]])
    np.testing.assert_allclose(f, np.sort(w) / (2 * np.pi), rtol=1e-10)


# ---------------------------------------------------------------- rigid link against a stiff beam
SEC = dict(A=3e-4, Iy=2e-8, Iz=4e-8, J=5e-8)


def column_with_arm(rigid: bool, *, offset_mass: bool = False, offset=None) -> np.ndarray:
    """Clamped column along z (frame elements) carrying an arm to node 100 with a heavy mass.

    The arm is a rigid link (``rigid``), or a nearly massless frame element 10^6 times stiffer
    than the column. With ``offset_mass`` the mass sits on the column top with an offset instead
    (default: the arm vector).
    """
    n = 10
    z = np.linspace(0.0, 1.2, n + 1)
    b = ModelBuilder("arm")
    b.add_nodes(np.arange(n + 1), np.column_stack([0 * z, 0 * z, z]))
    arm_end = np.array([0.4, 0.25, 1.3])
    b.add_nodes([100], [arm_end])
    conn = np.column_stack([np.arange(n), np.arange(1, n + 1)])
    b.add_block(frame3d(np.arange(n), conn, b.coordinates(conn), [1.0, 0.0, 0.0], E=210e9, G=80e9, rho=7850.0,
                        group="column", **SEC))
    inertia = np.array([[[0.02, 0.001, 0.0], [0.001, 0.03, 0.0], [0.0, 0.0, 0.015]]])
    if offset_mass:
        e = arm_end - [0.0, 0.0, 1.2] if offset is None else offset
        b.add_block(point_masses([1], [n], [5.0], "mass", inertia=inertia, offset=[e]))
    else:
        b.add_block(point_masses([1], [100], [5.0], "mass", inertia=inertia))
        if rigid:
            b.add_rigid_link(n, [100])
        else:
            b.add_block(frame3d([100], [[n, 100]], b.coordinates([[n, 100]]), [0.0, 0.0, 1.0], E=210e15, G=80e15,
                                rho=1e-6, group="arm", **SEC))
    b.fix(0)
    model = b.build(())
    return modes(model.stiffness(), model.mass(), 8).frequencies_hz


def test_rigid_link_matches_a_very_stiff_beam():
    f_rigid = column_with_arm(True)
    f_stiff = column_with_arm(False)
    np.testing.assert_allclose(f_rigid, f_stiff, rtol=1e-5)


def test_mass_offset_matters_for_the_column():
    """The arm's lever changes the modes: the same mass without offset gives other frequencies."""
    f_arm = column_with_arm(True)
    f_top = column_with_arm(False, offset_mass=True, offset=np.zeros(3))
    assert np.max(np.abs(f_arm / f_top - 1)) > 0.05


def test_offset_point_mass_equals_rigidly_linked_mass():
    np.testing.assert_allclose(column_with_arm(False, offset_mass=True), column_with_arm(True), rtol=1e-10)
