"""The subcommands. Each module-level ``*_cmd`` object adds its parser and runs it."""

from __future__ import annotations

import argparse
import sys
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from ..errors import InputError


@dataclass(frozen=True)
class Source:
    """What a MODEL / MODEL_AND_DATA argument resolves to."""

    name: str
    model: object
    data: object = None
    reference: dict = field(default_factory=dict)
    planted: dict = field(default_factory=dict)
    cre: object = None
    update: object = None
    out: object = None
    outputs: dict = field(default_factory=dict)
    bdf: object = None
    compute: dict = field(default_factory=dict)
    inputs: tuple = ()


def resolve(spec: str, *, need_data: bool, strict: bool | None = None,
            drop_unobservable: bool | None = None) -> Source:
    """``example:NAME``, a study file (.toml) or, for a model alone, a Nastran deck."""
    if spec.startswith("example:"):
        from ..examples.registry import load_example

        ex = load_example(spec.split(":", 1)[1])
        src = Source(ex.name, ex.model, ex.data, ex.reference, ex.planted, update=ex.update,
                     inputs=((f"{spec} (generated)", None),))
    else:
        path = Path(spec)
        if not path.exists():
            raise InputError(f"{spec}: no such file (give a study file, a Nastran deck or example:NAME)")
        suffix = path.suffix.lower()
        if suffix == ".toml":
            from ..study import load_study

            from ..report.provenance import study_inputs

            st = load_study(path, strict=strict, drop_unobservable=drop_unobservable)
            src = Source(st.name or path.stem, st.model, st.data, {}, {}, st.cre, st.update, st.out,
                         dict(st.outputs), st.bdf, dict(st.compute), tuple(study_inputs(path)))
        elif suffix in (".bdf", ".dat", ".nas", ".blk"):
            from ..io.bdf import read_bdf

            bdf = read_bdf(path)
            src = Source(path.stem, bdf.model, bdf=bdf, inputs=(("Nastran deck", path),))
        else:
            raise InputError(f"{spec}: unknown input type '{suffix}' (expected .toml, .bdf, .dat, .nas or example:NAME)")
    if need_data and src.data is None:
        raise InputError(f"{spec}: this source has a model but no test data (use a study file or example:beam)")
    return src


def finite_float(text: str) -> float:
    """An argparse type: a finite number (ranges are checked by the settings, naming them)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
    if v != v or v in (float("inf"), float("-inf")):
        raise argparse.ArgumentTypeError(f"'{text}' is not a finite number")
    return v


def _int_at_least(lo: int, hi: int | None = None):
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"'{text}' is not an integer") from None
        if v < lo or (hi is not None and v > hi):
            raise argparse.ArgumentTypeError(f"{v} must be >= {lo}" + ("" if hi is None else f" and <= {hi}"))
        return v

    parse.__name__ = "integer"
    return parse


positive_int = _int_at_least(1)


def check_output_dir(path, what: str = "--out") -> Path:
    """Refuse, before any computation, an output directory that cannot be one (InputError).

    ``path`` may exist (a directory) or not (created later): an existing file, a file among its
    parents or a non-writable parent is an error naming it.
    """
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise InputError(f"{what} {path}: exists and is not a directory")
    q = p
    while not q.exists():
        if q.parent == q:
            break
        q = q.parent
    if q.exists() and not q.is_dir():
        raise InputError(f"{what} {path}: {q} is a file, not a directory")
    import os

    if q.exists() and not os.access(q, os.W_OK | os.X_OK):
        raise InputError(f"{what} {path}: {q} is not writable")
    return p


def _drop_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--drop-unobservable", action="store_true",
                   help="drop, with a warning, channels on a constrained DOF or one the model lacks "
                        "(default: an error; the study key sensors.drop_unobservable)")


def _cre_options() -> dict:
    """CRE settings on the command line: name -> argparse type, or the choices of a string setting."""
    from ..cre.settings import NORM_MASSES, NORMS
    from ..fe.linalg import SOLVERS

    return {"r": finite_float, "gamma": finite_float, "norm": tuple(n for n in NORMS if n != "user"),
            "norm_mass": NORM_MASSES, "norm_scale": finite_float, "solver": SOLVERS}


def _update_options() -> dict:
    """Updating settings on the command line (as :func:`_cre_options`)."""
    return {"delta": finite_float, "xi_0": _xi_0_arg, "max_iterations": _int_at_least(0, 1000)}


def _setting_args(group, cls, options: dict) -> None:
    """One option a setting; its help and default are the settings class's (recalage.settings_doc)."""
    from ..settings_doc import setting_help

    for name, kind in options.items():
        typ, choices = (None, kind) if isinstance(kind, tuple) else (kind, None)
        group.add_argument("--" + name.replace("_", "-"), dest=name, type=typ, choices=choices,
                           help=setting_help(cls, name).replace("%", "%%"))


def _with_args(args, cls, options: dict, base=None):
    """``base`` (default: the class's defaults) with the settings given on the command line."""
    import dataclasses

    kw = {k: getattr(args, k) for k in options if getattr(args, k, None) is not None}
    return dataclasses.replace(base or cls(), **kw)


def _cre_args(p: argparse.ArgumentParser) -> None:
    from ..cre.settings import CRESettings

    _setting_args(p.add_argument_group("CRE settings (override the study file)"), CRESettings, _cre_options())


def _cre_settings(args, base=None):
    from ..cre.settings import CRESettings

    return _with_args(args, CRESettings, _cre_options(), base)


def _print(text: str) -> None:
    sys.stdout.write(text + "\n")


def _compute_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("distributed runs (override [compute] of the study file; docs/distributed.md)")
    g.add_argument("--scheduler", metavar="ADDRESS",
                   help="address of a running dask.distributed scheduler (tcp://host:8786 or a scheduler .json file)")
    g.add_argument("--workers", type=positive_int, metavar="N", help="start a local Dask cluster with N worker processes")


def _compute_settings(args, src=None):
    from ..compute import ComputeSettings

    base = dict(src.compute) if src is not None else {}
    if getattr(args, "scheduler", None):
        base["scheduler"] = args.scheduler
        base.pop("workers", None)
    if getattr(args, "workers", None) is not None:
        if args.workers < 1:
            raise InputError(f"--workers must be a positive integer, got {args.workers}")
        base["workers"] = args.workers
        if not getattr(args, "scheduler", None):
            base.pop("scheduler", None)
    return ComputeSettings(**base)


def _progress(args):
    from .progress import TerminalProgress

    return TerminalProgress(quiet=getattr(args, "quiet", False))


def _report(out, ctx, figures: bool = True) -> list:
    from ..report.html import write_report

    return write_report(out, ctx, figures=figures)


# --------------------------------------------------------------------------- modes
def modes_cmd(args) -> int:
    from ..fe.eigen import modes

    src = resolve(args.model, need_data=False)
    m = src.model
    r = modes(m.stiffness(), m.mass(), args.n, solver=args.solver)
    if args.json:
        from .main import print_json

        print_json({"frequencies_hz": [float(f) for f in r.frequencies_hz], "n_dof": int(m.n_dof)})
        return 0
    from ..text import text_table

    _print(text_table(["mode", "f [Hz]"], [[str(i + 1), f"{f:.5g}"] for i, f in enumerate(r.frequencies_hz)],
                      f"{src.name}: {m.n_dof} DOF, {len(m.substructures)} substructures, "
                      f"{len(m.parameters)} parameters"))
    return 0


# --------------------------------------------------------------------------- evaluate
@dataclass
class _Session:
    """What evaluate and sensors share: the source, the CRE settings, the problem, the warnings."""

    src: Source
    cre: object
    problem: object
    logged: list
    hooks: object


@contextmanager
def _session(args):
    """The source of ``args`` resolved, the CRE settings with the command line's, its problem on the
    compute executor (``[compute]``, --workers/--scheduler), warnings captured for the report and
    progress shown while the block runs."""
    from ..compute import compute_executor
    from ..cre.forced import problem_for
    from ..report.logcapture import captured_warnings

    if args.out:
        check_output_dir(args.out)
    src = resolve(args.source, need_data=True, strict=getattr(args, "strict", None) or None,
                  drop_unobservable=args.drop_unobservable or None)
    prog = _progress(args)
    hooks = prog.hooks()
    cre = _cre_settings(args, src.cre)
    try:
        with captured_warnings() as logged, compute_executor(_compute_settings(args, src)) as ex:
            problem = problem_for(src.model, src.data, cre, executor=ex,
                                  progress=hooks)
            yield _Session(src, cre, problem, logged, hooks)
    finally:
        prog.close()


def evaluate_cmd(args) -> int:
    from ..report.tables import contribution_table, mode_table

    with _session(args) as session:
        res = session.problem.evaluate()
    src, cre, logged = session.src, session.cre, session.logged
    from ..report.export import check_finite_result

    check_finite_result(res, f"{args.source}: evaluation")  # nothing printed or written unless finite
    if args.json:
        from .main import print_json

        print_json(res.to_dict())
        return 0
    if hasattr(src.data, "n_excitations"):  # FRF data: a table per frequency line
        from ..report.tables import frf_line_table

        d = src.data
        _print(frf_line_table(res, f"{src.name}: {src.model.n_dof} DOF, {d.n_freq} frequency lines x "
                                   f"{d.n_excitations} excitations, {d.sensors.n} channels ({d.quantity} per force)"))
    else:
        _print(mode_table(res, f"{src.name}: {src.model.n_dof} DOF, {src.data.n_modes} modes, "
                               f"{src.data.sensors.n} channels"))
    _print("")
    _print(contribution_table(res.substructure_names, res.substructure_T, "Substructures by contribution (eq. 15)"))
    _print("")
    _print(contribution_table(res.sensor_labels, res.sensor_T, "Sensors by contribution (eq. 20)",
                              top=args.top, what="sensor"))
    if args.out:
        from ..report.export import write_evaluation

        from ..io.outputs import OutputSet
        from ..report.html import ReportContext

        with OutputSet(args.out, info={"command": "evaluate", "name": src.name}) as o:  # published as one set
            files = write_evaluation(res, src.model, o.staging, bdf=src.bdf)
            files += _report(o.staging, ReportContext(
                name=src.name, command="evaluate", summary=res.to_dict(), model=src.model, data=src.data, initial=res,
                settings=_settings_of(cre), inputs=src.inputs, warnings=tuple(logged)))
            files = o.publish(files)
        for f in files:
            _print(f"wrote {f}")
    return 0


def _settings_of(cre) -> dict:
    return {k: getattr(cre, k) for k in ("r", "gamma", "norm", "norm_mass", "norm_scale", "solver")
            if hasattr(cre, k)}


# --------------------------------------------------------------------------- sensors
def sensors_cmd(args) -> int:
    from ..updating.sensors import check_sensors

    with _session(args) as session:
        hooks = session.hooks
        rep = check_sensors(session.problem, correct=not args.remove_only,
                            progress=hooks)
    src, cre, logged = session.src, session.cre, session.logged
    if args.json:
        from .main import print_json

        print_json({"defective_sensors": rep.defective, "actions": [a.to_dict() for a in rep.actions],
                    "indicator": {l: float(v) for l, v, _ in rep.initial.ranking()},
                    "z": {l: float(z) for l, _, z in rep.initial.ranking()}})
        _sensor_report(args, src, rep, cre, logged)
        return 0
    from ..text import text_table

    rows = [[l, f"{v:.4e}", f"{z:.1f}", "*" if l in rep.initial.outliers else ""]
            for l, v, z in rep.initial.ranking()[: args.top]]
    _print(text_table(["sensor", "indicator", "robust z", "outlier"], rows, "Sensor indicator over modes (eq. 20)"))
    if rep.actions:
        for a in rep.actions:
            _print(f"{'/'.join(a.sensors)}: {a.diagnosis} -> {a.action}"
                   + ("" if a.to_dict()["factor"] is None else f" (factor {a.factor:.4g})"))
    else:
        _print("no defective channel found")
    _sensor_report(args, src, rep, cre, logged)
    return 0


def _sensor_report(args, src, rep, cre, logged) -> None:
    if args.out:
        from ..io.outputs import OutputSet
        from ..report.html import ReportContext

        summary = {"defective_sensors": rep.defective, "sensor_actions": [a.to_dict() for a in rep.actions]}
        with OutputSet(args.out, info={"command": "sensors", "name": src.name}) as o:  # published as one set
            files = o.publish(_report(o.staging, ReportContext(
                name=src.name, command="sensors", summary=summary, model=src.model, data=src.data, sensors=rep,
                settings=_settings_of(cre), inputs=src.inputs, warnings=tuple(logged))))
        for f in files:
            print(f"wrote {f}", file=sys.stderr if args.json else sys.stdout)


# --------------------------------------------------------------------------- run / demo
def _update_settings(args, base=None):
    from ..updating.loop import UpdateSettings

    return _with_args(args, UpdateSettings, _update_options(), base)


def _xi_0_arg(text: str):
    """--xi-0: a non-negative number or 'auto'."""
    if text == "auto":
        return text
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number or 'auto', got {text!r}") from None
    if not v >= 0 or v == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a non-negative number or 'auto', got {text!r}")
    return v


def _update_args(p) -> None:
    from ..updating.loop import UpdateSettings

    _setting_args(p.add_argument_group("updating (override the study file; or the demo's library defaults)"),
                  UpdateSettings, _update_options())


def _run_source(src, args, out, command: str = "run") -> int:
    from ..compute import compute_executor
    from ..workflow import run_procedure

    outputs = src.outputs
    prog = _progress(args)
    with compute_executor(_compute_settings(args, src)) as ex:
        try:
            pr = run_procedure(src.model, src.data, cre=_cre_settings(args, src.cre),
                               settings=_update_settings(args, src.update),
                               reference=src.reference, planted=src.planted, out=out, name=src.name,
                               figures_on=outputs.get("figures", True) and not getattr(args, "no_figures", False),
                               vtk=outputs.get("vtk", True), bdf=src.bdf, progress=prog.hooks(), executor=ex,
                               inputs=src.inputs, command=command, bdf_patch=outputs.get("bdf_patch", True),
                               resume=getattr(args, "resume", False))
        finally:
            prog.close()
    _print(pr.text)
    for f in pr.files:
        _print(f"wrote {f}")
    return 0


def run_cmd(args) -> int:
    if args.out:
        check_output_dir(args.out)
    src = resolve(args.study, need_data=True, strict=getattr(args, "strict", None) or None,
                  drop_unobservable=args.drop_unobservable or None)
    out = args.out or src.out
    if out is None:
        raise InputError("give --out DIR (or [output] dir in the study file)")
    check_output_dir(out, "--out" if args.out else "outputs.directory")
    return _run_source(src, args, out)


def demo_cmd(args) -> int:
    if args.out:
        check_output_dir(args.out)
    if args.name == "beam":
        from ..examples.registry import beam_case

        ex = beam_case(args.case)
        src = Source(ex.name, ex.model, ex.data, ex.reference, ex.planted, update=ex.update,
                     inputs=((f"beam example, {args.case} case (generated)", None),))
        return _run_source(src, args, args.out, command=f"demo beam --case {args.case}")
    if args.name == "beam-frf":
        from ..examples.registry import load_example

        ex = load_example("beam-frf")
        src = Source(ex.name, ex.model, ex.data, ex.reference, ex.planted, update=ex.update,
                     inputs=(("beam FRF example (generated)", None),))
        return _run_source(src, args, args.out, command="demo beam-frf")
    if args.name == "sylda":
        try:
            from ..sylda_demo import run_sylda_demo
        except ImportError as exc:
            raise InputError(f"the sylda demo is not available in this build ({exc})") from None
        from ..compute import compute_executor

        # the library's defaults (stiffness parameters free), with what the command line overrides
        prog = _progress(args)
        with compute_executor(_compute_settings(args)) as ex:
            try:
                run_sylda_demo(dof=args.dof, out=args.out, quiet=args.quiet, cre=_cre_settings(args),
                               settings_override=lambda s: _update_settings(args, s),
                               figures_on=not args.no_figures, progress=prog.hooks(),
                               executor=ex, report=_print)  # returns the result.json dict
            finally:
                prog.close()
        return 0
    raise InputError(f"unknown demo '{args.name}'")


def example_cmd(args) -> int:
    from ..examples.registry import EXAMPLES, _load_optional

    if args.action == "list":
        _load_optional()
        for n in sorted(EXAMPLES):
            _print(f"example:{n}")
        return 0
    if not args.name or not args.directory:
        raise InputError("usage: recalage example export NAME DIR")
    from ..study import export_example

    for f in export_example(args.name, args.directory, force=args.force):
        _print(f"wrote {f}")
    return 0


@dataclass(frozen=True)
class _Cmd:
    name: str
    help: str
    func: Callable
    setup: Callable

    def add_parser(self, sub) -> None:
        p = sub.add_parser(self.name, help=self.help, description=self.help)
        self.setup(p)
        p.set_defaults(func=self.func)


def _strict_arg(p) -> None:
    p.add_argument("--strict", action="store_true",
                   help="refuse a UFF file with datasets recalage would skip (default: skip them with a warning)")


def _modes_setup(p):
    p.add_argument("model", help="study file, Nastran deck, or example:NAME")
    p.add_argument("--n", type=positive_int, default=10, help="number of modes (default 10)")
    p.add_argument("--json", action="store_true", help='print {"frequencies_hz": [...], "n_dof": N} only')
    p.add_argument("--solver", default="auto", choices=["auto", "pardiso", "superlu"])


def _evaluate_setup(p):
    p.add_argument("source", help="study file or example:NAME (model and test data)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--top", type=positive_int, default=30, help="sensors listed (default 30)")
    p.add_argument("--out", help="also write report.html, CSV tables and a VTK error map to this directory")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    _strict_arg(p)
    _drop_arg(p)
    _cre_args(p)
    _compute_args(p)


def _sensors_setup(p):
    p.add_argument("source", help="study file or example:NAME")
    p.add_argument("--json", action="store_true")
    p.add_argument("--top", type=positive_int, default=30)
    p.add_argument("--remove-only", action="store_true", help="flag and remove, do not try corrections")
    p.add_argument("--out", help="write report.html (and its figures) to this directory")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    _strict_arg(p)
    _drop_arg(p)
    _cre_args(p)
    _compute_args(p)


def _run_setup(p):
    p.add_argument("study", help="study file (or example:NAME)")
    p.add_argument("--out", help="output directory (result.json, report.txt, figures)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.add_argument("--no-figures", action="store_true", help="report.html without figures, no PNG files")
    _strict_arg(p)
    p.add_argument("--resume", action="store_true",
                   help="continue a killed run from its last complete iteration (checkpoint in the output directory)")
    _drop_arg(p)
    _cre_args(p)
    _update_args(p)
    _compute_args(p)


def _demo_setup(p):
    p.add_argument("name", choices=["beam", "beam-frf", "sylda"])
    p.add_argument("--case", default="paper", choices=["paper", "remark"], help="beam: paper or remark case")
    p.add_argument("--dof", type=positive_int, default=None, help="sylda: model size in DOF (default about 28,000)")
    p.add_argument("--out", default=None, help="output directory")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.add_argument("--no-figures", action="store_true", help="report.html without figures, no PNG files")
    _cre_args(p)
    _update_args(p)
    _compute_args(p)


def _example_setup(p):
    p.add_argument("action", choices=["list", "export"])
    p.add_argument("name", nargs="?")
    p.add_argument("directory", nargs="?")
    p.add_argument("--force", action="store_true", help="export: overwrite files that exist in DIR")


COMMANDS = [
    _Cmd("modes", "first modes of a model", modes_cmd, _modes_setup),
    _Cmd("evaluate", "CRE of a model against a test: per mode, per substructure, per sensor", evaluate_cmd,
         _evaluate_setup),
    _Cmd("sensors", "find, diagnose and correct defective channels", sensors_cmd, _sensors_setup),
    _Cmd("run", "the whole procedure: sensors, localisation, correction", run_cmd, _run_setup),
    _Cmd("demo", "the paper's examples end to end", demo_cmd, _demo_setup),
    _Cmd("example", "list bundled examples or export one as a study file", example_cmd, _example_setup),
]
