"""Orthotropic and laminated plates: cross-ply FSDT reference, material axes and rotations."""

import numpy as np
import pytest

from recalage.fe import modes
from recalage.fe import shell_meshes as sm
from recalage.fe.materials import OrthotropicMaterial, Ply, laminate_section, orthotropic_section
from recalage.model import ModelBuilder

E2 = 1e9
CROSS = OrthotropicMaterial(40 * E2, E2, 0.25, 0.6 * E2, 0.6 * E2, 0.5 * E2, 1000.0)
# w_bar = w a^2 / h sqrt(rho / E2), first-order shear deformation with k = 5/6 (fe-verification.md)
CROSS_PLY = {5: 10.854, 10: 15.1426, 20: 17.660, 100: 18.836}


def _ss_plate(mesh, section, n_modes, *, hard=True, **kw):
    b = ModelBuilder()
    b.add_nodes(mesh.node_ids, mesh.coords)
    b.add_block(sm.mesh_block(mesh, section, "plate", split="groups", **kw))
    x_edges = np.concatenate([mesh.nodes_where(i=0), mesh.nodes_where(i=-1)])
    y_edges = np.concatenate([mesh.nodes_where(j=0), mesh.nodes_where(j=-1)])
    # hard simple support (as the Navier solution): w = 0 and the tangential rotation fixed
    b.fix(x_edges, (2, 3) if hard else (2,))
    b.fix(y_edges, (2, 4) if hard else (2,))
    b.fix(mesh.node_ids, (0, 1, 5))
    m = b.build(())
    return modes(m.stiffness(), m.mass(), n_modes)


@pytest.mark.parametrize("a_over_h", sorted(CROSS_PLY))
def test_cross_ply_square_plate_matches_first_order_shear_deformation(a_over_h):
    h = 1.0 / a_over_h
    sec = laminate_section([Ply(CROSS, h / 4, a) for a in (0, 90, 90, 0)])
    md = _ss_plate(sm.plate(1.0, 1.0, 16, 16), sec, 1)
    w_bar = np.sqrt(md.omega2[0]) / h * np.sqrt(1000.0 / E2)
    assert w_bar == pytest.approx(CROSS_PLY[a_over_h], rel=0.01)


def test_transverse_shear_lowers_the_thick_cross_ply_frequency_by_the_expected_amount():
    # a/h = 5 is 42% below the thin limit in FSDT; the element must carry that shear flexibility
    thin, thick = CROSS_PLY[100], CROSS_PLY[5]
    h = 0.2
    sec = laminate_section([Ply(CROSS, h / 4, a) for a in (0, 90, 90, 0)])
    w_bar = np.sqrt(_ss_plate(sm.plate(1.0, 1.0, 16, 16), sec, 1).omega2[0]) / h * np.sqrt(1000.0 / E2)
    assert (thin - w_bar) / (thin - thick) == pytest.approx(1.0, abs=0.02)


ORTHO = dict(E1=140e9, E2=10e9, nu12=0.3, G12=5e9, G1z=5e9, G2z=3e9, rho=1600.0, t=0.01)


def _cantilever(mesh_coords_fn, section, material_axis, n=12):
    mesh = sm.plate(1.0, 0.6, n, n // 2 + 2)
    xyz = mesh_coords_fn(mesh.coords)
    mesh = sm.ShellMesh(mesh.node_ids, xyz, mesh.quads, mesh.grid, mesh.shape)
    b = ModelBuilder()
    b.add_nodes(mesh.node_ids, mesh.coords)
    b.add_block(sm.mesh_block(mesh, section, "plate", split="groups", material_axis=material_axis))
    b.fix(mesh.nodes_where(i=0))
    m = b.build(())
    return modes(m.stiffness(), m.mass(), 8, dense=False).frequencies_hz


def test_orthotropic_plate_rotated_with_its_material_axes_has_the_same_frequencies():
    sec = orthotropic_section(**ORTHO, angle=20.0)
    f0 = _cantilever(lambda x: x, sec, [1.0, 0.0, 0.0])
    q, _ = np.linalg.qr(np.random.default_rng(4).normal(size=(3, 3)))
    R = q * np.sign(np.linalg.det(q))
    f1 = _cantilever(lambda x: x @ R.T + [1.0, 2.0, 3.0], sec, R[:, 0])
    np.testing.assert_allclose(f1, f0, rtol=1e-9)
    # the material axes matter: the same plate with the axes turned by 70 deg is different
    f2 = _cantilever(lambda x: x, orthotropic_section(**ORTHO, angle=90.0), [1.0, 0.0, 0.0])
    assert abs(f2[0] / f0[0] - 1) > 0.2


def test_section_angle_equals_the_material_axis_turned_by_that_angle():
    a = np.deg2rad(35.0)
    f_angle = _cantilever(lambda x: x, orthotropic_section(**ORTHO, angle=35.0), [1.0, 0.0, 0.0])
    f_axis = _cantilever(lambda x: x, orthotropic_section(**ORTHO), [np.cos(a), np.sin(a), 0.0])
    np.testing.assert_allclose(f_axis, f_angle, rtol=1e-10)


def test_square_plate_with_fibres_turned_by_90_degrees_has_the_same_spectrum():
    mesh = sm.plate(1.0, 1.0, 16, 16)
    f0 = _ss_plate(mesh, orthotropic_section(**ORTHO), 4).frequencies_hz
    f90 = _ss_plate(mesh, orthotropic_section(**ORTHO, angle=90.0), 4).frequencies_hz
    np.testing.assert_allclose(f90, f0, rtol=1e-9)
    assert f0[1] / f0[0] > 1.2  # orthotropy shows: no double mode
