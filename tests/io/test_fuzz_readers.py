"""Mutated real fixtures: the readers raise the project's InputError or succeed, nothing else."""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from io_helpers import DATA
from recalage.errors import InputError
from recalage.io.bdf import read_bdf
from recalage.io.study import export_example, load_study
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


def _check(reader, path: Path) -> None:
    try:
        reader(path)
    except InputError:
        pass


DECK_TEXT = (DATA / "nastran" / "beam_modes" / "beam_modes.dat").read_text().replace(
    "INCLUDE 'cbar_cbeam.blk'", (DATA / "nastran" / "beam_modes" / "cbar_cbeam.blk").read_text())


@FUZZ
@given(st.lists(edit, min_size=1, max_size=4))
def test_mutated_nastran_deck_raises_only_input_errors(edits):
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "deck.dat"
        p.write_text(mutate(DECK_TEXT, edits))
        _check(read_bdf, p)


UFF_TEXTS = [(DATA / "uff" / n).read_text() for n in
             ("uff55_translation.uff", "uff55_sample_test_record10.uff", "TestLab_161_164_18_15_82.uff")]


@FUZZ
@given(st.sampled_from(range(len(UFF_TEXTS))), st.lists(edit, min_size=1, max_size=4))
def test_mutated_uff_files_raise_only_input_errors(which, edits):
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "test.uff"
        p.write_text(mutate(UFF_TEXTS[which], edits))
        _check(read_uff, p)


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
        _check(load_study, p)
