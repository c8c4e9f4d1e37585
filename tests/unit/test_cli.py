"""The command line: main(argv) -> int, JSON outputs, clear errors."""

import json

import pytest

from recalage.cli import main


def test_modes_json_of_the_beam_reference(capsys):
    assert main(["modes", "example:beam-reference", "--n", "5", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["n_dof"] == 180
    ref = [3.0142, 29.321, 78.732, 155.53, 270.08]
    assert out["frequencies_hz"] == pytest.approx(ref, rel=5e-4)


def test_evaluate_json_has_the_indicators(capsys):
    assert main(["evaluate", "example:beam", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) >= {"xi_T", "modes", "substructures", "sensors"}
    assert len(out["modes"]) == 5 and set(out["modes"][0]) >= {"f_test", "f_model", "delta_f", "mac", "xi"}
    xi_r2 = sum((m["xi"] / 100) ** 2 for m in out["modes"]) / 5
    assert sum(out["substructures"].values()) == pytest.approx(xi_r2, rel=1e-8)
    assert out["xi_T"] == pytest.approx(100 * xi_r2**0.5, rel=1e-8)
    assert max(out["sensors"], key=out["sensors"].get) == "10"


def test_evaluate_text_lists_groups_and_sensors(capsys):
    assert main(["evaluate", "example:beam"]) == 0
    out = capsys.readouterr().out
    assert "xi_T =" in out and "Substructures by contribution" in out and "Sensors by contribution" in out


def test_sensors_command_finds_sensor_10(capsys):
    assert main(["sensors", "example:beam", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["defective_sensors"] == ["10"]


def test_unknown_example_is_a_clear_error(capsys):
    assert main(["modes", "example:bem"]) == 2
    err = capsys.readouterr().err
    assert "unknown example 'bem'" in err and "beam" in err


def test_missing_file_is_a_clear_error(capsys, tmp_path):
    assert main(["evaluate", str(tmp_path / "nope.toml")]) == 2
    assert "no such file" in capsys.readouterr().err
