"""One writer of a run's outputs (workflow.write_outputs), used by run_procedure and the SYLDA demo;
the report's closing line placed by the caller, not by popping the last block."""

from __future__ import annotations

import json

from recalage.cre import CREProblem
from recalage.examples.registry import beam_case
from recalage.updating import UpdateSettings, update
from recalage.updating.localise import localise
from recalage.workflow import closing_line, report_parts, result_summary, write_outputs


def _run():
    ex = beam_case("paper")
    problem = CREProblem(ex.model, ex.data)
    s = UpdateSettings(max_iterations=1, prune=False, final_sensor_check=False)
    initial = problem.evaluate()
    res = update(problem, s)
    loc0, loc1 = localise(initial, delta=s.delta), localise(res.iterations[0].result, delta=s.delta)
    return ex, problem, s, initial, res, loc0, loc1


def test_report_blocks_and_closing_line():
    ex, problem, s, initial, res, loc0, loc1 = _run()
    parts = report_parts(initial, res, loc0, loc1, ex.reference)
    assert parts[-1] == closing_line(res) and parts[-1].startswith(f"xi_T: {res.iterations[0].xi_T:.3f} % -> ")
    open_ended = report_parts(initial, res, loc0, loc1, ex.reference, closing=False)
    assert open_ended == parts[:-1]
    assert closing_line(res, "a note").endswith(f"({res.stop_reason}); a note")


def test_write_outputs_writes_the_files_it_returns(tmp_path):
    ex, problem, s, initial, res, loc0, loc1 = _run()
    summary = result_summary("beam", ex.model, ex.data, problem.settings, s, initial, res, loc0, loc1)
    kw = dict(name="beam", command="test", summary=summary, text="the report", model=ex.model, data=ex.data,
              initial=initial, update=res, loc0=loc0, loc1=loc1, figures_on=False)
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    full = write_outputs(tmp_path / "a", **kw)
    short = write_outputs(tmp_path / "b", evaluation=False, **kw)
    names = [p.name for p in full]
    assert names[:2] == ["result.json", "report.txt"] and "final_modes.csv" in names and "report.html" in names
    assert [p.name for p in short] == [n for n in names if not n.startswith("final_")]
    assert all(p.exists() for p in full + short)
    assert json.loads((tmp_path / "a" / "result.json").read_text()) == json.loads(json.dumps(summary))
    assert (tmp_path / "b" / "report.txt").read_text() == "the report\n"
