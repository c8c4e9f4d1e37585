"""Progress hooks of long work (numerics call them; they never print).

The library reports progress through plain callbacks: ``step(text)`` for one line per step (the
basis built, an iteration started, a channel corrected), ``modes(done, total)`` as the per-mode
solves of one evaluation finish, ``frequencies(done, total)`` as the frequency-line solves of one
evaluation on FRF data finish, ``evaluation(n, J, best_xi_T)`` after each cost evaluation of a
correction. :class:`ProgressHooks` carries them, and every ``progress`` argument takes one (each
function calls the hook it has use for); a bare callable is the one hook that function calls:
``step`` for the loop and the basis, the solves counter for a CRE problem, ``evaluation`` for a
correction.
Showing them (a bar on a terminal, plain lines in a log) is the command line's job
(:mod:`recalage.cli.progress`).

>>> lines = []
>>> h = ProgressHooks.of(lines.append)
>>> h.say("basis built"); h.on_evaluation(3, 0.1, 0.5); lines
['basis built']
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable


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
    def of(cls, progress) -> "ProgressHooks":
        """``progress`` as hooks: None, a callable (the step lines) or ProgressHooks."""
        if progress is None:
            return cls()
        if isinstance(progress, cls):
            return progress
        if callable(progress):
            return cls(step=progress)
        raise TypeError(f"progress must be a callable or ProgressHooks, not {type(progress).__name__}")

    def say(self, text: str) -> None:
        if self.step is not None:
            self.step(text)

    def on_evaluation(self, n: int, J: float, best_xi_T: float) -> None:
        if self.evaluation is not None:
            self.evaluation(n, J, best_xi_T)


def modes_hook(progress, data=None) -> Callable[[int, int], None] | None:
    """The per-solve callback of a ``progress`` argument: ProgressHooks' counter of the solves of
    ``data`` (:meth:`ProgressHooks.solves`: per mode, or per frequency line), or the callable
    ``progress(done, total)`` itself (:class:`recalage.cre.CREProblem` and its kin)."""
    if isinstance(progress, ProgressHooks):
        return progress.modes if data is None else progress.solves(data)
    return progress


def evaluation_hook(progress) -> Callable[[int, float, float], None] | None:
    """The per-evaluation callback of a ``progress`` argument: ProgressHooks' ``evaluation``, or the
    callable ``progress(n, J, best_xi_T)`` itself (:func:`recalage.updating.correct.correct`)."""
    return progress.evaluation if isinstance(progress, ProgressHooks) else progress
