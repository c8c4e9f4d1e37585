"""The beam on FRFs end to end: the defective channel, group 7's stiffness and group 3's damping."""

from __future__ import annotations

import json

import pytest

from recalage.cli.main import main


@pytest.mark.slow
def test_demo_beam_frf(tmp_path):
    out = tmp_path / "out"
    assert main(["demo", "beam-frf", "--out", str(out), "--quiet"]) == 0
    r = json.loads((out / "result.json").read_text())
    assert r["defective_sensors"] == ["10"]
    assert r["planted"]["parameters"] == {"E_7": 355e9, "eta_3": 0.05}
    # first localisation after the sensor check: group 7; group 3 is selected in a later iteration
    assert r["iterations"][1]["selected"] == ["7"]
    assert any("3" in it["selected"] for it in r["iterations"][2:])
    p = r["parameters"]
    assert abs(p["E_7"] / 355e9 - 1) < 0.01          # 0.00 % measured
    assert abs(p["eta_3"] / 0.05 - 1) < 0.10         # -4.1 % measured
    assert r["xi_T_final"] < r["xi_T_initial"] / 5
    # the defaults: stopped at the noise floor (the data's standard deviations), 95 % intervals
    # that hold the truth (E_7 [354.57, 355.27] GPa, eta_3 [0.0480, 0.0512] measured)
    assert r["settings"]["xi_0"] == "auto"
    fl = r["noise_floor"]
    assert fl["low"] <= r["xi_T_final"] <= fl["high"] and "carried by the data" in fl["source"]
    u = r["uncertainty"]
    assert u["E_7"]["low"] <= 355e9 <= u["E_7"]["high"]
    assert u["eta_3"]["low"] <= 0.05 <= u["eta_3"]["high"]
    assert set(r["frf"]["excitations"]) == {"F90", "F44"}
    html = (out / "report.html").read_text()
    assert "FRFs: test against model" in html and "frf_overlay_F90.png" in [f.name for f in out.iterdir()]
