"""The SYLDA-like example over noise draws with the library's defaults (issue 12, item 5).

Each run: the example at ``dof`` with noise seed ``seed`` (``recalage.examples.sylda.sylda_example``),
the reduced basis of the demo (``AdaptiveBasis``: 20 modes and the sensor statics, following the
parameters), ``update`` with ``UpdateSettings(parameters=<the stiffness parameters>)`` and nothing
else (the masses are known, as in the paper's Table 4: a property of the problem, not a setting).
Scored against what was planted:

- the defective channels found exactly (the three planted, no more);
- the 11 planted parameters: within 5 % of the truth, and inside their 95 % interval;
- corrections of unplanted parameters outside their 95 % interval;
- the final xi_T against the loop's noise floor (``UpdateResult.noise_floor``, estimated from the
  data) and against the truth's own xi_T on the same sensor-handled data (the oracle);
- the wall time.

Usage::

    python studies/robustness_sylda.py --dof 8000 --seeds 5005 7 11 1 2 [--jsonl runs.jsonl]

``studies/robustness.py --cases sylda --sylda-dof 8000 28000 --sylda-seeds 5`` runs the same and
prints the table rows of docs/robustness.md.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import asdict, dataclass, field

#: the noise seeds of the study: the example's own draw first, then the two of the issue, then others
SEEDS = (5005, 7, 11, 1, 2, 3, 4, 5)


@dataclass
class SyldaRun:
    """One draw of the SYLDA-like example, scored."""

    dof: int
    n_dof: int
    seed: int
    channels_exact: bool
    channels: list
    planted_n: int
    planted_within_5: int
    planted_in: int
    unplanted_out: int
    xi_T: float
    floor: float
    floor_low: float
    floor_high: float
    floor_source: str
    oracle: float
    stop: str
    iterations: int
    seconds: float
    errors: dict = field(default_factory=dict)
    intervals: dict = field(default_factory=dict)
    unplanted: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)


def stiffness_parameters(model) -> tuple:
    """The free parameters of the SYLDA problem: every stiffness parameter (masses known)."""
    return tuple(n for n in model.parameter_names if not n.startswith("M_"))


def sylda_run(dof: int, seed: int, *, settings=None, progress=None, tol: float = 0.05) -> tuple[SyldaRun, object]:
    """Run and score one draw; returns (SyldaRun, UpdateResult)."""
    import dataclasses

    import numpy as np

    from recalage.cre.settings import CRESettings
    from recalage.examples.sylda import sylda_example
    from recalage.reduction import AdaptiveBasis
    from recalage.updating import UpdateSettings, update

    say = progress or (lambda m: None)
    t0 = time.perf_counter()
    ex = sylda_example(dof, seed=seed)
    model, data = ex.model, ex.data
    s = settings or UpdateSettings()
    s = dataclasses.replace(s, parameters=stiffness_parameters(model))
    basis = AdaptiveBasis(model, data.sensors, n_modes=20)
    problem = basis.problem(data, CRESettings())
    res = update(problem, s, adapter=basis, progress=say)
    seconds = time.perf_counter() - t0
    names = model.parameter_names
    truth = dict(zip(names, ex.truth.values))
    final = res.final.parameters  # name -> value (Iteration.values is the array)
    planted = dict(ex.planted["parameters"])
    unc = res.uncertainty
    iv = unc.to_dict() if unc is not None else {}
    notes, errors, intervals, unpl = [], {}, {}, {}

    def inside(n):
        d = iv.get(n)
        if d is None or d.get("low") is None:
            return False
        return d["low"] <= truth[n] <= d["high"]

    within = pin = 0
    for n, t in planted.items():
        e = final[n] / t - 1
        errors[n] = float(e)
        d = iv.get(n)
        intervals[n] = None if d is None else [d.get("low"), d.get("high")]
        ok5 = abs(e) <= tol and n in res.parameters
        within += ok5
        ok = n in res.parameters and inside(n)
        pin += ok
        if n not in res.parameters:
            notes.append(f"{n} not corrected ({e:+.1%})")
        elif not ok or not ok5:
            notes.append(f"{n} {e:+.1%}" + ("" if ok else " outside its interval"))
    uout = 0
    for n in res.parameters:
        if n in planted:
            continue
        e = final[n] / truth[n] - 1
        unpl[n] = float(e)
        if not inside(n):
            uout += 1
            notes.append(f"unplanted {n} {e:+.1%} outside its interval")
    found = [] if res.sensors is None else list(res.sensors.defective)
    exact = sorted(found) == sorted(ex.planted["defective_sensors"])
    if not exact:
        notes.append(f"channels {found}")
    nf = res.noise_floor
    # the oracle: the truth on the same sensor-handled data and norms, on a basis rebuilt there
    v_true = ex.truth.values
    oracle = basis.for_evaluation(res.problem, v_true).evaluate(v_true, n_model_modes=0, element_maps=False).xi_T
    run = SyldaRun(int(dof), int(model.n_dof), int(seed), bool(exact), found, len(planted), int(within), int(pin),
                   int(uout), float(res.final.xi_T),
                   float(nf.value), float(nf.low), float(nf.high), str(nf.source), float(oracle), res.stop_reason,
                   len(res.iterations) - 1, seconds, errors, intervals, unpl, notes)
    del np
    return run, res


def score_result(path, seed: int, seconds: float | None = None, tol: float = 0.05) -> SyldaRun:
    """Score a ``recalage demo sylda`` result.json (run with the defaults) as :func:`sylda_run` does.

    The truth of an unplanted parameter is its initial value; the oracle is the demo's own
    ``noise_floor.xi_T`` (the truth on the same sensor-handled data and norms).
    """
    r = json.loads(open(path).read())
    final, init, planted = r["parameters"], r["initial_parameters"], r["planted"]["parameters"]
    iv = r.get("uncertainty") or {}
    notes, errors, intervals, unpl = [], {}, {}, {}

    def inside(n, t):
        d = iv.get(n)
        return d is not None and d.get("low") is not None and d["low"] <= t <= d["high"]

    within = pin = 0
    for n, t in planted.items():
        v = final.get(n, init.get(n))
        e = v / t - 1
        errors[n] = float(e)
        d = iv.get(n)
        intervals[n] = None if d is None else [d.get("low"), d.get("high")]
        ok5 = abs(e) <= tol and n in final
        ok = n in final and inside(n, t)
        within += ok5
        pin += ok
        if n not in final:
            notes.append(f"{n} not corrected ({e:+.1%})")
        elif not ok or not ok5:
            notes.append(f"{n} {e:+.1%}" + ("" if ok else " outside its interval"))
    uout = 0
    for n, v in final.items():
        if n in planted:
            continue
        e = v / init[n] - 1
        unpl[n] = float(e)
        if not inside(n, init[n]):
            uout += 1
            notes.append(f"unplanted {n} {e:+.1%} outside its interval")
    found = list(r["defective_sensors"])
    exact = sorted(found) == sorted(r["planted"]["defective_sensors"])
    if not exact:
        notes.append(f"channels {found}")
    nf = r["noise_floor"]
    wall = sum(r.get("timings_s", {}).values()) if seconds is None else seconds
    return SyldaRun(int(r["n_dof"]), int(r["n_dof"]), int(seed), exact, found, len(planted), within, pin, uout,
                    float(r["xi_T_final"]), float(nf["value"]), float(nf["low"]), float(nf["high"]), str(nf["source"]),
                    float(nf["xi_T"]), r["stop_reason"], len(r["iterations"]) - 1, float(wall), errors, intervals,
                    unpl, notes)


def line(r: SyldaRun) -> str:
    return (f"sylda {r.dof} ({r.n_dof} DOF) seed {r.seed}: channels {'ok' if r.channels_exact else 'WRONG'}, "
            f"planted within 5 % {r.planted_within_5}/{r.planted_n}, in interval {r.planted_in}/{r.planted_n}, "
            f"unplanted out {r.unplanted_out}, xi_T {r.xi_T:.3f} / floor {r.floor:.3f} "
            f"[{r.floor_low:.3f}-{r.floor_high:.3f}] / oracle {r.oracle:.3f} %, {r.stop}, {r.iterations} it, "
            f"{r.seconds:.0f} s" + (f"  [{'; '.join(r.notes)}]" if r.notes else ""))


def table(runs) -> str:
    """One row per run and one per size (docs/robustness.md)."""
    out = ["| size | seed | channels exact | planted within 5 % | planted in 95 % interval | unplanted outside | "
           "xi_T / floor [band] / oracle % | stop (iterations) | wall s | misses |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    by: dict = {}
    for r in runs:
        by.setdefault(r.dof, []).append(r)
        out.append(f"| {r.n_dof} | {r.seed} | {'yes' if r.channels_exact else 'no'} | {r.planted_within_5}/{r.planted_n} | "
                   f"{r.planted_in}/{r.planted_n} | {r.unplanted_out} | {r.xi_T:.3f} / {r.floor:.3f} "
                   f"[{r.floor_low:.3f}-{r.floor_high:.3f}] / {r.oracle:.3f} | {r.stop} ({r.iterations}) | "
                   f"{r.seconds:.0f} | {'; '.join(r.notes) or '-'} |")
    for dof, rs in by.items():
        n_p = sum(r.planted_n for r in rs)
        out.append(f"| **{rs[0].n_dof}, {len(rs)} runs** | | {rate(sum(r.channels_exact for r in rs), len(rs))} | "
                   f"{rate(sum(r.planted_within_5 for r in rs), n_p)} | {rate(sum(r.planted_in for r in rs), n_p)} | "
                   f"{sum(r.unplanted_out for r in rs)} | {sum(r.xi_T <= r.floor_high for r in rs)}/{len(rs)} "
                   f"at or below the floor's band top | "
                   f"{sum(r.stop == 'converged' for r in rs)}/{len(rs)} converged | | |")
    return "\n".join(out)


def rate(k: int, n: int) -> str:
    """``k/n = p % (low-high)``: the rate with its 95 % (Clopper-Pearson) binomial interval."""
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from coverage import binomial_interval  # noqa: PLC0415 - the sibling study

    if n == 0:
        return "0/0"
    lo, hi = binomial_interval(k, n)
    return f"{k}/{n} = {100 * k / n:.0f} % ({100 * lo:.0f}-{100 * hi:.0f})"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dof", type=int, nargs="+", default=[8000])
    ap.add_argument("--seeds", type=int, nargs="+", default=list(SEEDS[:5]))
    ap.add_argument("--jsonl", help="append one JSON line per run")
    ap.add_argument("--verbose", action="store_true")
    ap.add_argument("--table", nargs="+", metavar="JSONL", help="print the table of runs saved with --jsonl, run nothing")
    ap.add_argument("--score", metavar="RESULT_JSON", help="score a `recalage demo sylda` result.json (with --seeds "
                    "SEED: its noise seed; --dof: the size it was asked for), run nothing")
    a = ap.parse_args(argv)
    if a.score:
        r = score_result(a.score, a.seeds[0])
        r.dof = a.dof[0]
        print(line(r), file=sys.stderr, flush=True)
        if a.jsonl:
            with open(a.jsonl, "a") as fh:
                fh.write(json.dumps(asdict(r), default=float) + "\n")
        return
    if a.table:
        rs = [SyldaRun(**json.loads(x)) for f in a.table for x in open(f) if x.strip()]
        for r in rs:  # counts saved as floats by older runs
            r.planted_within_5, r.planted_in, r.unplanted_out = int(r.planted_within_5), int(r.planted_in), int(r.unplanted_out)
        print(table(sorted(rs, key=lambda r: (r.dof, SEEDS.index(r.seed) if r.seed in SEEDS else r.seed))))
        return
    runs = []
    for dof in a.dof:
        for seed in a.seeds:
            r, _ = sylda_run(dof, seed, progress=(lambda m: print("  " + m, file=sys.stderr, flush=True))
                             if a.verbose else None)
            runs.append(r)
            print(line(r), file=sys.stderr, flush=True)
            if a.jsonl:
                with open(a.jsonl, "a") as fh:
                    fh.write(json.dumps(asdict(r), default=float) + "\n")
    print(table(runs))


if __name__ == "__main__":
    main()
