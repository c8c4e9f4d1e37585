"""Exceptions raised by recalage for bad input, with the item they concern."""

from __future__ import annotations


class RecalageError(Exception):
    """Base class of every error that recalage raises on purpose."""


class InputError(RecalageError, ValueError):
    """Bad user input: a malformed file, an unknown node, NaN, a wrong shape.

    The message names the file and line, the key, or the array concerned.
    """

    def __init__(self, message: str, *, source: str | None = None, line: int | None = None):
        where = ""
        if source is not None:
            where = f"{source}"
            if line is not None:
                where += f", line {line}"
            where += ": "
        super().__init__(where + message)
        self.source = source
        self.line = line


def shown(value, n: int = 40) -> str:
    """``repr(value)`` for a message, cut to ``n`` characters (``'abc...'``): a message stays one short line.

    >>> shown("x" * 100, 10)
    "'xxxxxxxx...'"
    """
    r = repr(value)
    return r if len(r) <= n else r[:n - 1] + ("...'" if r[:1] in "'\"" else "...")


class ModelError(RecalageError, ValueError):
    """A model that cannot be analysed: singular, unconstrained DOF, inconsistent pieces."""


class MissingDependencyError(RecalageError, ImportError):
    """An optional package is needed for the requested feature."""

    def __init__(self, package: str, feature: str, extra: str | None = None):
        hint = f"pip install '{package}'" if extra is None else f"pip install 'recalage[{extra}]'"
        super().__init__(f"{feature} needs the optional package '{package}': {hint}")


def check_array(name: str, a, shape: tuple, dtype_kind: str | None = None, finite: bool = True):
    """Validate an array's shape (None = any size) and finiteness; return it as ndarray.

    Parameters
    ----------
    name : str
        Name used in the error message.
    a : array_like
    shape : tuple of int or None
        Expected shape, ``None`` for a free dimension.
    dtype_kind : str, optional
        Allowed numpy kinds, e.g. ``"fc"`` for real or complex, ``"iu"`` for integers.
    finite : bool
        Reject NaN and infinities.
    """
    import numpy as np

    arr = np.asarray(a)
    if arr.ndim != len(shape) or any(s is not None and s != d for s, d in zip(shape, arr.shape)):
        want = "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"
        raise InputError(f"array '{name}' has shape {arr.shape}, expected {want}")
    if dtype_kind is not None and arr.dtype.kind not in dtype_kind:
        if dtype_kind == "iu" and arr.dtype.kind == "f" and arr.size and np.all(arr == np.round(arr)):
            arr = arr.astype(np.int64)
        elif not (arr.size == 0):
            raise InputError(f"array '{name}' has dtype {arr.dtype}, expected kind '{dtype_kind}'")
    if finite and arr.dtype.kind in "fc" and arr.size and not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise InputError(f"array '{name}' has a non-finite value at index {tuple(int(i) for i in bad)}")
    return arr


def check_number(name: str, value, lo: float | None = None, hi: float | None = None, *,
                 lo_open: bool = False, hi_open: bool = False, integer: bool = False, why: str = ""):
    """Validate a scalar setting: a finite (integer) number in [lo, hi] (open ends as asked).

    Raises InputError ``setting 'name' must be ...`` naming the setting; returns the value.

    >>> check_number("r", 0.5, 0.0, 1.0, lo_open=True, hi_open=True)
    0.5
    """
    import math
    import numbers

    kind = "an integer" if integer else "a number"
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or (
            integer and not isinstance(value, numbers.Integral)):
        raise InputError(f"setting '{name}' must be {kind}, got {value!r}")
    if not math.isfinite(float(value)):
        raise InputError(f"setting '{name}' must be a finite number, got {value}")
    below = lo is not None and (value <= lo if lo_open else value < lo)
    above = hi is not None and (value >= hi if hi_open else value > hi)
    if below or above:
        if lo is not None and hi is not None:
            rng = f"in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
        elif lo is not None:
            rng = f"{'>' if lo_open else '>='} {lo:g}"
        else:
            rng = f"{'<' if hi_open else '<='} {hi:g}"
        raise InputError(f"setting '{name}' must be {rng}, got {value:g}" + (f" ({why})" if why else ""))
    return value
