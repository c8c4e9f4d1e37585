"""Checkpoints and resume; a subprocess ``recalage run`` killed with SIGKILL at random moments.

After each kill the output folder is the previous complete set or the new complete set (checked
with the manifest's checksums; a kill inside the publish window leaves the journal that the next
start completes), and ``--resume`` finishes with the numbers of an uninterrupted run.
"""

from __future__ import annotations

import json
import os
import random
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from recalage.cre.problem import CREProblem
from recalage.errors import InputError
from recalage.examples.registry import beam_case
from recalage.checkpoint import Checkpoint, fingerprint
from recalage.io.outputs import MANIFEST, check_outputs, read_manifest, recover
from recalage.study import export_example
from recalage.updating.loop import UpdateSettings, update

# the beam example with a low target and a wide selection: three iterations, the third without
# significant progress (two kept), so a kill can fall between iterations
SETTINGS = UpdateSettings(xi_0=0.01, delta=0.5, prune=False)  # every iteration a checkpoint (the significance step is not one)


def _numbers(obj, path=""):
    """Every number of a JSON document, by path."""
    if isinstance(obj, dict):
        out = {}
        for k, v in obj.items():
            out.update(_numbers(v, f"{path}/{k}"))
        return out
    if isinstance(obj, list):
        out = {}
        for i, v in enumerate(obj):
            out.update(_numbers(v, f"{path}/{i}"))
        return out
    if isinstance(obj, (int, float)) and not isinstance(obj, bool):
        return {path: float(obj)}
    return {path: obj}


def assert_same_numbers(a: dict, b: dict, rtol=1e-10):
    na, nb = _numbers(a), _numbers(b)
    assert na.keys() == nb.keys()
    for k in na:
        if isinstance(na[k], float):
            assert na[k] == pytest.approx(nb[k], rel=rtol, abs=1e-13), k
        else:
            assert na[k] == nb[k], k


def test_resume_from_every_checkpoint_gives_the_uninterrupted_result(tmp_path):
    ex = beam_case("paper")
    problem = CREProblem(ex.model, ex.data)
    fp = fingerprint(ex.model, ex.data, {"case": "paper"})
    states = []
    ck = Checkpoint(tmp_path, fp)

    def save(state):
        ck.save(state)
        states.append(ck.load())  # through the file, as a resume would read it

    full = update(problem, SETTINGS, on_iteration=save)
    assert len(full.iterations) >= 3 and len(states) == len(full.iterations)
    for st in states:
        res = update(problem, SETTINGS, start=st)
        assert res.stop_reason == full.stop_reason
        assert [it.number for it in res.iterations] == [it.number for it in full.iterations]
        np.testing.assert_allclose(res.values, full.values, rtol=1e-10, atol=0)
        assert res.final.xi_T == pytest.approx(full.final.xi_T, rel=1e-10)
        assert [a.to_dict() for a in res.sensors.actions] == [a.to_dict() for a in full.sensors.actions]
        np.testing.assert_array_equal(res.problem.data.shapes, full.problem.data.shapes)


def test_a_checkpoint_refuses_other_inputs_and_damage(tmp_path):
    ex = beam_case("paper")
    fp = fingerprint(ex.model, ex.data, {"xi_0": 0.01})
    ck = Checkpoint(tmp_path, fp)
    update(CREProblem(ex.model, ex.data), UpdateSettings(max_iterations=0), on_iteration=ck.save)
    other = beam_case("remark")
    with pytest.raises(InputError, match="changed: the model, the data"):
        Checkpoint(tmp_path, fingerprint(other.model, other.data, {"xi_0": 0.01})).load()
    with pytest.raises(InputError, match="changed: settings xi_0"):
        Checkpoint(tmp_path, fingerprint(ex.model, ex.data, {"xi_0": 0.02})).load()
    ck.path.write_bytes(ck.path.read_bytes()[:100])
    with pytest.raises(InputError, match="unreadable checkpoint"):
        ck.load()


# --------------------------------------------------------------------------- subprocess kills
def _run(study: Path, out: Path, *extra) -> subprocess.Popen:
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1", MPLBACKEND="Agg")
    return subprocess.Popen([sys.executable, "-c", "from recalage.cli.main import run; run()", "run", str(study), "--out", str(out),
                             "--quiet", *extra], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env)


def _finish(study, out, *extra) -> None:
    p = _run(study, out, *extra)
    _, err = p.communicate(timeout=300)
    assert p.returncode == 0, err.decode()[-2000:]


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """The beam example exported, with the settings above, and an uninterrupted run's result."""
    d = tmp_path_factory.mktemp("kill")
    export_example("beam", d)
    text = (d / "study.toml").read_text()
    text = re.sub(r"(?m)^xi_0 = .*$", "xi_0 = 0.01", text)
    text = re.sub(r"(?m)^delta = .*$", "delta = 0.5", text)
    (d / "study.toml").write_text(text)
    t = time.perf_counter()
    _finish(d / "study.toml", d / "reference")
    wall = time.perf_counter() - t
    ref = json.loads((d / "reference" / "result.json").read_text())
    assert len(ref["iterations"]) >= 3, "the kill test needs a run of >= 2 iterations"
    return d / "study.toml", ref, read_manifest(d / "reference"), wall


def _state(out: Path, old: dict | None, ref_names: set) -> str:
    """'old', 'new' or 'publishing' (then completed and checked as new); fails on a mixture."""
    status, problems = check_outputs(out)
    if status == "publishing":
        recover(out)  # what the next start does first
        status, problems = check_outputs(out)
        assert status == "complete", problems
        assert read_manifest(out) != old
        return "publishing"
    if old is None and status == "none":
        return "old"
    assert status == "complete", problems
    man = read_manifest(out)
    listed = set(man["files"])
    present = {p.name for p in out.iterdir()} - {MANIFEST, ".recalage"}
    assert present == listed, f"files outside the manifest: {present ^ listed}"
    if man == old:
        return "old"
    assert listed == ref_names
    return "new"


def _kill_campaign(study_fixture, tmp_path, n_kills: int, seed: int) -> dict:
    path, ref, ref_manifest, wall = study_fixture
    out = tmp_path / "out"
    _finish(path, out, "--max-iterations", "1")  # a previous complete set (another run's)
    old = read_manifest(out)
    rng = random.Random(seed)
    seen: dict = {}
    for i in range(n_kills):
        p = _run(path, out, *(["--resume"] if i else []))
        time.sleep(rng.uniform(0.0, 1.1 * wall))
        if p.poll() is None:
            os.kill(p.pid, signal.SIGKILL)  # only the process this test started
        p.wait(timeout=60)
        state = _state(out, old, set(ref_manifest["files"]))
        seen[state] = seen.get(state, 0) + 1
        if state != "old":
            old = read_manifest(out)
    _finish(path, out, "--resume")
    assert check_outputs(out) == ("complete", [])
    assert_same_numbers(json.loads((out / "result.json").read_text()), ref)
    assert [p.name for p in (out / ".recalage").iterdir()] == ["lock"]  # no checkpoint, staging or journal left
    print(f"states after {n_kills} kills: {seen}")  # shown by pytest -rA
    return seen


def test_killed_between_iterations_resume_gives_the_same_result(study, tmp_path):
    path, ref, ref_manifest, _ = study
    out = tmp_path / "out"
    p = _run(path, out)
    ck = out / ".recalage" / "checkpoint.npz"
    t0 = time.time()
    while p.poll() is None and time.time() - t0 < 120:
        if ck.is_file():
            with np.load(ck, allow_pickle=False) as z:
                meta = json.loads(str(z["meta"]))
            if len(meta["state"]["fields"]["iterations"]["__tuple__"]) >= 2:  # iterations 0 and 1 done
                os.kill(p.pid, signal.SIGKILL)
                break
        time.sleep(0.02)
    p.wait(timeout=60)
    assert p.returncode == -signal.SIGKILL, "the run ended before its first iteration was checkpointed"
    assert check_outputs(out)[0] == "none" and not (out / "result.json").exists()
    r = _run(path, out, "--resume")
    _, err = r.communicate(timeout=300)
    assert r.returncode == 0, err.decode()[-2000:]
    assert_same_numbers(json.loads((out / "result.json").read_text()), ref)
    assert check_outputs(out) == ("complete", [])


def test_random_kills_leave_one_complete_set_and_resume_finishes(study, tmp_path):
    seen = _kill_campaign(study, tmp_path, n_kills=2, seed=11)
    assert sum(seen.values()) == 2


@pytest.mark.slow
def test_many_random_kills(study, tmp_path):
    seen = _kill_campaign(study, tmp_path, n_kills=10, seed=2027)
    assert sum(seen.values()) == 10
