"""Issue 11 items 2, 4, 5, 6: each failing input of the issue, small, as a regression test.

A run either gives finite numbers or raises InputError / ModelError (CLI exit 2) with one line
naming the input; results do not depend on the scale of a measured shape.
"""

import json

import numpy as np
import pytest

from recalage.cre.problem import CREProblem
from recalage.cre.settings import CRESettings
from recalage.errors import InputError, ModelError, RecalageError
from recalage.examples.registry import load_example
from recalage.study import export_example, load_study
from recalage.measurement import ModalData, Sensors
from recalage.updating.loop import UpdateSettings


@pytest.fixture(scope="module")
def beam():
    return load_example("beam")


@pytest.fixture
def study(tmp_path):
    """The exported beam study (npz test); returns (study path, arrays of test.npz)."""
    export_example("beam", tmp_path)
    with np.load(tmp_path / "test.npz") as z:
        arrays = {k: z[k] for k in z.files}
    return tmp_path / "study.toml", arrays


def _save(path, arrays, **changes):
    a = dict(arrays)
    for k, v in changes.items():
        if v is None:
            a.pop(k, None)
        else:
            a[k] = v
    np.savez(path.parent / "test.npz", **a)


def _edit(path, old, new):
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))


def _finite_json(obj):
    json.dumps(obj, allow_nan=False)  # raises ValueError on NaN / inf


# ----------------------------------------------------------------------------- item 2: scale, NaN
@pytest.mark.parametrize("exponent", [-300, -200, -160, 160, 200, 300])
def test_results_do_not_depend_on_the_scale_of_the_shapes(beam, exponent):
    base = CREProblem(beam.model, beam.data).evaluate()
    data = ModalData(beam.data.frequencies_hz, beam.data.shapes * 10.0**exponent, beam.data.sensors)
    res = CREProblem(beam.model, data).evaluate()
    _finite_json(res.to_dict())
    assert res.xi_T == pytest.approx(base.xi_T, rel=1e-8)
    np.testing.assert_allclose(res.sensor_T, base.sensor_T, rtol=1e-7)
    np.testing.assert_allclose(res.substructure_T, base.substructure_T, rtol=1e-7)
    # the fields are in the data's units: scaled like the shapes
    np.testing.assert_allclose(res.U / 10.0**exponent, base.U, rtol=1e-7, atol=1e-7 * np.abs(base.U).max())


def test_a_power_of_two_scale_gives_the_same_numbers_to_the_last_bit(beam):
    base = CREProblem(beam.model, beam.data).cost()
    data = ModalData(beam.data.frequencies_hz, beam.data.shapes * 2.0**-700, beam.data.sensors)
    c = CREProblem(beam.model, data).cost()
    assert c.xi_T == base.xi_T and c.J == base.J
    np.testing.assert_array_equal(c.gradient, base.gradient)


def test_acceleration_shapes_of_any_scale_are_finite(beam):
    w2 = beam.data.omega**2
    for s in (1e-250, 1e250):
        data = ModalData(beam.data.frequencies_hz, -beam.data.shapes * w2 * s, beam.data.sensors,
                         quantity="acceleration")
        res = CREProblem(beam.model, data).evaluate(n_model_modes=0)
        assert res.xi_T == pytest.approx(CREProblem(beam.model, beam.data).evaluate(n_model_modes=0).xi_T, rel=1e-8)


def test_one_shape_value_of_1e300_gives_finite_numbers(beam):
    s = beam.data.shapes.copy()
    s[0, 0] = 1e300
    res = CREProblem(beam.model, ModalData(beam.data.frequencies_hz, s, beam.data.sensors)).evaluate()
    _finite_json(res.to_dict())
    assert np.all(np.isfinite(res.U))


def test_one_shape_value_of_1e300_in_a_study_gives_finite_json(study, capsys):
    from recalage.cli import main

    p, arrays = study
    s = arrays["shapes"].copy()
    s[0, 0] = 1e300
    _save(p, arrays, shapes=s)
    assert main(["evaluate", str(p), "--json"]) == 0
    out = capsys.readouterr().out
    assert "NaN" not in out and "Infinity" not in out
    json.loads(out)


@pytest.mark.parametrize("kw,match", [
    (dict(r=1e-300), "setting 'r' must be in"),
    (dict(r=float("nan")), "setting 'r' must be a finite number"),
    (dict(gamma=1e-300), "setting 'gamma' must be in"),
    (dict(norm_scale=1e-300), "setting 'norm_scale' must be in"),
    (dict(norm_scale=float("inf")), "setting 'norm_scale' must be a finite number"),
    (dict(noise_level=2.0), "setting 'noise_level' must be in"),
    (dict(r="0.5"), "setting 'r' must be a number"),
])
def test_cre_settings_out_of_range_name_the_setting(kw, match):
    with pytest.raises(InputError, match=match):
        CRESettings(**kw)


@pytest.mark.parametrize("kw,match", [
    (dict(xi_0=float("nan")), "setting 'xi_0' must be a finite number"),
    (dict(xi_0="high"), "setting 'xi_0' must be a number or 'auto'"),
    (dict(xi_0=-1.0), "setting 'xi_0' must be in"),
    (dict(delta=0.0), "setting 'delta' must be in"),
    (dict(delta=float("nan")), "setting 'delta'"),
    (dict(max_iterations=-1), "setting 'max_iterations'"),
    (dict(max_iterations=2.5), "setting 'max_iterations' must be an integer"),
    (dict(min_progress=float("inf")), "setting 'min_progress'"),
])
def test_update_settings_out_of_range_name_the_setting(kw, match):
    with pytest.raises(InputError, match=match):
        UpdateSettings(**kw)


def test_study_r_1e_300_is_refused_naming_the_key(study):
    p, _ = study
    _edit(p, "r = 0.5", "r = 1e-300")
    with pytest.raises(InputError, match=r"study.toml: settings.r = 1e-300 must be in \[1e-06, 0.999999\]"):
        load_study(p)


def test_a_zero_property_is_refused_naming_the_parameter(study, beam):
    p, _ = study
    p.write_text(p.read_text() + '\n[[parameters]]\nname = "E_7"\nvalue = 0.0\nlower = 0.0\n')
    with pytest.raises(InputError, match=r"study.toml: \[\[parameters\]\] parameter 'E_7': value 0 .*stiffness of "
                                         r"substructure '7'"):
        load_study(p)
    import dataclasses

    params = tuple(dataclasses.replace(q, value=0.0, lower=0.0) if q.name == "rho_3" else q
                   for q in beam.model.parameters)
    with pytest.raises(ModelError, match=r"parameter 'rho_3': value 0 .*mass of substructure '3'"):
        CREProblem(dataclasses.replace(beam.model, parameters=params), beam.data)


def test_a_zero_lower_bound_is_refused(beam):
    import dataclasses

    params = tuple(dataclasses.replace(q, lower=0.0) if q.name == "E_2" else q for q in beam.model.parameters)
    with pytest.raises(ModelError, match=r"parameter 'E_2': lower bound 0"):
        CREProblem(dataclasses.replace(beam.model, parameters=params), beam.data)


def test_strict_json_names_the_non_finite_key():
    from recalage.report.export import strict_json

    assert strict_json({"a": [1.0, 2]}) == '{"a": [1.0, 2]}'
    with pytest.raises(InputError, match=r"result.json: 'iterations\[1\].xi_T' is not finite \(nan\)"):
        strict_json({"iterations": [{"xi_T": 1.0}, {"xi_T": float("nan")}]}, "result.json")
    with pytest.raises(InputError, match="'x' is not finite"):
        strict_json({"x": np.float64("inf")})


def test_no_file_is_written_from_a_non_finite_result(beam, tmp_path):
    import dataclasses

    from recalage.report.export import write_evaluation

    res = CREProblem(beam.model, beam.data).evaluate()
    bad = dataclasses.replace(res, U=res.U * np.nan)
    with pytest.raises(InputError, match="'U' is not finite"):
        write_evaluation(bad, beam.model, tmp_path / "out")
    assert not (tmp_path / "out").exists()


# ----------------------------------------------------------------------------- item 4: clean errors
@pytest.mark.parametrize("change,match", [
    (dict(sensor_nodes=np.array(5)), r"test.npz: array 'sensor_nodes' has shape \(\)"),
    (dict(shapes=np.array(1.0)), r"test.npz: array 'shapes' has shape \(\)"),
    (dict(frequencies_hz=np.array(3.0)), r"test.npz: array 'frequencies_hz' has shape \(\)"),
    (dict(sensor_nodes=None, sensor_directions=None, sensor_labels=None, sensor_rotational=None,
          dofs=np.array(["a", "b"])), r"test.npz: array 'dofs' holds <U1 values"),
    (dict(sensor_nodes=np.array(["x"] * 10)), r"test.npz: array 'sensor_nodes' holds <U1"),
    (dict(sensor_directions=np.ones((10, 2))), r"test.npz: array 'sensor_directions' has shape \(10, 2\)"),
    (dict(sensor_labels=np.array(["a"] * 3)), r"test.npz: array 'sensor_labels' has shape \(3,\)"),
    (dict(sensor_directions=None), r"test.npz: array 'sensor_directions' \(m, 3\) is missing"),
    (dict(shapes_x=np.ones(3)), r"test.npz: unknown array 'shapes_x'; did you mean 'shapes'"),
    (dict(frequencies_hz=np.array([1e300, 29.3, 78.7, 155.5, 270.1])),
     r"test.npz: mode 1 has the frequency 1e\+300 Hz, outside \[1e-06, 1e\+09\] Hz"),
    (dict(frequencies_hz=np.array([np.nan, 29.3, 78.7, 155.5, 270.1])),
     r"test.npz: array 'frequencies_hz' has a non-finite value at index \(0,\)"),
])
def test_npz_errors_name_the_file_and_the_users_key(study, change, match):
    p, arrays = study
    _save(p, arrays, **change)
    with pytest.raises(InputError, match=match):
        load_study(p)


def _csv_study(p, arrays, freqs='[3.0, 29.3, 78.7, 155.5, 270.1]', dofs=None):
    np.savetxt(p.parent / "shapes.csv", arrays["shapes"], delimiter=",")
    (p.parent / "sensors.csv").write_text("label,node,direction\n" + "".join(
        f"{lab},{n},+Y\n" for lab, n in zip(arrays["sensor_labels"], arrays["sensor_nodes"])))
    sens = 'sensors = "sensors.csv"' if dofs is None else f"dofs = {dofs}"
    _edit(p, 'source = "npz"            # exact data; test.uff holds the same modes (UFF 15 + 55)\npath = "test.npz"',
          f'source = "csv"\nfrequencies = {freqs}\nshapes = "shapes.csv"\n{sens}')


def test_csv_inline_frequencies_must_be_numbers(study):
    p, arrays = study
    _csv_study(p, arrays, freqs='["a"]')
    with pytest.raises(InputError, match=r"study.toml: test.frequencies must be a non-empty array of finite numbers"):
        load_study(p)


def test_csv_inline_dofs_must_be_integers(study):
    p, arrays = study
    _csv_study(p, arrays, dofs='["a", "b"]')
    with pytest.raises(InputError, match=r"study.toml: test.dofs must be a non-empty array of integers"):
        load_study(p)


def test_csv_study_still_loads(study):
    p, arrays = study
    _csv_study(p, arrays)
    st = load_study(p)
    assert st.data.sensors.n == len(arrays["sensor_nodes"])


def test_sensors_from_dofs_refuses_strings(beam):
    from recalage.io.matrices import sensors_from_dofs

    with pytest.raises(InputError, match=r"dofs.csv: measured DOFs must be integers"):
        sensors_from_dofs(beam.model, np.array(["a", "b"]), source="dofs.csv")


def test_channel_direction_with_a_string_is_an_error(tmp_path):
    export_example("beam", tmp_path)
    p = tmp_path / "study.toml"
    _edit(p, 'source = "npz"            # exact data; test.uff holds the same modes (UFF 15 + 55)\npath = "test.npz"',
          'source = "uff"\npath = "test.uff"')
    _edit(p, "exclude = []", 'channels = [ { node = 4, direction = [1, "a", 0] } ]')
    with pytest.raises(InputError, match=r"study.toml: sensors.channels\[1\].direction = \[1, 'a', 0\] must be"):
        load_study(p)


# ----------------------------------------------------------------------------- item 5: keys per source
@pytest.mark.parametrize("old,new,match", [
    ('example = "beam"', 'example = "beam"\npath = "my_model.bdf"',
     r"key 'model.path' does not apply to model.source = 'example' \(only to 'bdf'\)"),
    ('example = "beam"', 'example = "beam"\nmass = "heavy"', r"key 'model.mass' does not apply to model.source"),
    ('example = "beam"', 'example = "beam"\nk = "K.mtx"', r"key 'model.k' does not apply to model.source = 'example'"),
    ('path = "test.npz"', 'path = "test.npz"\nfrequencies = [nan]',
     r"key 'test.frequencies' does not apply to test.source = 'npz' \(only to 'csv'\)"),
    ('path = "test.npz"', 'path = "test.npz"\ngeometry = "g.uff"', r"key 'test.geometry' does not apply"),
    ("exclude = []", 'mapping = "nearest"', r"key 'sensors.mapping' does not apply to test.source = 'npz'"),
])
def test_keys_that_do_not_apply_to_the_source_are_errors(study, old, new, match):
    p, _ = study
    _edit(p, old, new)
    with pytest.raises(InputError, match="study.toml: " + match):
        load_study(p)


def test_example_parameters_take_only_name_value_bounds(study):
    p, _ = study
    p.write_text(p.read_text() + '\n[[parameters]]\nname = "E_7"\nsubstructure = "7"\n')
    with pytest.raises(InputError, match=r"key 'parameters\[1\].substructure' does not apply to model.source"):
        load_study(p)


def test_rad_per_s_with_a_uff_test_is_refused(study):
    p, _ = study
    _edit(p, 'source = "npz"            # exact data; test.uff holds the same modes (UFF 15 + 55)\npath = "test.npz"',
          'source = "uff"\npath = "test.uff"\nfrequency_unit = "rad/s"')
    with pytest.raises(InputError, match=r"test.frequency_unit = 'rad/s' does not apply to a UFF test"):
        load_study(p)
    _edit(p, 'frequency_unit = "rad/s"', 'frequency_unit = "Hz"')
    assert load_study(p).data.n_modes == 5  # "Hz" is the file's own unit


# ----------------------------------------------------------------------------- item 6: unobservable channels
def _on_clamp(p, arrays):
    nodes = arrays["sensor_nodes"].copy()
    nodes[2] = 0  # the clamped node of the beam
    _save(p, arrays, sensor_nodes=nodes)


def test_a_sensor_on_the_clamped_node_is_an_error_naming_channel_node_component(study):
    p, arrays = study
    _on_clamp(p, arrays)
    with pytest.raises(InputError, match=r"study.toml: \[sensors\]: channel '3': node 0, component T2 is "
                                         r"constrained in the model"):
        load_study(p)


def test_a_dof_the_model_lacks_is_an_error_naming_the_channel(study):
    p, arrays = study
    d = arrays["sensor_directions"].copy()
    d[4] = [1.0, 0.0, 0.0]  # the 2D beam has no T1
    _save(p, arrays, sensor_directions=d)
    with pytest.raises(InputError, match=r"channel '5': node \d+ has no DOF T1 in the model"):
        load_study(p)


def test_unobservable_channels_dropped_on_request_with_a_warning(study, caplog):
    p, arrays = study
    _on_clamp(p, arrays)
    _edit(p, "exclude = []", "drop_unobservable = true")
    with caplog.at_level("WARNING"):
        st = load_study(p)
    assert st.data.sensors.n == len(arrays["sensor_nodes"]) - 1 and "3" not in st.data.sensors.labels
    assert "dropped 1 channel(s) the model cannot observe: '3' (node 0, component T2 is constrained" in caplog.text


def test_excluding_the_unobservable_channel_is_enough(study):
    p, arrays = study
    _on_clamp(p, arrays)
    _edit(p, "exclude = []", 'exclude = ["3"]')
    assert load_study(p).data.sensors.n == len(arrays["sensor_nodes"]) - 1


def test_observation_raises_for_a_channel_on_constrained_dofs(beam):
    s = Sensors(np.array(["a", "b"]), np.array([0, 4]), np.array([[0.0, 1, 0], [0, 1, 0]]))
    assert s.unobservable(beam.model.dofmap) == [
        ("a", "node 0, component T2 is constrained in the model (SPC, clamp or AUTOSPC): its reading cannot be "
              "compared")]
    with pytest.raises(InputError, match="sensor 'a': node 0, component T2 is constrained"):
        s.observation(beam.model.dofmap)


def test_all_errors_are_recalage_errors():
    assert issubclass(ModelError, RecalageError) and issubclass(InputError, RecalageError)


def test_read_modal_arrays_refuses_strings_and_0d_shapes(beam):
    from recalage.io.matrices import read_modal_arrays

    s = beam.data.sensors
    with pytest.raises(InputError, match="frequencies must be numbers"):
        read_modal_arrays(np.array(["a"]), np.ones((s.n, 1)), s)
    with pytest.raises(InputError, match=r"shapes must be a \(sensors, modes\) array of numbers"):
        read_modal_arrays(np.array([3.0]), np.array(1.0), s)


def test_weights_that_overflow_are_refused(study):
    p, _ = study
    _edit(p, "[settings]", "[settings]\nweights = [1e308, 1e308, 1e308, 1e308, 1e308]")
    with pytest.raises(InputError, match="settings.weights must be 5 non-negative numbers"):
        load_study(p)
