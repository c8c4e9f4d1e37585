"""Robustness of the procedure with one set of untuned defaults (issue 12, items 5-7).

Runs the cases below over noise seeds with ``UpdateSettings()`` (the library's defaults; the only
thing a case chooses is which parameters are free, a property of the problem, not a tuning) and
prints one table, one row per case family:

- **channels**: runs whose defective channels were found exactly (no more, no fewer);
- **planted in**: planted parameters (those whose initial value differs from the truth's) inside
  their 95 % interval (``UpdateResult.uncertainty``) after the update; a planted parameter left
  uncorrected, or at a bound, is a miss;
- **unplanted out**: corrections of parameters that were not planted whose 95 % interval does not
  contain the truth;
- **xi_T / floor**: median over runs of the final xi_T over the noise floor (``UpdateResult.noise_floor``),
  and the runs whose final xi_T is at or below the top of the floor's 90 % band.

The totals give the rates with their 95 % Clopper-Pearson intervals.

Cases (beam: the paper's cantilever, 180 DOF, 23 channels, 5 modes):
``paper`` (+10 % stiffness in group 7, sensor 10 gain 1.5, 1 % peak noise), ``single`` (the same
+10 % in each of the nine groups in turn), ``pairs`` (E_4 x 0.8 with E_6 x 1.15, and E_2 x 0.85 with
E_8 x 1.2, in the truth), ``faults`` (sign on sensor 5, gain 1.4 on sensor 12, swap of sensors 6 and
14, with the paper's model error), ``noise`` (0.5, 1 and 3 % of each mode's peak and of each
reading), ``remark`` (+30 %, sensor 10 gain 1.025, 1 % of each reading), ``bounds`` (the footbridge
analogue: bounded stiffness factors, a whole mass matrix without parameters), ``modelform`` (a
plate measured on a mesh twice as fine, a planted patch), ``sylda`` (the SYLDA-like example at
``--sylda-dof`` sizes over ``--sylda-seeds`` noise draws, the demo's reduced basis; scored and
tabled per run by studies/robustness_sylda.py: the three channels, the 11 planted parameters within
5 % and inside their 95 % intervals, unplanted corrections outside theirs, xi_T against the floor).

Usage::

    python studies/robustness.py [--seeds 5] [--cases paper single pairs ...] [--sylda-dof 8000 28000]
        [--sylda-seeds 5] [--tol 0.02] [--json out.json] [--workers N | --scheduler ADDRESS]

``--workers N`` (a local Dask cluster) or ``--scheduler ADDRESS`` runs the cases on Dask workers, one
task per case family and seed (:func:`family_runs`); the table is the one-process run's
(docs/distributed.md).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
import zlib
from dataclasses import dataclass, field

import numpy as np

from recalage.cre import CREProblem
from recalage.updating import UpdateSettings, update


@dataclass
class Run:
    """One draw of one case: what it planted and the updated result."""

    case: str
    seed: int
    channels_exact: bool
    planted_in: int
    planted_n: int
    unplanted_out: int
    xi_T: float
    floor: float
    floor_source: str
    interval_based: bool
    stop: str
    seconds: float
    notes: list = field(default_factory=list)
    floor_high: float = float("nan")


def _rel(a, b):
    return abs(a / b - 1.0)


def score(case: str, seed: int, res, truth_values: dict, planted_sensors, problem_after_check, tol: float,
          seconds: float) -> Run:
    """Compare an UpdateResult with what the case planted.

    A planted parameter counts as recovered when its 95 % interval (``UpdateResult.uncertainty``)
    contains the truth; one the procedure did not correct, or ended at a bound (no interval), is
    a miss. An unplanted parameter that was corrected counts against the procedure when its
    interval does not contain the truth (its initial value). Only without any uncertainty object
    (older results) does ``tol`` (relative error) stand in for the intervals.
    """
    model = res.problem.model
    init = res.initial.parameters
    final = res.final.parameters
    planted = [n for n, v in truth_values.items() if not math.isclose(init[n], v, rel_tol=1e-12)]
    unc = getattr(res, "uncertainty", None)
    corrected = set(res.parameters)
    # nothing corrected: no interval, every planted parameter a miss (not a relative-error check)
    iv = unc.to_dict() if unc is not None else ({} if not corrected and hasattr(res, "uncertainty") else None)
    notes = []

    def inside(name):
        t = truth_values[name]
        if iv is None:
            return _rel(final[name], t) <= tol
        if name not in iv or name not in corrected:
            return False
        lo, hi = iv[name]["low"], iv[name]["high"]
        return lo is not None and lo <= t <= hi

    pin = 0
    for n in planted:
        ok = inside(n)
        pin += ok
        if not ok:
            why = "not corrected" if n not in corrected else (
                "at a bound" if iv is not None and iv.get(n, {}).get("low") is None else "truth outside")
            notes.append(f"{n} {final[n] / truth_values[n] - 1:+.1%} ({why})")
    uout = 0
    for n in sorted(corrected):
        if n in planted:
            continue
        if not inside(n):
            uout += 1
            notes.append(f"unplanted {n} {final[n] / truth_values[n] - 1:+.1%}")
    found = [] if res.sensors is None else res.sensors.defective
    exact = sorted(found) == sorted(planted_sensors)
    if not exact:
        notes.append(f"channels {found}")
    nf = getattr(res, "noise_floor", None)
    high = float("nan")
    if nf is not None and getattr(nf, "value", None) is not None:
        floor, src, high = float(nf.value), str(getattr(nf, "source", "noise_floor")), float(nf.high)
    else:
        v = model.values.copy()
        v[model.parameter_index(list(truth_values))] = list(truth_values.values())
        floor, src = problem_after_check.evaluate(v, n_model_modes=0, element_maps=False).xi_T, "oracle"
    return Run(case, seed, exact, pin, len(planted), uout, float(res.final.xi_T), float(floor), src,
               iv is not None, res.stop_reason, seconds, notes, high)


def settings_for(problem, truth_values, parameters=None, base: UpdateSettings | None = None) -> UpdateSettings:
    """The defaults; while xi_0 = "auto" is not available, the target is 1.2 x the oracle floor."""
    s = base or UpdateSettings()
    if parameters is not None:
        s = dataclasses.replace(s, parameters=tuple(parameters))
    return s


def oracle_target(problem, truth_values) -> float:
    """1.2 x the xi_T of the truth on the data after the sensor check (interim stand-in for xi_0 = auto)."""
    from recalage.updating import check_sensors

    rep = check_sensors(problem)
    p = problem.with_data(rep.data) if rep.actions else problem
    m = p.model
    v = m.values.copy()
    v[m.parameter_index(list(truth_values))] = list(truth_values.values())
    return 1.2 * p.evaluate(v, n_model_modes=0, element_maps=False).xi_T


def run_problem(case, seed, problem, truth_values, planted_sensors, tol, parameters=None, adapter=None,
                sensor_options=None) -> Run:
    t = time.perf_counter()
    s = settings_for(problem, truth_values, parameters)
    if not isinstance(s.xi_0, str):  # no xi_0 = "auto" yet: the interim oracle target
        s = dataclasses.replace(s, xi_0=oracle_target(problem, truth_values))
    res = update(problem, s, adapter=adapter, sensor_options=sensor_options)
    after = problem.with_data(res.sensors.data) if res.sensors is not None and res.sensors.actions else problem
    if adapter is not None:
        v = problem.model.values.copy()
        v[problem.model.parameter_index(list(truth_values))] = list(truth_values.values())
        after = adapter.for_evaluation(res.problem.with_data(after.data), v)
    return score(case, seed, res, truth_values, planted_sensors, after, tol, time.perf_counter() - t)


# ----------------------------------------------------------------------------------------- beam
def _beam_truth(E=None):
    from recalage.examples.beam import E_REF, RHO_REF

    E = np.full(9, E_REF) if E is None else np.asarray(E, float)
    return {f"E_{g + 1}": float(E[g]) for g in range(9)} | {f"rho_{g + 1}": RHO_REF for g in range(9)}


def noise_seed(case: str, seed: int) -> int:
    """The noise draw of run ``seed`` of ``case``: independent across cases (with one shared draw,
    an unusual one, e.g. the truth at 3 std in rho_1, sinks every case at once and the rates are
    not those of independent runs), the same from one run of the study to the next."""
    return 1000 * (zlib.crc32(case.encode()) % 100_000) + seed


def beam_runs(kind: str, seeds, tol):
    from recalage.examples.beam import E_REF, beam_initial, beam_model
    from recalage.examples.beam_data import beam_measurements

    def go(name, seed, model, truth_E=None, sensors=("10",), **kw):
        tv = _beam_truth(truth_E)
        truth = beam_model(E=[tv[f"E_{g}"] for g in range(1, 10)])
        data = beam_measurements(seed=noise_seed(name, seed), truth=truth, **kw)
        return run_problem(name, seed, CREProblem(model, data), tv, list(sensors), tol)

    for seed in seeds:
        if kind == "paper":
            yield go("beam paper", seed, beam_initial(0.10))
        elif kind == "single":
            for g in range(9):
                E = np.full(9, E_REF)
                E[g] *= 1.10
                yield go(f"beam single E_{g + 1}", seed, beam_model(E=E))
        elif kind == "pairs":
            for (a, fa), (b, fb) in (((4, 0.8), (6, 1.15)), ((2, 0.85), (8, 1.2))):
                E = np.full(9, E_REF)
                E[a - 1] *= fa
                E[b - 1] *= fb
                yield go(f"beam pair E_{a} x{fa}, E_{b} x{fb}", seed, beam_model(), truth_E=E, sensors=(),
                         bad_sensor=None)
        elif kind == "faults":
            m = beam_initial(0.10)
            yield go("beam fault sign 5", seed, m, sensors=("5",), bad_sensor=None, faults={"5": -1.0})
            yield go("beam fault gain 12", seed, m, sensors=("12",), bad_sensor=None, faults={"12": 1.4})
            yield go("beam fault swap 6/14", seed, m, sensors=("6", "14"), bad_sensor=None, swap=("6", "14"))
        elif kind == "noise":
            m = beam_initial(0.10)
            for model_ in ("peak", "reading"):
                for lev in (0.005, 0.01, 0.03):
                    yield go(f"beam noise {lev:.1%} {model_}", seed, m, noise=lev, noise_model=model_)
        elif kind == "remark":
            yield go("beam remark (0.5 % reading)", seed, beam_initial(0.30), bad_gain=1.025, noise=0.005,
                     noise_model="reading")
        elif kind == "bounds":
            from recalage.examples.footbridge_like import footbridge_case

            for tf in ({"K_g7": 0.88, "K_g3": 1.12},):
                model, data, tv = footbridge_case(tf, seed=seed)
                yield run_problem("footbridge-like (whole mass matrix, bounded factors)", seed,
                                  CREProblem(model, data), tv, [], tol)


CASES = ("paper", "single", "pairs", "faults", "noise", "remark", "bounds")


def family_runs(kind: str, seed: int, tol: float, here: str | None = None) -> list[Run]:
    """The runs of one case family and one seed (a task of a distributed study).

    ``here``: the studies directory, put on ``sys.path`` (a worker needs it for ``modelform``).
    """
    if here is not None and here not in sys.path:
        sys.path.insert(0, here)
    if kind == "modelform":
        from model_form import model_form_runs  # noqa: PLC0415

        return list(model_form_runs([seed], tol))
    return list(beam_runs(kind, [seed], tol))


def map_families(kinds, seeds, tol: float, executor, on_done=None, here: str | None = None) -> list[Run]:
    """Every (family, seed) of ``kinds`` x ``seeds`` through ``executor`` (one task each), runs in
    the order of the one-process loop (families, then seeds, then the family's cases)."""
    from recalage.executors import run_all

    tasks = [(k, int(s), tol, here) for k in kinds for s in seeds]
    return [r for rs in run_all(executor, family_runs, tasks, on_done=on_done) for r in rs]


def _rate(k: int, n: int) -> str:
    """k/n = p % (95 % Clopper-Pearson interval)."""
    from coverage import binomial_interval  # noqa: PLC0415 - the sibling study

    if n == 0:
        return "-"
    lo, hi = binomial_interval(k, n)
    return f"{k}/{n} = {100 * k / n:.1f} % ({100 * lo:.1f}-{100 * hi:.1f} %)"


def table(runs) -> str:
    """One markdown table: a row per case, then the totals with their 95 % binomial intervals."""
    fams: dict[str, list[Run]] = {}
    for r in runs:
        fams.setdefault(r.case, []).append(r)
    lines = ["| case | runs | channels exactly found | planted inside their 95 % interval | unplanted outside "
             "theirs | xi_T / floor (median) | xi_T within the floor's band | stop |",
             "|---|---|---|---|---|---|---|---|"]
    for name, rs in fams.items():
        ce = sum(r.channels_exact for r in rs)
        pin = sum(r.planted_in for r in rs)
        pn = sum(r.planted_n for r in rs)
        uo = sum(r.unplanted_out for r in rs)
        ratio = float(np.median([r.xi_T / r.floor if r.floor > 0 else np.nan for r in rs]))
        band = sum(r.xi_T <= r.floor_high for r in rs)
        stops = ", ".join(f"{k} {v}" for k, v in sorted({s: sum(r.stop == s for r in rs) for s in
                                                         {r.stop for r in rs}}.items()))
        iv = "" if all(r.interval_based for r in rs) else " (rel. error)"
        lines.append(f"| {name} | {len(rs)} | {ce}/{len(rs)} | {pin}/{pn}{iv} | {uo} | {ratio:.2f} | "
                     f"{band}/{len(rs)} | {stops} |")
    n = len(runs)
    ce = sum(r.channels_exact for r in runs)
    pin = sum(r.planted_in for r in runs)
    pn = sum(r.planted_n for r in runs)
    uo = sum(r.unplanted_out for r in runs)
    band = sum(r.xi_T <= r.floor_high for r in runs)
    lines.append(f"| **all** | {n} | {_rate(ce, n)} | {_rate(pin, pn)} | {uo} | "
                 f"{float(np.median([r.xi_T / r.floor for r in runs if r.floor > 0])):.2f} | {band}/{n} | |")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--cases", nargs="+", default=list(CASES))
    ap.add_argument("--tol", type=float, default=0.02, help="relative tolerance when no interval is available")
    ap.add_argument("--sylda-dof", type=int, nargs="*", default=[])
    ap.add_argument("--sylda-seeds", type=int, default=5)
    ap.add_argument("--json")
    ap.add_argument("--verbose", action="store_true")
    from recalage.compute import add_compute_arguments, compute_executor, settings_from_arguments

    add_compute_arguments(ap)
    a = ap.parse_args(argv)
    here = __file__.rsplit("/", 1)[0]
    sys.path.insert(0, here)
    runs = []
    sylda_rows = []
    t0 = time.perf_counter()
    compute = settings_from_arguments(a)
    if compute.distributed:
        if "sylda" in a.cases:
            raise SystemExit("--workers/--scheduler: the sylda case is not mapped to workers")
        with compute_executor(compute) as ex:
            runs = map_families(a.cases, range(a.seeds), a.tol, ex, here=here,
                                on_done=lambda k, n: print(f"{k}/{n} case families done, "
                                                           f"{time.perf_counter() - t0:.0f} s", file=sys.stderr,
                                                           flush=True))
        for r in runs:
            print(f"{r.case} seed {r.seed}: channels {'ok' if r.channels_exact else 'WRONG'}, planted "
                  f"{r.planted_in}/{r.planted_n}, unplanted out {r.unplanted_out}, xi_T {r.xi_T:.3f} / floor "
                  f"{r.floor:.3f} %, {r.stop}, {r.seconds:.1f} s (on a worker)", file=sys.stderr)
    for kind in ([] if compute.distributed else a.cases):
        if kind == "sylda":  # the SYLDA-like example: its own scoring and table (studies/robustness_sylda.py)
            from robustness_sylda import SEEDS, line, sylda_run  # noqa: PLC0415
            from robustness_sylda import table as sylda_table  # noqa: PLC0415

            srun = []
            for dof in a.sylda_dof or [8000]:
                for seed in SEEDS[:a.sylda_seeds]:
                    r, _ = sylda_run(dof, seed)
                    srun.append(r)
                    print(line(r), file=sys.stderr, flush=True)
            sylda_rows.append(sylda_table(srun))
            continue
        elif kind == "modelform":
            from model_form import model_form_runs  # noqa: PLC0415

            gen = model_form_runs(range(a.seeds), a.tol)
        else:
            gen = beam_runs(kind, range(a.seeds), a.tol)
        for r in gen:
            runs.append(r)
            print(f"{r.case} seed {r.seed}: channels {'ok' if r.channels_exact else 'WRONG'}, planted "
                  f"{r.planted_in}/{r.planted_n}, unplanted out {r.unplanted_out}, xi_T {r.xi_T:.3f} / floor "
                  f"{r.floor:.3f} %, {r.stop}, {r.seconds:.1f} s" + (f"  [{'; '.join(r.notes)}]" if r.notes else ""),
                  file=sys.stderr, flush=True)
    if runs:
        print(table(runs))
    for rows in sylda_rows:
        print("\n" + rows)
    print(f"\n{len(runs)} runs in {time.perf_counter() - t0:.0f} s")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump([dataclasses.asdict(r) for r in runs], fh, indent=1, default=float)


if __name__ == "__main__":
    main()
