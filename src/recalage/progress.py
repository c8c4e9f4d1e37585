"""Progress of long work: one ``progress`` argument everywhere (numerics call it; they never print).

Every function of the library that reports progress takes the same ``progress`` argument:

- None: nothing is reported;
- a :class:`ProgressHooks`: its callbacks receive the events structured, ``step(text)`` one line
  per step (the basis built, an iteration started, a channel corrected), ``modes(done, total)`` as
  the per-mode solves of one evaluation finish, ``frequencies(done, total)`` as the
  frequency-line solves of one evaluation on FRF data finish, ``evaluation(n, J, best_xi_T)``
  after each cost evaluation of a correction (each function calls the hooks it has use for);
- a callable ``progress(text)``: every event as one line of text (:meth:`ProgressHooks.lines`:
  the step lines as they are, the counters and evaluations as the command line prints them when
  not on a terminal, at most one line every 5 s of each).

Showing them (a bar on a terminal, plain lines in a log) is the command line's job
(:mod:`recalage.cli.progress`), with the texts of :func:`counter_text` and :func:`evaluation_text`.

>>> lines = []
>>> h = ProgressHooks.of(lines.append)
>>> h.say("basis built"); h.on_evaluation(3, 0.1, 0.5); h.solves(object())(2, 4); lines
['basis built', 'correction: 3 evaluations, J = 0.1, best xi_T = 0.500 %', 'per-mode solves: 2/4']
"""

from __future__ import annotations

import inspect
import time
import warnings
from dataclasses import dataclass, field
from typing import Callable, Union

#: what the counters count, in their text lines
COUNTERS = {"modes": "per-mode solves", "frequencies": "frequency lines"}


def counter_text(kind: str, done: int, total: int) -> str:
    """The line of a counter event: ``counter_text("modes", 3, 10)`` -> ``'per-mode solves: 3/10'``."""
    return f"{COUNTERS[kind]}: {done}/{total}"


def evaluation_text(n: int, J: float, best_xi_T: float) -> str:
    """The line of a correction's evaluation (J and the best xi_T so far [%])."""
    return f"correction: {n} evaluations, J = {J:.4g}, best xi_T = {best_xi_T:.3f} %"


@dataclass(frozen=True)
class _Lines:
    """Every event as a text line to ``write``; the counters and evaluations at most one line per
    ``interval`` seconds each (the first always), as the command line's plain lines (picklable)."""

    write: Callable[[str], None]
    interval: float = 5.0
    _last: dict = field(default_factory=dict, compare=False, repr=False)

    def step(self, text: str) -> None:
        self.write(text)
        self._last.clear()  # the next counters' first lines show

    def _rate_limited(self, kind: str, text: str) -> None:
        now = time.monotonic()
        if now - self._last.get(kind, float("-inf")) >= self.interval:
            self._last[kind] = now
            self.write(text)

    def modes(self, done: int, total: int) -> None:
        self._rate_limited("modes", counter_text("modes", done, total))

    def frequencies(self, done: int, total: int) -> None:
        self._rate_limited("frequencies", counter_text("frequencies", done, total))

    def evaluation(self, n: int, J: float, best_xi_T: float) -> None:
        self._rate_limited("evaluation", evaluation_text(n, J, best_xi_T))


#: the former meaning of a bare callable, by the hook it was (deprecated): its positional arity
_LEGACY_ARITY = {"modes": 2, "evaluation": 3}


def _positional_arity(fn) -> int | None:
    """How many positional arguments ``fn`` requires (None: it takes any number, or is not inspectable)."""
    try:
        params = inspect.signature(fn).parameters.values()
    except (TypeError, ValueError):
        return None
    if any(p.kind is p.VAR_POSITIONAL for p in params):
        return None
    return sum(1 for p in params if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD) and p.default is p.empty)


@dataclass(frozen=True)
class ProgressHooks:
    """Optional callbacks for the steps, the per-mode (or per-frequency) solves and the correction evaluations."""

    step: Callable[[str], None] | None = None
    modes: Callable[[int, int], None] | None = None
    evaluation: Callable[[int, float, float], None] | None = None
    frequencies: Callable[[int, int], None] | None = None

    def solves(self, data) -> Callable[[int, int], None] | None:
        """The counter of one evaluation's independent solves for ``data``: ``frequencies`` for FRF
        data (one solve per frequency line; ``modes`` when no ``frequencies`` hook is given), ``modes``
        for modal data.

        >>> h = ProgressHooks(modes=print, frequencies=len)
        >>> h.solves(object()) is print
        True
        """
        if hasattr(data, "n_excitations") and self.frequencies is not None:
            return self.frequencies
        return self.modes

    @classmethod
    def lines(cls, write: Callable[[str], None], interval: float = 5.0) -> "ProgressHooks":
        """Every event as one line of text to ``write`` (what a bare callable ``progress`` means): the
        steps as they come, the counters and evaluations at most one line per ``interval`` seconds each."""
        t = _Lines(write, interval)
        return cls(step=t.step, modes=t.modes, evaluation=t.evaluation, frequencies=t.frequencies)

    @classmethod
    def of(cls, progress, *, legacy: str | None = None) -> "ProgressHooks":
        """A ``progress`` argument as hooks: None, ProgressHooks, or a callable ``progress(text)``.

        ``legacy`` names the hook a bare callable used to be in the calling function (``"modes"``:
        ``progress(done, total)`` of CREProblem, ForcedCREProblem and direct_response;
        ``"evaluation"``: ``progress(n, J, best_xi_T)`` of correct): a callable that requires that
        many positional arguments is still taken as that hook, with a DeprecationWarning.
        """
        if progress is None:
            return cls()
        if isinstance(progress, cls):
            return progress
        if not callable(progress):
            raise TypeError(f"progress must be a callable or ProgressHooks, not {type(progress).__name__}")
        if legacy is not None and _positional_arity(progress) == _LEGACY_ARITY[legacy]:
            warnings.warn(f"a progress callable taking {_LEGACY_ARITY[legacy]} arguments is deprecated: give "
                          f"ProgressHooks({legacy}=...); a bare callable is progress(text) everywhere",
                          DeprecationWarning, stacklevel=3)
            return cls(**{legacy: progress})
        return cls.lines(progress)

    def say(self, text: str) -> None:
        if self.step is not None:
            self.step(text)

    def on_evaluation(self, n: int, J: float, best_xi_T: float) -> None:
        if self.evaluation is not None:
            self.evaluation(n, J, best_xi_T)


#: the type of every ``progress`` argument
Progress = Union[ProgressHooks, Callable[[str], None], None]
