"""Study files: complete examples, relative paths, and errors that name the file and the key."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from io_helpers import DATA
from recalage.errors import InputError
from recalage.examples.registry import load_example
from recalage.fe import modes
from recalage.io.bdf import read_bdf
from recalage.study import export_example, load_study
from recalage.io.uff import write_uff
from recalage.measurement import ModalData, Sensors

NASTRAN = DATA / "nastran" / "beam_modes"


def test_exported_beam_example_loads_back_exactly(tmp_path):
    files = export_example("beam", tmp_path / "ex")
    assert {f.name for f in files} == {"study.toml", "test.npz", "test.uff"}
    st = load_study(tmp_path / "ex" / "study.toml")
    ex = load_example("beam")
    np.testing.assert_array_equal(st.data.shapes, ex.data.shapes)
    np.testing.assert_array_equal(st.data.frequencies_hz, ex.data.frequencies_hz)
    assert st.model.parameter_names == ex.model.parameter_names
    assert st.output_dir == (tmp_path / "ex" / "results").resolve()
    assert st.update.xi_0 == ex.update.xi_0 and st.cre.r == 0.5


def _deck_study(tmp_path, extra_test="", extra="", sensors=""):
    d = tmp_path / "s"
    d.mkdir()
    shutil.copy(NASTRAN / "beam_modes.dat", d)
    shutil.copy(NASTRAN / "cbar_cbeam.blk", d)
    r = read_bdf(d / "beam_modes.dat")
    md = modes(r.model.stiffness(), r.model.mass(), 4)
    nodes = np.arange(2, 12)
    sens = Sensors(np.array([f"{n}z" for n in nodes]), nodes, np.tile([0.0, 0.0, 1.0], (len(nodes), 1)))
    data = ModalData(md.frequencies_hz, sens.observation(r.model.dofmap) @ md.shapes, sens)
    (d / "test").mkdir()
    write_uff(d / "test" / "modes.uff", data, model=r.model)
    text = f"""
[study]
name = "deck"

[model]
source = "bdf"
path = "beam_modes.dat"

[test]
source = "uff"
path = "test/modes.uff"
{extra_test}

[sensors]
mapping = "id"
{sensors}

[[parameters]]
substructure = "PBARL 1"
kind = "stiffness_factor"
lower = 0.5
upper = 2.0

[[parameters]]
substructure = "CONM2"
kind = "mass_factor"

[settings]
r = 0.3
modes = [1, 3]
{extra}

[outputs]
directory = "out"
"""
    (d / "study.toml").write_text(text)
    return d / "study.toml", data


def test_deck_and_uff_study_with_relative_paths(tmp_path):
    p, data = _deck_study(tmp_path)
    st = load_study(p)
    assert st.model.parameter_names == ["K_PBARL 1", "M_CONM2"]
    assert st.model.parameters[0].lower == 0.5
    assert st.data.n_modes == 2
    np.testing.assert_allclose(st.data.frequencies_hz, data.frequencies_hz[[0, 2]], rtol=2e-6)
    assert st.settings.r == 0.3 and st.bdf is not None
    assert st.output_dir == p.parent / "out"


@pytest.mark.parametrize("edit,match", [
    (("[settings]", "[settings]\ngama = 0.3"), r"study.toml: unknown key 'settings.gama'; did you mean 'gamma'\?"),
    (("[test]", "[test]\npth = 'x'"), r"unknown key 'test.pth'; did you mean 'path'\?"),
    (("[sensors]", "[sensor]\n[sensors]"), r"unknown key 'sensor'; did you mean 'sensors'\?"),
    (("path = \"test/modes.uff\"", "path = \"test/nope.uff\""), r"test.path = 'test/nope.uff': no such file"),
    (("r = 0.3", "r = 1.3"), r"settings.r = 1.3 must be in \[1e-06, 0.999999\]"),
    (("modes = [1, 3]", "modes = [1, 9]"), r"mode 9 does not exist \(the test has 4 modes\)"),
    (("source = \"bdf\"", "source = \"bfd\""), r"model.source = 'bfd' is not one of .*did you mean 'bdf'\?"),
    (("substructure = \"CONM2\"", "substructure = \"CONM\""), r"unknown substructure 'CONM'"),
    (("[test]", "[test]\nlength_unit = 'mm'"), r"units do not match: test.length_unit = 'mm' but model.length_unit = 'm'"),
    (("r = 0.3", "r = 'high'"), r"key 'settings.r' must be a number, got 'high'"),
    (("mapping = \"id\"", "mapping = \"id\"\nnode_map = { \"5\" = 99 }"), r"FE node 99, which does not exist"),
    (("[settings]", "[settings\n"), r"not valid TOML"),
])
def test_study_errors_name_file_and_key(tmp_path, edit, match):
    p, _ = _deck_study(tmp_path)
    text = p.read_text().replace(*edit, 1)
    p.write_text(text)
    with pytest.raises(InputError, match=match):
        load_study(p)


def test_csv_test_source_with_sensor_table_and_units(tmp_path):
    p, data = _deck_study(tmp_path)
    d = p.parent
    np.savetxt(d / "f.csv", data.frequencies_hz / (2 * np.pi) * (2 * np.pi) ** 2 / (2 * np.pi))
    np.savetxt(d / "f_rad.csv", 2 * np.pi * data.frequencies_hz)
    np.savetxt(d / "shapes.csv", data.shapes, delimiter=",")
    (d / "sensors.csv").write_text("label,node,direction\n" + "".join(
        f"{lab},{n},+Z\n" for lab, n in zip(data.sensors.labels, data.sensors.nodes)))
    text = p.read_text().replace('source = "uff"\npath = "test/modes.uff"',
                                 'source = "csv"\nfrequencies = "f_rad.csv"\nshapes = "shapes.csv"\n'
                                 'sensors = "sensors.csv"\nfrequency_unit = "rad/s"')
    p.write_text(text)
    with pytest.raises(InputError, match=r"key 'sensors.mapping' does not apply to test.source = 'csv'"):
        load_study(p)  # the test-node mapping is for UFF tests only (issue 11 item 5)
    text = text.replace('mapping = "id"\n', "", 1)
    p.write_text(text)
    st = load_study(p)
    np.testing.assert_allclose(st.data.frequencies_hz, data.frequencies_hz[[0, 2]], rtol=1e-12)
    np.testing.assert_allclose(st.data.shapes, data.shapes[:, [0, 2]], rtol=1e-12)
    (d / "sensors.csv").write_text("label,node,direction\n2z,2,+Z\n2z,3,+Z\n")
    with pytest.raises(InputError, match=r"sensors.csv, line 3: duplicate channel '2z'"):
        load_study(p)
    (d / "sensors.csv").write_text("label,node,direction\na,2,+Q\n")
    with pytest.raises(InputError, match=r"sensors.csv, line 2: direction '\+Q'"):
        load_study(p)


def test_documented_complete_example_uses_only_valid_keys():
    import re
    import tomllib
    from pathlib import Path

    from recalage.study import check_keys

    doc = Path(__file__).resolve().parents[2] / "docs" / "study-file.md"
    block = re.search(r"```toml\n(.*?)```", doc.read_text(), re.S).group(1)
    parsed = tomllib.loads(block)
    check_keys(parsed, doc)
    assert {"model", "test", "sensors", "parameters", "settings", "outputs"} <= set(parsed)
    parsed["settings"]["gama"] = 0.5
    with pytest.raises(InputError, match="did you mean 'gamma'"):
        check_keys(parsed, doc)


def test_test_file_length_unit_from_dataset_164_must_match(tmp_path):
    import pyuff

    p, _ = _deck_study(tmp_path)
    uff = p.parent / "test" / "modes.uff"
    body = uff.read_text()
    d = pyuff.prepare_164(units_code=5, units_description="mm", temp_mode=1, length=0.001, force=1.0, temp=1.0,
                          temp_offset=273.15)
    pyuff.UFF(str(uff)).write_sets([d], mode="overwrite")
    uff.write_text(uff.read_text() + body)
    with pytest.raises(InputError, match=r"units do not match: the test file's dataset 164 gives lengths in units "
                                         r"of 0.001 m, but test.length_unit = 'm'"):
        load_study(p)


def test_matrix_model_study_with_measured_dof_indices(tmp_path):
    import scipy.io
    import scipy.sparse as sp

    from recalage.examples.beam import beam_initial

    m = beam_initial()
    d = tmp_path / "mat"
    d.mkdir()
    scipy.io.savemat(d / "pieces.mat", {f"K{s}": sum(p.matrix for p in m.k_pieces if p.substructure == i)
                                        for i, s in enumerate(m.substructures)})
    sp.save_npz(d / "M.npz", sp.csr_matrix(m.mass()))
    lab = m.dofmap.free_labels()
    (d / "dofs.csv").write_text("node,component\n" + "".join(f"{n},{c + 1}\n" for n, c in lab))
    md = modes(m.stiffness(), m.mass(), 3, dense=False)
    idx = np.arange(6, 180, 8)  # 0-based free DOFs; written 1-based as MATLAB users do
    np.savetxt(d / "f.csv", md.frequencies_hz)
    np.savetxt(d / "shapes.csv", md.shapes[idx], delimiter=",")
    ks = "\n".join(f'"{s}" = "pieces.mat:K{s}"' for s in m.substructures)
    (d / "study.toml").write_text(f"""
[model]
source = "matrices"
m = "M.npz"
dof_labels = "dofs.csv"
[model.k]
{ks}

[test]
source = "csv"
frequencies = "f.csv"
shapes = "shapes.csv"
dofs = {list(int(i) + 1 for i in idx)}
""")
    st = load_study(d / "study.toml")
    assert st.model.parameter_names == [f"K_{s}" for s in m.substructures]
    np.testing.assert_array_equal(st.data.sensors.nodes, lab[idx, 0])
    np.testing.assert_allclose(st.data.sensors.observation(st.model.dofmap) @
                               modes(st.model.stiffness(), st.model.mass(), 3, dense=False).shapes,
                               md.shapes[idx], rtol=1e-8, atol=1e-10)
