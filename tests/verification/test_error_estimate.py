"""The a-posteriori estimate of the reduced functional against its true error (one full-order cost)."""

import numpy as np
import pytest

from recalage.cre import CREProblem
from recalage.examples.beam import beam_initial
from recalage.examples.beam_data import beam_measurements
from recalage.reduction import AdaptiveBasis, ReducedCREProblem, full_norms, reduce
from recalage.reduction.check import check_reduction, estimate_error

BASES = {"10 modes": dict(n_modes=10, enrich=()), "4 modes + statics": dict(n_modes=4),
         "10 modes + statics": dict(n_modes=10), "+ mass statics": dict(n_modes=10, enrich=("sensors", "mass")),
         "+ parameter responses": dict(n_modes=10, enrich=("sensors", "parameters"))}


@pytest.fixture(scope="module")
def cases():
    data = beam_measurements(n_modes=4)
    model = beam_initial()
    G = full_norms(model, data)
    full = CREProblem(model, data, norms=G)
    far = model.values * 1.2
    far[model.parameter_index(["E_3"])] *= 0.5 / 1.2
    out = {}
    for label, kw in BASES.items():
        pr = ReducedCREProblem(reduce(model, data.sensors, **kw), data, norms=G)
        for where, v in (("nominal", model.values), ("far", far)):
            cf = full.cost(v)
            out[label, where] = (estimate_error(pr, v).J_relative, abs(pr.cost(v).J - cf.J) / cf.J)
    return out


def test_estimate_is_conservative_and_within_a_factor_200_of_the_true_error(cases):
    for key, (est, true) in cases.items():
        if true > 1e-5:
            assert 1.0 <= est / true <= 200, (key, est, true)
        else:
            assert est < 1e-4, (key, est, true)


def test_estimate_ranks_the_bases_as_the_true_error_does(cases):
    far = {k[0]: v for k, v in cases.items() if k[1] == "far"}
    assert far["10 modes"][0] > far["10 modes + statics"][0] > 1e3 * far["+ parameter responses"][0]
    assert far["10 modes"][1] > far["10 modes + statics"][1] > 1e3 * far["+ parameter responses"][1]


def test_adaptive_basis_keeps_a_basis_the_estimate_accepts_and_rebuilds_otherwise():
    data = beam_measurements(n_modes=4)
    model = beam_initial()
    basis = AdaptiveBasis(model, data.sensors, n_modes=10, estimate_tol=0.05, carry_parameters=True)
    p = basis.problem(data)
    v = model.values.copy()
    v[model.parameter_index(["E_3"])] *= 1.06          # moved > rebuild_tol (5 %), a small change
    basis.for_correction(p, ("E_3",), model.values)
    p = basis.for_evaluation(basis.problem(data), v)   # extended with E_3's responses: still accurate
    est = basis.estimates[-1][1].J_relative
    assert basis.rebuilds == 0 and est <= 0.05
    true = check_reduction(basis.reduced, data, v, norms=p.G)
    # with E_3's responses in the basis both are at round-off (the estimate's floor is about 1e-8)
    assert abs(true.J_reduced - true.J_full) / true.J_full <= max(est, 1e-6)
    far = model.values * 1.2
    far[model.parameter_index(["E_3", "E_7"])] *= 0.5 / 1.2   # E_7's responses are not in the basis
    basis.for_evaluation(p, far)
    assert basis.rebuilds == 1 and basis.estimates[-1][1].J_relative > 0.05
    # the responses to E_3 were carried through the rebuild: not computed again
    n = basis.reduced.n_basis
    assert not basis.add_parameters(["E_3"]) and basis.reduced.n_basis == n
