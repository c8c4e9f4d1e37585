"""Noise floor and parameter uncertainty (recalage.cre.noise, recalage.updating.uncertainty).

- the sensitivity of the gradient of J to the data (the M of the sandwich) against central
  differences of the exact gradient, full and reduced problems, real and complex shapes;
- the analytic floor against a parametric bootstrap through the problem's own evaluation, and
  against the truth's xi_T over independent noise draws;
- the residual-based noise estimate over noise draws at the true model;
- bounds, identifiability warnings, invariance to the shapes' complex phase;
- (slow) coverage of the 95 % intervals through the whole correction over 40 noise draws, and
  the reported standard deviation against the scatter of the estimates.
"""

import dataclasses

import numpy as np
import pytest

from recalage.cre import CREProblem
from recalage.cre.noise import NoiseModel, bootstrap_floor, estimate_noise, noise_directions, noise_floor, with_shapes
from recalage.examples.beam import E_REF, beam_initial, beam_reference
from recalage.examples.beam_data import beam_measurements
from recalage.reduction import ReducedCREProblem, full_norms, reduce
from recalage.updating import UpdateSettings, update
from recalage.updating.uncertainty import gradient_sensitivity, parameter_uncertainty

NAMES = ["E_7", "rho_7", "E_3"]


def _values(model):
    v = model.values.copy()
    v[model.parameter_index(["E_7"])] *= 0.93
    return v


def _fd_sensitivity(problem, names, v, noise, cols, h=1.0):
    dirs = noise_directions(noise, problem.data)
    idx = problem.model.parameter_index(names)
    out = []
    for j, s in cols:
        g = []
        for sgn in (1, -1):
            ut = problem.ut.copy()
            ut[:, j] += sgn * h * dirs[j][:, s]
            g.append(with_shapes(problem, ut).cost(v).gradient[idx])
        out.append((g[0] - g[1]) / (2 * h))
    return np.column_stack(out)


@pytest.mark.parametrize("kind", ["full", "reduced", "complex"])
def test_gradient_sensitivity_matches_finite_differences(kind):
    data = beam_measurements(n_modes=4, bad_sensor=None)
    model = beam_initial()
    if kind == "complex":
        data = dataclasses.replace(data, shapes=data.shapes * np.exp(0.7j))
    problem = CREProblem(model, data)
    if kind == "reduced":
        red = reduce(model, data.sensors, n_modes=10)
        problem = ReducedCREProblem(red, data, norms=full_norms(model, data))
    v = _values(model)
    nm = NoiseModel.of_peak(0.01)
    ME = gradient_sensitivity(problem, NAMES, v, nm)
    dirs = noise_directions(nm, data)
    off = np.cumsum([0] + [E.shape[1] for E in dirs])
    cols = [(0, 5), (1, 10), (2, 16), (3, 22)] + ([(1, 23 + 4)] if kind == "complex" else [])
    fd = _fd_sensitivity(problem, NAMES, v, nm, cols)
    an = np.column_stack([ME[:, off[j] + s] for j, s in cols])
    # the gradient is a ratio of quadratic forms in the data: central differences of one noise
    # standard deviation are exact to second order
    scale = np.abs(fd).max(axis=1, keepdims=True)
    assert np.all(np.abs(an - fd) <= 1e-3 * scale)


def test_analytic_floor_matches_bootstrap_and_independent_draws():
    ref = beam_reference()
    nm = NoiseModel.of_peak(0.01)
    data = beam_measurements(bad_sensor=None)
    p = CREProblem(ref, data)
    fl = noise_floor(p, None, nm)
    assert fl.low < fl.value < fl.high
    bs = bootstrap_floor(p, ref.values, nm, n_draws=120, seed=3)
    # 120 draws: the mean of xi_T^2 has a relative standard error of about 2 %
    assert abs(bs.value ** 2 / fl.value ** 2 - 1) < 0.12
    assert abs(bs.low / fl.low - 1) < 0.15 and abs(bs.high / fl.high - 1) < 0.15
    # the truth scored on independent noise draws (each with its own norms, as a user would)
    xt = np.array([CREProblem(ref, beam_measurements(bad_sensor=None, seed=s)).evaluate(
        n_model_modes=0, element_maps=False).xi_T for s in range(60)])
    assert abs(np.mean(xt ** 2) / fl.value ** 2 - 1) < 0.15
    inside = np.mean((xt >= fl.low) & (xt <= fl.high))
    assert 0.75 <= inside <= 0.99


def test_floor_per_reading_noise_and_complex_phase():
    ref = beam_reference()
    data = beam_measurements(bad_sensor=None)
    p = CREProblem(ref, data)
    a = noise_floor(p, None, NoiseModel.of_reading(0.01))
    pc = CREProblem(ref, dataclasses.replace(data, shapes=data.shapes * np.exp(1.1j)))
    b = noise_floor(pc, None, NoiseModel.of_reading(0.01))
    # the same expectation; circular complex noise has two degrees of freedom per reading, so the
    # variance of xi^2 halves and the band narrows
    assert a.value > 0 and abs(a.value / b.value - 1) < 1e-6
    assert b.low > a.low and b.high < a.high
    # per-reading noise is smaller than 1 % of the peak on every reading but the peak's
    assert a.value < noise_floor(p, None, NoiseModel.of_peak(0.01)).value


def test_noise_estimate_at_the_true_model_is_unbiased():
    ref = beam_reference()
    est = np.array([estimate_noise(CREProblem(ref, beam_measurements(bad_sensor=None, seed=s))).level
                    for s in range(25)])
    assert abs(np.mean(est) / 0.01 - 1) < 0.05
    carried = beam_measurements(bad_sensor=None)
    sd = 0.02 * np.abs(carried.shapes).max(axis=0)[None, :] * np.ones((carried.sensors.n, 1))
    p = CREProblem(ref, dataclasses.replace(carried, std=sd))
    fl = noise_floor(p)
    assert "carried by the data" in fl.source
    assert abs(fl.value / noise_floor(p, None, NoiseModel.of_peak(0.02)).value - 1) < 1e-9


def test_parameter_at_bound_and_identifiability_warnings():
    data = beam_measurements(bad_sensor=None)
    model = beam_initial()
    p = CREProblem(model, data)
    v = model.values.copy()
    i = model.parameter_index(["E_3"])[0]
    v[i] = model.parameters[i].upper
    u = parameter_uncertainty(p, ["E_7", "E_3"], v, NoiseModel.of_peak(0.01))
    assert u.at_bound == ("E_3",) and u.bounds["E_3"] == "upper"
    assert u.to_dict()["E_3"]["std"] is None and u.to_dict()["E_7"]["std"] > 0
    assert any("E_3 ended at its upper bound" in w for w in u.warnings)
    # a singular curvature names the combination the data do not fix
    H = np.array([[1.0, 1.0], [1.0, 1.0]])
    u2 = parameter_uncertainty(p, ["E_7", "rho_7"], model.values, NoiseModel.of_peak(0.01), hessian=H)
    assert any("do not determine the combination" in w and "E_7" in w and "rho_7" in w for w in u2.warnings)


def test_update_fills_floor_and_uncertainty():
    data = beam_measurements()
    res = update(CREProblem(beam_initial(), data), UpdateSettings())
    assert res.stop_reason == "converged"
    assert res.noise_floor.low <= res.final.xi_T <= res.noise_floor.high
    u = res.uncertainty
    assert "E_7" in u.names and set(u.names) <= {"E_7", "rho_7"}  # rho_7 may be put back (prune)
    lo, hi = u.interval("E_7")
    assert lo < E_REF < hi and lo < u.values[0] < hi
    assert (hi - lo) / E_REF < 0.05
    d = u.to_dict()
    assert set(d["E_7"]) == {"std", "low", "high"}
    with pytest.raises(Exception):
        UpdateSettings(xi_0="floor")


@pytest.mark.slow
def test_coverage_of_the_intervals_over_noise_draws():
    """60 draws of 1 % peak noise through the whole correction with the defaults (noise estimated
    from each draw's data): the coverage of the 95 % intervals of the parameters the procedure
    keeps (E_7 in every draw, the others only where the significance step keeps them) is
    consistent with the 90-99 % target (its 95 % Clopper-Pearson interval meets it: with about 61
    intervals, at least 50 hold the truth; a true coverage of 70 % passes with probability 0.025,
    75 % with 0.13), and the reported standard deviation of E_7
    agrees with the scatter of its estimates within [0.7, 1.4]. The 200-draw measurement is
    studies/coverage.py (docs/uncertainty.md)."""
    from scipy.stats import beta

    hits, n = 0, 0
    e7, s7, missed = [], [], []
    for s in range(60):
        data = beam_measurements(bad_sensor=None, seed=500 + s)
        res = update(CREProblem(beam_initial(), data), UpdateSettings(), check=False)
        u = res.uncertainty
        assert "E_7" in u.names
        for name in u.names:
            true = E_REF if name.startswith("E_") else 2700.0
            n += 1
            ok = u.contains(name, true)
            hits += ok
            if not ok:
                missed.append(f"{500 + s}:{name}")
        i = u.names.index("E_7")
        e7.append(np.log(u.values[i]))
        s7.append(u.log_std[i])
    lo = beta.ppf(0.025, hits, n - hits + 1) if hits else 0.0
    hi = beta.ppf(0.975, hits + 1, n - hits) if hits < n else 1.0
    assert hi >= 0.90 and lo <= 0.99, f"{hits} of {n} intervals hold the truth ({lo:.3f}-{hi:.3f}); missed {missed}"
    ratio = np.std(e7, ddof=1) / np.sqrt(np.mean(np.square(s7)))
    assert 0.7 < ratio < 1.4, ratio


def test_procedure_reports_floor_and_intervals(tmp_path):
    import json

    from recalage.examples.registry import beam_case
    from recalage.workflow import run_procedure

    ex = beam_case("paper")
    pr = run_procedure(ex.model, ex.data, settings=ex.update, reference=ex.reference, out=tmp_path,
                       figures_on=False, vtk=False)
    s = json.loads((tmp_path / "result.json").read_text())
    nf = s["noise_floor"]
    assert nf["low"] < nf["value"] < nf["high"] and "estimated" in nf["source"]
    assert s["settings"]["xi_0"] == "auto"
    e7 = s["uncertainty"]["E_7"]
    assert e7["low"] < E_REF < e7["high"] and e7["std"] > 0
    if "rho_7" in s["parameter_correlation"]:   # rho_7 may be put back by the significance step
        assert abs(s["parameter_correlation"]["E_7"]["rho_7"]) < 1
    assert "at the noise floor" in pr.text
    table1 = pr.text[pr.text.index("Table 1"):]
    assert "95 % interval" in table1.splitlines()[1]


def test_floor_and_intervals_on_the_reduced_problem_agree_with_full_order():
    data = beam_measurements(n_modes=4, bad_sensor=None)
    model = beam_initial()
    full = CREProblem(model, data)
    red = ReducedCREProblem(reduce(model, data.sensors, n_modes=10), data, norms=full_norms(model, data))
    nm = NoiseModel.of_peak(0.01)
    v = _values(model)
    a, b = noise_floor(full, v, nm), noise_floor(red, v, nm)
    assert abs(a.value / b.value - 1) < 1e-3 and abs(a.high / b.high - 1) < 1e-3
    ua = parameter_uncertainty(full, ["E_7", "rho_7"], v, nm)
    ub = parameter_uncertainty(red, ["E_7", "rho_7"], v, nm)
    np.testing.assert_allclose(ua.std, ub.std, rtol=1e-2)


def test_high_noise_warns_that_the_intervals_are_first_order():
    data = beam_measurements(bad_sensor=None)
    p = CREProblem(beam_initial(), data)
    assert not any("first-order" in w for w in parameter_uncertainty(p, ["E_7"], p.model.values,
                                                                      NoiseModel.of_peak(0.01)).warnings)
    u = parameter_uncertainty(p, ["E_7"], p.model.values, NoiseModel.of_peak(0.03))
    assert any("first-order" in w for w in u.warnings)
