"""End to end on the paper's beam: planted errors are found, localised and corrected."""

import json

import numpy as np
import pytest

from recalage.cli import main
from recalage.cre import CREProblem, CRESettings
from recalage.examples.beam import E_REF, RHO_REF, beam_model
from recalage.updating import UpdateSettings, check_sensors, update
from tests.helpers import beam_initial, beam_measurements, beam_reference, beam_sensors, exact_data


@pytest.mark.parametrize("group", range(1, 10))
def test_noise_free_updating_recovers_a_stiffness_error_in_any_single_group(group):
    E = np.full(9, E_REF)
    E[group - 1] *= 1.15
    model = beam_model(E=E)
    data = exact_data(beam_reference(), beam_sensors(), 5)
    # exact data: a high data weight (noise_level 0.1 %; the default weight suits ~1 % noise and lets
    # the tip group's error be shared with its neighbour, docs/measurement-norm.md)
    res = update(CREProblem(model, data, CRESettings(noise_level=1e-3)), UpdateSettings(xi_0=0.05, max_iterations=3),
                 check=False)
    assert str(group) in res.iterations[1].selected
    assert res.final.parameters[f"E_{group}"] == pytest.approx(E_REF, rel=2e-3)
    assert res.final.parameters[f"rho_{group}"] == pytest.approx(RHO_REF, rel=5e-3)
    assert res.final.xi_T < 0.05


@pytest.mark.parametrize("case", ["gain", "sign", "swap"])
def test_defective_sensors_are_found_and_diagnosed(case):
    data = beam_measurements(bad_sensor=None)
    if case == "gain":
        bad, expect = data.scale_sensors(["12"], [1.4]), (("12",), "gain", 1 / 1.4)
    elif case == "sign":
        bad, expect = data.scale_sensors(["5"], [-1.0]), (("5",), "sign", -1.0)
    else:
        bad, expect = data.swap_sensors("6", "14"), (("6", "14"), "swap", None)
    rep = check_sensors(CREProblem(beam_initial(), bad))
    assert len(rep.actions) == 1
    a = rep.actions[0]
    assert set(a.sensors) == set(expect[0])
    assert a.diagnosis == expect[1]
    assert a.action == "corrected"
    if expect[2] is not None:
        assert a.factor == pytest.approx(expect[2], rel=0.03)


def test_clean_data_have_no_defective_sensor():
    for seed in range(3):
        rep = check_sensors(CREProblem(beam_initial(), beam_measurements(bad_sensor=None, seed=seed)))
        assert rep.actions == ()


def test_beam_demo_reproduces_table_1(tmp_path):
    assert main(["demo", "beam", "--out", str(tmp_path), "--quiet"]) == 0
    r = json.loads((tmp_path / "result.json").read_text())
    assert r["defective_sensors"] == ["10"]
    assert max(r["localization"], key=r["localization"].get) == "7"
    assert r["parameters"]["E_7"] == pytest.approx(355e9, rel=5e-3)
    # rho_7 (exact in the initial model) is corrected or put back by the significance step
    assert r["parameters"].get("rho_7", 2700) == pytest.approx(2700, rel=1e-2)
    assert r["xi_T_final"] < r["xi_T_initial"]
    loop = [it["xi_T"] for it in r["iterations"] if "support" not in it]
    assert loop == sorted(loop, reverse=True)
    assert all(it["reason"] for it in r["iterations"])
    for f in ("localization_initial.png", "sensors.png", "localization.png", "sensors_per_mode.png"):
        assert (tmp_path / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
