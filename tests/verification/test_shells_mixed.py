"""Shells in mixed models: with frame beams, springs, point masses and rigid links (ModelBuilder)."""

import numpy as np
import pytest

from recalage.fe import frame3d, ground_springs, modes, point_masses
from recalage.fe import shell_meshes as sm
from recalage.fe.materials import isotropic_section
from recalage.model import ModelBuilder

E, NU, RHO, T = 210e9, 0.3, 7850.0, 0.002
CYL = isotropic_section(E, NU, RHO, T)
R_CYL, L_CYL = 0.25, 1.0
MASTER = 100000


def _freqs(b, n):
    m = b.build(())
    return modes(m.stiffness(), m.mass(), n), m


# ------------------------------------------------------------------ plate with a stiffener
def _stiffened_plate(n, EI, mu):
    plate = isotropic_section(200e9, 0.3, 8000, 0.05)
    mesh = sm.plate(10, 10, n, n)
    b = ModelBuilder()
    b.add_nodes(mesh.node_ids, mesh.coords)
    b.add_block(sm.mesh_block(mesh, plate, "plate", split="groups"))
    line = mesh.nodes_where(j=n // 2)
    conn = np.column_stack([line[:-1], line[1:]])
    A = 1e-3
    I = EI / 70e9
    b.add_block(frame3d(np.arange(len(conn)) + 1, conn, b.coordinates(conn), [0, 0, 1.0], E=70e9, G=27e9, A=A,
                        Iy=I, Iz=I, J=2 * I, rho=mu / A, group="stiffener"))
    edge = np.unique(np.concatenate([mesh.nodes_where(i=0), mesh.nodes_where(i=-1), mesh.nodes_where(j=0),
                                     mesh.nodes_where(j=-1)]))
    b.fix(edge, (2,))
    b.fix(mesh.node_ids, (0, 1, 5))
    return _freqs(b, 1)[0].frequencies_hz[0]


def test_stiffener_tuned_to_the_plate_mode_leaves_its_frequency_unchanged():
    # a beam along y = b/2 whose own frequency for sin(pi x / a) equals the plate's (1,1) frequency
    # exerts no force on the plate in that mode: the frequency must not move. A beam twice as stiff
    # raises it as the Rayleigh quotient says, (M_p + 2 M_b) / (M_p + M_b) with modal masses
    # M_p = rho h a b / 4 and M_b = mu a / 2: the beam and the shell share their DOFs consistently.
    f0 = _stiffened_plate(16, EI=1e-12, mu=1e-12)
    w = 2 * np.pi * f0
    mu = 200.0  # kg/m
    EI = w**2 * mu * (10 / np.pi) ** 4
    f_tuned = _stiffened_plate(16, EI, mu)
    f_stiff = _stiffened_plate(16, 2 * EI, mu)
    assert f_tuned == pytest.approx(f0, rel=2e-3)
    Mp, Mb = 8000 * 0.05 * 100 / 4, mu * 10 / 2
    assert f_stiff / f0 == pytest.approx(np.sqrt((Mp + 2 * Mb) / (Mp + Mb)), rel=3e-3)


# ------------------------------------------------------------------ cylinder with rigid ends
def _cylinder(n_ax=8, n_c=32):
    mesh = sm.cylinder(R_CYL, L_CYL, n_ax, n_c)
    b = ModelBuilder()
    b.add_nodes(mesh.node_ids, mesh.coords)
    b.add_block(sm.mesh_block(mesh, CYL, "cylinder", split="groups"))
    return mesh, b


@pytest.mark.slow
def test_rigid_end_diaphragm_with_fixed_master_equals_a_clamped_end():
    mesh, b = _cylinder()
    b.fix(mesh.nodes_where(i=0))
    f_clamped = _freqs(b, 6)[0].frequencies_hz
    mesh, b = _cylinder()
    b.add_nodes([MASTER], [[0.0, 0.0, 0.0]])
    b.add_rigid_link(MASTER, mesh.nodes_where(i=0))
    b.fix([MASTER])
    f_link = _freqs(b, 6)[0].frequencies_hz
    np.testing.assert_allclose(f_link, f_clamped, rtol=1e-9)
    # stiff ground springs on the master instead of the fixity converge to the same modes
    mesh, b = _cylinder()
    b.add_nodes([MASTER], [[0.0, 0.0, 0.0]])
    b.add_rigid_link(MASTER, mesh.nodes_where(i=0))
    b.add_block(ground_springs([1], [MASTER], np.full((1, 6), 1e14), "support"))
    np.testing.assert_allclose(_freqs(b, 6)[0].frequencies_hz, f_clamped, rtol=1e-4)


def test_end_mass_on_a_clamped_cylinder_oscillates_axially_at_the_bar_frequency():
    mesh, b = _cylinder(8, 32)
    z_top = L_CYL
    b.add_nodes([MASTER], [[0.0, 0.0, z_top]])
    b.add_rigid_link(MASTER, mesh.nodes_where(i=-1))
    M = 500.0
    b.add_block(point_masses([1], [MASTER], [M], "mass"))
    b.fix(mesh.nodes_where(i=0))
    md, model = _freqs(b, 8)
    k = model.dofmap.raw_index([MASTER], [2])
    col = np.searchsorted(model.dofmap.free, k)
    axial = int(np.argmax(np.abs(md.shapes[col[0]])))
    m_cyl = RHO * T * 2 * np.pi * R_CYL * L_CYL
    f_bar = np.sqrt(E * 2 * np.pi * R_CYL * T / L_CYL / (M + m_cyl / 3)) / (2 * np.pi)
    assert md.frequencies_hz[axial] == pytest.approx(f_bar, rel=0.01)


def test_free_ring_stiffened_cylinder_has_six_rigid_modes_and_its_total_mass():
    mesh, b = _cylinder(8, 32)
    A, I = 4e-4, 2e-8
    for k, i in enumerate((0, 4, 8)):  # ring beams at both ends and mid-length
        ring = mesh.nodes_where(i=i)
        conn = np.column_stack([ring, np.roll(ring, -1)])
        xyz = b.coordinates(conn)
        radial = xyz.mean(axis=1) * np.array([1, 1, 0])
        b.add_block(frame3d(1000 * (k + 1) + np.arange(len(conn)), conn, xyz, radial, E=E, G=E / 2.6, A=A,
                            Iy=I, Iz=I, J=2 * I, rho=RHO, group="rings"))
    b.add_nodes([MASTER], [[0.0, 0.0, L_CYL]])
    b.add_rigid_link(MASTER, mesh.nodes_where(i=-1))
    b.add_block(point_masses([1], [MASTER], [25.0], "mass"))
    md, model = _freqs(b, 8)
    f = md.frequencies_hz
    assert np.all(f[:6] < 0.05) and f[6] > 10.0
    # rigid translation along x carries every mass: shell + rings (as polygons) + point mass
    u = np.zeros(model.dofmap.n_free)
    lab = model.dofmap.free_labels()
    u[lab[:, 1] == 0] = 1.0
    ring_len = 3 * 32 * 2 * R_CYL * np.sin(np.pi / 32)
    m_shell = sum(CYL.rho_t * 0.5 * np.linalg.norm(np.cross(q[2] - q[0], q[3] - q[1])) for q in mesh.quad_coords())
    assert u @ (model.mass() @ u) == pytest.approx(m_shell + RHO * A * ring_len + 25.0, rel=1e-10)


def _ring_stiffened(n_ax, n_c):
    mesh, b = _cylinder(n_ax, n_c)
    A, I = 4e-4, 2e-8
    for k, i in enumerate((n_ax // 2, n_ax)):  # rings at mid-length and at the free end
        ring = mesh.nodes_where(i=i)
        conn = np.column_stack([ring, np.roll(ring, -1)])
        xyz = b.coordinates(conn)
        b.add_block(frame3d(1000 * (k + 1) + np.arange(len(conn)), conn, xyz, xyz.mean(axis=1) * [1, 1, 0], E=E,
                            G=E / 2.6, A=A, Iy=I, Iz=I, J=2 * I, rho=RHO, group="rings"))
    b.fix(mesh.nodes_where(i=0))
    f = _freqs(b, 4)[0].frequencies_hz
    np.testing.assert_allclose(f[0::2], f[1::2], rtol=1e-6)  # cos / sin pairs
    return f[0::2]


@pytest.mark.slow
def test_ring_stiffened_cylinder_frequencies_converge_with_the_mesh():
    # clamped cylinder with two ring beams: the two lowest mode pairs on three meshes
    f1, f2, f3 = _ring_stiffened(6, 24), _ring_stiffened(12, 48), _ring_stiffened(24, 96)
    assert np.all(f3 < f2) and np.all(f2 < f1)  # from above
    d12, d23 = f1 / f2 - 1, f2 / f3 - 1
    assert np.all(d23 < d12 / 2)
    assert np.all(d23 < 0.01)
