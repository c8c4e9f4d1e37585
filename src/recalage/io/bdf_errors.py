"""One-line errors for a Nastran deck: the file (the INCLUDEd one), the line, the card, what was expected.

pyNastran's exceptions are turned into :class:`~recalage.errors.InputError` here: the card is found
from the line pyNastran was parsing, from the card object whose method raised, or from the card
printed in pyNastran's message; its file and line come from the deck's pre-scan
(:class:`recalage.io.bdf_text.DeckText`). The reason is pyNastran's first line when it says what
was expected (``"x3 = 'abc' (field #7) on card must be a float or blank"``), shortened; raw Python
texts (KeyError, IndexError, "list index out of range", ...) are replaced by what was expected.
Nothing of a card's content is echoed beyond the offending token.
"""

from __future__ import annotations

import contextlib
import re

import numpy as np

from ..errors import InputError

MAX_REASON = 110
RAW_TYPES = (KeyError, IndexError, AttributeError, TypeError, AssertionError, ZeroDivisionError, RecursionError,
             UnicodeError, OverflowError)
RAW_TEXT = ("index out of range", "keyerror", "traceback", "not enough values to unpack", "too many values",
            "object has no attribute", "unsupported operand", "not subscriptable", "nonetype", "could not convert",
            "invalid literal", "object is not", "argument must be", "is not defined.; ", "self.")
EXPECTED = {
    "parse": "a field is missing or malformed (see the card's format in the Nastran QRG)",
    "validate": "a value is out of range or inconsistent with the card's other fields",
    "xref": "it refers to a grid, property, material or coordinate system that is not defined",
}


class CardFault(Exception):
    """pyNastran failed while parsing one card (the line of the merged text is known)."""

    def __init__(self, name, iline, exc):
        super().__init__(str(exc))
        self.name, self.iline, self.exc = name, iline, exc


def _short(text: str) -> str:
    text = " ".join(text.split())
    if len(text) > MAX_REASON:
        text = text[: MAX_REASON - 3].rstrip() + "..."
    return text


def reason(exc: BaseException, expected: str) -> str:
    """A short one-line reason (no raw Python text, no card dump)."""
    full = str(exc)
    if isinstance(exc, KeyError) and exc.args:
        full = str(exc.args[0])
    xref = xref_reason(full)
    if xref:
        return xref
    if "old_" in full and "new_" in full:
        return "an earlier card has the same id with other values (duplicate id)"
    if "characters long" in full:
        return "a field is longer than 16 characters"
    if isinstance(exc, RAW_TYPES):
        return expected
    first = full.strip().splitlines()[0] if full.strip() else ""
    for cut in ("; allowed", " allowed", "card=", "card = ", "fields=", "; card", "Allowed", "...", "rawValue"):
        k = first.find(cut)
        if k > 0:
            first = first[:k]
    first = re.sub(r"(['\"])([^'\"]{17,})\1", lambda m: m.group(1) + m.group(2)[:16] + "..." + m.group(1), first)
    first = first.strip(" ;:,.")
    low = first.lower()
    if not first or any(r in low for r in RAW_TEXT):
        return expected
    return _short(first)


def xref_reason(text: str) -> str | None:
    """What a pyNastran cross-reference message says is missing, in recalage's words."""
    m = re.search(r"nids?=\[?([-\d ,]+)\]? (?:is|are) not a GRID", text)
    if m:
        ids = ", ".join(m.group(1).replace(",", " ").split())
        return f"grid {ids} is not defined (expected a GRID)"
    m = re.search(r"\b(pid|mid|cid|nid|eid|sid)=(-?\d+) (?:not found|is not|was not)", text, re.IGNORECASE)
    if m:
        what = {"pid": "property", "mid": "material", "cid": "coordinate system", "nid": "grid",
                "eid": "element", "sid": "set"}[m.group(1).lower()]
        return f"{what} {m.group(2)} is not defined"
    m = re.search(r"\b(Coord|CORD\w*|Property|Material|Node|Element)\s*(?:id)?=?\s*(-?\d+) "
                  r"(?:not found|is not|does not)", text, re.IGNORECASE)
    if m:
        return f"{m.group(1).lower()} {m.group(2)} is not defined"
    return None


def card_in_traceback(tb):
    """The innermost pyNastran card object whose method raised, or None."""
    card = None
    while tb is not None:
        obj = tb.tb_frame.f_locals.get("self")
        if obj is not None and type(obj).__module__.startswith("pyNastran.bdf.cards") and \
                isinstance(getattr(obj, "type", None), str):
            card = obj
        tb = tb.tb_next
    return card


def card_being_parsed(tb):
    """(card name, merged line) of the card pyNastran's card loop was on when it raised, or None."""
    found = None
    while tb is not None:
        f = tb.tb_frame
        if f.f_code.co_name == "_parse_cards_list":
            c = f.f_locals.get("card")
            with contextlib.suppress(Exception):
                found = (c[0], int(c[3][1]))
        tb = tb.tb_next
    return found


def card_id(card):
    """The id (first field) of a pyNastran card object, or None."""
    with contextlib.suppress(Exception):
        v = card.raw_fields()[1]
        if isinstance(v, (int, np.integer)):
            return int(v)
    for attr in ("eid", "pid", "mid", "nid", "cid", "sid", "conid", "oid", "equation_id"):
        v = getattr(card, attr, None)
        if isinstance(v, (int, np.integer)):
            return int(v)
    return None


def located(deck, name, ident, message: str, *, iline=None, where=None) -> InputError:
    """InputError at the card's file and line (the INCLUDEd file where it is written)."""
    if where is None and iline is not None:
        where = deck.where(iline)
    if where is None and name is not None:
        where = deck.find(name, ident) if ident is not None else None
        where = where or deck.first_card(name)
    src, line = where if where else (str(deck.files[0]), None)
    if name is not None and ident is not None:
        what = f"{name} {ident}: "
    else:
        what = f"{name}: " if name else ""
    return InputError(what + message, source=src, line=line)


def _printed_card(text: str, key: str):
    """(name, id) of a card printed after ``key`` in a pyNastran message (``card=CBAR  1 ...``)."""
    m = re.search(rf"{key}\s*\n?\s*([A-Za-z][A-Za-z0-9]*\*?)[ ,\t]+(-?\d+)", text)
    return (m.group(1).upper().rstrip("*"), int(m.group(2))) if m else None


def pynastran_error(deck, exc: BaseException, stage: str) -> InputError:
    """An InputError, located in the deck, for an exception pyNastran raised at a stage."""
    expected = EXPECTED.get(stage, EXPECTED["parse"])
    if isinstance(exc, CardFault):
        inner = exc.exc
        return located(deck, exc.name, None, reason(inner, expected), iline=exc.iline)
    text = str(exc.args[0]) if isinstance(exc, KeyError) and exc.args else str(exc)
    kind = type(exc).__name__
    if kind == "DuplicateIDsError":
        card = _printed_card(text, r"new_\w+=")
        if card:
            hits = deck.find_all(*card)
            return located(deck, card[0], card[1], "an earlier card has the same id with other values (duplicate id)",
                           where=hits[1] if len(hits) > 1 else (hits[0] if hits else None))
    card = _printed_card(text, r"^card=") or _printed_card(text, r"\ncard=")
    if card is None:
        m = re.search(r"required by ([A-Z][A-Z0-9]*)[;,]?\s+\w+=(-?\d+)", text)
        card = (m.group(1), int(m.group(2))) if m else None
    if card is not None:
        return located(deck, card[0], card[1], reason(exc, EXPECTED["xref"] if stage == "xref" else expected))
    obj = card_in_traceback(exc.__traceback__)
    if obj is not None:
        return located(deck, obj.type, card_id(obj), reason(exc, expected))
    m = re.search(r"No spaces allowed in card name ['\"](.*?)['\"]?\.?(?:\n|$)|card_name='([^']*)' was misparsed", text)
    if m:
        token = (m.group(1) if m.group(1) is not None else m.group(2)).strip()
        where = (deck.first_card(token.upper()) or deck.line_matching(rf"^\s*{re.escape(token)}\s*(,|$|\s)")) \
            if token else None
        return _at(deck, where, f"'{token[:8]}' is not a card name (a card starts with its name in columns 1-8, "
                                "a continuation with '+', '*' or a blank)")
    parsing = card_being_parsed(exc.__traceback__)
    if parsing is not None:
        name, iline = parsing
        name = name if isinstance(name, str) and re.fullmatch(r"[A-Z][A-Z0-9]{0,7}", name.upper()) else None
        return located(deck, name, None, reason(exc, expected), iline=iline)
    if kind == "MissingDeckSections" or "not a valid" in text:
        return _missing_sections(deck)
    if kind == "SuperelementFlagError":
        hits = [k for k, ln in enumerate(deck.text.splitlines()) if re.match(r"\s*BEGIN\s+BULK", ln, re.I)]
        return _at(deck, deck.where(hits[-1]) if hits else None,
                   "a second BEGIN BULK (superelements are not supported); expected one BEGIN BULK")
    text_line = line_in_traceback(exc.__traceback__)
    if text_line is not None:
        where = deck.line_equal(text_line)
        if where is not None:
            if any(f.startswith("pyNastran.bdf.case_control") or ".subcase" in f for f in _modules(exc.__traceback__)):
                return _at(deck, where, "case control: expected 'KEYWORD = value' (e.g. SPC = 1, METHOD = 1)")
            return _at(deck, where, f"{reason(exc, 'cannot read this line')}; expected a Nastran deck line")
    return InputError(f"cannot read the deck ({reason(exc, 'malformed deck structure')}); expected a Nastran deck",
                      source=str(deck.files[0]))


def _at(deck, where, message: str) -> InputError:
    if where is None:
        return InputError(message, source=str(deck.files[0]))
    return InputError(message, source=where[0], line=where[1])


def _modules(tb) -> list[str]:
    out = []
    while tb is not None:
        out.append(str(tb.tb_frame.f_globals.get("__name__", "")))
        tb = tb.tb_next
    return out


def line_in_traceback(tb) -> str | None:
    """The deck line (text) the innermost pyNastran frame was working on, or None."""
    found = None
    while tb is not None:
        f = tb.tb_frame
        if str(f.f_globals.get("__name__", "")).startswith("pyNastran"):
            for name in ("line", "line_upper", "text"):
                v = f.f_locals.get(name)
                if isinstance(v, str) and v.strip():
                    found = v
                    break
        tb = tb.tb_next
    return found


def _missing_sections(deck) -> InputError:
    """Which of CEND / BEGIN BULK is missing, at the line that needs it."""
    sol = deck.line_matching(r"^\s*SOL\b")
    cend = deck.line_matching(r"^\s*CEND\s*$")
    bulk = deck.line_matching(r"^\s*BEGIN\s+BULK")
    if sol and not cend:
        return _at(deck, sol, "an executive control deck (SOL) with no CEND line after it; expected CEND, "
                              "case control, BEGIN BULK")
    if cend and not bulk:
        return _at(deck, cend, "CEND with no BEGIN BULK line after it; expected BEGIN BULK before the bulk data")
    return InputError("not a complete deck: expected executive control, CEND, case control, BEGIN BULK and "
                      "bulk data (or bulk data alone)", source=str(deck.files[0]))


CARD_REF = re.compile(r"\b([A-Z][A-Z0-9]{1,7})\b[^0-9\n]{0,24}?(-?\d+)")


def relocate(exc: InputError, deck) -> InputError:
    """recalage's own error about a card of the deck, moved to the card's file and line."""
    main = str(deck.files[0])
    msg = str(exc)
    if exc.line is not None:
        return exc
    body = msg
    for prefix in (f"{main}: ",):
        if body.startswith(prefix):
            body = body[len(prefix):]
    if exc.source not in (None, main) and exc.source != main:
        return exc
    for m in CARD_REF.finditer(body):
        name, ident = m.group(1), m.group(2)
        if name == "SPC" and "SPC =" in body:
            continue
        hit = deck.find(name, ident)
        if hit:
            return InputError(body, source=hit[0], line=hit[1])
    m = re.search(r"\bSPC = (\d+)", body)
    if m:
        hit = deck.line_matching(rf"^\s*SPC\s*=\s*{m.group(1)}\b")
        if hit:
            return InputError(body, source=hit[0], line=hit[1])
    if exc.source is None and msg.startswith(f"{main}: "):
        return InputError(body, source=main)
    return exc


def unsupported_cards(deck, bad: dict, known=None) -> InputError:
    """Cards that would change the mechanics: named with their count and where the first one is.

    ``known`` (the Nastran card names pyNastran knows; default: every name) decides what is
    echoed: up to three known cards are named, but of the names that are no Nastran card (the
    first field of a line of some other file, ``root:x:0:0`` or a user name) only the first is,
    the others are counted: a message never lists the lines of a file.
    """
    names = sorted(k for k in bad if known is None or k in known)
    junk = sorted((k for k in bad if k not in names), key=lambda k: deck.first_card(k) or ("", 0))
    first = deck.first_card((names or junk)[0])  # the message's file and line: the first card named
    parts = [f"{k} ({bad[k]})" for k in names[:3]]
    more = f" and {len(names) - 3} other(s)" if len(names) > 3 else ""
    text = ""
    if names:
        text = f"unsupported card {', '.join(parts)}{more}: it would change the model (cards read: docs/inputs.md, 'Cards')"
    if junk:
        k = junk[0]
        tok = k if re.fullmatch(r"[A-Z][A-Z0-9]{0,7}", k) else repr(k[:8])
        n_more = sum(bad[j] for j in junk) - 1
        rest = f" and {n_more} more line(s) that are not Nastran cards (is it a deck?)" if n_more else ""
        text = (f"{text}; {tok} ({bad[k]}) is not a Nastran card{rest}" if text else
                f"unsupported card {tok} ({bad[k]}): not a Nastran card{rest}")
    return InputError(text, source=first[0] if first else str(deck.files[0]),
                      line=first[1] if first else None)
