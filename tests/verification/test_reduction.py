"""Reduced bases for the CRE (docs/method.md section 4) on the paper's beam example."""

import numpy as np
import pytest

from recalage.cre import CREProblem
from recalage.errors import InputError
from recalage.examples.beam import beam_initial
from recalage.examples.beam_data import beam_measurements
from recalage.reduction import (ReducedCREProblem, adapt_basis, check_reduction, enrich, full_norms,
                                orthonormalize, reduce)


@pytest.fixture(scope="module")
def beam():
    data = beam_measurements(n_modes=4)
    model = beam_initial()
    G = full_norms(model, data)
    return model, data, G, CREProblem(model, data, norms=G)


def _far(model):
    """+20% on every parameter and -50% on group 3's stiffness: far from the nominal values."""
    v = model.values * 1.2
    v[model.parameter_index(["E_3"])] = model.values[model.parameter_index(["E_3"])] * 0.5
    return v


def test_low_modes_alone_are_a_poor_basis_and_sensor_statics_fix_it(beam):
    model, data, G, full = beam
    cf = full.cost()
    modes_only = CREProblem(reduce(model, data.sensors, n_modes=10, enrich=()), data, norms=G).cost()
    red = reduce(model, data.sensors, n_modes=10, enrich=("sensors",))
    cr = CREProblem(red, data, norms=G).cost()
    assert red.n_basis == 10 + data.sensors.n
    err_modes = np.abs(modes_only.e2 / cf.e2 - 1).max()
    err_static = np.abs(cr.e2 / cf.e2 - 1).max()
    assert err_modes > 1e-4
    assert err_static < 1e-6
    assert err_modes > 1e3 * err_static
    assert abs(cr.xi_T / cf.xi_T - 1) < 1e-6
    assert np.abs(cr.gradient - cf.gradient).max() < 1e-5 * np.abs(cf.gradient).max()


def test_reduced_local_maps_match_full_order(beam):
    model, data, G, full = beam
    rf = full.evaluate(n_model_modes=0)
    rr = ReducedCREProblem(reduce(model, data.sensors, n_modes=10), data).evaluate(n_model_modes=0)
    assert np.abs(rr.substructure_T - rf.substructure_T).max() < 1e-3 * rf.substructure_T.max()
    assert np.abs(rr.element_T - rf.element_T).max() < 1e-2 * rf.element_T.max()
    assert np.abs(rr.sensor_T - rf.sensor_T).max() < 1e-5 * rf.sensor_T.max()
    # element contributions computed from the expanded reduced fields add up to the substructures
    per_sub = np.bincount(model.elements.substructure, weights=rr.element_T, minlength=len(model.substructures))
    assert np.allclose(per_sub, rr.substructure_T, rtol=1e-9, atol=1e-12 * rr.substructure_T.max())


def test_error_grows_far_from_nominal_and_piece_responses_restore_it(beam):
    model, data, G, full = beam
    v = _far(model)
    cf = full.cost(v)
    static = CREProblem(reduce(model, data.sensors, n_modes=10), data, norms=G).cost(v)
    pieces = CREProblem(reduce(model, data.sensors, n_modes=10, enrich=("sensors", "parameters")), data,
                        norms=G).cost(v)
    err_static = np.abs(static.e2 / cf.e2 - 1).max()
    err_pieces = np.abs(pieces.e2 / cf.e2 - 1).max()
    assert err_static > 1e-3
    assert err_pieces < 1e-2 * err_static
    assert abs(pieces.xi_T / cf.xi_T - 1) < 1e-4


def test_dense_fast_path_equals_generic_cre_on_the_reduced_model(beam):
    model, data, G, _ = beam
    red = reduce(model, data.sensors, n_modes=10)
    v = _far(model)
    generic = CREProblem(red, data, norms=G)
    fast = ReducedCREProblem(red, data)
    assert np.allclose(fast.G, G)
    a, b = generic.cost(v), fast.cost(v)
    assert b.J == pytest.approx(a.J, rel=1e-10)
    assert np.allclose(b.gradient, a.gradient, rtol=1e-8, atol=1e-10 * np.abs(a.gradient).max())
    ea, eb = generic.evaluate(v), fast.evaluate(v)
    for name in ("xi2", "e2", "D2", "substructure", "element", "sensor", "U", "V", "W"):
        x, y = getattr(ea, name), getattr(eb, name)
        assert np.allclose(y, x, rtol=1e-6, atol=1e-9 * np.abs(x).max()), name
    assert np.allclose(eb.correlation.pairing.mac, ea.correlation.pairing.mac)


def test_reduced_gradient_matches_central_differences(beam):
    model, data, G, _ = beam
    p = ReducedCREProblem(reduce(model, data.sensors, n_modes=10), data)
    v0 = _far(model)
    g = p.cost(v0).gradient
    for i in model.parameter_index(["E_3", "E_7", "rho_7", "rho_2"]):
        h = 1e-5 * v0[i]
        vp, vm = v0.copy(), v0.copy()
        vp[i] += h
        vm[i] -= h
        fd = (p.cost(vp).J - p.cost(vm).J) / (2 * h)
        assert g[i] == pytest.approx(fd, rel=1e-5, abs=1e-9 * np.abs(g).max())


def test_complex_shapes_give_the_same_reduced_functional_as_full_order(beam):
    import dataclasses

    model, data, G, _ = beam
    dc = dataclasses.replace(data, shapes=data.shapes * np.exp(1j * np.arange(data.n_modes)))
    red = reduce(model, data.sensors, n_modes=10)
    a = CREProblem(red, dc, norms=G).cost()
    b = ReducedCREProblem(red, dc).cost()
    assert b.J == pytest.approx(a.J, rel=1e-10)
    assert b.J == pytest.approx(ReducedCREProblem(red, data).cost().J, rel=1e-8)


def test_sensor_edits_keep_the_reduced_problem_equal_to_full_order(beam):
    model, data, G, _ = beam
    red = reduce(model, data.sensors, n_modes=10)
    d2 = data.remove_sensors(["10"])
    a = ReducedCREProblem(red, data).with_data(d2).cost()
    b = CREProblem(model, d2).cost()
    assert a.J == pytest.approx(b.J, rel=1e-6)


def test_check_and_adapt_basis(beam):
    model, data, G, _ = beam
    red = reduce(model, data.sensors, n_modes=10)
    near = check_reduction(red, data, model.values, norms=G, tol=1e-4)
    assert near.passed and near.relative_error < 1e-5
    v = _far(model)
    far = check_reduction(red, data, v, norms=G, tol=1e-4)
    assert not far.passed
    red2, checks = adapt_basis(red, data, v, norms=G, tol=1e-4)
    assert checks[0].relative_error == pytest.approx(far.relative_error)
    assert checks[-1].passed and red2.n_basis > red.n_basis


def test_orthonormalization_truncates_rank_and_extends_a_basis(beam):
    model = beam[0]
    K, M = model.stiffness(), model.mass()
    A = (K + 1e-3 * M).tocsr()
    rng = np.random.default_rng(1)
    X = rng.standard_normal((model.n_dof, 6))
    V = orthonormalize(np.column_stack([X, X[:, :2] @ [[1.0], [2.0]]]), A)
    assert V.shape[1] == 6
    assert np.allclose(V.T @ (A @ V), np.eye(6), atol=1e-10)
    Y = rng.standard_normal((model.n_dof, 3))
    W = orthonormalize(np.column_stack([Y, V[:, :1]]), A, previous=V)
    assert W.shape[1] == 9
    assert np.array_equal(W[:, :6], V)
    assert np.allclose(W.T @ (A @ W), np.eye(9), atol=1e-9)


def test_enrich_keeps_the_old_directions(beam):
    model, data, G, _ = beam
    red = reduce(model, data.sensors, n_modes=4, enrich=())
    bigger = enrich(red, reduce(model, data.sensors, n_modes=4).basis)
    assert bigger.n_basis == 4 + data.sensors.n
    P = bigger.basis @ np.linalg.lstsq(bigger.basis, red.basis, rcond=None)[0]
    assert np.allclose(P, red.basis, atol=1e-8 * np.abs(red.basis).max())


def test_reduced_model_is_a_model_with_projected_pieces(beam):
    model, data, G, _ = beam
    red = reduce(model, data.sensors, n_modes=10)
    V = red.basis
    for p, q in zip(model.k_pieces, red.k_pieces):
        assert np.allclose(q.matrix.toarray(), V.T @ (p.matrix @ V), atol=1e-9 * abs(q.matrix).max())
    assert red.parameter_names == model.parameter_names
    assert np.allclose(data.sensors.observation(red.dofmap).toarray(), data.sensors.observation(model.dofmap) @ V)
    assert red.with_values(model.values * 2).full.values == pytest.approx(model.values * 2)
    with pytest.raises(InputError):
        red.dofmap.free_labels()
    with pytest.raises(InputError):
        reduce(model, data.sensors, enrich=("bogus",))
