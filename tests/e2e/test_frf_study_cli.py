"""The CLI on an FRF study: `example export beam-frf`, then evaluate, sensors and run on its study.toml."""

from __future__ import annotations

import json

import pytest

from recalage.cli.main import main


@pytest.fixture()
def study(tmp_path):
    assert main(["example", "export", "beam-frf", str(tmp_path / "s")]) == 0
    return tmp_path / "s" / "study.toml"


def test_evaluate_and_sensors_on_the_exported_frf_study(study, capsys):
    capsys.readouterr()
    assert main(["evaluate", str(study), "--quiet", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert len(r["frf"]["frequencies_hz"]) == 13 and set(r["frf"]["excitations"]) == {"F90", "F44"}
    assert max(r["sensors"], key=r["sensors"].get) == "10"
    assert main(["evaluate", str(study), "--quiet", "--top", "3"]) == 0
    text = capsys.readouterr().out
    assert "13 frequency lines x 2 excitations" in text and "xi F90 [%]" in text
    assert main(["sensors", str(study), "--quiet", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["defective_sensors"] == ["10"]


def test_bad_frequencies_key_exits_2_with_one_line(study, capsys):
    study.write_text(study.read_text().replace('select = "auto"', 'select = "peaks"'))
    assert main(["evaluate", str(study), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "study.toml" in err and "frequencies.select = 'peaks'" in err and "\n" not in err


@pytest.mark.slow
def test_run_on_the_exported_frf_study(study, tmp_path):
    out = tmp_path / "out"
    assert main(["run", str(study), "--out", str(out), "--quiet"]) == 0
    r = json.loads((out / "result.json").read_text())
    assert r["defective_sensors"] == ["10"]
    p = r["parameters"]
    assert abs(p["E_7"] / 355e9 - 1) < 0.01          # -0.02 % measured
    assert abs(p["eta_3"] / 0.05 - 1) < 0.10         # -0.9 % measured
    f = r["frf"]
    assert len(f["lines_hz"]) == 13 and f["quantity"] == "acceleration" and f["estimator"] == "H1"
    assert len(f["xi_per_line_final"]) == 13 and set(f["force_indicator_final"]) == {"F90", "F44"}
    assert r["xi_T_final"] < r["xi_T_initial"] / 5
