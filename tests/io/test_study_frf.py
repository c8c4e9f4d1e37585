"""FRF studies: [test] sources holding FRFs, [frequencies], [damping], dampers, errors naming file and key."""

from __future__ import annotations

import functools
import shutil

import numpy as np
import pytest

from recalage.errors import InputError
from recalage.examples.registry import load_example
from recalage.io.frf_files import write_frf_csv
from recalage.measurement.frf_data import FRFData, resonance_lines
from recalage.study import export_example, load_study


@functools.lru_cache(maxsize=1)
def _exported(root):
    export_example("beam-frf", root)
    return root


@pytest.fixture()
def frf_dir(tmp_path_factory, tmp_path):
    """A copy of the exported beam-frf study (exported once per session)."""
    src = _exported(tmp_path_factory.getbasetemp() / "beam-frf-export")
    d = tmp_path / "study"
    shutil.copytree(src, d)
    return d


def _edit(d, old: str, new: str, name="study.toml"):
    p = d / "study.toml"
    text = p.read_text()
    assert old in text, old
    (d / name).write_text(text.replace(old, new))
    return d / name


def test_exported_frf_example_loads_the_example_lines(frf_dir):
    ex = load_example("beam-frf")
    st = load_study(frf_dir / "study.toml")
    assert isinstance(st.data, FRFData)
    # select = "auto": the example's own lines, the exact values and the noise std
    np.testing.assert_array_equal(st.data.frequencies_hz, ex.data.frequencies_hz)
    np.testing.assert_array_equal(st.data.frf, ex.data.frf)
    np.testing.assert_array_equal(st.data.std, ex.data.std)
    for k in ("xi_0", "cumulative", "prune", "max_iterations", "delta", "min_progress"):
        assert getattr(st.update, k) == getattr(ex.update, k), k
    assert st.model.damped and "eta_3" in st.model.parameter_names


def test_the_same_study_on_the_uff_58_file(frf_dir):
    ex = load_example("beam-frf")
    text = (frf_dir / "study.toml").read_text().replace('path = "test.npz"', 'path = "test.uff"')
    text = text.replace('source = "npz"', 'source = "uff"')
    (frf_dir / "uff.toml").write_text(text)
    st = load_study(frf_dir / "uff.toml")
    assert isinstance(st.data, FRFData) and st.data.quantity == "acceleration"
    np.testing.assert_allclose(st.data.frequencies_hz, ex.data.frequencies_hz)
    # channels by response node, excitations by reference node (UFF 58 order: sorted by node)
    order = np.argsort(ex.data.excitations.nodes)
    np.testing.assert_allclose(st.data.frf, ex.data.frf[:, order], rtol=2e-5, atol=0)


@pytest.mark.parametrize("table,n", [('select = "all"', 1200), ('select = [29.1, 78.4, 155.6]', 3),
                                     ('select = "all"\nband = [20.0, 40.0]', 81),
                                     ('select = "auto"\nper_peak = 1', 5),
                                     ('select = "auto"\nmax_peaks = 2\nper_peak = 1', 2)])
def test_frequency_selection(frf_dir, table, n):
    st = load_study(_edit(frf_dir, 'select = "auto" ', table + "\n# "))
    assert st.data.n_freq == n
    if "29.1" in table:
        np.testing.assert_allclose(st.data.frequencies_hz, [29.0, 78.5, 155.5])


def test_frequency_weights(frf_dir):
    st = load_study(_edit(frf_dir, 'select = "auto" ', 'select = [29.0, 78.5]\nweights = [1.0, 3.0]\n# '))
    np.testing.assert_allclose(st.data.weights, [0.25, 0.75])


F8 = lambda *x: "".join(f"{str(v):<8}" for v in x).rstrip() + "\n"  # noqa: E731


def small_study(d):
    """A two-mass deck with a PDAMP damper and FRFs at 0.25 Hz steps to 40 Hz (fast to load)."""
    from recalage.io.frf_files import write_frf_npz
    from recalage.measurement import Sensors

    d.mkdir(parents=True, exist_ok=True)
    body = "BEGIN BULK\n" + F8("GRID", 1, "", 0.0, 0.0, 0.0, "", 3456) + F8("GRID", 2, "", 1.0, 0.0, 0.0, "", 3456)
    body += F8("CONM2", 11, 1, "", 1.0) + F8("CONM2", 12, 2, "", 1.0)
    body += F8("CELAS2", 21, 1000.0, 1, 1) + F8("CELAS2", 22, 1000.0, 1, 2) + F8("CELAS1", 23, 7, 1, 1, 2, 1)
    body += F8("CELAS1", 24, 7, 1, 2, 2, 2) + F8("PELAS", 7, 500.0)
    body += F8("CDAMP1", 31, 5, 1, 2, 2, 2) + F8("PDAMP", 5, 3.0) + "ENDDATA\n"
    (d / "m.bdf").write_text(body)
    s = Sensors(["1:Y", "2:Y"], [1, 2], [[0, 1, 0], [0, 1, 0]])
    e = Sensors(["F2"], [2], [[0, 1, 0]])
    f = np.arange(1, 161) * 0.25
    h = 1 / (1000.0 - (2 * np.pi * f) ** 2 + 2j * np.pi * f)
    write_frf_npz(d / "t.npz", FRFData(f, np.tile(h, (2, 1, 1)), s, e, quantity="acceleration"))
    (d / "study.toml").write_text('[model]\npath = "m.bdf"\n\n[test]\nsource = "npz"\npath = "t.npz"\n'
                                  'quantity = "acceleration"\n\n[frequencies]\nselect = "auto" \n\n'
                                  '[damping]\nloss_factor = 0.01\n\n[settings]\n')
    return d


@pytest.mark.parametrize("old,new,match", [
    ('select = "auto" ', 'selct = "auto"\n# ', r"unknown key 'frequencies.selct'; did you mean 'select'"),
    ('select = "auto" ', 'select = "best"\n# ', r"frequencies.select = 'best' is not \"auto\", \"all\""),
    ('select = "auto" ', 'select = [29.1, 400.0]\n# ', r"frequencies.select: 400 Hz is not a measured line"),
    ('select = "auto" ', 'select = [29.1, 29.05]\n# ', r"the same line \(29 Hz\)"),
    ('select = "auto" ', 'select = [29.1, -3]\n# ', r"frequencies.select must be"),
    ('select = "auto" ', 'select = "all"\nper_peak = 2\n# ', r"'frequencies.per_peak' applies to select = \"auto\""),
    ('select = "auto" ', 'per_peak = 0\n# ', r"frequencies.per_peak = 0 must be a positive integer"),
    ('select = "auto" ', 'band = [400.0, 500.0]\n# ', r"frequencies.band = \[400.0, 500.0\]: no FRF line"),
    ('select = "auto" ', 'band = [40.0, 20.0]\n# ', r"frequencies.band = \[40.0, 20.0\] must be two finite"),
    ('select = "auto" ', 'select = [29.0]\nweights = [1.0, 2.0]\n# ', r"frequencies.weights must be 1 non-negative"),
    ("[settings]", "[settings]\nmodes = [1, 2]", r"settings.modes applies to modes; an FRF study"),
    ("[settings]", "[settings]\nr_force = 1.5", r"settings.r_force = 1.5 must be in \(0, 1\)"),
    ("loss_factor = 0.01", "loss_factor = {PELAS = 0.02}", r"damping.loss_factor: unknown substructure 'PELAS'; "
                                                           r"did you mean \['PELAS 7'"),
    ("loss_factor = 0.01", "loss_factor = 0.01\nloss_factor_bounds = [0.1, 0.5]",
     r"damping.loss_factor: loss factor of substructure 'PELAS 7' = 0.01 is outside \[0.1, 0.5\]"),
    ("loss_factor = 0.01", "rayleigh = [1.0]", r"damping.rayleigh = \[1.0\] must be \[alpha, beta\]"),
    ("loss_factor = 0.01", "damper_bounds = [0.0, 2.0]", r"the lower bound of a damper factor must be positive"),
    ("loss_factor = 0.01", "rayleigh_substructure = \"x\"", r"damping.rayleigh_substructure needs damping.rayleigh"),
    ('path = "t.npz"', 'path = "t.npz"\nestimator = "H1"', r"key 'test.estimator' does not apply to "
                                                            r"test.source = 'npz'"),
    ('quantity = "acceleration"', 'quantity = "velocity"', r"the file's FRFs are acceleration per force, not velocity"),
    ('path = "m.bdf"', 'path = "m.bdf"\ndampers = "off"', r"model.dampers = 'off' is not one of"),
])
def test_bad_frf_study_keys_are_one_line_errors(tmp_path, old, new, match):
    d = small_study(tmp_path / "s")
    assert load_study(d / "study.toml").data.n_freq >= 1
    p = _edit(d, old, new)
    with pytest.raises(InputError, match=match) as e:
        load_study(p)
    assert "\n" not in str(e.value) and ("study.toml" in str(e.value) or "t.npz" in str(e.value))


def test_example_model_is_damped_already(frf_dir):
    p = _edit(frf_dir, "[settings]", "[damping]\nloss_factor = 0.02\n\n[settings]")
    with pytest.raises(InputError, match=r"study.toml: damping.loss_factor: the model has structural damping already"):
        load_study(p)


def test_frequencies_table_on_a_modal_study_is_an_error(tmp_path):
    export_example("beam", tmp_path)
    p = tmp_path / "study.toml"
    p.write_text(p.read_text() + '\n[frequencies]\nselect = "all"\n')
    with pytest.raises(InputError, match=r"study.toml: the \[frequencies\] table applies to FRF tests"):
        load_study(p)


def test_uff_with_modes_and_frfs_asks_which(frf_dir, tmp_path):
    from recalage.io.uff import read_uff  # noqa: F401 - the file is read through the study
    from recalage.io.uff_frf import write_frf_uff
    from recalage.io.uff import write_uff
    from recalage.measurement import ModalData

    ex = load_example("beam-frf")
    d = ex.data.select_frequencies([0, 1])
    write_frf_uff(tmp_path / "frf.uff", d)
    write_uff(tmp_path / "modes.uff", ModalData([3.0], np.ones((d.sensors.n, 1)), d.sensors))
    both = frf_dir / "both.uff"
    import re

    blocks = re.split(r"(?m)^ *-1\n", (tmp_path / "frf.uff").read_text())
    frf58 = "".join(f"    -1\n{b}    -1\n" for b in blocks if b.strip() and b.split()[0] in ("58", "58b"))
    both.write_text((tmp_path / "modes.uff").read_text() + frf58)
    text = (frf_dir / "study.toml").read_text().replace('path = "test.npz"', 'path = "both.uff"')
    text = text.replace('source = "npz"', 'source = "uff"').replace('select = "auto" ', 'select = "all" ')
    (frf_dir / "both.toml").write_text(text)
    with pytest.raises(InputError, match=r"holds modes \(dataset 55\) and FRFs \(dataset 58\): set test.data"):
        load_study(frf_dir / "both.toml")
    (frf_dir / "both.toml").write_text(text.replace('source = "uff"', 'source = "uff"\ndata = "frf"'))
    assert isinstance(load_study(frf_dir / "both.toml").data, FRFData)
    (frf_dir / "both.toml").write_text(text.replace('source = "uff"', 'source = "uff"\ndata = "modes"')
                                       .replace('[frequencies]\nselect = "all" ', "#")
                                       .replace('quantity = "acceleration"', 'quantity = "displacement"'))
    assert not isinstance(load_study(frf_dir / "both.toml").data, FRFData)


def test_csv_frf_study_with_sensor_and_excitation_tables(frf_dir):
    ex = load_example("beam-frf")
    d = ex.data
    write_frf_csv(frf_dir / "frf.csv", d)
    lines = ["label,node,direction"] + [f"{lab},{n},+Y" for lab, n in zip(d.sensors.labels, d.sensors.nodes)]
    (frf_dir / "sensors.csv").write_text("\n".join(lines) + "\n")
    lines = ["label,node,direction"] + [f"{lab},{n},+Y" for lab, n in zip(d.excitations.labels, d.excitations.nodes)]
    (frf_dir / "excitations.csv").write_text("\n".join(lines) + "\n")
    text = (frf_dir / "study.toml").read_text().replace(
        'source = "npz"', 'source = "csv"\nfrf = "frf.csv"\nsensors = "sensors.csv"\nexcitations = "excitations.csv"'
        '\nestimator = "H1"').replace('path = "test.npz"\n', "").replace('select = "auto" ', 'select = "all" ')
    (frf_dir / "csv.toml").write_text(text)
    st = load_study(frf_dir / "csv.toml")
    np.testing.assert_array_equal(st.data.frf, d.frf)
    np.testing.assert_array_equal(st.data.std, d.std)
    assert st.data.estimator == "H1"
    (frf_dir / "csv.toml").write_text(text.replace('excitations = "excitations.csv"\n', ""))
    with pytest.raises(InputError, match=r"an FRF csv needs test.excitations"):
        load_study(frf_dir / "csv.toml")


def test_deck_study_with_dampers_and_damping_table(tmp_path):
    d = small_study(tmp_path / "s")
    p = _edit(d, "loss_factor = 0.01", "loss_factor = 0.01\nrayleigh = [0.1, 0.0001]\ndamper_bounds = [0.5, 2.0]")
    st = load_study(p)
    m = st.model
    assert {"c_PDAMP 5", "eta_PELAS 7", "eta_CELAS2", "alpha", "beta"} <= set(m.parameter_names)
    pc = m.parameters[m.parameter_index(["c_PDAMP 5"])[0]]
    assert (pc.lower, pc.upper) == (0.5, 2.0)
    assert st.bdf.model is m
    # select = "auto": the resonances of the two-mass FRF and their half-power points
    assert 1 <= st.data.n_freq < 160
    p = _edit(d, "damper_bounds = [0.5, 2.0]", "")
    assert "c_PDAMP 5" not in load_study(_edit(d, 'path = "m.bdf"', 'path = "m.bdf"\ndampers = "none"')).model.parameter_names


def test_complex_modes_with_damping_in_a_modal_npz_study(tmp_path):
    export_example("beam", tmp_path)
    z = dict(np.load(tmp_path / "test.npz"))
    n = z["frequencies_hz"].size
    z["shapes"] = z["shapes"] * np.exp(1j * np.linspace(0.2, 2.0, n))[None, :]
    z["damping_ratios"] = np.linspace(0.01, 0.03, n)
    np.savez(tmp_path / "test.npz", **z)
    st = load_study(tmp_path / "study.toml")
    assert st.data.complex
    np.testing.assert_allclose(st.data.damping_ratios, z["damping_ratios"])
    p = tmp_path / "study.toml"
    p.write_text(p.read_text().replace('path = "test.npz"', 'path = "test.npz"\ncomplex_modes = "real"'))
    st = load_study(p)
    assert not st.data.complex and st.data.damping_ratios is not None
    np.testing.assert_allclose(np.abs(st.data.shapes), np.abs(z["shapes"].real / np.cos(np.linspace(0.2, 2.0, n))),
                               rtol=1e-9, atol=1e-12 * np.abs(z["shapes"]).max())
    p.write_text(p.read_text().replace('complex_modes = "real"', 'complex_modes = "real part"'))
    with pytest.raises(InputError, match=r"test.complex_modes = 'real part' is not one of \['keep', 'real'\]"):
        load_study(p)
    p.write_text(p.read_text().replace('complex_modes = "real part"', 'complex_modes = "keep"'))
    z["damping_ratios"] = np.full(n, 2.0)
    np.savez(tmp_path / "test.npz", **z)
    with pytest.raises(InputError, match=r"test.npz: array 'damping_ratios': mode 1 has the damping ratio 2"):
        load_study(tmp_path / "study.toml")
