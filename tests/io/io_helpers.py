"""Shared helpers of the tests/io suite."""

from __future__ import annotations

from pathlib import Path

DATA = Path(__file__).resolve().parents[1] / "data"


def write_deck(directory: Path, lines: list[str], name: str = "deck.bdf") -> Path:
    """A bulk-data-only deck (free field) in ``directory``."""
    p = directory / name
    p.write_text("\n".join(["BEGIN BULK", *lines, "ENDDATA"]) + "\n")
    return p
