"""SYLDA-like 8.4k, noise seed 11, library defaults: the loop stops on a plateau ("no progress") at the
truth's own xi_T, with two healthy channels (BEAM:4Y, ACU:292R) still removed by the first sensor check.
The first check's actions are tested again at the updated model after a plateau too (not only after
"converged"), so that the healthy channels get their readings back and the loop goes on.
Without it: channels wrong, stop "no progress" (docs/robustness.md, SYLDA rows)."""
import importlib.util
import sys
from pathlib import Path

import pytest

spec = importlib.util.spec_from_file_location(
    "robustness_sylda", Path(__file__).resolve().parents[2] / "studies" / "robustness_sylda.py")
rs = importlib.util.module_from_spec(spec)
sys.modules.setdefault("robustness_sylda", rs)  # its dataclasses look their module up
spec.loader.exec_module(rs)


@pytest.mark.slow
def test_healthy_channels_are_restored_after_a_plateau():
    run, res = rs.sylda_run(8000, 11)
    assert run.channels_exact, run
    assert run.planted_in == run.planted_n, run
