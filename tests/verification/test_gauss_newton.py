"""The residual form of the CRE cost: exact Jacobian against finite differences of an explicit
residual, and the Gauss-Newton correction against L-BFGS-B (docs/method.md section 3)."""

import numpy as np
import pytest

from recalage.cre import CREProblem
from recalage.cre.gauss_newton import full_gauss_newton
from recalage.examples.beam import beam_initial
from recalage.examples.beam_data import beam_measurements
from recalage.reduction import ReducedCREProblem, full_norms, reduce
from recalage.reduction.gauss_newton import reduced_gauss_newton
from recalage.updating import UpdateSettings, update
from recalage.updating.correct import correct
from recalage.updating.support import correction_support


@pytest.fixture(scope="module")
def beam():
    data = beam_measurements(n_modes=4)
    model = beam_initial()
    G = full_norms(model, data)
    red = reduce(model, data.sensors, n_modes=10)
    return model, data, CREProblem(model, data, norms=G), ReducedCREProblem(red, data, norms=G)


def _point(model):
    v = model.values * 1.1
    v[model.parameter_index(["E_3"])] *= 0.7
    return v


def _roots(pieces):
    """L_q with L_q^T L_q = A_q for every (symmetric positive semi-definite) piece."""
    out = []
    for p in pieces:
        a = p.matrix.toarray()
        e, E = np.linalg.eigh(0.5 * (a + a.T))
        out.append(np.sqrt(np.clip(e, 0, None))[:, None] * E.T)
    return out


def _explicit_residual(pr: ReducedCREProblem, v):
    """The residual vector of cre/gauss_newton.py, built from square roots of the pieces."""
    m, s = pr.model, pr.settings
    g, a = s.gamma, s.gamma / (1 - s.gamma)
    _, th, K, M = pr.assemble(v)
    f, _ = pr.fields(K, M, adjoint=False, method="block")
    Lk, Lm = _roots(m.k_pieces), _roots(m.m_pieces)
    out = []
    for j in range(f.U.shape[1]):
        u, w2 = f.U[:, j], f.omega2[j]
        D2 = g / 2 * u @ K @ u + (1 - g) / 2 * w2 * u @ M @ u
        sj = np.sqrt(pr.data.weights[j] / D2)
        x1 = f.X1[:, j]
        out += [sj * np.sqrt(g / 2 * th.k[q]) * (L @ x1) for q, L in enumerate(Lk)]
        out += [sj * np.sqrt((1 - g) / 2 * th.m[q] * w2) * a * (L @ x1) for q, L in enumerate(Lm)]
        e, E = np.linalg.eigh(pr.G[j])
        out.append(sj * np.sqrt(s.c / 2) * (np.sqrt(np.clip(e, 0, None))[:, None] * E.T) @ f.residual[:, j])
    return np.concatenate(out)


def test_reduced_jacobian_matches_finite_differences_of_the_explicit_residual(beam):
    model, data, _, pr = beam
    v = _point(model)
    free = np.arange(len(model.parameters))
    t = reduced_gauss_newton(pr, v, free)
    r0 = _explicit_residual(pr, v)
    assert r0 @ r0 == pytest.approx(t.J, rel=1e-10)
    Jr = np.zeros((r0.size, free.size))
    for p in free:
        h = 1e-5 * v[p]
        vp, vm = v.copy(), v.copy()
        vp[p] += h
        vm[p] -= h
        Jr[:, p] = (_explicit_residual(pr, vp) - _explicit_residual(pr, vm)) / (2 * h)
    scale = v[None, :] * v[:, None]   # compare in log-parameters (E ~ 1e11, rho ~ 3e3)
    H = 2 * Jr.T @ Jr * scale
    assert np.abs(t.gauss_newton * scale - H).max() <= 1e-6 * np.abs(H).max()
    assert np.allclose(t.gradient * v, 2 * Jr.T @ r0 * v, rtol=0, atol=1e-6 * np.abs(t.gradient * v).max())


def test_gradients_from_the_sensitivities_equal_the_adjoint_gradient(beam):
    model, data, pf, pr = beam
    v = _point(model)
    free = np.arange(len(model.parameters))
    for problem, fn, tol in ((pr, reduced_gauss_newton, 1e-11), (pf, full_gauss_newton, 1e-6)):
        t, c = fn(problem, v, free), problem.cost(v)
        assert t.J == pytest.approx(c.J, rel=1e-9)
        assert t.xi_T == pytest.approx(c.xi_T, rel=1e-9)
        assert np.abs(t.gradient - c.gradient).max() <= tol * np.abs(c.gradient).max()
    # the full-order and reduced Gauss-Newton matrices describe the same functional (basis error only)
    gf, gr = full_gauss_newton(pf, v, free).gauss_newton, reduced_gauss_newton(pr, v, free).gauss_newton
    s = v[None, :] * v[:, None]
    assert np.abs((gf - gr) * s).max() <= 2e-2 * np.abs(gf * s).max()


def test_gauss_newton_correction_reaches_the_lbfgsb_optimum_in_few_evaluations():
    data = beam_measurements()
    problem = CREProblem(beam_initial(), data)
    res = update(problem, UpdateSettings(xi_0=0.2, method="L-BFGS-B"))
    used = res.problem
    names = list(res.iterations[1].corrected)
    v0 = used.model.values
    ref = correct(used, names, v0, method="L-BFGS-B", ftol=1e-15, gtol=1e-11, max_iterations=2000)
    gn = correct(used, names, v0, method="gauss-newton")
    assert gn.success and gn.method == "gauss-newton"
    assert np.abs(gn.final / ref.final - 1).max() < 1e-4
    assert gn.J_final == pytest.approx(ref.J_final, rel=1e-7)
    assert gn.n_evaluations <= 15 < ref.n_evaluations
    # the Gauss-Newton Hessian in the log-parameters is reported for both methods, symmetric PSD
    for c in (gn, ref):
        assert c.hessian.shape == (len(names), len(names))
        assert np.allclose(c.hessian, c.hessian.T)
        assert np.linalg.eigvalsh(c.hessian).min() >= -1e-12 * np.abs(c.hessian).max()


def test_gauss_newton_is_bounded():
    data = beam_measurements()
    problem = CREProblem(beam_initial(), data)
    model = problem.model
    import dataclasses
    # the initial model's E_7 is too stiff (the correction lowers it by about 9 %): a lower bound
    # 2 % below the start binds
    pars = tuple(dataclasses.replace(p, lower=p.value * 0.98) if p.name == "E_7" else p for p in model.parameters)
    bounded = CREProblem(dataclasses.replace(model, parameters=pars), data)
    c = correct(bounded, ["E_7", "rho_7"], method="gauss-newton")
    k = c.values[model.parameter_index(["E_7"])[0]]
    k0 = model.values[model.parameter_index(["E_7"])[0]]
    assert k >= k0 * 0.98 * (1 - 1e-12)
    assert k == pytest.approx(k0 * 0.98, rel=1e-6)
    assert c.J_final < c.J_initial


def test_gauss_newton_converges_when_the_data_push_a_parameter_hard_against_its_bound():
    # E_7 is 5x too stiff but may only go down by 20 %: the optimum has it on the bound and the
    # others compensating (a rejected widening rung of the SYLDA loop is such a correction). The
    # reflective interior method ("trf") crept towards the bound and stopped at 200 evaluations
    # without converging (E_9 at 9.54 of its bound 10); the active-set dogleg stops in about 40
    import dataclasses

    from recalage.examples.beam import E_REF, beam_model
    from tests.helpers import beam_sensors, exact_data

    E = np.full(9, E_REF)
    E[6] *= 0.2
    E[2] *= 0.9
    data = exact_data(beam_model(E=E), beam_sensors(), 5)
    model = beam_model()
    pars = tuple(dataclasses.replace(p, lower=0.8 * p.value) if p.name == "E_7" else p for p in model.parameters)
    model = dataclasses.replace(model, parameters=pars)
    red = reduce(model, data.sensors, n_modes=10, enrich=("sensors", "parameters"))
    problem = ReducedCREProblem(red, data, norms=full_norms(model, data))
    names = [f"E_{g}" for g in range(1, 10)]
    c = correct(problem, names, method="gauss-newton")
    assert c.success and c.n_evaluations <= 80
    f = dict(zip(c.names, c.factors))
    assert f["E_7"] == pytest.approx(0.8, rel=1e-9)        # on its bound
    assert f["E_9"] == pytest.approx(10.0, rel=1e-9)       # and E_9 on its upper one
    # the optimum: no lower J nearby (L-BFGS-B, run long from there, finds nothing better)
    ref = correct(problem, names, c.values, method="L-BFGS-B", ftol=1e-15, gtol=1e-12, max_iterations=500)
    assert ref.J_final >= c.J_final * (1 - 1e-6)


def test_significance_step_with_gauss_newton_curvature_agrees_with_finite_differences(beam):
    model, data, pf, pr = beam
    names = ["E_3", "rho_3", "E_5", "E_7"]
    cor = correct(pr, names, method="gauss-newton")
    a = correction_support(pr, names, cor.values, model.values, curvature="gauss-newton")
    b = correction_support(pr, names, cor.values, model.values, curvature="finite-differences")
    assert list(a.supported) == list(b.supported)
    assert np.allclose(a.delta_J, b.delta_J, rtol=0.3, atol=1e-3 * a.J)


@pytest.mark.slow
def test_gauss_newton_reaches_the_tight_lbfgsb_optimum_on_a_reduced_sylda_correction():
    """The default method against L-BFGS-B converged far past the loop's tolerances (ftol 1e-15),
    on a reduced SYLDA problem with 12 free parameters (measured at 3k DOF: 4e-6 in 11
    evaluations; L-BFGS-B at the loop's ftol/gtol stops 5e-4 from that optimum)."""
    from recalage.examples.sylda import sylda_example
    from recalage.reduction import AdaptiveBasis

    ex = sylda_example(3000)
    basis = AdaptiveBasis(ex.model, ex.data.sensors, n_modes=20)
    names = [n for n in ex.planted["parameters"] if n != "K_ACU_lashing"] + ["K_SYL_C1a", "K_J4"]
    basis.add_parameters(names)
    p = basis.problem(ex.data)
    ref = correct(p, names, method="L-BFGS-B", ftol=1e-15, gtol=1e-10, max_iterations=2000)
    s = UpdateSettings()
    assert s.method == "gauss-newton"
    gn = correct(p, names, method=s.method, ftol=s.ftol, gtol=s.gtol)
    assert gn.success
    assert np.abs(gn.final / ref.final - 1).max() < 1e-4
    assert gn.J_final <= ref.J_final * (1 + 1e-8)
    assert gn.n_evaluations <= 20 < ref.n_evaluations
