"""Mutated real fixtures: the readers raise the project's InputError, or succeed with a valid result.

A mutation the reader accepts must still give a usable result (finite, symmetric matrices of the
right size; finite frequencies and mode values of one row per node; sensors that observe the
model): a reader that returned silently wrong output would fail here.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from io_helpers import DATA
from recalage.errors import InputError
from recalage.io.bdf import read_bdf
from recalage.study import export_example, load_study
from recalage.io.uff import read_uff

FUZZ = settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)
CHARS = st.sampled_from(list("0123456789.-+eEDd ,*$\t\nabcXYZ=\"[]{}#") + ["nan", "inf", "-1", "    -1\n"])

edit = st.tuples(st.sampled_from(["delete", "insert", "replace", "dup_line", "drop_line"]),
                 st.floats(0, 1, allow_nan=False), CHARS)


def mutate(text: str, edits) -> str:
    for kind, where, ch in edits:
        if not text:
            break
        i = int(where * (len(text) - 1))
        if kind == "delete":
            text = text[:i] + text[i + 1:]
        elif kind == "insert":
            text = text[:i] + ch + text[i:]
        elif kind == "replace":
            text = text[:i] + ch + text[i + 1:]
        else:
            lines = text.splitlines(keepends=True)
            k = int(where * (len(lines) - 1))
            lines = lines[:k] + ([lines[k]] * 2 if kind == "dup_line" else []) + lines[k + 1:]
            text = "".join(lines)
    return text


def _symmetric_finite(a, n: int) -> None:
    assert a.shape == (n, n)
    assert np.all(np.isfinite(a.data))
    asym = abs(a - a.T).max() if a.nnz else 0.0
    assert asym <= 1e-9 * (abs(a).max() if a.nnz else 1.0)


def _valid_model(model) -> None:
    n = model.n_dof
    assert n > 0 and model.dofmap.T.shape[1] == n
    _symmetric_finite(model.stiffness(), n)
    _symmetric_finite(model.mass(), n)
    assert np.all(np.isfinite(model.values))


def _valid_bdf(r) -> None:
    _valid_model(r.model)


def _valid_uff(u) -> None:
    for m in u.modes:
        assert np.isfinite(m.frequency_hz) and m.frequency_hz >= 0
        assert m.values.ndim == 2 and m.values.shape[0] == m.node_ids.shape[0] and m.values.shape[1] in (3, 6)
        assert np.all(np.isfinite(m.values))
    if u.nodes is not None:
        assert np.all(np.isfinite(u.nodes.xyz)) and u.nodes.xyz.shape == (u.nodes.ids.shape[0], 3)


def _valid_study(st) -> None:
    _valid_model(st.model)
    d = st.data
    assert np.all(np.isfinite(d.frequencies_hz)) and np.all(d.frequencies_hz > 0)
    assert d.shapes.shape == (d.sensors.n, d.n_modes) and np.all(np.isfinite(d.shapes))
    assert d.sensors.observation(st.model.dofmap).shape == (d.sensors.n, st.model.n_dof)


def _check(reader, path: Path, valid) -> None:
    try:
        out = reader(path)
    except InputError:
        return
    valid(out)


DECK_TEXT = (DATA / "nastran" / "beam_modes" / "beam_modes.dat").read_text().replace(
    "INCLUDE 'cbar_cbeam.blk'", (DATA / "nastran" / "beam_modes" / "cbar_cbeam.blk").read_text())


MIXED_DECK = "\n".join([
    "SOL 103", "CEND", "SPC = 1", "BEGIN BULK", "PARAM,COUPMASS,1", "PARAM,WTMASS,0.5",
    "CORD2C,5,,0.,0.,0.,0.,0.,1.,+C", "+C,1.,0.,0.", "MAT1,1,7.+10,,0.3,2700.", "MAT8,2,1.+11,1.+10,0.3,5.+9,,,1600.",
    "PSHELL,1,1,0.005,1,,1", "PCOMP,2,,,,,,,,+P", "+P,2,0.001,0.,,2,0.001,90.", "PBAR,3,1,1.-4,1.-9,2.-9,3.-9",
    "GRID,1,,0.,0.,0.", "GRID,2,,1.,0.,0.,5", "GRID,3,,1.,1.,0.", "GRID,4,,0.,1.,0.", "GRID,5,,2.,0.,0.",
    "GRID,6,,2.,1.,0.", "CQUAD4,1,1,1,2,3,4", "CTRIA3,2,2,2,5,6", "CTRIA3,3,2,2,6,3", "CBAR,4,3,4,1,0.,0.,1.",
    "PELAS,7,1000.", "CELAS1,5,7,5,3", "PBUSH,8,K,1.+4,1.+4,1.+4", "CBUSH,6,8,6,,,,,0", "CONM2,7,3,,1.5",
    "RBE2,8,4,123456,1", "SPC1,1,123456,1", "ENDDATA", ""])


@FUZZ
@given(st.sampled_from([DECK_TEXT, MIXED_DECK]), st.lists(edit, min_size=1, max_size=4))
def test_mutated_nastran_deck_raises_only_input_errors(text, edits):
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "deck.dat"
        p.write_text(mutate(text, edits))
        _check(read_bdf, p, _valid_bdf)


def test_mixed_fuzz_deck_is_valid():
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "deck.dat"
        p.write_text(MIXED_DECK)
        r = read_bdf(p)
    assert set(r.model.substructures) == {"PSHELL 1", "PCOMP 2", "PBAR 3", "PELAS 7", "PBUSH 8", "CONM2"}
    assert r.conventions["wtmass"] == 0.5 and not r.conventions["lumped"]


UFF_TEXTS = [(DATA / "uff" / n).read_text() for n in
             ("uff55_translation.uff", "uff55_sample_test_record10.uff", "TestLab_161_164_18_15_82.uff")]


@FUZZ
@given(st.sampled_from(range(len(UFF_TEXTS))), st.lists(edit, min_size=1, max_size=4))
def test_mutated_uff_files_raise_only_input_errors(which, edits):
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "test.uff"
        p.write_text(mutate(UFF_TEXTS[which], edits))
        _check(read_uff, p, _valid_uff)


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    d = tmp_path_factory.mktemp("study")
    export_example("beam", d)
    return d


@FUZZ
@given(edits=st.lists(edit, min_size=1, max_size=4))
def test_mutated_study_files_raise_only_input_errors(exported, edits):
    text = (exported / "study.toml").read_text()
    with tempfile.TemporaryDirectory() as d:
        shutil.copy(exported / "test.npz", d)
        p = Path(d) / "study.toml"
        p.write_text(mutate(text, edits))
        _check(load_study, p, _valid_study)
