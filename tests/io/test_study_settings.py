"""Settings in one place: the study file's [settings], the command line and correct() all follow
CRESettings and UpdateSettings (their fields, defaults and checks)."""

from __future__ import annotations

import dataclasses
import inspect

import pytest

from recalage.cre import CREProblem, CRESettings
from recalage.errors import InputError
from recalage.examples.registry import load_example
from recalage.study import SCHEMA, StudySettings, export_example, load_study
from recalage.updating import UpdateSettings
from recalage.updating.correct import correct


@pytest.fixture(scope="module")
def beam_study(tmp_path_factory):
    d = tmp_path_factory.mktemp("beam")
    export_example("beam", d)
    return d / "study.toml"


def _with_settings(path, tmp_path, lines: str):
    """The study with ``lines`` added to [settings] (replacing the exported keys of the same names)."""
    new = {ln.split("=")[0].strip() for ln in lines.splitlines()}
    text = "\n".join(ln for ln in path.read_text().splitlines() if ln.split("=")[0].strip() not in new)
    text = text.replace("[settings]", "[settings]\n" + lines, 1)
    p = tmp_path / "study.toml"
    p.write_text(text)
    for f in ("test.npz", "test.uff"):
        (tmp_path / f).write_bytes((path.parent / f).read_bytes())
    return p


def test_every_field_of_both_settings_classes_is_a_study_key():
    keys = set(SCHEMA["settings"])
    assert {f.name for f in dataclasses.fields(CRESettings)} <= keys
    assert {f.name for f in dataclasses.fields(UpdateSettings)} <= keys
    assert keys - {f.name for f in dataclasses.fields(CRESettings)} - {f.name for f in dataclasses.fields(UpdateSettings)} \
        == {"modes", "weights"}


def test_study_defaults_are_the_classes_defaults():
    s = StudySettings()
    assert s.cre == CRESettings() and s.update == UpdateSettings()
    assert s.r == CRESettings().r and s.max_iterations == UpdateSettings().max_iterations  # read through
    with pytest.raises(AttributeError):
        s.no_such_setting


def test_settings_the_old_study_loader_dropped_reach_the_classes(beam_study, tmp_path):
    p = _with_settings(beam_study, tmp_path, 'method = "gauss-newton"\nform = "schur"\nsolver = "superlu"\n'
                       "ftol = 1e-12\ngtol = 1e-7\nrecheck_sensors = true\nnoise_level = 0.02\nr_force = 0.7\n"
                       'prune_threshold = 0.05\nwiden_factor = 0.5\nmax_widen = 2\nparameters = ["E_7"]\n'
                       'prune_curvature = "gauss-newton"\ndamping_weight = 0.4\nfinal_sensor_check = false')
    st = load_study(p)
    assert (st.update.method, st.update.ftol, st.update.gtol, st.update.recheck_sensors) == \
        ("gauss-newton", 1e-12, 1e-7, True)
    assert (st.update.prune_threshold, st.update.widen_factor, st.update.max_widen) == (0.05, 0.5, 2)
    assert (st.update.parameters, st.update.prune_curvature, st.update.final_sensor_check) == \
        (("E_7",), "gauss-newton", False)
    assert (st.cre.form, st.cre.solver, st.cre.noise_level, st.cre.r_force, st.cre.damping_weight) == \
        ("schur", "superlu", 0.02, 0.7, 0.4)
    # the exported values (the example's own) are still there
    assert st.update.delta == load_example("beam").update.delta


@pytest.mark.parametrize("line,match", [
    ('method = "newton"', r"settings.method = 'newton' must be one of gauss-newton, L-BFGS-B, BFGS"),
    ('form = "block"', r"settings.form = 'block' must be one of"),
    ('solver = "mumps"', r"settings.solver = 'mumps' must be one of"),
    ("widen_factor = 1.5", r"settings.widen_factor = 1.5 must be in \(0, 1\)"),
    ('parameters = ["E_77"]', r"settings.parameters: .*E_77"),
    ("max_widen = 1.5", r"key 'settings.max_widen' must be an integer"),
    ('norm = "user"', r"settings.norm = 'user' is not one of"),
])
def test_bad_settings_are_errors_naming_the_key(beam_study, tmp_path, line, match):
    with pytest.raises(InputError, match=match):
        load_study(_with_settings(beam_study, tmp_path, line))


@pytest.mark.parametrize("key", ["json", "csv"])
def test_output_switches_that_do_nothing_are_refused(beam_study, tmp_path, key):
    text = beam_study.read_text().replace(f"{key} = true", f"{key} = false")
    p = tmp_path / "study.toml"
    p.write_text(text)
    for f in ("test.npz", "test.uff"):
        (tmp_path / f).write_bytes((beam_study.parent / f).read_bytes())
    with pytest.raises(InputError, match=rf"outputs.{key} = false is not supported"):
        load_study(p)


def test_correct_defaults_are_update_settings_defaults():
    sig = inspect.signature(correct).parameters
    u = UpdateSettings()
    assert (sig["method"].default, sig["ftol"].default, sig["gtol"].default) == (u.method, u.ftol, u.gtol)


def test_a_bad_method_is_refused_before_any_evaluation():
    ex = load_example("beam")
    problem = CREProblem(ex.model, ex.data)
    calls = []
    cost = problem.cost
    problem.cost = lambda *a, **k: calls.append(1) or cost(*a, **k)
    with pytest.raises(InputError, match="method must be one of"):
        correct(problem, ["E_7"], method="newton")
    assert calls == []
    correct(problem, ["E_7"], max_iterations=1)   # the counter sees evaluations when there are some
    assert calls


def test_command_line_help_is_the_settings_docs_and_defaults(capsys):
    from recalage.cli.main import main

    assert main(["run", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    u, c = UpdateSettings(), CRESettings()
    assert f"Largest number of localisation-correction iterations (default {u.max_iterations})" in text
    assert f"Localisation threshold (eq. 17) (default {u.delta})" in text
    assert f"(default {c.norm_scale})" in text and "stop at the noise floor (default auto)" in text
