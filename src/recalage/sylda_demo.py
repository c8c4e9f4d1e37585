"""The paper's procedure on the SYLDA5-like example, with a reduced basis (``recalage demo sylda``).

Steps: build the example (initial model, truth with the Table 4 corrections, test data with three
defective channels); reduce the model on low modes plus static responses to unit loads at the
sensors (docs/reduction.md); check the reduced against the full-order CRE at the start; sensor
check, localisation and correction iterations on the reduced problem; check again at the end and,
if the reduced functional has drifted beyond the tolerance, enrich the basis at the current
parameters and continue. Prints the quality table, the defective channels, Tables 3 and 4, and
writes ``result.json`` (the beam demo's schema plus ``planted`` and ``reduction``) and figures.
"""

from __future__ import annotations

import logging
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable


from .cre.problem import CREProblem
from .cre.settings import CRESettings
from .progress import ProgressHooks
from .reduction import AdaptiveBasis, ReducedCREProblem, adapt_basis, check_reduction
from .updating.localise import localise
from .updating.loop import UpdateResult, UpdateSettings, update
from .workflow import closing_line, report_parts, result_summary, write_outputs
from .examples.sylda import DEFAULT_DOF, sylda_example

log = logging.getLogger(__name__)



def _update_settings(model) -> UpdateSettings:
    # The library's defaults (UpdateSettings()), nothing tuned to this example: the only choice is
    # which parameters are free, a property of the problem (the paper's Table 4 corrects the
    # stiffnesses, its masses are known). Measured over noise draws and sizes: docs/robustness.md.
    stiff = tuple(n for n in model.parameter_names if not n.startswith("M_"))
    return UpdateSettings(parameters=stiff)


def reduced_update(problem: ReducedCREProblem, settings: UpdateSettings, basis: AdaptiveBasis, *,
                   check: bool = True, progress: Callable[[str], None] | None = None,
                   on_evaluation=None) -> tuple[UpdateResult, int, list]:
    """The paper's loop (:func:`recalage.updating.update`) on a reduced problem whose basis follows
    the parameters: ``basis`` is the loop's adapter (extended with the responses to the pieces of
    each correction's parameters, rebuilt at the corrected values).

    Returns
    -------
    result : UpdateResult
    n_evaluations : int
        Cost-and-gradient evaluations of all the corrections.
    bases : list of int
        Basis size after every build or extension.
    """
    res = update(problem, settings, check=check, progress=progress, adapter=basis, on_evaluation=on_evaluation)
    n_eval = sum(it.correction.n_evaluations for it in res.iterations[1:] if it.correction is not None)
    return res, n_eval, list(basis.history)


def run_sylda_demo(dof: int | None = DEFAULT_DOF, out: str | Path | None = None, *,
                   progress: Callable[[str], None] | None = None, quiet: bool = False,
                   settings: UpdateSettings | None = None, cre: CRESettings | None = None,
                   n_modes_basis: int = 20, check_tol: float = 0.01, full_check: bool = True,
                   figures_on: bool = True, seed: int | None = None,
                   settings_override: Callable[[UpdateSettings], UpdateSettings] | None = None,
                   executor=None, report: Callable[[str], None] | None = None) -> dict:
    """Run the SYLDA demo; return the content of result.json.

    Parameters
    ----------
    dof : int, optional
        Target model size (None or default: 28,000).
    out : path, optional
        Directory for result.json, report.txt and figures.
    progress : callable, optional
        Receives one line per step (default: print to stderr unless ``quiet``).
    settings : UpdateSettings, optional
    cre : CRESettings, optional
    n_modes_basis : int
        Low modes in the reduced basis (plus the static responses to the 260 sensor loads).
    check_tol : float
        Relative tolerance of the reduced against the full xi_T (a-posteriori check).
    full_check : bool
        Run the full-order checks at the start and the end (one full-order cost each).
    figures_on : bool
    seed : int, optional
        Seed of the test's noise and pair rotations (default the example's).
    settings_override : callable, optional
        Applied to the demo's update settings (the command line's --delta, --xi-0, ...).
    executor : concurrent.futures.Executor, optional
        Runs the static responses of the basis and the full-order per-mode solves of the checks
        (:func:`recalage.compute.compute_executor`).
    report : callable, optional
        Receives the final report text (the content of report.txt); default: with the progress lines.
    """
    hooks = ProgressHooks.of(progress or ((lambda m: None) if quiet else (lambda m: print(m, file=sys.stderr,
                                                                                          flush=True))))
    run = _DemoRun(timings={})
    _build_example(run, DEFAULT_DOF if dof is None else dof, seed, hooks.say)
    run.cre = cre or CRESettings()
    run.settings = _demo_settings(run.model, settings, settings_override)
    _reduce(run, n_modes_basis, executor, hooks.say)
    _run_update(run, hooks)
    _truth_floor(run, hooks.say)
    if full_check:
        with _timed(run.timings, "full_checks"):
            run.checks = _full_order_checks(run.model, run.red_start, run.res, run.cre, check_tol,
                                            executor, hooks)
    run.rebuilds = run.basis.rebuilds
    run.estimate_end = run.basis.estimate(run.res.problem, run.res.values)
    hooks.say(f"a-posteriori estimate of the reduced J's relative error: start {run.estimate_start.J_relative:.1e}, "
              f"end {run.estimate_end.J_relative:.1e}")
    run.loc1 = localise(run.res.iterations[0].result, delta=run.settings.delta)  # after the sensor check
    text = _report_text(run)
    (report or hooks.say)(text)
    summary = _summary(run)
    _write_outputs(run, summary, text, out, figures_on, hooks.say)
    return summary


@dataclass
class _DemoRun:
    """What one run of the demo has built so far (filled step by step by the functions below)."""

    timings: dict
    example: object = None
    cre: CRESettings | None = None
    settings: UpdateSettings | None = None
    basis: AdaptiveBasis | None = None
    red_start: object = None        # the reduced model the update started from
    estimate_start: object = None
    initial: object = None
    loc0: object = None
    res: UpdateResult | None = None
    n_eval: int = 0
    bases: list = field(default_factory=list)
    floor: float = float("nan")
    checks: list = field(default_factory=list)
    rebuilds: int = 0
    estimate_end: object = None
    loc1: object = None

    @property
    def model(self):
        return self.example.model

    @property
    def data(self):
        return self.example.data


@contextmanager
def _timed(timings: dict, key: str):
    """Record the wall time of the block in ``timings[key]`` [s]."""
    t = time.perf_counter()
    try:
        yield
    finally:
        timings[key] = time.perf_counter() - t


def _build_example(run: _DemoRun, dof: int, seed: int | None, say) -> None:
    """The SYLDA-like example at ``dof`` (noise seed ``seed``, default the example's), one line on it."""
    with _timed(run.timings, "example"):
        run.example = sylda_example(dof, **({} if seed is None else {"seed": seed}))
    model, data = run.model, run.data
    say(f"SYLDA-like model: {model.n_dof} DOF, {model.elements.n} elements, {len(model.substructures)} "
        f"substructures, {len(model.parameters)} parameters, {data.sensors.n} channels, {data.n_modes} modes "
        f"({data.frequencies_hz.min():.1f}-{data.frequencies_hz.max():.1f} Hz)")


def _demo_settings(model, settings: UpdateSettings | None,
                   override: Callable[[UpdateSettings], UpdateSettings] | None) -> UpdateSettings:
    """``settings`` or the library's defaults with the stiffness parameters free, then ``override``."""
    s = settings or _update_settings(model)
    return s if override is None else override(s)


def _reduce(run: _DemoRun, n_modes_basis: int, executor, say) -> None:
    """The reduced basis (low modes + sensor statics, following the parameters)."""
    with _timed(run.timings, "reduce"):
        run.basis = AdaptiveBasis(run.model, run.data.sensors, n_modes=n_modes_basis, progress=say, executor=executor)
    run.red_start = run.basis.reduced
    say(f"reduced basis: {run.red_start.n_basis} vectors ({run.red_start.families}) in {run.timings['reduce']:.1f} s")


def _run_update(run: _DemoRun, hooks: ProgressHooks) -> None:
    """The a-posteriori estimate at the start, the initial evaluation and localisation, the loop."""
    problem = run.basis.problem(run.data, run.cre)
    run.estimate_start = run.basis.estimate(problem)   # a-posteriori error estimate of the reduced functional
    with _timed(run.timings, "update"):
        run.initial = problem.evaluate()
        run.loc0 = localise(run.initial, delta=run.settings.delta)
        hooks.say(f"initial model: xi_T = {run.initial.xi_T:.3f} % with all {run.data.sensors.n} channels")
        run.res, run.n_eval, run.bases = reduced_update(problem, run.settings, run.basis, progress=hooks.say,
                                                        on_evaluation=hooks.evaluation)


def _truth_floor(run: _DemoRun, say) -> None:
    """The oracle's noise floor: the planted truth scored on the same (sensor-corrected) data and norms."""
    v_true = run.example.truth.values
    with _timed(run.timings, "noise_floor"):
        run.floor = run.basis.for_evaluation(run.res.problem, v_true).evaluate(
            v_true, n_model_modes=0, element_maps=False).xi_T
    say(f"noise floor (the truth on these data): xi_T = {run.floor:.3f} %")


def _reference(run: _DemoRun) -> dict:
    """The planted parameters, name -> planted value (Table 4's reference column)."""
    return dict(run.example.planted["parameters"])


def _report_text(run: _DemoRun) -> str:
    """The printed report: the beam's blocks, the SYLDA ones before the closing line, the timings."""
    res, reference = run.res, _reference(run)
    loc1 = run.loc1
    parts = report_parts(run.initial, res, run.loc0, loc1, reference, closing=False)  # SYLDA blocks before the last line
    missed = [k for k in reference if k not in res.parameters]
    if missed:
        parts.append("Planted but not corrected: " + ", ".join(missed))
    parts.append(closing_line(res, f"noise floor (the planted truth on these data) {run.floor:.3f} %"))
    if run.checks:
        parts.append("Reduced vs full-order xi_T: " + "; ".join(
            f"{name}: {c.xi_T_reduced:.4f} vs {c.xi_T_full:.4f} % ({100 * c.relative_error:.3f} %)"
            for name, c in run.checks))
    parts.append("Timings [s]: " + ", ".join(f"{k} {v:.1f}" for k, v in run.timings.items()))
    return "\n\n".join(parts)


def _summary(run: _DemoRun) -> dict:
    """The content of result.json: the beam demo's schema plus ``planted``, ``reference``, ``reduction``."""
    res, reference, planted = run.res, _reference(run), run.example.planted
    loc1 = run.loc1
    summary = result_summary("sylda", run.model, run.data, run.cre, run.settings, run.initial, res, run.loc0, loc1,
                             reference=reference,
                             planted={"defective_sensors": list(planted["defective_sensors"]),
                                      "parameters": {k: float(v) for k, v in planted["parameters"].items()},
                                      "sensor_faults": {k: float(v) for k, v in planted["sensor_faults"].items()},
                                      "rotated_pairs": planted["rotated_pairs"]})
    summary["reference"] = {k: float(v) for k, v in reference.items()}
    summary.update(_reduction_summary(run.model, res.problem.model, run.n_eval, run.bases, run.rebuilds,
                                      run.checks, (run.estimate_start, run.estimate_end), run.timings, run.floor,
                                      summary.get("noise_floor", {})))
    return summary


def _write_outputs(run: _DemoRun, summary: dict, text: str, out, figures_on: bool, say) -> None:
    """result.json (checked finite before anything is written), report.txt and figures, published as one set."""
    from .report.export import strict_json

    summary_json = strict_json(summary, "result.json", indent=2)  # nothing written unless finite
    if out is None:
        return
    from .io.outputs import OutputSet

    res = run.res
    loc1 = run.loc1
    with OutputSet(out, info={"command": "demo sylda", "name": "sylda"}) as o:
        write_outputs(o.staging, name="sylda", command="demo sylda", summary=summary, summary_json=summary_json,
                      text=text, model=run.model, data=run.data, initial=run.initial, update=res, loc0=run.loc0,
                      loc1=loc1, inputs=[("SYLDA-like example (generated)", None)], figures_on=figures_on,
                      evaluation=False)
        o.publish()
    say(f"wrote {Path(out) / 'result.json'}")


def _full_order_checks(model, red, res, cre, check_tol, executor, hooks) -> list:
    """The reduced against the full-order xi_T at the start and the end, [(name, ReductionCheck)];
    when the end fails, the basis enriched at the final parameters (two rounds at most)."""
    final_problem = res.problem
    used = final_problem.data
    full = CREProblem(model, used, cre, norms=final_problem.G, executor=executor, progress=hooks)
    c_start = check_reduction(red, used, model.values, settings=cre, norms=final_problem.G, tol=check_tol,
                              full_problem=full)
    c_end = check_reduction(final_problem.model, used, res.values, settings=cre, norms=final_problem.G,
                            tol=check_tol, full_problem=full)
    checks = [("start", c_start), ("end", c_end)]
    hooks.say(f"reduced vs full xi_T: start {c_start.xi_T_reduced:.4f} / {c_start.xi_T_full:.4f} % "
              f"({100 * c_start.relative_error:.3f} %), end {c_end.xi_T_reduced:.4f} / {c_end.xi_T_full:.4f} % "
              f"({100 * c_end.relative_error:.3f} %)")
    if not c_end.passed:  # enrich at the final parameters (fields + responses to the corrected pieces)
        names = sorted({n for it in res.iterations for n in it.corrected})
        red_e, more = adapt_basis(final_problem.model, used, res.values, parameters=names or None,
                                  settings=cre, norms=final_problem.G, tol=check_tol, max_rounds=2)
        checks += [(f"end, enriched ({red_e.n_basis} vectors)", c) for c in more[1:]]
        hooks.say(f"basis enriched at the end: {red_e.n_basis} vectors, reduced vs full "
                  f"{100 * more[-1].relative_error:.3f} %")
    return checks


def _reduction_summary(model, red, n_eval, bases, rounds, checks, estimates, timings, floor, noise_floor) -> dict:
    """The SYLDA demo's keys of result.json beyond the beam's: sizes, the reduction, timings, floor."""
    estimate_start, estimate_end = estimates
    return {
        "n_elements": model.elements.n,
        "n_substructures": len(model.substructures),
        "n_parameters": len(model.parameters),
        "n_cost_evaluations": n_eval,
        "reduction": {"n_basis": red.n_basis, "families": red.families, "basis_sizes": bases,
                      "rebuilds": rounds,
                      "checks": [dict(c.to_dict(), at=name) for name, c in checks],
                      "estimates": {"start": estimate_start.to_dict(), "end": estimate_end.to_dict(),
                                    "what": "a-posteriori estimate of the reduced J's relative error "
                                            "(residual of the reduced fields in the full equations, "
                                            "conservative)"}},
        "timings_s": timings,
        "noise_floor": {**noise_floor, "xi_T": float(floor), "what": "xi_T of the planted truth on the same data "
                        "(defective channels corrected as the sensor check did) and norms, reduced basis rebuilt there"},
    }


def main(argv=None) -> int:  # pragma: no cover - convenience entry point
    import argparse

    p = argparse.ArgumentParser(description="SYLDA demo")
    p.add_argument("--dof", type=int, default=DEFAULT_DOF)
    p.add_argument("--out")
    p.add_argument("--quiet", action="store_true")
    p.add_argument("--no-full-check", action="store_true")
    a = p.parse_args(argv)
    run_sylda_demo(a.dof, a.out, quiet=a.quiet, full_check=not a.no_full_check)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
