"""Findings of the 10,000-case fuzz campaign on FRF inputs and the API, each from its failing input.

Each test is the smallest form of a case that gave a traceback (or a misleading error) on main
017967f (studies/fuzz_campaign.py and the issue-11 walk-through); each now ends in one
InputError line naming the item, or works.
"""

from pathlib import Path

import numpy as np
import pytest

from recalage.errors import InputError
from recalage.examples.registry import load_example
from recalage.io.sensor_map import modal_data_from_uff, parse_direction
from recalage.study import export_example, load_study
from recalage.io.uff import write_uff


@pytest.fixture(scope="module")
def beam():
    return load_example("beam")


@pytest.mark.parametrize("direction", [[1, "a", 0], [[1], [2, 3]], {"a": 1}, [1, None, 0]])
def test_a_channel_direction_that_is_not_numbers_is_an_input_error_naming_the_channel(tmp_path, beam, direction):
    # was: ValueError "could not convert string to float: 'a'" out of modal_data_from_uff(channels=)
    p = write_uff(tmp_path / "modes.uff", beam.data, model=beam.model)
    node = int(beam.data.sensors.nodes[1])
    with pytest.raises(InputError, match=r"channel 2: direction.* (vector of 3 numbers|3-vector)"):
        modal_data_from_uff(p, beam.model, channels=[(node, "+Y"), (node + 0, direction)])


def test_a_large_direction_vector_is_normalised_without_overflow():
    np.testing.assert_allclose(parse_direction([1e308, 1e308, 0]), [2 ** -0.5, 2 ** -0.5, 0])
    np.testing.assert_allclose(parse_direction([0, 0, 1e-320]), [0, 0, 1])


def test_exporting_the_frf_example_writes_a_study(tmp_path):
    # was: AttributeError 'FRFData' object has no attribute 'shapes' (recalage example export beam-frf DIR),
    # then a clean InputError until FRF studies landed
    files = export_example("beam-frf", tmp_path / "x")
    assert sorted(f.name for f in files) == ["study.toml", "test.npz", "test.uff"]
    st = load_study(tmp_path / "x" / "study.toml")
    np.testing.assert_array_equal(st.data.frequencies_hz, load_example("beam-frf").data.frequencies_hz)


def test_a_study_on_the_frf_example_data_loads_its_lines(tmp_path):
    # was: ModelError "eta_1: lower bound 0 ... makes the mass ... scale" (loss factors may be zero),
    # then AttributeError 'FRFData' object has no attribute 'n_modes'
    p = tmp_path / "study.toml"
    p.write_text('[study]\nname = "f"\n[model]\nsource = "example"\nexample = "beam-frf"\n[test]\nsource = "example"\n')
    ex = load_example("beam-frf")
    st = load_study(p)
    np.testing.assert_array_equal(st.data.frf, ex.data.frf)  # [frequencies] select = "auto" by default


def test_zero_loss_factor_bounds_are_a_valid_model():
    from recalage.cre.checks import check_parameters
    from recalage.errors import ModelError

    m = load_example("beam-frf").model
    check_parameters(m)  # eta_* bounds [0, 0.5]: no damping is valid
    i = m.parameter_names.index("E_1")
    v = m.values.copy()
    v[i] = 0.0
    with pytest.raises(ModelError, match="parameter 'E_1': value 0"):  # a zero stiffness still is not
        check_parameters(m, v)


# ----------------------------------------------------------------------------- UFF 58: messages name the dataset
@pytest.fixture(scope="module")
def frf_sets(tmp_path_factory):
    """pyuff dictionaries of a small FRF file (23 responses x 2 references, 6 lines): 15 then 46 x 58."""
    import pyuff

    from recalage.examples.beam_frf_data import beam_frf_measurements
    from recalage.io.uff_frf import write_frf_uff

    p = write_frf_uff(tmp_path_factory.mktemp("frf") / "frf.uff",
                      beam_frf_measurements(frequencies_hz=np.linspace(5.0, 30.0, 6)))
    return pyuff.UFF(str(p)).read_sets()


def _write(tmp_path, sets):
    import pyuff

    q = tmp_path / "frf.uff"
    pyuff.UFF(str(q)).write_sets(sets, mode="overwrite")
    return q


def _frf_error(tmp_path, sets):
    from recalage.examples.beam import beam_reference
    from recalage.io.uff_frf import frf_data_from_uff

    with pytest.raises(InputError) as e:
        frf_data_from_uff(_write(tmp_path, sets), beam_reference())
    return str(e.value)


def test_an_frf_with_other_lines_names_its_dataset_and_line(tmp_path, frf_sets):
    # was: "frf.uff: FRF 3 (response 12:2, reference 90:2) has other frequency lines than FRF 1" (no dataset, no line)
    sets = [dict(d) for d in frf_sets]
    sets[3]["x"] = sets[3]["x"] * 1.01
    msg = _frf_error(tmp_path, sets)
    line = _write(tmp_path, sets).read_text().splitlines()
    assert msg.startswith(f"{tmp_path / 'frf.uff'}, line "), msg
    n = int(msg.split(", line ")[1].split(":")[0])
    assert line[n - 1].strip() == "-1" and line[n].strip() == "58"  # the dataset's own first line
    assert "dataset 4 (type 58), FRF 3 (response" in msg and "other frequency lines than FRF 1 (dataset 2" in msg


def test_a_second_frf_for_one_pair_names_its_dataset(tmp_path, frf_sets):
    sets = [dict(d) for d in frf_sets] + [dict(frf_sets[5])]
    msg = _frf_error(tmp_path, sets)
    assert f"dataset {len(sets)} (type 58): a second FRF for response" in msg, msg


# ----------------------------------------------------------------------------- item 9: only the offending token
SECRET = ["alice:x:1000:1000:Alice Secret:/home/alice:/bin/bash", "bob:x:1001:1001:Bob Hidden:/home/bob:/bin/zsh"]


def _no_leak(msg):
    for leak in ("/home/", "/bin/", "Secret", "Hidden"):
        assert leak not in msg, msg
    assert len(msg) < 200, msg


def test_a_text_table_echoes_the_token_not_the_line(tmp_path):
    # was: "passwd, line 2: not a number in 'bob:x:1001:1001:Bob Hidden:/home/bob:/bin/zsh'"
    from recalage.io.matrices import read_text_table

    p = tmp_path / "passwd"
    p.write_text("\n".join(SECRET) + "\n")
    with pytest.raises(InputError) as e:
        read_text_table(p)
    msg = str(e.value)
    assert msg == f"{p}, line 2: value 1 of the line, 'bob:x:1001:1001:', is not a number", msg
    _no_leak(msg)


def test_a_dof_label_table_echoes_the_token_not_the_line(tmp_path):
    from recalage.io.matrices import read_dof_labels

    p = tmp_path / "labels.csv"
    p.write_text("node, component\n1, 2\n" + "\n".join(SECRET) + "\n")
    with pytest.raises(InputError, match=r"labels.csv, line 3: expected 'node, component'") as e:
        read_dof_labels(p)
    _no_leak(str(e.value))


@pytest.mark.parametrize("row", ["a, 4, direction_123456_Hidden_/home/x", "a, node_1234567890_Secret_/home/x, +Y",
                                 "a, 4, 1, vector_123456789_/home/bob/Secret, 0", "z, 4, +Y",
                                 "b, 4, 1, 0, 0, x_123456789012345_Secret"])
def test_a_sensor_table_echoes_the_token_not_the_line(tmp_path, row):
    from recalage.study import _Ctx, _read_sensor_table

    p = tmp_path / "sensors.csv"
    p.write_text("label, node, direction\nz, 8, +Y\n" + row + "\n")
    with pytest.raises(InputError, match=r"sensors.csv, line 3: ") as e:
        _read_sensor_table(_Ctx(tmp_path / "study.toml"), p)
    _no_leak(str(e.value))


# ----------------------------------------------------------------------------- paths the system refuses
def _beam_study(tmp_path, old, new):
    export_example("beam", tmp_path)
    p = tmp_path / "study.toml"
    text = p.read_text()
    assert old in text
    p.write_text(text.replace(old, new))
    return p


def test_a_path_too_long_is_an_input_error_naming_the_key(tmp_path):
    # was: OSError [Errno 36] File name too long (a traceback, exit 1)
    p = _beam_study(tmp_path, 'path = "test.npz"', f'path = "{"p" * 300}.npz"')
    with pytest.raises(InputError, match=r"study.toml: test.path = 'p{60}'...: not a usable path \(File name too long"):
        load_study(p)


@pytest.mark.skipif(not hasattr(__import__("os"), "mkfifo"), reason="no FIFOs here")
def test_a_pipe_as_a_data_file_is_refused_not_read(tmp_path):
    # was: np.load blocked for ever on a FIFO (a hang)
    import os

    p = _beam_study(tmp_path, 'path = "test.npz"', 'path = "pipe.npz"')
    os.mkfifo(tmp_path / "pipe.npz")
    with pytest.raises(InputError, match=r"test.path = 'pipe.npz': not a regular file"):
        load_study(p)


@pytest.mark.parametrize("argv", [["modes", "{long}.bdf"], ["run", "example:beam", "--out", "{long}"],
                                  ["example", "export", "beam", "{long}"]])
def test_cli_paths_too_long_are_one_line_errors(tmp_path, capsys, argv, monkeypatch):
    from recalage.cli.main import main

    monkeypatch.chdir(tmp_path)
    code = main([a.replace("{long}", "a" * 300) for a in argv])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].endswith(": File name too long"), err
    assert len(err[0]) < 200


def test_long_keys_and_labels_are_cut_in_messages(tmp_path):
    p = _beam_study(tmp_path, "exclude = []", f'exclude = ["{"z" * 300}"]')
    with pytest.raises(InputError) as e:
        load_study(p)
    assert "unknown sensor 'zzzz" in str(e.value) and len(str(e.value)) < 200 + len(str(tmp_path))
    p.write_text(p.read_text().replace(f'exclude = ["{"z" * 300}"]', f'{"y" * 300} = 1'))
    with pytest.raises(InputError, match=r"unknown key 'sensors.yyy+\.\.\.'") as e:
        load_study(p)


# ----------------------------------------------------------------------------- [compute]: no remote code, no fork bomb
def test_a_study_file_may_not_name_a_dask_scheduler(tmp_path):
    # a scheduler runs the computation and sends pickled results back: a study from a supplier must not choose one
    p = _beam_study(tmp_path, "[outputs]", '[compute]\nscheduler = "tcp://203.0.113.7:8786"\n\n[outputs]')
    with pytest.raises(InputError, match=r"study.toml: compute.scheduler: a study file may not name a Dask "
                                         r"scheduler .* give --scheduler ADDRESS on the command line"):
        load_study(p)


@pytest.mark.parametrize("key", ["workers", "threads_per_worker"])
def test_a_study_file_cannot_ask_for_thousands_of_processes(tmp_path, key):
    p = _beam_study(tmp_path, "[outputs]", f"[compute]\n{key} = 100000\n\n[outputs]")
    with pytest.raises(InputError, match=rf"study.toml: compute.{key} = 100000 must be in \[1, \d+\]"):
        load_study(p)
    p.write_text(p.read_text().replace(f"{key} = 100000", f"{key} = 1"))
    assert load_study(p).compute == {key: 1}


def test_an_npz_declaring_terabytes_is_refused_from_its_header(tmp_path):
    # a zip bomb (or a damaged header) is refused before anything is decompressed or allocated
    import io
    import zipfile

    export_example("beam", tmp_path)
    with np.load(tmp_path / "test.npz") as z:
        arrays = {k: z[k] for k in z.files}
    hdr = io.BytesIO()
    np.lib.format.write_array_header_1_0(hdr, {"descr": "<f8", "fortran_order": False, "shape": (10 ** 6, 10 ** 6)})
    with zipfile.ZipFile(tmp_path / "test.npz", "w") as f:
        for k, v in arrays.items():
            b = io.BytesIO()
            np.save(b, v)
            f.writestr(f"{k}.npy", hdr.getvalue() if k == "shapes" else b.getvalue())
    with pytest.raises(InputError, match=r"test.npz: array 'shapes' declares shape \(1000000, 1000000\): the test "
                                         r"data would take over 1 GiB"):
        load_study(tmp_path / "study.toml")


def test_an_include_name_too_long_is_an_error_at_the_include_line(tmp_path):
    # was: OSError File name too long out of read_bdf (the CLI printed it without the deck's line)
    from recalage.io.bdf import read_bdf

    deck = tmp_path / "d.bdf"
    deck.write_text(f"SOL 103\nCEND\nBEGIN BULK\nINCLUDE '{'b' * 300}'\nENDDATA\n")
    with pytest.raises(InputError, match=r"d.bdf, line 4: INCLUDE 'b+\.\.\.': file not found$") as e:
        read_bdf(deck)
    assert len(str(e.value)) < 200 + len(str(tmp_path))


def test_csv_outputs_never_hold_a_spreadsheet_formula_from_a_label(tmp_path):
    # a sensor label '=HYPERLINK(...)' from the test file would run in a spreadsheet opening sensors.csv
    import csv
    import dataclasses

    from recalage.cre.problem import CREProblem
    from recalage.report.export import write_evaluation

    ex = load_example("beam")
    s = ex.data.sensors
    labels = s.labels.astype(object)
    labels[:4] = ['=HYPERLINK("http://x")', "+1+2", "@SUM(A1)", "-3.5"]
    data = dataclasses.replace(ex.data, sensors=dataclasses.replace(s, labels=labels.astype(str)))
    res = CREProblem(ex.model, data).evaluate()
    write_evaluation(res, ex.model, tmp_path, vtk=False)
    rows = list(csv.reader((tmp_path / "sensors.csv").open()))
    first = {r[0] for r in rows[1:]}
    assert {"'=HYPERLINK(\"http://x\")", "'+1+2", "'@SUM(A1)", "-3.5"} <= first, first
    assert not any(c[:1] in "=+@" for r in rows for c in r), rows[:3]


@pytest.mark.skipif(not __import__("os").path.exists("/proc/self/mem"), reason="no /proc/self/mem here")
def test_a_file_that_fails_on_reading_is_an_input_error(tmp_path):
    # campaign study-matrices:770: model.dof_labels = "/proc/self/mem" -> OSError [Errno 5] out of read_text
    from recalage.io.matrices import read_dof_labels

    with pytest.raises(InputError, match=r"/proc/self/mem: cannot read: Input/output error"):
        read_dof_labels(Path("/proc/self/mem"))
    from recalage.study import _Ctx, _read_sensor_table

    with pytest.raises(InputError, match=r"/proc/self/mem: cannot read: Input/output error"):
        _read_sensor_table(_Ctx(tmp_path / "study.toml"), Path("/proc/self/mem"))


# ----------------------------------------------------------------------------- matrix files: no crash of the process
def _mtx(tmp_path, text):
    p = tmp_path / "k.mtx"
    p.write_text(text)
    return p


@pytest.mark.parametrize("body,match", [
    # campaign study-matrices:757: a truncated coordinate file crashed scipy's C++ reader (SIGSEGV)
    ("%%MatrixMarket matrix coordinate real general\n3 3 4\n1 1 1.0\n2 2 1.0\n3 3 1.", r"line 5: 3 entries, the size "
                                                                                     r"line declares 4"),
    ("%%MatrixMarket matrix coordinate real general\n3 3 2\n1 1 1.0\n4 2 1.0\n", r"line 4: entry \(4, 2\) is outside"),
    ("%%MatrixMarket matrix coordinate real general\n3 3 1\n1 1 nan\n", r"line 3: a value is not finite"),
    ("%%MatrixMarket matrix coordinate complex general\n1 1 1\n1 1 1.0 2.0\n", r"line 1: expected a header"),
    ("%%MatrixMarket matrix coordinate real general\n3 x 1\n1 1 1.0\n", r"line 2: the size line"),
    ("%%MatrixMarket matrix coordinate real general\n3 3 1\n1 1.5 1.0\n", r"line 3: '1 1.5 1.0' is not an entry")])
def test_a_malformed_matrix_market_file_is_an_error_at_its_line(tmp_path, body, match):
    from recalage.io.matrices import read_matrix

    with pytest.raises(InputError, match=match):
        read_matrix(_mtx(tmp_path, body))


def test_matrix_market_reader_agrees_with_scipy_on_valid_files(tmp_path):
    import scipy.io
    import scipy.sparse as sp

    from recalage.io.matrices import read_matrix_market

    a = np.random.default_rng(1).standard_normal((5, 5))
    for name, m, kw in [("g", a, {}), ("s", a + a.T, {"symmetry": "symmetric"}),
                        ("k", a - a.T, {"symmetry": "skew-symmetric"}), ("c", sp.random(6, 4, 0.5, random_state=2), {}),
                        ("cs", sp.csr_matrix(a + a.T), {"symmetry": "symmetric"})]:
        f = tmp_path / f"{name}.mtx"
        scipy.io.mmwrite(str(f), m, **kw)
        ref = scipy.io.mmread(str(f))
        ref = ref.toarray() if sp.issparse(ref) else ref
        np.testing.assert_array_equal(read_matrix_market(f).toarray(), ref)


@pytest.mark.parametrize("change,match", [
    # campaign study-matrices:2857 / 5695: corrupt pointers crashed the process in scipy's C routines
    (lambda d: d["indptr"].__setitem__(2, 1), "indptr must be a non-decreasing sequence"),
    (lambda d: d.update(indptr=d["indptr"][::-1].copy()), "cannot read the sparse matrix: 'index pointer should start"),
    (lambda d: d.update(indices=d["indices"] + 1000), "indices must be < 4"),
    # campaign study-matrices:7632: string data -> ValueError
    (lambda d: d.update(data=d["data"].astype(str)), "must hold real numbers")])
def test_a_corrupt_scipy_npz_is_an_input_error(tmp_path, change, match):
    import scipy.sparse as sp

    from recalage.io.matrices import read_matrix

    p = tmp_path / "k.npz"
    sp.save_npz(p, sp.csr_matrix(np.eye(4) * 2 + np.eye(4, k=1)))
    with np.load(p) as z:
        d = {k: z[k] for k in z.files}
    change(d)
    np.savez(p, **d)
    with pytest.raises(InputError, match=match):
        read_matrix(p)


def test_an_frf_value_that_overflows_the_forced_cre_is_an_error_naming_the_line():
    # campaign frf-58b:5329: one FRF value 1.6e261 (a damaged binary 58b) gave xi_T = nan with success
    import dataclasses

    from recalage.cre.forced import ForcedCREProblem
    from recalage.errors import ModelError

    ex = load_example("beam-frf")
    h = ex.data.frf.copy()
    h[5, 1, 12] = 1.6e261
    data = dataclasses.replace(ex.data, frf=h)
    with pytest.raises(ModelError, match=r"FRF line 13 \(.* Hz\): the forced CRE is not finite .* 1\.6e\+261 at "
                                         rf"channel '{ex.data.sensors.labels[5]}'"):
        with np.errstate(over="ignore", invalid="ignore"):
            ForcedCREProblem(ex.model, data).evaluate(element_maps=False)


UFF = Path(__file__).resolve().parents[1] / "data" / "uff"


@pytest.mark.parametrize("name, old, new, match", [
    # dataset 15: the displacement system '0' of node 2 made 1e300 (campaign case uff-4:14 at cc5e0e9: the
    # int64 cast gave "displacement coordinate system -9223372036854775808 is not defined")
    ("TestLab_161_164_18_15_82.uff", "         2         0         2         8", "         2         0     1e300         8",
     r"line \d+: dataset \d+ \(type 15\): displacement coordinate system '1e\+300' is not an integer"),
    # dataset 82: a trace-line node made NaN (was cast to a garbage node number, read without a word)
    ("TestLab_161_164_18_15_82.uff", "         2         5         6         3", "         2       NaN         6         3",
     r"line \d+: dataset \d+ \(type 82\): trace line node 'nan' is not an integer"),
])
def test_a_node_number_that_is_not_an_integer_names_the_dataset_and_line(tmp_path, name, old, new, match):
    from recalage.io.uff import read_uff

    text = (UFF / name).read_text(encoding="latin-1")
    assert old in text
    p = tmp_path / name
    p.write_text(text.replace(old, new, 1), encoding="latin-1")
    with pytest.raises(InputError, match=match):
        read_uff(p)
    assert read_uff(UFF / name) is not None


def test_an_unknown_settings_key_is_a_short_line(tmp_path):
    # campaign case study-matrices:7 at cc5e0e9: 'unknown key settings.quantity (valid keys: ...)' listed all
    # 40 keys of [settings] (about 600 characters); a message stays under ~200 characters past the path
    export_example("beam", tmp_path)
    p = tmp_path / "study.toml"
    p.write_text(p.read_text().replace("[settings]", "[settings]\nquantity = 1", 1))
    with pytest.raises(InputError) as exc:
        load_study(p)
    msg = str(exc.value)
    assert "unknown key 'settings.quantity'" in msg and "docs/study-file.md" in msg, msg
    assert len(msg) - len(str(p)) < 200, msg


@pytest.mark.parametrize("key, change", [("indices", lambda a: a * (1 + 1j)), ("indices", lambda a: a + 0.5),
                                         ("indptr", lambda a: a.astype(float) + 0.25)])
def test_sparse_npz_index_arrays_that_are_not_integers_are_refused(tmp_path, key, change):
    # the default tier's fuzz cases at 1eb3004 (study-matrices): scipy's load_npz cast complex indices to int
    # with only a ComplexWarning, and indices 2.5 to 2, reading another matrix without a word
    import scipy.sparse as sp

    from recalage.io.matrices import read_matrix

    a = sp.random(6, 6, density=0.5, format="csr", random_state=1)
    a = (a + a.T).tocsr()
    sp.save_npz(tmp_path / "k.npz", a)
    z = dict(np.load(tmp_path / "k.npz"))
    z[key] = change(z[key])
    np.savez(tmp_path / "bad.npz", **z)
    with pytest.raises(InputError, match=rf"bad\.npz: sparse matrix array '{key}' holds (complex128|float64) values that "
                                         r"are not integers"):
        read_matrix(tmp_path / "bad.npz")
    c = a.tocoo()  # COO arrays with integral float indices (as MATLAB or a computation writes them) still read
    np.savez(tmp_path / "coo.npz", row=c.row.astype(float), col=c.col.astype(float), data=c.data,
             shape=np.array(c.shape, float))
    assert abs(read_matrix(tmp_path / "coo.npz") - a).max() == 0


@pytest.mark.parametrize("old, new, match", [
    # campaign uff-1:3836 / uff-1:8236 at dbb2675: a coordinate-system number or type of ~1e300 was printed
    # in full (some 300 digits) in the message
    ("         1         0         0         8         1", "         1         0    -1e300         8         1",
     r"coordinate system -1000+\.\.\. is not defined"),
    ("         1         0         0         8         1", "         1     1e300         0         8         1",
     r"coordinate system 1 has an unknown type 1000+\.\.\.$"),
])
def test_a_huge_coordinate_system_number_is_cut_in_the_message(tmp_path, old, new, match):
    from recalage.io.uff import read_uff

    name = "TestLab_161_164_18_15_82.uff"
    text = (UFF / name).read_text(encoding="latin-1")
    assert old in text
    p = tmp_path / name
    p.write_text(text.replace(old, new, 1), encoding="latin-1")
    with pytest.raises(InputError, match=match) as exc:
        read_uff(p)
    assert len(str(exc.value)) - len(str(p)) < 100, str(exc.value)


def test_a_huge_sensor_direction_is_normalised_without_overflow():
    # campaign study-bdf:3355 / 9905 at dbb2675: a direction of ~1e200 overflowed its norm to inf, the
    # direction became 0 and the channel was reported "component  is constrained" (an empty name)
    from recalage.measurement.modal_data import Sensors

    s = Sensors(np.array(["a", "b"]), np.array([1, 2]), np.array([[1e200, 1e200, 0.0], [0.0, 0.0, -3e-200]]))
    assert np.allclose(s.directions, [[2 ** -0.5, 2 ** -0.5, 0.0], [0.0, 0.0, -1.0]], rtol=0, atol=1e-15)
    with pytest.raises(InputError, match="sensor 'b' has a zero direction vector"):
        Sensors(np.array(["a", "b"]), np.array([1, 2]), np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]))
