"""The text of a Nastran deck, read by recalage before pyNastran sees it.

:func:`read_deck_text` reads the main deck and every INCLUDEd file (nested), and returns one
merged text with, for each of its lines, the file and line it came from. pyNastran then parses
that text (``StringIO``) and never opens a file itself. What this closes (docs/inputs.md,
"Security rules"):

- ``$ pyNastran: key=value`` comment directives (``code-block=`` is executed by pyNastran with
  ``exec``; ``dumplines``, ``punch``, ``encoding``, ``version``, ``skip_cards``, ``skip ...``,
  ``is_superelements`` change what is read or write files): every comment that mentions
  pyNastran, in any case or spacing, in the main deck and in every INCLUDEd file, is replaced by a
  plain ``$`` in the merged text (the user's files are never modified) and logged;
- pyNastran's own INCLUDE handling (environment variables expanded, ``pyNastran_crash.bdf`` written
  into the working directory on a missing file): INCLUDEs are resolved here, relative to the
  including file's folder (then to the main deck's, pyNastran's rule), absolute paths as written.

The card index (card name and first field -> file and line) lets the reader report a fault
against the file and line where the card is written.
"""

from __future__ import annotations

import logging
import os
import re
import unicodedata
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import InputError, shown

log = logging.getLogger(__name__)

#: A Nastran card name (what may be echoed in a message: at most 8 characters of a first field).
CARD_NAME = re.compile(r"[A-Z][A-Z0-9]{0,7}")
MAX_INCLUDE_DEPTH = 50


def _fold(s: str) -> str:
    """Text as pyNastran compares it, made stricter: NFKC, case-folded, without any whitespace."""
    return "".join(unicodedata.normalize("NFKC", s).casefold().split())


def is_directive(line: str) -> bool:
    """True for a line whose comment (after a ``$``) mentions pyNastran (a comment directive)."""
    i = line.find("$")
    return i >= 0 and "pynastran" in _fold(line[i:])


@dataclass(frozen=True)
class Card:
    """A card's first line as the pre-scan found it."""

    name: str
    first: str
    file: int
    line: int


@dataclass(frozen=True)
class DeckText:
    """A deck merged with its INCLUDEs.

    Attributes
    ----------
    text : str
        What pyNastran reads (directives neutralised, INCLUDE lines replaced by comments).
    origin : list of (int, int)
        For each line of ``text``: index into ``files`` and 1-based line number in that file.
    files : tuple of Path
        The main deck first, then each INCLUDEd file in the order met.
    cards : tuple of Card
        Every line that starts a card (name in its first field), in order.
    directives : tuple of (int, int)
        (file index, line) of each neutralised pyNastran directive.
    """

    text: str
    origin: list
    files: tuple
    cards: tuple = ()
    directives: tuple = ()
    _index: dict = field(default_factory=dict, repr=False, compare=False)

    def where(self, merged_line: int) -> tuple[str, int]:
        """(file, line) of a 0-based line of ``text``."""
        if not self.origin:
            return str(self.files[0]), 1
        f, n = self.origin[max(0, min(int(merged_line), len(self.origin) - 1))]
        return str(self.files[f]), n

    def find(self, name: str, ident) -> tuple[str, int] | None:
        """(file, line) of the first card ``name`` whose first field is ``ident``, or None."""
        hits = self.find_all(name, ident)
        return hits[0] if hits else None

    def find_all(self, name: str, ident) -> list[tuple[str, int]]:
        """(file, line) of every card ``name`` whose first field is ``ident`` (any when None)."""
        if not self._index:
            for c in self.cards:
                self._index.setdefault((c.name, c.first), []).append((c.file, c.line))
                self._index.setdefault((c.name, _as_int_text(c.first)), []).append((c.file, c.line))
                self._index.setdefault((c.name, None), []).append((c.file, c.line))
        name = str(name).upper().rstrip("*").strip()
        hits = self._index.get((name, None if ident is None else str(ident).strip()))
        if not hits and ident is not None:
            hits = self._index.get((name, _as_int_text(ident)))
        seen, out = set(), []
        for f, n in hits or []:
            if (f, n) not in seen:
                seen.add((f, n))
                out.append((str(self.files[f]), n))
        return out

    def line_equal(self, text: str) -> tuple[str, int] | None:
        """(file, line) of the first line of ``text`` equal to a line (blanks, case and comment aside)."""
        want = " ".join(text.split("$", 1)[0].split()).upper()
        if not want:
            return None
        for k, ln in enumerate(self.text.splitlines()):
            if " ".join(ln.split("$", 1)[0].split()).upper() == want:
                return self.where(k)
        return None

    def line_matching(self, pattern: str) -> tuple[str, int] | None:
        """(file, line) of the first line of ``text`` matching a regular expression (case-insensitive)."""
        rx = re.compile(pattern, re.IGNORECASE)
        for k, ln in enumerate(self.text.splitlines()):
            if rx.search(ln.split("$", 1)[0]):
                return self.where(k)
        return None

    def first_card(self, name: str) -> tuple[str, int] | None:
        """(file, line) of the first card ``name``."""
        return self.find(name, None)


def _as_int_text(ident) -> str | None:
    try:
        return str(int(float(str(ident))))
    except (TypeError, ValueError, OverflowError):
        return None


def card_start(line: str) -> tuple[str, str] | None:
    """(first field, second field) when a line starts a card (not a continuation), else None.

    The first field is upper-cased, without a trailing ``*``; it is a card name when it matches
    :data:`CARD_NAME` (other first fields are kept so that pyNastran's complaints can be located).
    """
    s = line.split("$", 1)[0].rstrip("\r\n")
    if not s.strip() or s[0] in " \t+*,":
        return None
    if "," in s[:10]:
        fields = [f.strip() for f in s.split(",")]
    else:
        s = s.expandtabs(8)
        head = s[:8].strip()
        w = 16 if head.endswith("*") else 8
        fields = [head] + [s[8 + i * w: 8 + (i + 1) * w].strip() for i in range(2)]
    name = fields[0].upper().rstrip("*").strip()
    if not name:
        return None
    return name, fields[1] if len(fields) > 1 else ""


def _decode(data: bytes, path: Path, parent: tuple[str, int] | None) -> str:
    src, line = (parent if parent else (str(path), None))
    if b"\x00" in data:
        what = f"INCLUDEd file {path} is binary" if parent else "binary file"
        raise InputError(f"{what}, not a Nastran deck (NUL bytes)", source=src, line=line)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        log.info("%s: not UTF-8; read as Latin-1", path)
        return data.decode("latin-1")


def _include_name(lines: list[str], i: int) -> tuple[str, int]:
    """File name of the INCLUDE statement starting at line i, and the index after it."""
    first = lines[i].split("$", 1)[0].strip()
    parts = [first[7:].strip()]
    j = i + 1
    if parts[0].count("'") == 1:  # a quoted name continued on the next lines
        while j < len(lines):
            nxt = lines[j].split("$", 1)[0].strip()
            parts.append(nxt)
            j += 1
            if nxt.endswith("'"):
                break
    name = "".join(parts).strip().strip("'\"").strip()
    return name, j


def _exists(p: Path) -> bool:
    try:
        return p.exists()
    except (OSError, ValueError):  # a name too long, a NUL: not a file there
        return False


def _resolve(name: str, including: Path, main_dir: Path) -> tuple[Path | None, list[Path]]:
    p = Path(name)
    if p.is_absolute():
        return (p if _exists(p) else None), [p]
    here = Path(os.path.abspath(including)).parent
    tried = [here / p]
    if main_dir != here:
        tried.append(main_dir / p)
    for t in tried:
        if _exists(t):
            return t, tried
    return None, tried


def read_deck_text(path) -> DeckText:
    """Read a deck and its INCLUDEs into one text pyNastran can parse safely.

    Parameters
    ----------
    path : path-like
        The main deck.

    Returns
    -------
    DeckText

    Raises
    ------
    InputError
        A missing or unreadable file (the INCLUDE statement's file and line when INCLUDEd),
        an INCLUDE cycle, a binary file, a BEGIN other than BEGIN BULK (superelements, auxiliary
        models: pyNastran would read their decks with its defaults, equations compiled).
    """
    main = Path(path)
    if not main.is_file():
        raise InputError("file does not exist", source=str(main))
    main_dir = Path(os.path.abspath(main)).parent
    files: list[Path] = []
    out: list[str] = []
    origin: list[tuple[int, int]] = []
    directives: list[tuple[int, int]] = []
    cards: list[Card] = []

    def add_file(p: Path, stack: tuple, parent: tuple[str, int] | None) -> None:
        try:
            real = p.resolve()
        except (OSError, RuntimeError):
            real = p
        if real in stack:
            raise InputError(f"INCLUDE cycle: {p} includes itself (directly or not)", source=parent[0],
                             line=parent[1])
        if len(stack) > MAX_INCLUDE_DEPTH:
            raise InputError(f"INCLUDEs nested deeper than {MAX_INCLUDE_DEPTH}", source=parent[0], line=parent[1])
        if not p.is_file():
            raise InputError(f"INCLUDE {p}: not a regular file", source=parent[0], line=parent[1])
        try:
            data = p.read_bytes()
        except OSError as exc:
            src, ln = parent if parent else (str(p), None)
            raise InputError(f"cannot read {p}: {exc.strerror or type(exc).__name__}", source=src, line=ln) from None
        k = len(files)
        files.append(p)
        lines = _decode(data, p, parent).splitlines()
        i = 0
        while i < len(lines):
            ln = lines[i]
            if ln.rstrip("\r\n\t").upper().startswith("INCLUDE"):
                name, j = _include_name(lines, i)
                if not name:
                    raise InputError("INCLUDE without a file name", source=str(p), line=i + 1)
                target, tried = _resolve(name, p, main_dir)
                if target is None:
                    where = " or ".join(str(t) for t in tried)
                    where = f" ({where})" if len(where) <= 160 else ""
                    raise InputError(f"INCLUDE {shown(name, 60)}: file not found{where}", source=str(p), line=i + 1)
                for m in range(i, j):
                    out.append("$")
                    origin.append((k, m + 1))
                add_file(target, stack + (real,), (str(p), i + 1))
                i = j
                continue
            if is_directive(ln):
                directives.append((k, i + 1))
                ln = ln[: ln.find("$")] + "$"
            words = ln.split("$", 1)[0].upper().split()
            if words[:1] == ["BEGIN"] and words != ["BEGIN", "BULK"]:
                what = " ".join(words)[:24]
                raise InputError(f"'{what}': only BEGIN BULK is read (superelements and auxiliary models are not "
                                 "supported)", source=str(p), line=i + 1)
            start = card_start(ln)
            if start is not None:
                cards.append(Card(start[0], start[1], k, i + 1))
            out.append(ln)
            origin.append((k, i + 1))
            i += 1

    add_file(main, (), None)
    for f, n in directives:
        log.warning("%s, line %d: pyNastran comment directive ignored (a deck never runs code or changes "
                    "how it is read)", files[f], n)
    return DeckText("\n".join(out) + "\n", origin, tuple(files), tuple(cards), tuple(directives))
