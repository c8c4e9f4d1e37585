"""The command line's one progress adapter: library callbacks -> a bar on a terminal, lines otherwise.

On a terminal (stderr is a TTY) the per-mode (on FRF data, per-frequency-line) solves and the
correction's evaluations are tqdm bars and the step lines are written above them; otherwise each
step is one plain line and the counters give at most one line every ``interval`` seconds (and
their last one); with ``quiet`` nothing at all.
"""

from __future__ import annotations

import sys
import time

from ..progress import ProgressHooks, counter_text, evaluation_text


class TerminalProgress:
    """Shows :class:`recalage.progress.ProgressHooks` events on ``stream``.

    Parameters
    ----------
    quiet : bool
        Show nothing.
    stream : file, optional
        Default stderr.
    tty : bool, optional
        Force bar (True) or plain-line (False) mode (default: ``stream.isatty()``).
    interval : float
        Minimum seconds between two plain counter lines.
    """

    def __init__(self, quiet: bool = False, stream=None, tty: bool | None = None, interval: float = 5.0):
        self.quiet = quiet
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(tty if tty is not None else getattr(self.stream, "isatty", lambda: False)())
        self.interval = interval
        self._bar = None
        self._bar_kind = None
        self._last: dict = {}

    # ------------------------------------------------------------------ hooks
    def hooks(self) -> ProgressHooks | None:
        """The callbacks to hand to the library (None when quiet)."""
        if self.quiet:
            return None
        return ProgressHooks(step=self.step, modes=self.modes, evaluation=self.evaluation,
                             frequencies=self.frequencies)

    def step(self, text: str) -> None:
        if self.quiet:
            return
        if self.tty and self._bar is not None:
            self._close()
        self.stream.write(text + "\n")
        self.stream.flush()
        self._last.clear()  # the next counters' first lines show

    def modes(self, done: int, total: int) -> None:
        if self.quiet or (self.tty and self._bar_kind == "evaluation"):
            return  # within a correction the evaluation bar is the one that moves
        self._count("modes", "per-mode solves", done, total, counter_text("modes", done, total))

    def frequencies(self, done: int, total: int) -> None:
        """The frequency-line solves of one evaluation on FRF data."""
        if self.quiet or (self.tty and self._bar_kind == "evaluation"):
            return
        self._count("frequencies", "frequency lines", done, total, counter_text("frequencies", done, total))

    def evaluation(self, n: int, J: float, best_xi_T: float) -> None:
        if self.quiet:
            return
        text = evaluation_text(n, J, best_xi_T)
        if self.tty:
            bar = self._open("evaluation", "correction", None)
            bar.n = n
            bar.set_postfix_str(f"J = {J:.4g}, best ξ_T = {best_xi_T:.3f} %", refresh=False)
            bar.refresh()
        else:
            self._plain("evaluation", text, final=False)

    # ------------------------------------------------------------------ internals
    def _open(self, kind: str, desc: str, total):
        if self._bar is None or self._bar_kind != kind or (total is not None and self._bar.total != total):
            self._close()
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc=desc, file=self.stream, leave=False, dynamic_ncols=True,
                             unit={"evaluation": "eval", "frequencies": "line"}.get(kind, "mode"))
            self._bar_kind = kind
        return self._bar

    def _count(self, kind: str, desc: str, done: int, total: int, text: str) -> None:
        if self.tty:
            bar = self._open(kind, desc, total)
            if done < bar.n:
                bar.reset(total=total)
            bar.update(done - bar.n)
            if done >= total:
                self._close()
        else:
            self._plain(kind, text, final=False)  # one evaluation's modes: rate-limited lines only

    def _plain(self, kind: str, text: str, final: bool) -> None:
        now = time.monotonic()
        if final or now - self._last.get(kind, float("-inf")) >= self.interval:
            self._last[kind] = now
            self.stream.write(text + "\n")
            self.stream.flush()

    def _close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
            self._bar_kind = None

    def close(self) -> None:
        """Close an open bar."""
        self._close()
