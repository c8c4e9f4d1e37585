"""FRFs from npz and csv files: round trips, magnitude/phase, DOF channels, one-line errors."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from recalage.errors import InputError
from recalage.examples.beam import beam_initial
from recalage.examples.beam_frf_data import beam_frf_measurements
from recalage.io.frf_files import read_frf_csv, read_frf_npz, write_frf_csv, write_frf_npz
from recalage.measurement import Sensors


@functools.lru_cache(maxsize=1)
def data():
    return beam_frf_measurements(frequencies_hz=np.linspace(2.0, 100.0, 25))


def _same(a, b):
    np.testing.assert_array_equal(a.frequencies_hz, b.frequencies_hz)
    np.testing.assert_array_equal(a.frf, b.frf)
    np.testing.assert_array_equal(a.std, b.std)
    np.testing.assert_array_equal(a.sensors.labels, b.sensors.labels)
    np.testing.assert_array_equal(a.excitations.labels, b.excitations.labels)
    np.testing.assert_array_equal(a.excitations.nodes, b.excitations.nodes)
    np.testing.assert_allclose(a.sensors.directions, b.sensors.directions)
    assert (a.quantity, a.estimator) == (b.quantity, b.estimator)


def test_npz_round_trip_is_exact(tmp_path):
    d = data()
    back = read_frf_npz(write_frf_npz(tmp_path / "frf.npz", d), beam_initial())
    _same(back, d)


def test_csv_round_trip_is_exact(tmp_path):
    d = data()
    p = write_frf_csv(tmp_path / "frf.csv", d)
    back = read_frf_csv(p, d.sensors, d.excitations, quantity=d.quantity, estimator=d.estimator)
    _same(back, d)


def test_npz_magnitude_phase_and_dof_channels(tmp_path):
    m = beam_initial()
    h = np.array([[[1.0, 2.0], [0.5, 0.25]]])  # 1 channel, 2 excitations, 2 lines
    ph = np.array([[[0.0, 90.0], [180.0, -90.0]]])
    np.savez(tmp_path / "f.npz", frequencies_hz=[10.0, 20.0], frf_magnitude=h, frf_phase_deg=ph,
             dofs=np.array([[90, 2]]), excitation_dofs=np.array([[90, 2], [44, 2]]), quantity=np.array("velocity"),
             std=0.01)
    d = read_frf_npz(tmp_path / "f.npz", m)
    np.testing.assert_allclose(d.frf[0, :, :], [[1.0, 2j], [-0.5, -0.25j]], atol=1e-15)
    assert d.quantity == "velocity" and d.std.shape == (1, 2, 2) and np.all(d.std == 0.01)
    assert list(d.excitations.labels) == ["F90:T2", "F44:T2"] and list(d.excitations.nodes) == [90, 44]
    np.testing.assert_allclose(d.sensors.directions, [[0, 1, 0]])
    with pytest.raises(InputError, match="not displacement|not acceleration"):
        read_frf_npz(tmp_path / "f.npz", m, quantity="acceleration")


def test_csv_magnitude_phase_with_semicolons(tmp_path):
    s = Sensors(["a"], [90], [[0, 1, 0]])
    e = Sensors(["F1"], [44], [[0, 1, 0]])
    (tmp_path / "f.csv").write_text("# test\nexcitation;sensor;frequency_hz;magnitude;phase_deg\n"
                                    "F1;a;20;2;90\nF1;a;10;1;0\n")
    d = read_frf_csv(tmp_path / "f.csv", s, e, quantity="acceleration")
    np.testing.assert_allclose(d.frequencies_hz, [10.0, 20.0])
    np.testing.assert_allclose(d.frf[0, 0], [1.0, 2j], atol=1e-15)


@pytest.mark.parametrize("body,match", [
    ("sensor,excitation,frequency_hz,real,imaginary\n", r"unknown column 'imaginary'; did you mean 'imag'"),
    ("sensor,excitation,frequency_hz,real\n", r"column 'imag' is missing"),
    ("sensor,excitation,frequency_hz,real,imag\n", r"header but no FRF value"),
    ("sensor,excitation,frequency_hz,real,imag\nb,F1,10,1,0\n", r"line 2.*'b' is not a channel"),
    ("sensor,excitation,frequency_hz,real,imag\na,F2,10,1,0\n", r"'F2' is not an excitation"),
    ("sensor,excitation,frequency_hz,real,imag\na,F1,10,x,0\n", r"line 2.*column 'real': 'x' is not a number"),
    ("sensor,excitation,frequency_hz,real,imag\na,F1,10,nan,0\n", r"column 'real': nan is not finite"),
    ("sensor,excitation,frequency_hz,real,imag\na,F1,10,1,0\na,F1,10,1,0\n", r"line 3.*a second value"),
    ("sensor,excitation,frequency_hz,real,imag\na,F1,10,1\n", r"line 2.*4 fields, the header has 5"),
    ("sensor,excitation,frequency_hz,real,imag\na,F1,10,1,0\nc,F1,20,1,0\n", r"other frequency lines"),
    ("sensor,excitation,frequency_hz,real,imag\na,F1,10,1,0\nc,F3,10,1,0\n", r"no FRF for sensor 'a' and excitation 'F3'"),
    ("sensor,excitation,frequency_hz,real,imag\na,F1,-10,1,0\n", r"positive"),
])
def test_bad_csv_files_are_one_line_errors(tmp_path, body, match):
    s = Sensors(["a", "c"], [90, 80], [[0, 1, 0], [0, 1, 0]])
    e = Sensors(["F1", "F3"], [44, 90], [[0, 1, 0], [0, 1, 0]])
    p = tmp_path / "bad.csv"
    p.write_text(body)
    with pytest.raises(InputError, match=match) as err:
        read_frf_csv(p, s, e)
    assert "bad.csv" in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize("arrays,match", [
    (dict(frequencies_hz=[10.0]), r"'frf' \(complex\) or 'frf_magnitude' and 'frf_phase_deg' is missing"),
    (dict(frequencies_hz=[10.0], frf=np.ones((1, 1, 1)), dofs=[1], excitation_dofs=[1], freq=[1.0]),
     r"unknown array 'freq'"),
    (dict(frequencies_hz=[10.0, 20.0], frf=np.ones((1, 1, 1)), dofs=[1], excitation_dofs=[1]),
     r"last axis must be the 2 lines"),
    (dict(frequencies_hz=[10.0], frf=np.full((1, 1, 1), np.nan), dofs=[1], excitation_dofs=[1]),
     r"array 'frf' has a non-finite value at index \(0, 0, 0\)"),
    (dict(frequencies_hz=[10.0], frf=np.ones((2, 1, 1)), dofs=[1], excitation_dofs=[1]), r"1 channels but 'frf' has 2"),
    (dict(frequencies_hz=[10.0], frf=np.ones((1, 1, 1)), dofs=[1]), r"'excitation_dofs' \(1-based\), for the excitations"),
    (dict(frequencies_hz=[10.0], frf=np.ones((1, 1, 1)), dofs=[1], excitation_dofs=[1], quantity=np.array("force")),
     r"quantity 'force' is not one of"),
])
def test_bad_npz_files_are_one_line_errors(tmp_path, arrays, match):
    p = tmp_path / "bad.npz"
    np.savez(p, **arrays)
    with pytest.raises(InputError, match=match) as err:
        read_frf_npz(p, beam_initial())
    assert "bad.npz" in str(err.value) and "\n" not in str(err.value)
