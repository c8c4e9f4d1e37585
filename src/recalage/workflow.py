"""The paper's whole procedure on a model and a test, with its report (result.json, tables, figures).

Used by ``recalage demo`` and ``recalage run``. ``result.json`` (schema ``recalage.result/1``,
docs/result-json.md) and the other outputs are staged and published as one set
(:class:`recalage.io.outputs.OutputSet`); the loop is checkpointed after every iteration
(:class:`recalage.checkpoint.Checkpoint`) so that ``resume=True`` continues a killed run.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from .cre.forced import problem_for
from .reduction.forced import forced_adapter
from .cre.problem import CREProblem, CREResult
from .cre.settings import CRESettings
from .fe.linalg import solver_report
from .io.atomic import atomic_open
from .io.outputs import OutputSet
from .measurement.modal_data import ModalData
from .model.model import Model
from .progress import ProgressHooks
from .report import tables
from .report.logcapture import captured_warnings
from .updating.localise import localise
from .updating.loop import UpdateResult, UpdateSettings, update

log = logging.getLogger(__name__)

SCHEMA = "recalage.result/1"


@dataclass(frozen=True)
class ProcedureResult:
    """Outcome of :func:`run_procedure`.

    Attributes
    ----------
    initial : CREResult
        Evaluation of the initial model with all the channels.
    update : UpdateResult
        Sensor report and iteration history.
    summary : dict
        The content of result.json.
    text : str
        The printed report.
    files : tuple of Path
        Files written.
    """

    initial: CREResult
    update: UpdateResult
    summary: dict
    text: str
    files: tuple = field(default=())


def run_procedure(model: Model, data: ModalData, *, cre: CRESettings | None = None,
                  settings: UpdateSettings | None = None, check_sensors: bool = True,
                  reference: dict | None = None, planted: dict | None = None, out: str | Path | None = None,
                  figures_on: bool = True, name: str = "", progress: Callable[[str], None] | ProgressHooks | None = None,
                  executor=None, vtk: bool = True, bdf=None, inputs=(), command: str = "run",
                  noise=None, bdf_patch: bool = False, resume: bool = False) -> ProcedureResult:
    """Sensor check, localisation, correction loop; report.

    Parameters
    ----------
    model : Model
    data : ModalData
    cre : CRESettings, optional
    settings : UpdateSettings, optional
    check_sensors : bool
    reference : dict, optional
        Known true parameter values (synthetic examples), for Table 1.
    planted : dict, optional
        What a synthetic example planted, copied to result.json.
    out : path, optional
        Directory for result.json, report.txt, CSV tables, the VTK error map and figures (created).
    vtk : bool
        Write ``final_cre_map.vtu`` (per-element CRE of the final model, fields U) for ParaView.
    bdf : BdfResult, optional
        The Nastran deck the model came from (node frames for the VTK file).
    progress : callable or ProgressHooks, optional
        Step lines (a callable) or :class:`recalage.progress.ProgressHooks` (steps, per-mode
        solves, correction evaluations).
    executor : concurrent.futures.Executor, optional
        Runs the per-mode solves (:func:`recalage.compute.compute_executor` for Dask).
    inputs : sequence of (label, path or None)
        Input files, checksummed in report.html's provenance.
    command : str
        What runs the procedure (named in report.html).
    noise : NoiseModel, optional
        Noise level of the shapes (default: the data's ``std``, else estimated from the data).
    bdf_patch : bool
        Also write ``updated_properties.bdf`` (needs ``bdf``).
    resume : bool
        Continue from the checkpoint in ``out`` (an InputError if it was written for other inputs
        or settings; from the start when there is none).

    Notes
    -----
    With ``out``, the folder is checked, locked and cleaned of a killed run's leftovers before any
    computation; the loop is checkpointed there after every iteration; the files are written into
    a staging folder and published as one set at the end (docs/result-json.md, "Output folders").
    """
    outset = None if out is None else OutputSet(out, info={"command": command, "name": name or model.name}).open()
    try:
        with captured_warnings() as logged:
            return _run_procedure(model, data, cre, settings, check_sensors, reference, planted, outset, figures_on,
                                  name, progress, executor, vtk, bdf, inputs, command, logged, noise, bdf_patch, resume)
    finally:
        if outset is not None:
            outset.close()


def _settings_dict(cre: CRESettings, settings: UpdateSettings, noise=None) -> dict:
    return {"r": cre.r, "gamma": cre.gamma, "norm": cre.norm, "norm_mass": cre.norm_mass,
            "norm_scale": cre.norm_scale, "noise": None if noise is None else repr(noise),
            **{k: (list(v) if isinstance(v, tuple) else v) for k, v in settings.__dict__.items()}}


def _checkpoint(outset, model, data, problem, settings, check_sensors, inputs, resume, noise, say):
    """(Checkpoint, LoopState to resume from or None) of a run publishing into ``outset``."""
    from .checkpoint import Checkpoint, fingerprint

    files = [p for item in inputs for p in ([item[1]] if isinstance(item, tuple) else [item]) if p is not None]
    ckpt = Checkpoint(outset.control, fingerprint(model, data, _settings_dict(problem.settings, settings, noise)
                                                  | {"check_sensors": bool(check_sensors)}, files))
    start = None
    if resume:
        start = ckpt.load()
        say("no checkpoint to resume from: starting from the beginning" if start is None else
            f"resuming from the checkpoint after iteration {start.iterations[-1].number}")
    elif ckpt.exists():
        say("an interrupted run's checkpoint is there: starting again (--resume continues it)")
    return ckpt, start


def _run_procedure(model, data, cre, settings, check_sensors, reference, planted, outset, figures_on, name, progress,
                   executor, vtk, bdf, inputs, command, logged, noise=None, bdf_patch=False,
                   resume=False) -> ProcedureResult:
    hooks = ProgressHooks.of(progress)
    say = hooks.say
    problem = problem_for(model, data, cre, executor=executor, progress=hooks)
    # FRFs on a large model: the forced CRE on a reduced basis that follows the corrections
    problem, adapter = forced_adapter(problem, say=say, executor=executor)
    ckpt, start = (None, None) if outset is None else _checkpoint(
        outset, model, data, problem, settings or UpdateSettings(), check_sensors, inputs, resume, noise, say)
    initial = problem.evaluate()
    loc0 = localise(initial, delta=(settings or UpdateSettings()).delta)
    say(f"initial model: xi_T = {initial.xi_T:.3f} % with all {data.sensors.n} channels")
    res = update(problem, settings, check=check_sensors, progress=say, on_evaluation=hooks.evaluation, noise=noise,
                 on_iteration=None if ckpt is None else ckpt.save, start=start, adapter=adapter)
    loc1 = localise(res.iterations[0].result, delta=(settings or UpdateSettings()).delta)
    parts = report_parts(initial, res, loc0, loc1, reference)
    text = "\n\n".join(parts)
    summary = result_summary(name or model.name, model, data, problem.settings, settings or UpdateSettings(),
                             initial, res, loc0, loc1, reference=reference, planted=planted)
    from .report.export import check_finite_result, strict_json

    # nothing is written (or printed) unless every number is finite
    summary_json = strict_json(summary, "result.json", indent=2)
    check_finite_result(initial, "initial evaluation")
    check_finite_result(res.final.result, "final evaluation")
    files = []
    if outset is not None:
        files = write_outputs(outset.staging, name=name or model.name, command=command, summary_json=summary_json,
                              summary=summary, text=text, model=model, data=data, initial=initial, update=res,
                              loc0=loc0, loc1=loc1, inputs=inputs, warnings=logged, figures_on=figures_on,
                              vtk=vtk, bdf=bdf if bdf_patch else None, evaluation_bdf=bdf)
        files = outset.publish(files)  # published as one set
        ckpt.clear()
    return ProcedureResult(initial, res, summary, text, tuple(files))


def write_outputs(out: Path, *, name: str, command: str, summary: dict, text: str, model: Model, data,
                  initial: CREResult, update: UpdateResult, loc0, loc1, inputs=(), warnings=(),
                  figures_on: bool = True, evaluation: bool = True, vtk: bool = True, bdf=None,
                  evaluation_bdf=None, summary_json: str | None = None) -> list[Path]:
    """Write the outputs of a run into ``out`` (the staging folder of an OutputSet); the one writer.

    Files, in this order: ``result.json`` (``summary``, strict finite JSON), ``report.txt``
    (``text``), the final evaluation's CSV tables and VTK error map (``evaluation``; ``vtk``;
    ``evaluation_bdf`` gives the VTK frames of a Nastran model), ``report.html`` and its figures,
    and the updated property cards ``updated_properties.bdf`` when ``bdf`` (a BdfResult) is given.

    Returns
    -------
    list of Path
        The files written, for :meth:`recalage.io.outputs.OutputSet.publish`.
    """
    from .report.export import strict_json

    files = []
    with atomic_open(out / "result.json") as fh:
        fh.write(strict_json(summary, "result.json", indent=2) if summary_json is None else summary_json)
    files.append(out / "result.json")
    with atomic_open(out / "report.txt") as fh:
        fh.write(text + "\n")
    files.append(out / "report.txt")
    if evaluation:
        from .report.export import write_evaluation

        files += write_evaluation(update.final.result, model, out, prefix="final_", vtk=vtk, bdf=evaluation_bdf)
    files += write_html_report(out, name=name, command=command, summary=summary, model=model, data=data,
                               initial=initial, update=update, loc0=loc0, loc1=loc1, inputs=inputs,
                               warnings=warnings, figures_on=figures_on,
                               extra={"vtu": vtk} if evaluation else None)
    if bdf is not None:
        from .io.bdf_write import write_bdf_patch

        files.append(write_bdf_patch(out / "updated_properties.bdf", bdf, update.values))
    return files


def closing_line(res: UpdateResult, note: str | None = None) -> str:
    """The report's last line: xi_T from start to end, why the loop stopped, and ``note`` (default:
    the noise-floor verdict, when there is a floor)."""
    if note is None and getattr(res, "noise_floor", None) is not None:
        note = res.noise_floor.verdict(res.final.xi_T)
    return (f"xi_T: {res.iterations[0].xi_T:.3f} % -> {res.final.xi_T:.3f} % ({res.stop_reason})"
            + (f"; {note}" if note else ""))


def report_parts(initial: CREResult, res: UpdateResult, loc0, loc1, reference: dict | None = None, *,
                 closing: bool = True) -> list[str]:
    """The printed report as a list of blocks: initial quality, sensors, localisations, Tables 3, 4, 1.

    The last block is :func:`closing_line` unless ``closing`` is False (a caller that adds its own
    blocks before it, as the SYLDA demo does).
    """
    rep = res.sensors
    it0 = res.iterations[0]
    final_params = res.parameters
    parts = [tables.mode_table(initial, "Initial quality (all channels)"),
             tables.contribution_table(initial.sensor_labels, initial.sensor_T,
                                       "Sensor indicator over modes (eq. 20), all channels", top=15, what="sensor")]
    if rep is not None:
        if rep.actions:
            lines = ["Defective channels:"]
            for a in rep.actions:
                fac = "" if a.to_dict()["factor"] is None else f", factor {a.factor:.4g}"
                lines.append(f"  {'/'.join(a.sensors)}: {a.diagnosis} -> {a.action}{fac} (z = {a.z_before:.1f})")
            parts.append("\n".join(lines))
        else:
            parts.append("Defective channels: none found")
    parts.append(tables.contribution_table(loc0.labels, loc0.contributions, "Localisation with all channels (eq. 15)",
                                           top=30))
    parts.append(tables.contribution_table(loc1.labels, loc1.contributions,
                                           "Localisation after sensor handling (eq. 15)", top=30))
    parts.append(tables.history_table(res.iterations))
    if final_params:
        parts.append(tables.correction_table({n: it0.parameters[n] for n in final_params}, final_params, reference,
                                             getattr(res, "uncertainty", None)))
    parts += statistics_parts(res)
    why = [f"  {it.number}: {it.reason}" for it in res.iterations if it.reason]
    if why:
        parts.append("Why each iteration chose what it chose:\n" + "\n".join(why))
    limits = res.limits()
    if limits:
        parts.append("Limits met:\n" + "\n".join(f"  {line}" for line in limits))
    if closing:
        parts.append(closing_line(res))
    return parts


def statistics_parts(res: UpdateResult) -> list[str]:
    """The noise floor, the parameters' correlations and the uncertainty warnings, in words."""
    out = []
    fl = getattr(res, "noise_floor", None)
    if fl is not None:
        out.append(f"Noise floor of xi_T: {fl.value:.3f} % (90 % band {fl.low:.3f}-{fl.high:.3f} %), noise "
                   f"{fl.noise.describe()}; the final model is {fl.verdict(res.final.xi_T)}")
    u = getattr(res, "uncertainty", None)
    if u is not None:
        free = [n for n in u.names if n not in u.bounds]
        if len(free) > 1:
            idx = [u.names.index(n) for n in free]
            rows = [[a] + [f"{u.correlation[i, k]:+.3f}" for k in idx] for a, i in zip(free, idx)]
            out.append(tables.text_table(["parameter"] + free, rows,
                                         "Correlation of the corrected parameters (95 % intervals in Table 1)"))
        if u.warnings:
            out.append("Limits of the identification:\n" + "\n".join(f"  - {w}" for w in u.warnings))
    return out


def result_summary(name: str, model: Model, data: ModalData, cre: CRESettings, settings: UpdateSettings,
                   initial: CREResult, res: UpdateResult, loc0, loc1, *, reference: dict | None = None,
                   planted: dict | None = None) -> dict:
    """The content of result.json (schema ``recalage.result/1``, docs/result-json.md)."""
    rep = res.sensors
    it0 = res.iterations[0]
    final_params = res.parameters
    summary = {
        "schema": SCHEMA,
        "name": name,
        "n_dof": model.n_dof,
        "n_modes": initial.xi.shape[0],   # FRF data: the (line, excitation) cases
        "n_sensors": data.sensors.n,
        "settings": {"r": cre.r, "gamma": cre.gamma, "norm": cre.norm, "norm_mass": cre.norm_mass,
                     "norm_scale": cre.norm_scale,
                     **{k: (list(v) if isinstance(v, tuple) else v) for k, v in settings.__dict__.items()}},
        "defective_sensors": [] if rep is None else rep.defective,
        "sensor_actions": [] if rep is None else [a.to_dict() for a in rep.actions],
        "sensor_indicator_initial": {s: float(v) for s, v in zip(initial.sensor_labels, initial.sensor_T)},
        "localization_initial": loc0.to_dict(),
        "localization": loc1.to_dict(),
        "xi_T_all_channels": initial.xi_T,
        "xi_T_initial": it0.xi_T,
        "xi_T_final": res.final.xi_T,
        "stop_reason": res.stop_reason,
        "iterations": [it.to_dict() for it in res.iterations],
        "parameters": {k: float(v) for k, v in final_params.items()},
        "initial_parameters": {k: float(it0.parameters[k]) for k in final_params},
        "at_bounds": res.at_bounds,
        "uncorrectable": res.uncorrectable,
        "limits": res.limits(),
        "solver": {k: v for k, v in solver_report().items() if k != "factorizations"},  # PARDISO or SuperLU, and why
        # (the per-process counts are left out: a resumed run makes fewer factorisations)
    }
    fl = getattr(res, "noise_floor", None)
    if fl is not None:
        summary["noise_floor"] = {"value": fl.value, "low": fl.low, "high": fl.high, "source": fl.source,
                                  "noise": fl.noise.to_dict(), "method": fl.method,
                                  "verdict": fl.verdict(res.final.xi_T),
                                  "per_mode": {str(k): float(v) for k, v in zip(fl.mode_labels, fl.per_mode)}}
    u = getattr(res, "uncertainty", None)
    if u is not None:
        summary["uncertainty"] = u.to_dict()
        summary["parameter_correlation"] = u.correlation_dict()
        summary["uncertainty_warnings"] = list(u.warnings)
    if hasattr(data, "n_excitations"):
        summary["frf"] = {"lines_hz": [float(x) for x in data.frequencies_hz], "excitations": list(data.excitations.labels),
                          "quantity": data.quantity, "estimator": data.estimator,
                          "xi_per_line_initial": [float(x) for x in it0.result.line_xi()],
                          "xi_per_line_final": [float(x) for x in res.final.result.line_xi()],
                          "force_indicator_final": {str(k): float(v) for k, v in
                                                    zip(data.excitations.labels, res.final.result.force_T)}}
    if reference:
        summary["reference"] = {k: float(v) for k, v in reference.items() if k in final_params}
    if planted:
        summary["planted"] = planted
    return summary


def write_html_report(out: Path, *, name: str, command: str, summary: dict, model: Model, data: ModalData,
                      initial: CREResult, update: UpdateResult, loc0, loc1, inputs=(), warnings=(),
                      figures_on: bool = True, extra: dict | None = None) -> list[Path]:
    """report.html (self-contained) and its figures as PNG files in ``out`` (docs/report.md)."""
    from .report.html import ReportContext, write_report

    ctx = ReportContext(name=name, command=command, summary=summary, model=model, data=data, initial=initial,
                        final=update.final.result, update=update, sensors=update.sensors,
                        settings=summary.get("settings", {}), inputs=tuple(inputs), warnings=tuple(warnings),
                        extra={"localisations": (("all channels", loc0), ("after sensor handling", loc1)),
                               **(extra or {})})
    return write_report(out, ctx, figures=figures_on)
