"""The residual form of the forced CRE (recalage.cre.forced_gauss_newton): its gradient is the adjoint
gradient, its Gauss-Newton matrix the Hessian where the residuals vanish, and the Gauss-Newton
correction reaches the L-BFGS-B optimum."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from recalage.cre.forced import ForcedCREProblem
from recalage.examples.beam import beam_initial, beam_reference
from recalage.examples.beam_frf_data import LOSS_FACTORS, beam_frf_measurements
from recalage.measurement.frf_data import resonance_lines
from recalage.model.damping import with_dampers, with_loss_factors, with_rayleigh
from recalage.reduction.forced import reduced_forced_problem
from recalage.updating.correct import correct, gauss_newton_terms

LINES = np.array([3.0, 12.0, 29.3, 50.0, 78.7])


def _viscous():
    base = beam_initial()
    n = base.n_dof
    damper = sp.csr_matrix(([2.0], ([n - 2], [n - 2])), shape=(n, n))
    return with_dampers(with_rayleigh(base, 0.3, 1e-4), {"tip": (damper, "9")})


@pytest.mark.parametrize("case", ["structural", "viscous"])
def test_gradient_is_the_adjoint_gradient(case):
    data = beam_frf_measurements(frequencies_hz=LINES)
    if case == "structural":
        model, names = with_loss_factors(beam_initial(), 0.02), ["E_7", "rho_7", "eta_3", "eta_7"]
    else:
        model, names = _viscous(), ["E_7", "alpha", "beta", "c_tip"]
    p = ForcedCREProblem(model, data)
    idx = model.parameter_index(names)
    t = gauss_newton_terms(p, model.values, idx)
    c = p.cost()
    assert t.J == pytest.approx(c.J, rel=1e-9)
    assert t.xi_T == pytest.approx(c.xi_T, rel=1e-9)
    np.testing.assert_allclose(t.gradient, c.gradient[idx], rtol=1e-6)
    lam = np.linalg.eigvalsh(t.gauss_newton)
    assert lam.min() >= -1e-10 * lam.max()   # J_r^H J_r: positive semi-definite


def test_gauss_newton_matrix_is_the_hessian_at_zero_residual():
    """Exact data and the true model: J = 0, and the Hessian of J is 2 J_r^H J_r exactly."""
    data = beam_frf_measurements(frequencies_hz=LINES, noise=0.0, bad_sensor=None)
    model = with_loss_factors(beam_reference(), {str(i + 1): v for i, v in enumerate(LOSS_FACTORS)})
    p = ForcedCREProblem(model, data)
    names = ["E_7", "rho_7", "eta_3", "eta_7"]
    idx = model.parameter_index(names)
    v = model.values.copy()
    t = gauss_newton_terms(p, v, idx)
    assert t.J < 1e-14
    H = np.zeros((idx.size, idx.size))
    for a, i in enumerate(idx):
        h = 1e-4 * abs(v[i])
        w = v.copy()
        w[i] += h
        g1 = p.cost(w).gradient[idx]
        w[i] -= 2 * h
        H[:, a] = (g1 - p.cost(w).gradient[idx]) / (2 * h)
    H = 0.5 * (H + H.T)
    assert np.max(np.abs(t.gauss_newton - H)) <= 2e-3 * np.max(np.abs(H))
    # and not a matrix that merely has the right scale: the diagonal entry by entry
    np.testing.assert_allclose(np.diag(t.gauss_newton), np.diag(H), rtol=1e-3)


def test_reduced_problem_terms_match_its_cost():
    data = beam_frf_measurements(frequencies_hz=LINES)
    full = ForcedCREProblem(with_loss_factors(beam_initial(), 0.02), data)
    red, basis = reduced_forced_problem(full)
    names = ("E_7", "eta_3")
    red = basis.for_correction(red, names, red.model.values)
    idx = red.model.parameter_index(list(names))
    t = gauss_newton_terms(red, red.model.values, idx)
    c = red.cost()
    assert t.J == pytest.approx(c.J, rel=1e-9)
    np.testing.assert_allclose(t.gradient, c.gradient[idx], rtol=1e-6)


def test_gauss_newton_correction_reaches_the_lbfgsb_optimum():
    """beam-frf (without the sensor fault), E_7 and eta_3 from the initial model: the same optimum as
    a tightly converged L-BFGS-B to 1e-4, in fewer evaluations."""
    full = beam_frf_measurements(bad_sensor=None)
    data = full.select_frequencies(resonance_lines(full))
    p = ForcedCREProblem(with_loss_factors(beam_initial(0.10), 0.02), data)
    names = ["E_7", "eta_3"]
    gn = correct(p, names, method="gauss-newton")
    lb = correct(p, names, method="L-BFGS-B", ftol=1e-15, gtol=1e-12)
    assert gn.method == "gauss-newton"
    np.testing.assert_allclose(gn.final, lb.final, rtol=1e-4)
    assert gn.J_final <= lb.J_final * (1 + 1e-8)
    assert gn.n_evaluations < lb.n_evaluations
    assert gn.hessian is not None and lb.hessian is not None
    # the planted values are near (E_7 355 GPa, eta_3 0.05): a correction that went somewhere
    assert gn.final[0] == pytest.approx(355e9, rel=0.01)
    assert gn.final[1] == pytest.approx(0.05, rel=0.05)
