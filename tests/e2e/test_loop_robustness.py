"""The updating loop on data nobody tuned it for (issue 12 items 1, 2, 5): the defaults only.

The footbridge-like cases are a synthetic analogue of a real test's failure (the real data are not
in the repository): a model given as stiffness matrices with bounded factors and one whole mass
matrix (a substructure with no free parameter), built from the paper's beam.
"""

import json

import numpy as np
import pytest

from recalage.cli.main import main
from recalage.cre import CREProblem
from recalage.errors import InputError
from recalage.examples.beam import E_REF, beam_model, beam_reference
from recalage.examples.beam_data import beam_measurements
from recalage.examples.footbridge_like import footbridge_case
from recalage.updating import UpdateSettings, localise, update
from recalage.updating.localise import correctable_parts


def test_mass_matrix_without_parameter_is_reported_not_selected():
    model, data, truth = footbridge_case({"K_g7": 0.88, "K_g3": 1.12})
    problem = CREProblem(model, data)
    first = localise(problem.evaluate(element_maps=False))
    assert first.ranking()[0][0] == "mass"  # the failure: the largest part owns no parameter
    res = update(problem, UpdateSettings(xi_0=0.15))
    assert res.stop_reason == "converged"
    assert all("mass" not in it.selected for it in res.iterations)
    assert res.final.parameters["K_g7"] == pytest.approx(0.88, rel=0.02)
    assert res.final.parameters["K_g3"] == pytest.approx(1.12, rel=0.02)
    assert res.uncorrectable and next(iter(res.uncorrectable)) == "mass"
    assert any(line.startswith("error in parts with no free parameter") for line in res.limits())
    assert "error in parts with no free parameter" in res.iterations[0].reason
    assert not res.at_bounds


def test_bound_does_not_stall_the_loop_and_is_reported():
    # the data ask for K_g7 = 0.7 but its bounds are [0.8, 1.25]
    model, data, truth = footbridge_case({"K_g7": 0.7})
    res = update(CREProblem(model, data), UpdateSettings(xi_0=0.15))
    xi = [it.xi_T for it in res.iterations]
    assert xi[-1] < 0.3 * xi[0]  # did not stop at the first bound ("no progress" at once)
    assert any("widened" in it.reason for it in res.iterations)
    assert any("at a bound" in it.reason for it in res.iterations)
    low = [b for b in res.at_bounds if b["name"] == "K_g7"]
    assert low and low[0]["side"] == "lower" and low[0]["bound"] == pytest.approx(0.8)
    assert any(line.startswith("K_g7 ends at its lower bound") and "allowed range" in line for line in res.limits())


def test_two_simultaneous_errors_are_both_recovered():
    # the paper's non-cumulative loop alternated between the regions and stopped at E_4 -1.7 %
    E = np.full(9, E_REF)
    E[3] *= 0.8
    E[5] *= 1.15
    data = beam_measurements(truth=beam_model(E=E), bad_sensor=None)
    res = update(CREProblem(beam_model(), data), UpdateSettings(xi_0=0.1))
    assert res.stop_reason == "converged"
    assert res.final.parameters["E_4"] == pytest.approx(E[3], rel=0.01)
    assert res.final.parameters["E_6"] == pytest.approx(E[5], rel=0.01)


def test_candidates_restrict_the_localisation():
    model, data, _ = footbridge_case({"K_g7": 0.88})
    cands = correctable_parts(model)
    assert "mass" not in cands and len(cands) == 9
    res = CREProblem(model, data).evaluate(element_maps=False)
    loc = localise(res, candidates=cands)
    assert "mass" not in loc.selected and loc.selected[0] == "g7"
    assert 0 < loc.uncorrectable_share < 1
    assert loc.uncorrectable_share == pytest.approx(loc.contributions[list(loc.labels).index("mass")]
                                                    / loc.contributions.sum())
    assert correctable_parts(model, parameters=["K_g2"]) == ("g2",)


def test_per_reading_noise_scales_with_each_reading():
    exact = beam_measurements(noise=0.0, bad_sensor=None).shapes
    draws = np.stack([beam_measurements(noise=0.01, noise_model="reading", bad_sensor=None, seed=s).shapes
                      for s in range(40)])
    rel = (draws - exact) / exact
    assert np.std(rel) == pytest.approx(0.01, rel=0.1)
    peak = beam_measurements(noise=0.01, noise_model="peak", bad_sensor=None, seed=0).shapes
    assert not np.allclose(peak, draws[0])
    with pytest.raises(InputError, match="noise_model"):
        beam_measurements(noise_model="percent")


def test_remark_case_flags_exactly_sensor_10(tmp_path):
    assert main(["demo", "beam", "--case", "remark", "--out", str(tmp_path), "--quiet"]) == 0
    r = json.loads((tmp_path / "result.json").read_text())
    assert r["defective_sensors"] == ["10"]
    assert r["sensor_actions"][0]["diagnosis"] == "gain"
    assert 1 / r["sensor_actions"][0]["factor"] == pytest.approx(1.025, abs=0.01)
    assert r["parameters"]["E_7"] == pytest.approx(E_REF, rel=5e-3)
    assert isinstance(r["at_bounds"], list) and isinstance(r["limits"], list)


def test_clean_model_stays_clean():
    # nothing planted, 1 % noise: converges at once, nothing corrected
    data = beam_measurements(truth=beam_reference(), bad_sensor=None)
    res = update(CREProblem(beam_model(), data), UpdateSettings(xi_0=0.15))
    assert res.stop_reason == "converged" and not res.parameters
