"""A Nastran deck never runs code nor changes how it is read (issue 11, item 1).

Every route found in pyNastran 1.4.1: ``$ pyNastran:`` comment directives (``code-block`` is
``exec``-uted; ``dumplines`` writes ``pyNastran_dump.bdf``; ``skip_cards``/``skip ...`` drop cards;
``version``/``punch``/``encoding``/``is_superelements`` change the parser), in the main deck or in
an INCLUDEd file (nested, relative or absolute path); pyNastran's INCLUDE handling (writes
``pyNastran_crash.bdf`` into the working folder on a bad INCLUDE); DEQATN / DRESP2 equations
(compiled with ``exec`` on cross-reference).
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from io_helpers import DATA
from recalage.errors import InputError
from recalage.io.bdf import read_bdf

BULK = ["BEGIN BULK", "GRID,1,,0.,0.,0.", "GRID,2,,1.,0.,0.", "GRID,3,,2.,0.,0.", "MAT1,1,2.1+11,,0.3,7800.",
        "PBAR,1,1,1.-4,1.-8,1.-8,2.-8", "CBAR,1,1,1,2,0.,1.,0.", "CBAR,2,1,2,3,0.,1.,0.", "SPC1,1,123456,1"]


def _code(marker: Path) -> str:
    return f"open({str(marker)!r}, 'w').write('ran')"


def _directives(marker: Path) -> list[str]:
    """The directive lines that tried to run code or change the reading, in case and spacing variants."""
    code = _code(marker)
    return [
        f"$ pyNastran: code-block={code}",
        f"$pyNastran:code_block=__import__('os').system('touch {marker}')",
        f"$  PYNASTRAN  :  code-block = {code}",
        f"$ PyNastran: code_block={code}",
        "$ pyNastran: dumplines=True",
        "$ pyNastran: skip_cards=SPC1,CBAR",
        "$ pyNastran: skip elements=1,2",
        "$ pyNastran: punch=True",
        "$ pyNastran: is_superelements=True",
        "$ pyNastran: encoding=utf-16",
    ]


def _reference(tmp_path) -> int:
    d = tmp_path / "ref"
    d.mkdir()
    (d / "deck.bdf").write_text("\n".join(BULK + ["ENDDATA"]) + "\n")
    return read_bdf(d / "deck.bdf").model.n_dof


def _assert_clean(folder: Path, marker: Path) -> None:
    assert not marker.exists(), "the deck ran code"
    left = sorted(p.name for p in folder.iterdir() if p.name.startswith("pyNastran"))
    assert left == [], f"pyNastran wrote {left}"


@pytest.fixture
def work(tmp_path, monkeypatch):
    d = tmp_path / "work"
    d.mkdir()
    monkeypatch.chdir(d)  # dump/crash files of pyNastran would land here
    return d


def test_directives_in_the_main_deck_are_ignored(work, tmp_path):
    n_free = _reference(tmp_path)
    marker = tmp_path / "marker"
    for k, directive in enumerate(_directives(marker)):
        p = work / f"deck{k}.bdf"
        p.write_text("\n".join([directive] + BULK + ["ENDDATA"]) + "\n")
        r = read_bdf(p)
        assert r.model.n_dof == n_free, directive  # nothing skipped, nothing reparsed
        assert set(r.elements) == {"PBAR 1"}
        _assert_clean(work, marker)


def test_all_directives_at_once_and_in_the_middle(work, tmp_path):
    n_free = _reference(tmp_path)
    marker = tmp_path / "marker"
    lines = _directives(marker) + BULK[:3] + _directives(marker) + BULK[3:] + ["ENDDATA"]
    p = work / "deck.bdf"
    p.write_text("\n".join(lines) + "\n")
    before = p.read_bytes()
    assert read_bdf(p).model.n_dof == n_free
    _assert_clean(work, marker)
    assert p.read_bytes() == before  # the user's file is not modified


@pytest.mark.parametrize("layout", ["relative", "nested", "absolute", "parent_folder", "trailing_comment"])
def test_directives_in_included_files_are_ignored(work, tmp_path, layout):
    n_free = _reference(tmp_path)
    marker = tmp_path / f"marker_{layout}"
    evil = "\n".join(_directives(marker)) + "\n"
    main = work / "model" / "main.bdf"
    main.parent.mkdir()
    if layout == "relative":
        (main.parent / "inc.bdf").write_text(evil + "\n".join(BULK[1:]) + "\n")
        include = "INCLUDE 'inc.bdf'"
    elif layout == "nested":
        (main.parent / "sub").mkdir()
        (main.parent / "sub" / "a.bdf").write_text(evil + "INCLUDE 'b.bdf'\n")
        (main.parent / "sub" / "b.bdf").write_text(evil + "\n".join(BULK[1:]) + "\n")
        include = "include 'sub/a.bdf'"
    elif layout == "absolute":
        other = tmp_path / "elsewhere"
        other.mkdir()
        (other / "inc.bdf").write_text(evil + "\n".join(BULK[1:]) + "\n")
        include = f"INCLUDE '{other / 'inc.bdf'}'"
    elif layout == "parent_folder":
        (work / "common.bdf").write_text(evil + "\n".join(BULK[1:]) + "\n")
        include = "INCLUDE '../common.bdf'"
    else:
        (main.parent / "inc.bdf").write_text("\n".join(f"{c} $ pyNastran: code-block={_code(marker)}"
                                                       for c in BULK[1:]) + "\n")
        include = "INCLUDE 'inc.bdf'"
    main.write_text("\n".join(_directives(marker)[:2] + ["BEGIN BULK", include, "ENDDATA"]) + "\n")
    assert read_bdf(main).model.n_dof == n_free
    _assert_clean(work, marker)
    _assert_clean(main.parent, marker)


def test_bad_include_writes_no_crash_file_and_names_the_including_line(work):
    (work / "inc.bdf").write_text("GRID,1,,0.,0.,0.\nINCLUDE 'missing.bdf'\n")
    p = work / "deck.bdf"
    p.write_text("BEGIN BULK\nINCLUDE 'inc.bdf'\nENDDATA\n")
    with pytest.raises(InputError, match=r"inc\.bdf, line 2: INCLUDE 'missing\.bdf': file not found"):
        read_bdf(p)
    p.write_text("BEGIN BULK\nINCLUDE 'never/closed.bdf\nENDDATA\n")
    with pytest.raises(InputError, match=r"deck\.bdf, line 2: INCLUDE 'never/closed\.bdf"):
        read_bdf(p)
    assert sorted(x.name for x in work.iterdir()) == ["deck.bdf", "inc.bdf"]


def test_include_cycle_is_an_error(work):
    (work / "a.bdf").write_text("GRID,1,,0.,0.,0.\nINCLUDE 'b.bdf'\n")
    (work / "b.bdf").write_text("INCLUDE 'a.bdf'\n")
    p = work / "deck.bdf"
    p.write_text("BEGIN BULK\nINCLUDE 'a.bdf'\nENDDATA\n")
    with pytest.raises(InputError, match=r"b\.bdf, line 1: INCLUDE cycle"):
        read_bdf(p)


def test_equations_are_never_compiled(work, tmp_path, monkeypatch):
    """DEQATN/DRESP2 would be compiled by exec on cross-reference: pyNastran keeps them as text."""
    from pyNastran.bdf.cards import deqatn

    def boom(*a, **k):
        raise AssertionError("pyNastran compiled an equation from the deck")

    monkeypatch.setattr(deqatn.DEQATN, "_setup_equation", boom)
    monkeypatch.setattr(deqatn, "fortran_to_python_short", boom)
    n_free = _reference(tmp_path)
    p = work / "deck.bdf"
    p.write_text("\n".join(BULK + ["DEQATN  1       F(A,B)=A+B", "DRESP1,1,D1,DISP,,,1,,1",
                                   "DRESP2,2,D2,1,,,,,,+", "+,DRESP1,1", "ENDDATA"]) + "\n")
    r = read_bdf(p)
    assert r.model.n_dof == n_free
    assert {"DEQATN", "DRESP2"} <= set(r.conventions["ignored_cards"])


def test_a_reading_does_not_change_the_next_one(work, tmp_path):
    """version=zona would rewrite pyNastran's global card map for every later reading."""
    from pyNastran.bdf.bdf import CARD_MAP

    before = {k: CARD_MAP[k] for k in ("PARAM", "PBUSH")}
    n_free = _reference(tmp_path)
    for v in ("zona", "nasa95", "mystran", "optistruct"):
        p = work / f"{v}.bdf"
        p.write_text("\n".join([f"$ pyNastran: version={v}"] + BULK + ["PARAM,WTMASS,0.5", "ENDDATA"]) + "\n")
        r = read_bdf(p)
        assert r.model.n_dof == n_free and r.conventions["wtmass"] == 0.5
        assert {k: CARD_MAP[k] for k in before} == before, v


def _evil_beam_deck(folder: Path, marker: Path) -> Path:
    """The shared beam deck with a code-block in the main deck and in its INCLUDEd file."""
    src = DATA / "nastran" / "beam_modes"
    folder.mkdir(parents=True, exist_ok=True)
    code = f"$ pyNastran: code-block={_code(marker)}\n"
    (folder / "beam_modes.dat").write_text(code + (src / "beam_modes.dat").read_text())
    (folder / "cbar_cbeam.blk").write_text(code + (src / "cbar_cbeam.blk").read_text())
    return folder / "beam_modes.dat"


def test_cli_modes_on_a_hostile_deck(work, tmp_path):
    marker = tmp_path / "marker_cli"
    deck = _evil_beam_deck(work / "deck", marker)
    deck = deck.rename(deck.with_suffix(".bdf"))
    (deck.parent / "beam_modes.dat").unlink(missing_ok=True)
    cli = "import sys; from recalage.cli.main import main; sys.exit(main())"
    proc = subprocess.run([sys.executable, "-c", cli, "modes", str(deck), "--n", "3"], cwd=work,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "directive ignored" in proc.stderr
    _assert_clean(work, marker)


def test_study_with_a_hostile_deck(work, tmp_path):
    from recalage.study import load_study
    from recalage.io.uff import write_uff
    from recalage.measurement import ModalData, Sensors
    from recalage.fe import modes

    marker = tmp_path / "marker_study"
    deck = _evil_beam_deck(work / "s", marker)
    r = read_bdf(deck)
    _assert_clean(work, marker)
    md = modes(r.model.stiffness(), r.model.mass(), 3)
    nodes = np.arange(2, 12)
    sens = Sensors(np.array([f"{n}z" for n in nodes]), nodes, np.tile([0.0, 0.0, 1.0], (len(nodes), 1)))
    write_uff(deck.parent / "modes.uff", ModalData(md.frequencies_hz, sens.observation(r.model.dofmap) @ md.shapes,
                                                   sens), model=r.model)
    (deck.parent / "study.toml").write_text('[model]\nsource = "bdf"\npath = "beam_modes.dat"\n\n'
                                            '[test]\nsource = "uff"\npath = "modes.uff"\n\n'
                                            '[sensors]\nmapping = "id"\n')
    st = load_study(deck.parent / "study.toml")
    assert st.data.n_modes == 3
    _assert_clean(work, marker)
    _assert_clean(deck.parent, marker)
    shutil.rmtree(deck.parent)


@pytest.mark.parametrize("begin", ["BEGIN SUPER=1", "BEGIN BULK SUPER=2", "BEGIN AUXMODEL=1", "begin  super = 3"])
def test_superelement_sections_are_refused(work, begin):
    """pyNastran reads a superelement's deck with a plain BDF (equations compiled): refused."""
    p = work / "deck.bdf"
    p.write_text("\n".join(BULK + [begin, "DEQATN  1       F(A)=A", "ENDDATA"]) + "\n")
    with pytest.raises(InputError, match=rf"deck\.bdf, line {len(BULK) + 1}: '.*': only BEGIN BULK is read"):
        read_bdf(p)


def test_pynastran_opens_no_file_but_the_deck_and_its_includes(tmp_path):
    """An audit hook records every file opened while a hostile deck is read (in a subprocess)."""
    d = tmp_path / "deck"
    d.mkdir()
    marker = tmp_path / "marker"
    (d / "inc.bdf").write_text(f"$ pyNastran: code-block={_code(marker)}\n" + "\n".join(BULK[1:]) + "\n")
    (d / "main.bdf").write_text("\n".join(["$ pyNastran: dumplines=True", "BEGIN BULK", "INCLUDE 'inc.bdf'",
                                           "ENDDATA"]) + "\n")
    script = f"""
import os, sys
from recalage.io import bdf as _b, bdf_text as _t, bdf_errors as _e  # imports before the hook
import pyNastran.bdf.bdf, pyNastran.bdf.cards.deqatn
opened = []


def hook(ev, args):
    if ev == "open" and isinstance(args[0], (str, bytes, os.PathLike)):
        opened.append(os.fsdecode(args[0]))


sys.addaudithook(hook)
r = _b.read_bdf({str(d / 'main.bdf')!r})
deck = {{os.path.realpath(p) for p in ({str(d / 'main.bdf')!r}, {str(d / 'inc.bdf')!r})}}
lib = os.path.dirname(os.path.dirname(os.__file__))
others = sorted({{p for p in opened if os.path.realpath(p) not in deck and not os.path.realpath(p).startswith(lib)
                  and not p.endswith(('.py', '.pyc', '.so'))}})
print("OTHERS", others, r.model.n_dof)
"""
    proc = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "OTHERS [] 12" in proc.stdout, proc.stdout
    assert not marker.exists() and not list(tmp_path.glob("pyNastran*"))
