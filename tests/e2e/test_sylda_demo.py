"""`recalage demo sylda` end to end with the library's defaults: the planted channels are found, the
reduced functional matches the full-order one at the start and the end, the eleven planted parameters
come back within 5 % and inside their 95 % intervals, the loop stops at the noise floor."""

import dataclasses
import json

import pytest

from recalage.cli import main
from recalage.updating import UpdateSettings

pytestmark = pytest.mark.slow  # minutes on 2 cores: the slow tier (make test-slow)


def _defaults_except(settings: dict, *names) -> dict:
    """{setting: (demo's, library's)} of the settings that differ from UpdateSettings(), ``names`` aside."""
    ref = dataclasses.asdict(UpdateSettings())
    return {k: (settings[k], v) for k, v in ref.items() if k not in names
            and (list(v) if isinstance(v, tuple) else v) != settings[k]}


def test_sylda_demo_with_the_defaults_finds_the_channels_and_the_planted_parameters(tmp_path):
    # 8.4k DOF, the example's own noise draw (docs/robustness.md, "SYLDA": 11/11 within 5 % there)
    assert main(["demo", "sylda", "--dof", "8000", "--out", str(tmp_path), "--quiet", "--no-figures"]) == 0
    r = json.loads((tmp_path / "result.json").read_text())
    assert r["schema"] == "recalage.result/1"
    assert _defaults_except(r["settings"], "parameters") == {}  # nothing tuned to the example
    assert all(not n.startswith("M_") for n in r["settings"]["parameters"])  # masses known (Table 4)
    assert sorted(r["defective_sensors"]) == sorted(r["planted"]["defective_sensors"])
    assert {a["diagnosis"] for a in r["sensor_actions"]} == {"sign", "gain"}
    planted = r["planted"]["parameters"]
    assert set(planted) <= set(r["parameters"])
    for name, truth in planted.items():
        assert abs(r["parameters"][name] / truth - 1) < 0.05, name
        iv = r["uncertainty"][name]
        assert iv["low"] <= truth <= iv["high"], name
    # the reduced functional is the full-order one where the update starts and where it ends
    checks = r["reduction"]["checks"]
    assert [c["at"] for c in checks][:2] == ["start", "end"]
    assert all(c["relative_error"] < 0.01 for c in checks[:2])
    # stopped at the floor estimated from the data, and the truth itself scores about as much
    assert r["stop_reason"] == "converged"
    assert r["xi_T_final"] <= r["noise_floor"]["high"]
    assert 0.9 < r["xi_T_final"] / r["noise_floor"]["xi_T"] < 1.1
    assert (tmp_path / "report.txt").read_text().count("Table 4") == 1


def test_sylda_demo_honours_the_command_line_settings(tmp_path):
    assert main(["demo", "sylda", "--dof", "1500", "--out", str(tmp_path), "--quiet", "--max-iterations", "0",
                 "--delta", "0.5", "--no-figures"]) == 0
    r = json.loads((tmp_path / "result.json").read_text())
    assert r["settings"]["max_iterations"] == 0 and r["settings"]["delta"] == 0.5
    # what the command line does not set stays the library's default
    assert _defaults_except(r["settings"], "parameters", "max_iterations", "delta") == {}
    assert len(r["iterations"]) == 1 and r["xi_T_final"] == r["xi_T_initial"]
    assert not list(tmp_path.glob("*.png"))
