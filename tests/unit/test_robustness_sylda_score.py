"""studies/robustness_sylda.py scores a demo's result.json as it scores its own runs (docs/robustness.md)."""

import importlib.util
import json
import sys
from pathlib import Path

SPEC = importlib.util.spec_from_file_location(
    "robustness_sylda", Path(__file__).resolve().parents[2] / "studies" / "robustness_sylda.py")
rs = importlib.util.module_from_spec(SPEC)
sys.modules.setdefault("robustness_sylda", rs)  # its dataclasses look their module up
SPEC.loader.exec_module(rs)


def _result(**change):
    r = {"n_dof": 8000, "xi_T_final": 0.43, "stop_reason": "converged", "iterations": [{}, {}, {}],
         "defective_sensors": ["B", "A"], "planted": {"defective_sensors": ["A", "B"],
                                                      "parameters": {"p1": 0.5, "p2": 2.0, "p3": 0.8}},
         "initial_parameters": {"p1": 1.0, "p2": 1.0, "p3": 1.0, "u1": 1.0, "u2": 1.0},
         # p1 within 5 % and inside; p2 +6 % and its interval misses the truth; p3 not corrected;
         # u1 (unplanted) interval contains 1, u2's does not
         "parameters": {"p1": 0.51, "p2": 2.12, "u1": 1.01, "u2": 0.9},
         "uncertainty": {"p1": {"std": 0.01, "low": 0.49, "high": 0.53}, "p2": {"std": 0.01, "low": 2.1, "high": 2.14},
                         "u1": {"std": 0.01, "low": 0.99, "high": 1.03}, "u2": {"std": 0.01, "low": 0.88, "high": 0.92}},
         "noise_floor": {"value": 0.44, "low": 0.41, "high": 0.48, "source": "estimated", "xi_T": 0.433},
         "timings_s": {"a": 1.0, "b": 2.0}}
    r.update(change)
    return r


def test_a_demo_result_is_scored_channel_by_channel_and_parameter_by_parameter(tmp_path):
    p = tmp_path / "result.json"
    p.write_text(json.dumps(_result()))
    r = rs.score_result(p, seed=7)
    assert (r.seed, r.n_dof, r.channels_exact, r.planted_n) == (7, 8000, True, 3)
    assert (r.planted_within_5, r.planted_in, r.unplanted_out) == (1, 1, 1)
    assert abs(r.errors["p2"] - 0.06) < 1e-12 and r.errors["p3"] == 0.8 ** -1 - 1
    assert (r.floor, r.oracle, r.iterations, r.seconds, r.stop) == (0.44, 0.433, 2, 3.0, "converged")
    assert any("p3 not corrected" in n for n in r.notes) and any("unplanted u2" in n for n in r.notes)
    assert "u1" in r.unplanted and not any("u1" in n for n in r.notes)


def test_a_wrong_channel_set_is_not_exact(tmp_path):
    p = tmp_path / "result.json"
    p.write_text(json.dumps(_result(defective_sensors=["A", "B", "C"])))
    r = rs.score_result(p, seed=1)
    assert not r.channels_exact and "channels ['A', 'B', 'C']" in r.notes
    assert "WRONG" in rs.line(r)


def test_the_table_gives_each_size_its_rates_with_binomial_intervals(tmp_path):
    p = tmp_path / "result.json"
    p.write_text(json.dumps(_result()))
    good = rs.score_result(p, seed=1)
    p.write_text(json.dumps(_result(defective_sensors=["A"])))
    bad = rs.score_result(p, seed=2)
    total = rs.table([good, bad]).splitlines()[-1]
    # channels 1 of 2 runs (Clopper-Pearson 1.3-98.7 %), planted in interval 2 of 6 parameters (4.3-77.7 %)
    assert "| 1/2 = 50 % (1-99) |" in total and "| 2/6 = 33 % (4-78) |" in total and "| 2 |" in total
