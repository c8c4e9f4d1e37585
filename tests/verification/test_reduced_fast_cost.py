"""The modal Schur path of the reduced CRE equals the 2r block LU it replaced (beam example).

The fast path diagonalises the reduced pencil once, eliminates U - V = B^-1 Z U exactly and solves
one r x r symmetric positive definite system per mode (reduction/problem.py); the block path
factorises the whole 2r x 2r saddle matrix per mode. Both solve the same equations, so J, xi_T,
e^2, D^2, the gradient and every indicator must agree to round-off, for real and complex data,
a double test mode, a test frequency exactly on a model eigenvalue (Z singular) and any norm.
"""

import dataclasses

import numpy as np
import pytest

from recalage.cre import CRESettings
from recalage.examples.beam import beam_initial
from recalage.examples.beam_data import beam_measurements
from recalage.fe.eigen import modes
from recalage.reduction import ReducedCREProblem, full_norms, reduce

TOL = 1e-9


@pytest.fixture(scope="module")
def beam():
    data = beam_measurements(n_modes=4)
    model = beam_initial()
    red = reduce(model, data.sensors, n_modes=10)
    return model, data, red, full_norms(model, data)


def _far(model):
    v = model.values * 1.2
    i = model.parameter_index(["E_3"])
    v[i] = model.values[i] * 0.5
    return v


def _rel(a, b):
    a, b = np.atleast_1d(np.asarray(a)), np.atleast_1d(np.asarray(b))
    return float(np.abs(a - b).max() / np.abs(b).max())


def _assert_same_cost(p, v):
    block = p.cost(v, method="block")
    modal = p.cost(v, method="modal")
    assert _rel(modal.J, block.J) < TOL
    assert _rel(modal.xi_T, block.xi_T) < TOL
    for name in ("e2", "D2", "xi2", "gradient"):
        assert _rel(getattr(modal, name), getattr(block, name)) < TOL, name
    auto = p.cost(v)
    assert auto.J == modal.J and np.array_equal(auto.gradient, modal.gradient)
    return modal


def _double_mode_data(data):
    """Mode 2 measured twice (a double pair of the test: same frequency, shapes mixed in the pair)."""
    f = data.frequencies_hz
    s = data.shapes
    pair = np.column_stack([s[:, 1], 0.6 * s[:, 1] + 0.8 * s[:, 2]])
    return dataclasses.replace(data, frequencies_hz=np.r_[f[:2], f[1], f[2:]],
                               shapes=np.column_stack([s[:, :2], pair[:, 1], s[:, 2:]]), mode_labels=None,
                               weights=None)


@pytest.mark.parametrize("where", ["nominal", "far"])
def test_modal_schur_cost_equals_block_lu_real_data(beam, where):
    model, data, red, _ = beam
    p = ReducedCREProblem(red, data)
    _assert_same_cost(p, model.values if where == "nominal" else _far(model))


def test_modal_schur_cost_equals_block_lu_complex_data(beam):
    model, data, red, _ = beam
    dc = dataclasses.replace(data, shapes=data.shapes * np.exp(1j * np.arange(data.n_modes)))
    p = ReducedCREProblem(red, dc)
    c = _assert_same_cost(p, _far(model))
    # the functional does not see the phase of each shape
    assert c.J == pytest.approx(ReducedCREProblem(red, data).cost(_far(model)).J, rel=1e-8)


def test_double_test_mode_and_frequency_on_a_model_eigenvalue(beam):
    model, data, red, _ = beam
    v = _far(model)
    d2 = _double_mode_data(data)
    p = ReducedCREProblem(red, d2)
    _assert_same_cost(p, v)
    # a test frequency exactly on an eigenvalue of the reduced model at v: Z singular, z_i = 0
    lam = modes(red.stiffness(v), red.mass(v), 3, dense=True).omega2
    f = d2.frequencies_hz.copy()
    f[0] = np.sqrt(lam[0]) / (2 * np.pi)
    d3 = dataclasses.replace(d2, frequencies_hz=f)
    p3 = ReducedCREProblem(red, d3, norms=p.G)
    c = _assert_same_cost(p3, v)
    # and its gradient is still exact
    i = model.parameter_index(["E_3"])[0]
    h = 1e-5 * v[i]
    vp, vm = v.copy(), v.copy()
    vp[i] += h
    vm[i] -= h
    fd = (p3.cost(vp).J - p3.cost(vm).J) / (2 * h)
    assert c.gradient[i] == pytest.approx(fd, rel=1e-5)


def test_dense_and_per_mode_norms_use_the_modal_path_and_agree(beam):
    model, data, red, G = beam
    rng = np.random.default_rng(3)
    m = data.sensors.n
    A = rng.standard_normal((m, m))
    dense = G[0] + 0.1 * np.abs(G[0]).max() * (A @ A.T) / m          # SPD, not diagonal
    per_mode = np.stack([dense * (1 + j) if j % 2 else G[j] for j in range(data.n_modes)])  # two groups
    for norms in (dense, per_mode):
        p = ReducedCREProblem(red, data, CRESettings(norm="user"), norms=norms)
        assert p._norms.W is not None
        _assert_same_cost(p, _far(model))
    assert len(ReducedCREProblem(red, data, CRESettings(norm="user"), norms=per_mode)._norms.W) == 2


def test_indefinite_norm_falls_back_to_the_block_path(beam):
    model, data, red, G = beam
    g = np.diag(G[0]).copy()
    g[::3] *= -1
    p = ReducedCREProblem(red, data, norms=np.diag(g))   # precomputed norms are taken as they are
    assert p._norms.W is None
    v = _far(model)
    _, th, K, M = p.assemble(v)
    with pytest.raises(np.linalg.LinAlgError):
        p.fields(K, M, adjoint=False, method="modal")
    a, b = p.cost(v), p.cost(v, method="block")
    assert a.J == b.J and np.array_equal(a.gradient, b.gradient)


def test_modal_indicators_equal_block_indicators(beam):
    model, data, red, _ = beam
    v = _far(model)
    for d in (data, _double_mode_data(data)):
        p = ReducedCREProblem(red, d)
        a, b = p.evaluate(v, n_model_modes=0, method="block"), p.evaluate(v, n_model_modes=0)
        for name in ("xi2", "e2", "D2", "substructure", "sensor", "U", "V", "W"):
            assert _rel(getattr(b, name), getattr(a, name)) < TOL, name
        # element energies of the expanded U - V of the lowest mode (small, nearly rigid over each
        # element) amplify the round-off of the fields (1e-13 on both paths) to ~1e-8
        assert _rel(b.element, a.element) < 1e-7
        assert b.xi_T == pytest.approx(a.xi_T, rel=TOL)


def test_packed_pieces_reassemble_the_reduced_matrices(beam):
    model, data, red, _ = beam
    p = ReducedCREProblem(red, data)
    v = _far(model)
    _, th, K, M = p.assemble(v)
    Kd, Md = red.stiffness(v).toarray(), red.mass(v).toarray()
    assert np.array_equal(K, K.T) and np.array_equal(M, M.T)
    assert np.allclose(K, Kd, rtol=0, atol=1e-13 * np.abs(Kd).max())
    assert np.allclose(M, Md, rtol=0, atol=1e-13 * np.abs(Md).max())
    # the packed contraction is the Frobenius product with every piece, also for a non-symmetric C
    C = np.random.default_rng(0).standard_normal(K.shape)
    direct = np.array([np.sum(q.matrix.toarray() * C) for q in red.k_pieces])
    assert np.allclose(red.matrices["K"].contract(C), direct, rtol=1e-12, atol=1e-12 * np.abs(direct).max())


def test_semi_definite_reduced_mass_keeps_the_modal_path(beam):
    """rho_3 = 0 leaves the nodes inside group 3 without mass; a basis holding one of their DOFs
    gives a singular reduced M, which the pencil M phi = mu (K + s M) phi accepts."""
    model, data, _, _ = beam
    v = model.values.copy()
    v[model.parameter_index(["rho_3"])] = 0.0
    massless = np.nonzero(model.mass(v).diagonal() == 0)[0]
    assert massless.size
    E = np.zeros((model.n_dof, 1))
    E[massless[massless.size // 2], 0] = 1.0
    red = reduce(model, data.sensors, n_modes=10, extra=E)
    ev = np.linalg.eigvalsh(red.mass(v).toarray())
    assert abs(ev[0]) < 1e-14 * ev[-1]
    p = ReducedCREProblem(red, data)
    _assert_same_cost(p, v)


def test_packed_form_weights_without_the_outer_stack_are_the_same_numbers():
    # PackedAffineMatrix.forms and the reduced Gauss-Newton forms build the packed weights of
    # Re(l_j^H A r_j) directly: the same floating-point operations as dual(outer_stack(l, r))
    from recalage.reduction.packed import Packing, outer_dual, outer_stack

    rng = np.random.default_rng(3)
    for r, k in ((1, 1), (9, 4), (40, 7)):
        pk = Packing.of(r)
        L = rng.standard_normal((r, k)) + 1j * rng.standard_normal((r, k))
        R = rng.standard_normal((r, k)) + 1j * rng.standard_normal((r, k))
        for a, b in ((L, R), (L, L), (L.real, R.real), (L.real, L.real), (L, R.real)):
            np.testing.assert_array_equal(outer_dual(pk, a, b), pk.dual(outer_stack(a, b)))
        # and they are the weights of the forms: w . pack(A) = Re(l_j^H A r_j) for a symmetric A
        A = rng.standard_normal((r, r))
        A = A + A.T
        w = outer_dual(pk, L, R)
        np.testing.assert_allclose(pk.pack(A) @ w, np.real(np.einsum("ij,ik,kj->j", L.conj(), A, R)),
                                   rtol=1e-12, atol=1e-12 * np.abs(A).max() * r)
