"""No silent data loss in UFF reading (issue 11, item 3): a partial file is an error naming the
file, the dataset (index in the file, type) and the line; a dataset recalage does not use and
cannot read is skipped with a warning listing it, or refused with ``strict``."""

from __future__ import annotations

import logging
import re
from pathlib import Path

import numpy as np
import pytest

from io_helpers import DATA
from recalage.errors import InputError
from recalage.examples.beam import SENSOR_NODES, beam_initial
from recalage.fe import modes
from recalage.io.sensor_map import modal_data_from_uff
from recalage.io.uff import read_uff, write_uff
from recalage.measurement import ModalData, Sensors

SRC = DATA / "uff" / "uff55_translation.uff"  # datasets 55 at lines 1, 20, 39; 4 nodes each


def _lines():
    return SRC.read_text().splitlines(keepends=True)


def _write(tmp_path: Path, lines, name="test.uff") -> Path:
    p = tmp_path / name
    p.write_text("".join(lines))
    return p


def test_the_source_file_reads_three_modes():
    t = read_uff(SRC)
    assert [m.frequency_hz for m in t.modes] == [10.0, 12.0, 13.0]
    assert [(m.dataset, m.line) for m in t.modes] == [(1, 1), (2, 20), (3, 39)]
    assert t.skipped == ()


def test_truncated_last_dataset_is_an_error(tmp_path):
    p = _write(tmp_path, _lines()[:-4])  # the last mode loses two nodes and its closing -1
    with pytest.raises(InputError, match=r"test\.uff, line 39: dataset 3 \(type 55\) is truncated"):
        read_uff(p)


@pytest.mark.parametrize("which,line", [(18, 21), (19, 20)])  # closing -1 of dataset 1, opening -1 of dataset 2
def test_corrupted_delimiter_is_an_error(tmp_path, which, line):
    L = _lines()
    L[which] = "    -2\n"
    with pytest.raises(InputError, match=rf"test\.uff, line {line}: text outside the datasets after dataset 1 "
                                         r"\(type 55\): a '-1' delimiter line is missing or corrupted"):
        read_uff(_write(tmp_path, L))


@pytest.mark.parametrize("field", ["1.0.0", "1.0.0e+01", "1.2x3e+00", "1e+0e"])
def test_frequency_that_is_not_a_number_is_an_error(tmp_path, field):
    L = _lines()
    L[9] = f"  {field:<11s}  0.00000e+00  0.00000e+00  0.00000e+00\n"
    with pytest.raises(InputError, match=rf"test\.uff, line 10: dataset 1 \(type 55\): '{re.escape(field)}' is not "
                                         "a number"):
        read_uff(_write(tmp_path, L))


def test_node_with_missing_values_is_an_error(tmp_path):
    L = _lines()
    L[11] = " -1.46518e+00 -1.46518e+00\n"
    with pytest.raises(InputError, match=r"line 11: dataset 1 \(type 55\): node 1 has 2 value\(s\), expected 3"):
        read_uff(_write(tmp_path, L))


def _beam_file(tmp_path):
    m = beam_initial()
    md = modes(m.stiffness(), m.mass(), 3, dense=False)
    sens = Sensors(np.array([str(n) for n in SENSOR_NODES]), np.array(SENSOR_NODES),
                   np.tile([0.0, 1.0, 0.0], (len(SENSOR_NODES), 1)))
    data = ModalData(md.frequencies_hz, sens.observation(m.dofmap) @ md.shapes, sens)
    return m, write_uff(tmp_path / "beam.uff", data, model=m)


def test_node_absent_from_one_mode_is_not_read_as_zero(tmp_path):
    m, p = _beam_file(tmp_path)
    assert modal_data_from_uff(p, m).n_modes == 3
    lines = p.read_text().splitlines(keepends=True)
    starts = [i for i, ln in enumerate(lines) if ln.strip() == "55"]
    node = str(SENSOR_NODES[2])
    k = next(i for i in range(starts[1] + 9, len(lines)) if lines[i].split() == [node])  # in the second mode
    del lines[k:k + 2]
    q = _write(tmp_path, lines, "absent.uff")
    t = read_uff(q)
    assert len(t.modes[1].node_ids) == len(SENSOR_NODES) - 1
    with pytest.raises(InputError, match=rf"absent\.uff, line {starts[1]}: test node {node} has no value in mode 2 "
                                         r"\(dataset 3\) but has one in mode 1 \(dataset 2\): a missing reading is not "
                                         "zero"):
        modal_data_from_uff(q, m)
    # the modes measured at the same nodes still read
    assert modal_data_from_uff(q, m, modes=[1, 3]).n_modes == 2


def _with_unknown_dataset(tmp_path) -> Path:
    text = SRC.read_text() + "    -1\n  9999\nSOMETHING ELSE\n    -1\n"
    return _write(tmp_path, [text], "extra.uff")


def test_unused_unreadable_dataset_is_skipped_with_a_warning_or_refused_when_strict(tmp_path, caplog):
    p = _with_unknown_dataset(tmp_path)
    with caplog.at_level(logging.WARNING, logger="recalage.io.uff"):
        t = read_uff(p)
    assert len(t.modes) == 3 and t.skipped == ((4, 9999, 58),)
    assert "skipped 1 dataset(s) recalage does not use and cannot read: dataset 4 (type 9999, line 58)" in caplog.text
    with pytest.raises(InputError, match=r"extra\.uff, line 58: dataset 4 \(type 9999, line 58\) cannot be read "
                                         r"\(not used by recalage; strict refuses skipping\)"):
        read_uff(p, strict=True)


def test_used_dataset_that_pyuff_cannot_read_names_what_was_expected(tmp_path):
    L = _lines()
    L[7] = "         1         2\n"  # record 6 of dataset 1 cut short
    with pytest.raises(InputError, match=r"line 8: dataset 1 \(type 55\): record 6 must hold 6 integers"):
        read_uff(_write(tmp_path, L))


@pytest.mark.parametrize("path", sorted((DATA / "uff").glob("*.uff")), ids=lambda p: p.name)
def test_real_files_skip_nothing(path):
    assert read_uff(path, strict=True).skipped == ()


def test_strict_study_key_and_cli_flag(tmp_path):
    from recalage.cli.main import main
    from recalage.study import load_study

    m, p = _beam_file(tmp_path)
    (tmp_path / "beam.uff").write_text(p.read_text() + "    -1\n  9999\nX\n    -1\n")
    study = tmp_path / "study.toml"
    body = ('[model]\nsource = "example"\nexample = "beam"\n\n[test]\nsource = "uff"\npath = "beam.uff"\n{}\n'
            '[sensors]\nmapping = "id"\n')
    study.write_text(body.format(""))
    assert load_study(study).data.n_modes == 3
    with pytest.raises(InputError, match=r"beam\.uff, line \d+: dataset 5 \(type 9999"):
        load_study(study, strict=True)
    assert main(["sensors", str(study), "--strict", "--json"]) == 2
    study.write_text(body.format("strict = true"))
    with pytest.raises(InputError, match="strict refuses skipping"):
        load_study(study)


def test_node_defined_twice_names_the_dataset_and_line(tmp_path):
    lines = (DATA / "uff" / "mesh_Oros-modal_uff15_uff2412.uff").read_text().splitlines(keepends=True)
    k = next(i for i, ln in enumerate(lines) if ln.strip() == "15" and lines[i - 1].strip() == "-1")
    lines.insert(k + 2, lines[k + 1])  # the first node record twice
    node = lines[k + 1].split()[0]
    n_before = sum(1 for ln in lines[:k] if ln.strip() == "-1") // 2
    with pytest.raises(InputError, match=rf"dup\.uff, line {k}: dataset {n_before + 1} \(type 15\): test node {node} "
                                         "is defined 2 times"):
        read_uff(_write(tmp_path, lines, "dup.uff"))
