"""CLI arguments (issue 11 items 2, 4, 6): every bad number and output path is exit 2 with one line,
checked before any computation; --json output is strict JSON."""

import numpy as np
import pytest

from recalage.cli import main
from recalage.errors import InputError


def _one_line_error(capsys, *parts):
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    for p in parts:
        assert p in err, err
    return err


@pytest.mark.parametrize("argv,part", [
    (["modes", "example:beam", "--n", "0"], "argument --n: 0 must be >= 1"),
    (["modes", "example:beam", "--n", "-2"], "argument --n: -2 must be >= 1"),
    (["modes", "example:beam", "--n", "x"], "argument --n: 'x' is not an integer"),
    (["evaluate", "example:beam", "--top", "0"], "argument --top: 0 must be >= 1"),
    (["evaluate", "example:beam", "--r", "nan"], "argument --r: 'nan' is not a finite number"),
    (["evaluate", "example:beam", "--norm-scale", "inf"], "argument --norm-scale: 'inf' is not a finite number"),
    (["run", "example:beam", "--xi-0", "nan"], "argument --xi-0: expected a non-negative number or 'auto', got 'nan'"),
    (["run", "example:beam", "--xi-0", "-1"], "argument --xi-0: expected a non-negative number or 'auto'"),
    (["run", "example:beam", "--delta", "1e999"], "argument --delta: '1e999' is not a finite number"),
    (["run", "example:beam", "--max-iterations", "-1"], "argument --max-iterations: -1 must be >= 0"),
    (["demo", "sylda", "--dof", "0"], "argument --dof: 0 must be >= 1"),
])
def test_bad_numbers_are_one_line_exit_2(capsys, argv, part):
    assert main(argv) == 2
    _one_line_error(capsys, part)


@pytest.mark.parametrize("argv,part", [
    (["evaluate", "example:beam", "--r", "1e-300"], "setting 'r' must be in [1e-06, 0.999999]"),
    (["run", "example:beam", "--out", "OUT", "--xi-0", "150"], "setting 'xi_0' must be in [0, 100]"),
    (["run", "example:beam", "--out", "OUT", "--delta", "0"], "setting 'delta' must be in (0, 1]"),
    (["modes", "example:beam", "--n", "500"], "500 modes requested but the model has 180 DOF"),
])
def test_out_of_range_settings_are_one_line_exit_2(capsys, tmp_path, argv, part):
    argv = [str(tmp_path / "out") if a == "OUT" else a for a in argv]
    assert main(argv) == 2
    _one_line_error(capsys, part)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("cmd", [["run", "example:beam"], ["evaluate", "example:beam"], ["demo", "beam"]])
def test_out_an_existing_file_is_refused_before_any_computation(capsys, tmp_path, monkeypatch, cmd):
    from recalage.cli import commands

    f = tmp_path / "out.txt"
    f.write_text("mine")

    def no(*a, **k):
        raise AssertionError("computed before checking --out")

    monkeypatch.setattr(commands, "resolve", no)
    monkeypatch.setattr("recalage.examples.registry.beam_case", no)
    assert main(cmd + ["--out", str(f)]) == 2
    _one_line_error(capsys, f"--out {f}: exists and is not a directory")
    assert f.read_text() == "mine"
    assert main(cmd + ["--out", str(f / "sub")]) == 2
    _one_line_error(capsys, "is a file, not a directory")


def test_print_json_is_strict():
    from recalage.cli.main import print_json

    with pytest.raises(InputError, match=r"--json output: 'a.b' is not finite \(nan\)"):
        print_json({"a": {"b": float("nan")}})


def test_drop_unobservable_flag(tmp_path, capsys):
    from recalage.study import export_example

    export_example("beam", tmp_path)
    with np.load(tmp_path / "test.npz") as z:
        a = {k: z[k] for k in z.files}
    a["sensor_nodes"][0] = 0  # on the clamp
    np.savez(tmp_path / "test.npz", **a)
    assert main(["evaluate", str(tmp_path / "study.toml"), "--json"]) == 2
    _one_line_error(capsys, "channel '1': node 0, component T2 is constrained", "drop_unobservable")
    assert main(["evaluate", str(tmp_path / "study.toml"), "--json", "--drop-unobservable"]) == 0
