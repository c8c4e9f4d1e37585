"""Plate frequencies of the shell elements against NAFEMS and closed forms (docs fe-verification.md).

NAFEMS material: E = 200 GPa, nu = 0.3, rho = 8000 kg/m^3. Meshes are the coarsest on which the
element meets the 1% tolerance (5% for the thick FV22), so a loss of accuracy shows.
"""

import numpy as np
import pytest

from recalage.fe import modes
from recalage.fe import shell_meshes as sm
from recalage.fe.materials import isotropic_section
from recalage.model import ModelBuilder

THIN = isotropic_section(200e9, 0.3, 8000, 0.05)
THICK = isotropic_section(200e9, 0.3, 8000, 1.0)

QUAD_MITC = dict()
QUAD_DK = dict(bending="dkq")
TRIA_MITC = dict(triangles="alternate")
TRIA_DK = dict(triangles="alternate", bending="dkt")


def frequencies(mesh, section, fixes, n_modes, dense=None, **kw):
    b = ModelBuilder()
    b.add_nodes(mesh.node_ids, mesh.coords)
    b.add_block(sm.mesh_block(mesh, section, "plate", split="groups", **kw))  # same K, fewer pieces
    for nodes, comps in fixes:
        b.fix(nodes, comps)
    m = b.build(())
    return modes(m.stiffness(), m.mass(), n_modes, dense=dense).frequencies_hz


def boundary(mesh):
    return np.unique(np.concatenate([mesh.nodes_where(i=0), mesh.nodes_where(i=-1), mesh.nodes_where(j=0),
                                     mesh.nodes_where(j=-1)]))


def in_plane_fixed(mesh):
    return (mesh.node_ids, (0, 1, 5))


# FV12, Leissa-based values (NAFEMS prints modes 4-6 about 1% high)
FV12 = np.array([1.622, 2.360, 2.922, 4.190, 4.190, 7.356, 7.356, 7.668])


@pytest.mark.parametrize("n, kw", [(32, QUAD_MITC), (24, QUAD_DK)], ids=["mitc4", "dkq"])
def test_fv12_free_square_plate_matches_leissa(n, kw):
    mesh = sm.plate(10, 10, n, n)
    f = frequencies(mesh, THIN, [in_plane_fixed(mesh)], 11, **kw)
    assert np.all(f[:3] < 1e-3)  # three rigid-body modes (w, theta_x, theta_y)
    np.testing.assert_allclose(f[3:], FV12, rtol=0.01)


FV15 = np.array([7.938, 12.835, 17.941, 19.133, 24.009, 27.922])


def test_fv15_clamped_rhombic_thin_plate():
    mesh = sm.plate(10, 10, 48, 48, skew_deg=45)
    f = frequencies(mesh, THIN, [(boundary(mesh), range(6)), in_plane_fixed(mesh)], 6)
    np.testing.assert_allclose(f, FV15, rtol=0.01)


FV16 = np.array([0.421, 1.029, 2.582, 3.306, 3.753, 6.555])


@pytest.mark.parametrize("kw", [QUAD_MITC, QUAD_DK], ids=["mitc4", "dkq"])
def test_fv16_cantilever_square_plate(kw):
    mesh = sm.plate(10, 10, 16, 16)
    f = frequencies(mesh, THIN, [(mesh.nodes_where(i=0), range(6))], 6, **kw)
    np.testing.assert_allclose(f, FV16, rtol=0.01)


FV22 = np.array([133.95, 201.41, 265.81, 283.68, 334.45])


def test_fv22_clamped_rhombic_thick_plate_within_five_percent():
    mesh = sm.plate(10, 10, 24, 24, skew_deg=45)
    f = frequencies(mesh, THICK, [(boundary(mesh), range(6)), in_plane_fixed(mesh)], 5)
    np.testing.assert_allclose(f, FV22, rtol=0.05)
    # transverse shear matters at t/a = 0.1: the Kirchhoff frequency of mode 1 is ~ 20 x FV15's 7.938 x 1.0/0.05 ...
    assert f[0] < 7.938 * 20 * 0.95  # ... and the thick plate is clearly below it


def ss_plate_reference():
    D = 200e9 * 0.05**3 / (12 * (1 - 0.3**2))
    mn = sorted((m * m + n * n, m, n) for m in range(1, 5) for n in range(1, 5))[:7]
    return np.array([np.pi / 2 * (s / 100) * np.sqrt(D / (8000 * 0.05)) for s, _, _ in mn])


def test_simply_supported_reference_values_are_the_documented_ones():
    np.testing.assert_allclose(ss_plate_reference(), [2.377, 5.942, 5.942, 9.507, 11.884, 11.884, 15.449],
                               atol=6e-4)


@pytest.mark.parametrize("n, kw", [(32, QUAD_MITC), (32, TRIA_DK)], ids=["mitc4", "dkt"])
def test_simply_supported_square_plate_matches_kirchhoff(n, kw):
    mesh = sm.plate(10, 10, n, n)
    f = frequencies(mesh, THIN, [(boundary(mesh), (2,)), in_plane_fixed(mesh)], 7, **kw)
    np.testing.assert_allclose(f, ss_plate_reference(), rtol=0.01)


@pytest.mark.parametrize("kw", [QUAD_MITC, QUAD_DK, TRIA_MITC, TRIA_DK], ids=["mitc4", "dkq", "mitc3", "dkt"])
def test_simply_supported_plate_converges_at_second_order(kw):
    ref = ss_plate_reference()[0]
    err = []
    for n in (4, 8, 16):
        mesh = sm.plate(10, 10, n, n)
        f = frequencies(mesh, THIN, [(boundary(mesh), (2,)), in_plane_fixed(mesh)], 1, dense=False, **kw)
        err.append(abs(f[0] / ref - 1))
    assert err[2] < err[1] < err[0]
    assert err[1] / err[2] > 3.0  # ~4 for O(h^2)


def test_lumped_mass_brackets_the_frequency_from_below():
    mesh = sm.plate(10, 10, 16, 16)
    fixes = [(boundary(mesh), (2,)), in_plane_fixed(mesh)]
    f_c = frequencies(mesh, THIN, fixes, 1)
    f_l = frequencies(mesh, THIN, fixes, 1, lumped=True)
    ref = ss_plate_reference()[0]
    assert f_l[0] < f_c[0]
    assert abs(f_l[0] / ref - 1) < 0.01
