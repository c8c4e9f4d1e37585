"""Deck errors name the file (the INCLUDEd one), the line, the card and what was expected, in one
short line, and echo nothing of another file beyond the offending token (issue 11, items 7 and 9)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from recalage.errors import InputError
from recalage.io.bdf import read_bdf

MAIN = ["BEGIN BULK", "MAT1,1,2.1+11,,0.3,7800.", "PBAR,1,1,1.-4,1.-8,1.-8,2.-8", "SPC1,1,123456,1",
        "INCLUDE 'inc.bdf'", "ENDDATA"]
INC = ["GRID,1,,0.,0.,0.", "GRID,2,,1.,0.,0.", "GRID,3,,2.,0.,0.", "CBAR,1,1,1,2,0.,1.,0.", "CBAR,2,1,2,3,0.,1.,0."]


def _read(folder: Path, inc: list[str], main: list[str] = MAIN) -> str:
    (folder / "main.bdf").write_text("\n".join(main) + "\n")
    (folder / "inc.bdf").write_text("\n".join(inc) + "\n")
    with pytest.raises(InputError) as info:
        read_bdf(folder / "main.bdf")
    msg = str(info.value)
    body = msg.replace(str(folder), "<dir>")
    assert "\n" not in msg and len(body) < 200, body
    for raw in ("pyNastran", "KeyError", "IndexError", "index out of range", "Traceback"):
        assert raw not in msg, msg
    return body


CASES = [
    ("bad_float", INC[:1] + ["GRID,2,,abc,0.,0."] + INC[2:],
     r"<dir>/inc\.bdf, line 2: GRID: x1 = 'ABC' \(field #3\) on card must be a float"),
    ("missing_grid", INC[:4] + ["CBAR,2,1,2,99,0.,1.,0."], r"<dir>/inc\.bdf, line 5: CBAR 2: grid 99 is not defined"),
    ("missing_property", INC[:4] + ["CBAR,2,7,2,3,0.,1.,0."],
     r"<dir>/inc\.bdf, line 5: CBAR 2: property 7 is not defined"),
    ("duplicate_grid", INC + ["GRID,2,,1.,5.,0."], r"<dir>/inc\.bdf, line 6: GRID: an earlier card has the same id"),
    ("missing_field", INC + ["CBAR,3,1,1"], r"<dir>/inc\.bdf, line 6: CBAR: .*(field|missing)"),
    ("unknown", INC + ["FOOBAR,9,1,1,2,3"], r"<dir>/inc\.bdf, line 6: unsupported card FOOBAR \(1\): not a Nastran "
                                            r"card$"),
    ("unsupported", INC + ["CMASS2,9,1.0,1,2"], r"<dir>/inc\.bdf, line 6: unsupported card CMASS2 \(1\): it would "
                                               r"change the model"),
    ("not_modelled", INC + ["CQUAD8,9,1,1,2,3"], r"<dir>/inc\.bdf, line 6: CQUAD8: n4 = None \(field #6\) on card "
                                                 "must be an integer"),
    ("parallel_orientation", INC + ["CBAR,3,1,1,3,1.,0.,0."],
     r"<dir>/inc\.bdf, line 6: CBAR 3: orientation vector is parallel to its axis"),
    ("zero_length", INC + ["GRID,4,,2.,0.,0.", "CBAR,3,1,3,4,0.,1.,0."],
     r"<dir>/inc\.bdf, line 7: CBAR 3: .*zero length"),
    ("no_card_name", INC + ["    -1"], r"<dir>/inc\.bdf, line 6: '-1' is not a card name"),
]


@pytest.mark.parametrize("name,inc,match", CASES, ids=[c[0] for c in CASES])
def test_a_fault_in_an_included_file_is_reported_there(tmp_path, name, inc, match):
    assert re.match(match, _read(tmp_path, inc)), _read(tmp_path, inc)


def test_a_fault_in_the_main_deck_is_reported_there(tmp_path):
    main = MAIN[:2] + ["PBAR,1,1,-1.-4,1.-8,1.-8,2.-8"] + MAIN[3:]
    assert re.match(r"<dir>/main\.bdf, line 3: PBAR 1: ", _read(tmp_path, INC, main))
    main = ["SOL 103", "CEND", "SPC = 7"] + MAIN
    assert _read(tmp_path, INC, main).startswith("<dir>/main.bdf, line 3: the case control selects SPC = 7, which "
                                                 "is not defined")


def test_another_files_content_is_never_echoed(tmp_path):
    secret = ["root:x:0:0:root:/root:/bin/bash", "daemon,x,1,1,daemon_home_secret_value", "token = abcdef0123456789"]
    body = _read(tmp_path, INC + secret)
    assert body.startswith("<dir>/inc.bdf, line 8: "), body  # the replication card '=' of pyNastran
    for leak in ("/bin/bash", "/root", "daemon_home", "secret_value", "abcdef0123456789"):
        assert leak not in body, body


def test_lines_of_another_kind_of_file_are_counted_not_listed(tmp_path):
    # was: "unsupported card ALICEXYZ (1), BOBSMITH (1), CAROLANN (1) and 1 other(s)" (the user names of /etc/passwd)
    other = ["alicexyz", "bobsmith", "postgres", "carolann"]
    body = _read(tmp_path, INC + other)
    assert body.startswith("<dir>/inc.bdf, line 6: unsupported card ALICEXYZ (1): not a Nastran card and 3 more "
                           "line(s) that are not Nastran cards"), body
    assert sum(n.upper() in body for n in other) == 1, body


def test_a_system_file_as_include_is_named_not_echoed(tmp_path):
    target = Path("/etc/passwd")
    if not target.is_file():
        pytest.skip("no /etc/passwd here")
    first = target.read_text(errors="replace").splitlines()[0]
    main = MAIN[:4] + ["INCLUDE '/etc/passwd'"] + MAIN[4:]
    body = _read(tmp_path, INC, main)
    assert re.match(r"/etc/passwd, line \d+: ", body), body
    for part in first.split(":")[1:]:
        if len(part) > 3:
            assert part not in body, body
