"""The sparse shift-invert Lanczos (PARDISO, SuperLU) and the dense eigensolver agree."""

import numpy as np
import pytest

from recalage.correlation import mac_matrix
from recalage.examples.beam import beam_reference
from recalage.fe import beam2d, frame3d, modes
from recalage.fe.linalg import pardiso_available
from recalage.model import ModelBuilder

SOLVERS = ["superlu", pytest.param("pardiso", marks=pytest.mark.skipif(not pardiso_available(),
                                                                        reason="pypardiso not installed"))]


def plane_frame(n: int = 30):
    """An L-shaped clamped 3D frame (two legs at right angles): distinct, coupled modes."""
    s = np.linspace(0.0, 1.0, n + 1)
    leg1 = np.column_stack([0 * s, 0 * s, 1.5 * s])
    leg2 = np.column_stack([1.1 * s[1:], 0.3 * s[1:], 1.5 + 0 * s[1:]])
    xyz = np.vstack([leg1, leg2])
    b = ModelBuilder("frame")
    b.add_nodes(np.arange(len(xyz)), xyz)
    conn = np.column_stack([np.arange(len(xyz) - 1), np.arange(1, len(xyz))])
    b.add_block(frame3d(np.arange(len(conn)), conn, b.coordinates(conn), [0.3, 0.9, 0.1], E=70e9, G=26e9,
                        A=4e-4, Iy=3e-8, Iz=7e-8, J=6e-8, rho=2700.0, group="frame"))
    b.fix(0)
    return b.build(())


def free_free_beam(n: int = 320):
    x = np.linspace(0.0, 2.0, n + 1)
    b = ModelBuilder("free")
    b.add_nodes(np.arange(n + 1), np.column_stack([x, 0 * x, 0 * x]))
    conn = np.column_stack([np.arange(n), np.arange(1, n + 1)])
    b.add_block(beam2d(np.arange(n), conn, b.coordinates(conn), 70e9, 1e-8, 1e-4, 2700.0, "beam"))
    return b.build(())


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("case", ["frame", "beam-example"])
def test_sparse_and_dense_modes_agree_and_are_mass_normalised(case, solver):
    model = plane_frame() if case == "frame" else beam_reference()
    K, M = model.stiffness(), model.mass()
    n = 12
    dense = modes(K, M, n, dense=True)
    sparse = modes(K, M, n, dense=False, solver=solver)
    # both paths reach the accuracy that the conditioning of K allows (about 1e-7 here)
    np.testing.assert_allclose(sparse.frequencies_hz, dense.frequencies_hz, rtol=1e-6)
    for r in (dense, sparse):
        phi = r.shapes
        np.testing.assert_allclose(phi.T @ (M @ phi), np.eye(n), atol=1e-9)
        np.testing.assert_allclose(phi.T @ (K @ phi), np.diag(r.omega2), atol=1e-8 * r.omega2.max())
    # same shapes, and the same deterministic sign
    assert np.all(np.diag(mac_matrix(dense.shapes, sparse.shapes)) > 1 - 1e-9)
    np.testing.assert_allclose(sparse.shapes, dense.shapes, atol=1e-6 * np.abs(dense.shapes).max())


@pytest.mark.parametrize("solver", SOLVERS)
def test_sparse_path_finds_rigid_body_modes_of_a_free_beam(solver):
    model = free_free_beam()
    assert model.n_dof > 600  # the default picks the sparse path
    K, M = model.stiffness(), model.mass()
    sparse = modes(K, M, 5, solver=solver)
    dense = modes(K, M, 5, dense=True)
    f1 = 4.730041**2 / (2 * np.pi * 2.0**2) * np.sqrt(70e9 * 1e-8 / (2700.0 * 1e-4))
    assert np.all(sparse.frequencies_hz[:2] < 1e-4 * f1)
    np.testing.assert_allclose(sparse.frequencies_hz[2:], dense.frequencies_hz[2:], rtol=1e-6)
    assert sparse.frequencies_hz[2] == pytest.approx(f1, rel=1e-6)
    phi = sparse.shapes
    np.testing.assert_allclose(phi.T @ (M @ phi), np.eye(5), atol=1e-9)
    # the two rigid-body shapes span translation and rotation: w = a + b x
    x = model.dofmap.coords[model.dofmap.free_labels()[:, 0], 0]
    w = phi[model.dofmap.free_labels()[:, 1] == 1, :2]
    xs = x[model.dofmap.free_labels()[:, 1] == 1]
    basis = np.column_stack([np.ones_like(xs), xs])
    coef, *_ = np.linalg.lstsq(basis, w, rcond=None)
    np.testing.assert_allclose(basis @ coef, w, atol=1e-8 * np.abs(w).max())
