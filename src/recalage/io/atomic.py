"""Atomic output: write to a temporary file in the target's directory, then ``os.replace``.

A reader never sees a half-written output, and an interrupted run leaves the previous file intact.
Inputs are never opened for writing anywhere in :mod:`recalage.io`.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path
from typing import IO, Iterator


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str | None = None) -> Iterator[Path]:
    """A temporary path next to ``path``; on success it replaces ``path`` atomically.

    Use it with writers that take a file name (pyuff, meshio, scipy). The temporary file keeps
    the target's suffix (or ``suffix``) so that format detection by extension still works.

    Parameters
    ----------
    path : path-like
        Final file name; its directory must exist.
    suffix : str, optional
        Suffix of the temporary file (default: the suffix of ``path``).

    Yields
    ------
    Path
        The temporary file to write.
    """
    target = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=target.suffix if suffix is None else suffix,
                               dir=target.parent if str(target.parent) else ".")
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        os.replace(tmp_path, target)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp_path.unlink()
        raise


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "w", encoding: str | None = "utf-8",
                newline: str | None = None) -> Iterator[IO]:
    """Open a temporary file for writing; it replaces ``path`` when the block succeeds.

    Parameters
    ----------
    path : path-like
    mode : {"w", "wb"}
    encoding : str, optional
        Text encoding (ignored in binary mode).
    newline : str, optional
        As for :func:`open`.
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_open writes only ('w' or 'wb'), not {mode!r}")
    with atomic_path(path) as tmp:
        if "b" in mode:
            f = open(tmp, mode)
        else:
            f = open(tmp, mode, encoding=encoding, newline=newline)
        with f:
            yield f
            f.flush()
            os.fsync(f.fileno())


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Write a text file atomically; returns its path."""
    with atomic_open(path, "w") as f:
        f.write(text)
    return Path(path)


def write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write a binary file atomically; returns its path."""
    with atomic_open(path, "wb") as f:
        f.write(data)
    return Path(path)
