"""The studies' independent tasks on a 2-worker Dask LocalCluster give the one-process results.

``studies/coverage.py --workers 2`` maps its Monte Carlo draws (one task per draw),
``studies/robustness.py --workers 2`` its case families (one task per family and seed); each is
run as a user runs it (a script: its functions go to the workers by value) and must write the
rows of the one-process run, in its order, to 1e-12.
"""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("dask.distributed", reason="dask[distributed] is in the test extras")

STUDIES = Path(__file__).resolve().parents[2] / "studies"
pytestmark = pytest.mark.slow  # whole beam updates, twice: a few minutes on 2 shared cores


def _run(script, args, out):
    subprocess.run([sys.executable, str(STUDIES / script), *args, "--json", str(out)], check=True,
                   capture_output=True, text=True, timeout=1800)
    return json.loads(out.read_text())


def _same(a, b, path="row"):
    """Equal structures; floats to 1e-12 relative."""
    if isinstance(a, dict):
        assert a.keys() == b.keys(), path
        for k in a:
            _same(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            _same(x, y, f"{path}[{i}]")
    elif isinstance(a, float):
        assert (np.isnan(a) and np.isnan(b)) or abs(a - b) <= 1e-12 * max(abs(a), 1e-300), (path, a, b)
    else:
        assert a == b, (path, a, b)


def test_monte_carlo_draws_on_workers_are_the_sequential_draws(tmp_path):
    args = ["--draws", "3", "--noise", "0.01", "--kind", "peak"]
    seq = _run("coverage.py", args, tmp_path / "seq.json")
    dist = _run("coverage.py", args + ["--workers", "2"], tmp_path / "dist.json")
    assert [r["seed"] for r in dist] == [1000, 1001, 1002]
    _same(seq, dist)
    assert len({round(r["xi_T_final"], 9) for r in seq}) == 3  # three different draws, not one repeated


def test_robustness_cases_on_workers_are_the_sequential_cases(tmp_path):
    args = ["--cases", "paper", "remark", "--seeds", "2"]
    seq = _run("robustness.py", args, tmp_path / "seq.json")
    dist = _run("robustness.py", args + ["--workers", "2"], tmp_path / "dist.json")
    assert [(r["case"], r["seed"]) for r in dist] == [(r["case"], r["seed"]) for r in seq]
    assert len(seq) == 4
    for r in seq + dist:
        r.pop("seconds")
    _same(seq, dist)
