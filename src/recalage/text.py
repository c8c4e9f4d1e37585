"""Plain-text tables: the one formatter of every table recalage prints (correlation, CRE, updating)."""

from __future__ import annotations

from typing import Sequence


def text_table(header: Sequence[str], rows: Sequence[Sequence[str]], title: str | None = None) -> str:
    """Right-aligned columns separated by two spaces, with a rule under the header.

    Parameters
    ----------
    header : sequence of str, length n_col
    rows : sequence of sequences of str, each of length n_col
    title : str, optional
        A line printed above the table.

    Returns
    -------
    str
        The table, lines separated by newlines, no trailing newline.
    """
    cols = [list(header)] + [list(r) for r in rows]
    width = [max(len(c[j]) for c in cols) for j in range(len(header))]
    lines = [] if title is None else [title]
    lines.append("  ".join(h.rjust(w) for h, w in zip(header, width)))
    lines.append("  ".join("-" * w for w in width))
    for r in rows:
        lines.append("  ".join(str(v).rjust(w) for v, w in zip(r, width)))
    return "\n".join(lines)
