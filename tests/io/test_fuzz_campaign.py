"""Fuzz campaign in the test suite: mutated real fixtures through the API and the CLI.

Every case (studies/fuzz_campaign.py: study files with npz / UFF / csv / Nastran / matrix sources,
UFF files, FRFs as UFF 58 and 58b, a Nastran deck with INCLUDE, command lines; seeded mutations of
characters, lines, numeric tokens, TOML values, npz arrays, paths) must end in a clean one-line
error naming the file or key (InputError, exit 2) or a success with finite output. The longer campaign (>= 10,000 cases,
per-case timeouts in worker processes) is ``python studies/fuzz_campaign.py``.
"""

from __future__ import annotations

import signal
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "studies"))
import fuzz_campaign as F  # noqa: E402

N_PER_FAMILY = 24  # 516 cases, about a minute on two idle cores
TIMEOUT_S = 60


@pytest.fixture(scope="module")
def fixtures(tmp_path_factory):
    root = tmp_path_factory.mktemp("fuzz")
    return F.build_fixtures(root / "fixtures"), root


def test_the_fixtures_are_valid(fixtures):
    sets, root = fixtures
    for fam in sets:
        if fam.startswith("cli"):
            continue
        d = root / f"base-{fam}"
        d.mkdir()
        for n, c in sets[fam].items():
            (d / n).write_bytes(c)
        assert F._api(fam, d, F.entry(fam)).kind == "ok", fam


class _Hang(Exception):
    pass


def _alarm(signum, frame):
    raise _Hang()


FAMILIES = (["study-npz", "study-uff", "study-csv", "study-bdf", "study-matrices", "bdf", "cli"]
            + [f"uff-{i}" for i in range(8)] + ["frf-58", "frf-58b", "cli-frf"])


@pytest.mark.parametrize("family", FAMILIES)
def test_mutated_inputs_give_clean_errors_or_finite_results(fixtures, family):
    sets, root = fixtures
    bad = []
    old = signal.signal(signal.SIGALRM, _alarm)
    try:
        n = N_PER_FAMILY * (3 if family in ("study-npz", "cli") else 1) // (2 if family == "cli-frf" else 1)
        for seed in range(n):
            signal.alarm(TIMEOUT_S)
            try:
                o = F.run_case(family, seed, sets, root)
            except _Hang:
                o = F.Outcome("hang", f"over {TIMEOUT_S} s")
            finally:
                signal.alarm(0)
            if o.kind not in ("ok", "clean error"):
                bad.append(f"{family}:{seed} {o.kind}: {o.detail}")
    finally:
        signal.signal(signal.SIGALRM, old)
    assert not bad, "\n".join(bad)


def test_the_classification_catches_each_failure_class(tmp_path):
    d = tmp_path
    (d / "study.toml").write_text("")
    assert F.non_finite({"a": [1.0, float("nan")]}) == "a"
    with pytest.raises(ValueError, match="non-finite"):
        F.strict_json('{"x": NaN}')
    assert F._cli(["modes", "example:beam-reference", "--json", "--n", "2"], d).kind == "ok"
    assert F._cli(["evaluate", str(d / "nope.toml")], d).kind == "clean error"
    assert not F.names_item("something went wrong", [str(d / "study.toml")])


# cases the 10,000-case campaign found (studies/fuzz_campaign.py), kept as regressions
REGRESSIONS = ["uff-1:4434", "uff-1:7208",  # dataset 18 with an infinite coordinate system number (OverflowError)
               "cli:303",  # example export into an existing file (FileExistsError)
               "study-csv:4632"]  # test.sensors = "" names the study's folder (IsADirectoryError)


@pytest.mark.parametrize("case", REGRESSIONS)
def test_campaign_findings_stay_fixed(fixtures, case):
    sets, root = fixtures
    fam, seed = case.rsplit(":", 1)
    o = F.run_case(fam, int(seed), sets, root)
    assert o.kind in ("ok", "clean error"), f"{case} {o.kind}: {o.detail}"
