"""The command line's progress adapter: bars on a terminal, plain lines otherwise, nothing when quiet."""

import io

from recalage.cli import main
from recalage.cli.progress import TerminalProgress
from recalage.progress import ProgressHooks


def _feed(p: TerminalProgress):
    h = p.hooks()
    if h is None:
        return
    h.say("basis: 40 vectors")
    for n in range(1, 4):
        h.on_evaluation(n, 1.0 / n, 0.5 / n)
    for j in range(1, 6):
        h.modes(j, 5)
    h.say("iteration 1: xi_T = 0.1 %")
    p.close()


def test_plain_lines_when_not_a_terminal():
    s = io.StringIO()
    _feed(TerminalProgress(stream=s, tty=False, interval=0.0))
    lines = s.getvalue().splitlines()
    assert lines[0] == "basis: 40 vectors" and lines[-1] == "iteration 1: xi_T = 0.1 %"
    assert "correction: 3 evaluations, J = 0.3333, best xi_T = 0.167 %" in lines
    assert "per-mode solves: 5/5" in lines
    assert not any("\r" in l or "\x1b" in l for l in lines)


def test_plain_counter_lines_are_rate_limited():
    s = io.StringIO()
    _feed(TerminalProgress(stream=s, tty=False, interval=3600.0))
    lines = s.getvalue().splitlines()
    assert lines[0] == "basis: 40 vectors" and lines[-1] == "iteration 1: xi_T = 0.1 %"
    assert len(lines) == 4  # the two steps and the first line of each counter


def test_bar_on_a_terminal():
    s = io.StringIO()
    _feed(TerminalProgress(stream=s, tty=True))
    out = s.getvalue()
    assert "basis: 40 vectors\n" in out and "iteration 1: xi_T = 0.1 %\n" in out
    assert "\r" in out and "correction" in out and "best ξ_T = 0.167 %" in out


def test_quiet_shows_nothing(capsys):
    s = io.StringIO()
    p = TerminalProgress(quiet=True, stream=s)
    assert p.hooks() is None
    p.step("x")
    assert s.getvalue() == ""
    assert main(["demo", "beam", "--quiet"]) == 0
    assert capsys.readouterr().err == ""


def test_run_reports_steps_and_correction_evaluations(capsys):
    assert main(["demo", "beam"]) == 0
    err = capsys.readouterr().err.splitlines()
    assert any(l.startswith("sensor check: gain 10 corrected") for l in err)
    assert any(l.startswith("iteration 1: selected") for l in err)
    assert any(l.startswith("correction: 1 evaluations, J = ") for l in err)  # the first always shows


def test_hooks_from_a_callable():
    """A bare callable is progress(text) everywhere: the steps as they come, the counters and the
    evaluations as the command line's plain lines, each at most once per interval."""
    got = []
    h = ProgressHooks.of(got.append)
    h.say("a")
    h.on_evaluation(1, 2.0, 3.0)
    h.on_evaluation(2, 1.0, 2.0)  # within the interval: not shown
    h.modes(1, 4)
    h.say("b")  # a step: the next counter lines show again
    h.frequencies(3, 7)
    assert got == ["a", "correction: 1 evaluations, J = 2, best xi_T = 3.000 %", "per-mode solves: 1/4", "b",
                   "frequency lines: 3/7"]
    assert ProgressHooks.of(h) is h and ProgressHooks.of(None).step is None
    every = []
    e = ProgressHooks.lines(every.append, interval=0.0)
    for j in (1, 2):
        e.modes(j, 2)
    assert every == ["per-mode solves: 1/2", "per-mode solves: 2/2"]


def test_a_callable_of_the_former_counter_signature_is_deprecated():
    """CREProblem(progress=lambda done, total: ...) and correct(progress=lambda n, J, xi: ...) still
    work as their counter and evaluation hooks, with a DeprecationWarning."""
    import pytest

    from recalage.cre import CREProblem
    from recalage.examples.registry import beam_case
    from recalage.updating.correct import correct

    ex = beam_case("paper")
    done = []
    with pytest.warns(DeprecationWarning, match="ProgressHooks"):
        p = CREProblem(ex.model, ex.data, progress=lambda d, t: done.append((d, t)))
    p.evaluate()
    assert done == [(k, ex.data.n_modes) for k in range(1, ex.data.n_modes + 1)]
    evals = []
    with pytest.warns(DeprecationWarning, match="ProgressHooks"):
        correct(CREProblem(ex.model, ex.data), ["E_7"], max_iterations=2, progress=lambda n, J, x: evals.append(n))
    assert evals == list(range(1, len(evals) + 1)) and evals


def test_a_text_callable_gets_lines_from_every_progress_argument():
    """The same callable given to CREProblem, correct, check_sensors, update and AdaptiveBasis: lines
    from each (counters, evaluations, sensor actions, steps), never a tuple."""
    from recalage.cre import CREProblem
    from recalage.examples.registry import beam_case
    from recalage.reduction import AdaptiveBasis
    from recalage.updating import UpdateSettings, update
    from recalage.updating.correct import correct
    from recalage.updating.sensors import check_sensors

    ex = beam_case("paper")
    got = []
    CREProblem(ex.model, ex.data, progress=got.append).evaluate()
    assert got == [f"per-mode solves: 1/{ex.data.n_modes}"]
    got.clear()
    correct(CREProblem(ex.model, ex.data), ["E_7"], max_iterations=2, progress=got.append)
    assert got and got[0].startswith("correction: 1 evaluations, J = ")
    got.clear()
    check_sensors(CREProblem(ex.model, ex.data), progress=got.append)
    assert any(line.startswith("sensor check: gain 10") for line in got)
    steps = []
    check_sensors(CREProblem(ex.model, ex.data), progress=ProgressHooks(step=steps.append))  # as the CLI gives it
    assert [line for line in got if line.startswith("sensor check")] == steps
    got.clear()
    update(CREProblem(ex.model, ex.data), UpdateSettings(max_iterations=1), progress=got.append)
    assert any(line.startswith("iteration 1") for line in got) and any(line.startswith("correction: ") for line in got)
    got.clear()
    AdaptiveBasis(ex.model, ex.data.sensors, n_modes=6, progress=got.append)
    assert all(isinstance(line, str) for line in got)


def test_direct_response_counts_each_frequency_as_it_completes():
    """fe.frf.direct_response reports each frequency when it is solved, not in a burst at the end."""
    import numpy as np

    from recalage.examples.registry import load_example
    from recalage.fe.frf import direct_response

    ex = load_example("beam-frf")
    m, d = ex.model, ex.data
    seen, solved = [], []
    import recalage.fe.frf as frf

    orig = frf._solve_frequency

    def spy(*a):
        solved.append(len(solved) + 1)
        return orig(*a)

    frf._solve_frequency = spy
    try:
        f = d.frequencies_hz[:5]
        direct_response(m.stiffness(), m.mass(), d.load_matrix(m.dofmap), f,
                        progress=ProgressHooks(frequencies=lambda k, n: seen.append((k, n, len(solved)))))
    finally:
        frf._solve_frequency = orig
    assert seen == [(k, 5, k) for k in range(1, 6)]  # reported right after its own solve
    assert np.all(np.isfinite(f))


def test_frf_solves_are_counted_as_frequency_lines(capsys):
    """On FRF data the independent solves are frequency lines: their counter says so."""
    from recalage.examples.registry import load_example

    s = io.StringIO()
    p = TerminalProgress(stream=s, tty=False, interval=0.0)
    h = p.hooks()
    frf = load_example("beam-frf").data
    assert h.solves(frf) == h.frequencies and h.solves(load_example("beam").data) == h.modes
    for k in range(1, frf.n_freq + 1):
        h.solves(frf)(k, frf.n_freq)
    assert f"frequency lines: {frf.n_freq}/{frf.n_freq}" in s.getvalue().splitlines()
    assert main(["sensors", "example:beam-frf"]) == 0
    err = capsys.readouterr().err.splitlines()
    assert any(l.startswith("frequency lines: ") for l in err) and not any(l.startswith("per-mode") for l in err)


def test_every_progress_argument_takes_the_hooks():
    """CREProblem, ForcedCREProblem and correct() take ProgressHooks (each calls the hook it has use
    for) as well as a bare callable (its lines)."""
    from recalage.cre import CREProblem
    from recalage.examples.registry import beam_case
    from recalage.progress import ProgressHooks
    from recalage.updating.correct import correct

    ex = beam_case("paper")
    modes, evals, steps = [], [], []
    hooks = ProgressHooks(step=steps.append, modes=lambda d, t: modes.append((d, t)),
                          evaluation=lambda n, J, x: evals.append(n))
    p = CREProblem(ex.model, ex.data, progress=hooks)
    p.evaluate()
    n = ex.data.n_modes
    assert modes == [(k, n) for k in range(1, n + 1)]
    correct(CREProblem(ex.model, ex.data), ["E_7"], max_iterations=2, progress=hooks)
    assert evals and evals == list(range(1, len(evals) + 1)) and steps == []
    bare = []
    CREProblem(ex.model, ex.data, progress=bare.append).evaluate()
    assert bare == [f"per-mode solves: 1/{n}"]  # a bare callable: lines
