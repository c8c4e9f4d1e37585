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
    got = []
    h = ProgressHooks.of(got.append)
    h.say("a")
    h.on_evaluation(1, 2.0, 3.0)
    assert got == ["a"] and ProgressHooks.of(h) is h and ProgressHooks.of(None).step is None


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
    for) as well as their bare callable."""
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
    CREProblem(ex.model, ex.data, progress=lambda d, t: bare.append(d)).evaluate()
    assert bare == list(range(1, n + 1))
