"""The study file (TOML): model source, test source, sensor mapping, parameters, settings, outputs.

``load_study(path) -> Study``. Every key is checked: an unknown key is reported with the file, the
table and the nearest valid key; relative paths are relative to the study file; lengths of the
model and of the test must be in the same declared unit. docs/study-file.md documents the format
with a complete example. ``export_example(name, directory)`` writes a bundled example as a study
file plus its data files.
"""

from __future__ import annotations

import dataclasses
import difflib
import logging
import os
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .cre.settings import NORMS, CRESettings
from .settings_doc import field_kinds
from .updating.loop import UpdateSettings
from .cre.checks import check_parameters
from .errors import InputError, ModelError, shown
from .measurement import ModalData, Sensors

LENGTH_UNITS = {"m": 1.0, "mm": 1e-3, "cm": 1e-2, "in": 0.0254, "ft": 0.3048}
FREQUENCY_UNITS = ("Hz", "rad/s")

#: valid keys of each table (None: free-form table)
SCHEMA: dict[str, dict[str, Any]] = {
    "": {"study": dict, "model": dict, "test": dict, "sensors": dict, "parameters": list, "settings": dict,
         "outputs": dict, "compute": dict, "frequencies": dict, "damping": dict},
    "study": {"name": str, "description": str},
    "model": {"source": str, "path": str, "example": str, "substructures": dict, "mass": str, "spc_id": int,
              "length_unit": str, "k": (dict, str), "m": (dict, str), "k0": str, "m0": str, "dof_labels": str,
              "dampers": str, "c": (dict, str), "d": (dict, str), "c0": str, "d0": str},
    "test": {"source": str, "path": str, "geometry": str, "frequencies": (str, list), "shapes": str,
             "sensors": str, "dofs": (str, list), "quantity": str, "length_unit": str, "frequency_unit": str,
             "example": str, "strict": bool, "data": str, "frf": str, "excitations": str, "estimator": str,
             "complex_modes": str},
    "sensors": {"mapping": str, "tolerance": (float, int), "node_map": dict, "channels": list, "exclude": list,
                "rotations": bool, "drop_unobservable": bool},
    "parameters": {"name": str, "substructure": str, "kind": str, "property": str, "pieces": list,
                   "value": (float, int), "lower": (float, int), "upper": (float, int), "exponent": (float, int),
                   "unit": str, "matrix": str},
    "settings": {},  # filled below from CRESettings and UpdateSettings
    "outputs": {"directory": str, "json": bool, "csv": bool, "vtk": bool, "bdf_patch": bool, "figures": bool},
    "compute": {"scheduler": str, "workers": int, "threads_per_worker": int, "memory_limit": str},
}
from .io.frf_study import DAMPING_SCHEMA, FREQUENCY_SCHEMA  # noqa: E402 - the FRF tables (io/frf_study.py)

SCHEMA["frequencies"] = FREQUENCY_SCHEMA
SCHEMA["damping"] = DAMPING_SCHEMA
CHANNEL_KEYS = {"node": int, "direction": (str, list), "label": str}

#: keys that apply only to some sources (a key of another source is an error naming it)
SOURCE_KEYS: dict[str, dict[str, tuple[str, ...]]] = {
    "model": {"bdf": ("path", "substructures", "mass", "spc_id", "dampers"),
              "matrices": ("k", "m", "k0", "m0", "dof_labels", "c", "d", "c0", "d0"),
              "example": ("example",)},
    "test": {"uff": ("path", "geometry", "frequency_unit", "strict", "data"),
             "npz": ("path", "frequency_unit"),
             "csv": ("frequencies", "shapes", "sensors", "dofs", "frequency_unit", "frf", "excitations", "estimator"),
             "example": ("example",)},
    # the test-node -> FE-node mapping exists for UFF tests only (csv/npz name FE nodes or DOFs)
    "sensors": {"uff": ("mapping", "tolerance", "node_map", "channels", "rotations")},
}
#: keys of a [[parameters]] entry when the model is a bundled example
EXAMPLE_PARAMETER_KEYS = ("name", "value", "lower", "upper")


def _check_applies(ctx, table: dict, where: str, source: str) -> None:
    """A key meant for another source is an error naming it (and the sources it applies to)."""
    by_source = SOURCE_KEYS[where]
    for k in table:
        users = [src for src, keys in by_source.items() if k in keys]
        if users and source not in users:
            raise ctx.err(f"key '{where}.{k}' does not apply to {'test' if where == 'sensors' else where}.source = "
                          f"'{source}' (only to {' or '.join(repr(u) for u in users)}); remove it")


log = logging.getLogger(__name__)

#: [settings] keys of each settings class: the classes are the one home of names, defaults and checks
CRE_KEYS = tuple(f.name for f in dataclasses.fields(CRESettings))
UPDATE_KEYS = tuple(f.name for f in dataclasses.fields(UpdateSettings))
SCHEMA["settings"] = {**field_kinds(CRESettings), **field_kinds(UpdateSettings), "modes": list, "weights": list}


@dataclass(frozen=True)
class StudySettings:
    """CRE and updating settings of a study, and its choice of modes.

    The ``[settings]`` table holds the fields of :class:`~recalage.cre.CRESettings` and of
    :class:`~recalage.updating.UpdateSettings` (names, defaults and checks are theirs), plus
    ``modes`` and ``weights``. The fields of either class read through (``settings.r``).

    Attributes
    ----------
    cre : CRESettings
    update : UpdateSettings
    modes : tuple of int or None
        1-based positions of the measured modes used (default all).
    weights : tuple of float or None
        Mode weights z_j (default equal).
    """

    cre: CRESettings = field(default_factory=CRESettings)
    update: UpdateSettings = field(default_factory=UpdateSettings)
    modes: tuple | None = None
    weights: tuple | None = None

    def __getattr__(self, name):
        if name in CRE_KEYS:
            return getattr(self.cre, name)
        if name in UPDATE_KEYS:
            return getattr(self.update, name)
        raise AttributeError(f"'StudySettings' object has no attribute {name!r}")

    def cre_settings(self) -> CRESettings:
        """The :class:`recalage.cre.settings.CRESettings` of the study."""
        return self.cre

    def update_settings(self) -> UpdateSettings:
        """The :class:`recalage.updating.loop.UpdateSettings` of the study."""
        return self.update


@dataclass(frozen=True)
class Study:
    """A loaded study.

    Attributes
    ----------
    name : str
    source : Path
        The study file.
    model : Model
    data : ModalData or FRFData
        Modes, or FRFs (a dataset 58 file, an FRF npz/csv) with the ``[frequencies]`` selection applied.
    settings : StudySettings
    output_dir : Path
    outputs : dict
        ``json``, ``csv``, ``vtk``, ``bdf_patch``, ``figures`` switches.
    bdf : BdfResult or None
        When the model comes from a Nastran deck (for VTK frames and the updated cards).
    compute : dict
        The ``[compute]`` table: ``scheduler``, ``workers``, ``threads_per_worker``,
        ``memory_limit`` (:class:`recalage.compute.ComputeSettings`).
    """

    name: str
    source: Path
    model: Any
    data: ModalData
    settings: StudySettings
    output_dir: Path
    outputs: dict = field(default_factory=dict)
    bdf: Any = None
    compute: dict = field(default_factory=dict)

    @property
    def cre(self):
        return self.settings.cre_settings()

    @property
    def update(self):
        return self.settings.update_settings()

    @property
    def out(self) -> Path:
        return self.output_dir


# ----------------------------------------------------------------------------- validation helpers
class _Ctx:
    def __init__(self, path: Path):
        self.path = path
        self.dir = path.parent

    def err(self, msg: str) -> InputError:
        return InputError(msg, source=str(self.path))

    def uff(self, path: Path, strict: bool):
        """The UFF file read once (the FRF check and the modes both look at it)."""
        from .io.uff import read_uff

        cache = self.__dict__.setdefault("_uff", {})
        if (path, strict) not in cache:
            cache[(path, strict)] = read_uff(path, strict=strict)
        return cache[(path, strict)]

    def resolve(self, p: str, key: str) -> Path:
        """The file a path key names (relative to the study file): an existing regular file."""
        shown = repr(p) if len(p) <= 60 else repr(p[:60]) + "..."
        try:
            q = Path(os.path.expanduser(p))
            q = q if q.is_absolute() else self.dir / q
            exists, folder, regular = q.exists(), q.is_dir(), q.is_file()
        except (OSError, ValueError) as exc:  # a name too long, a NUL character
            raise self.err(f"{key} = {shown}: not a usable path ({getattr(exc, 'strerror', None) or exc})") from None
        if not exists:
            raise self.err(f"{key} = {shown}: no such file" + (f" ({q})" if len(str(q)) <= 100 else ""))
        if folder:
            raise self.err(f"{key} = {shown}: is a folder, not a file")
        if not regular:  # a FIFO would block the reader, a device never end
            raise self.err(f"{key} = {shown}: not a regular file (a pipe, a device or a socket)")
        return q


def _exists(path: Path) -> bool:
    try:
        return path.exists()
    except (OSError, ValueError):
        return False


def _type_name(t) -> str:
    ts = t if isinstance(t, tuple) else (t,)
    if set(ts) == {float, int}:
        return "a number"
    return " or ".join({str: "a string", int: "an integer", float: "a number", bool: "true/false",
                        dict: "a table", list: "an array"}[x] for x in ts)


def _check_table(ctx: _Ctx, table: dict, schema: dict, where: str) -> None:
    for k, v in table.items():
        if k not in schema:
            near = difflib.get_close_matches(k, list(schema), n=1, cutoff=0.5)
            keys = ", ".join(sorted(schema))
            if len(keys) > 100:  # the [settings] table has some 40: a message stays one short line
                keys = ", ".join(sorted(schema)[:6]) + f", ... ({len(schema)} keys: docs/study-file.md)"
            hint = f"; did you mean '{near[0]}'?" if near else f" (valid keys: {keys})"
            raise ctx.err(f"unknown key {shown((where + '.' if where else '') + k)}{hint}")
        t = schema[k]
        ts = t if isinstance(t, tuple) else (t,)
        ok = isinstance(v, ts) and not (isinstance(v, bool) and bool not in ts)
        if not ok:
            raise ctx.err(f"key '{(where + '.') if where else ''}{k}' must be {_type_name(t)}, got {shown(v)}")
        if isinstance(v, float) and not np.isfinite(v):
            raise ctx.err(f"key '{where}.{k}' is not finite ({v})")


def _is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and bool(np.isfinite(x))


def _number_list(ctx, v: list, key: str, integer: bool = False) -> np.ndarray:
    """An inline TOML array of finite numbers (integers), as an array; InputError naming the key."""
    ok = all((isinstance(x, int) and not isinstance(x, bool)) if integer else _is_number(x) for x in v)
    if not v or not ok:
        raise ctx.err(f"{key} must be a non-empty array of {'integers' if integer else 'finite numbers'}, got "
                      f"{str(v)[:60]}")
    return np.asarray(v, dtype=np.int64 if integer else float)


def _choice(ctx, value, choices, key):
    if value not in choices:
        near = difflib.get_close_matches(str(value), list(choices), n=1, cutoff=0.4)
        raise ctx.err(f"{key} = '{value}' is not one of {list(choices)}" + (f"; did you mean '{near[0]}'?" if near else ""))
    return value


# ----------------------------------------------------------------------------- model and test
def _parameter_specs(ctx: _Ctx, entries: list):
    from .model import ParameterSpec

    specs = []
    for i, e in enumerate(entries):
        where = f"parameters[{i + 1}]"
        if not isinstance(e, dict):
            raise ctx.err(f"{where} must be a table ([[parameters]])")
        _check_table(ctx, e, SCHEMA["parameters"], where)
        if "substructure" not in e:
            raise ctx.err(f"{where}: 'substructure' is required")
        kind = _choice(ctx, e.get("kind", "stiffness_factor"), ("stiffness_factor", "mass_factor", "property"),
                       f"{where}.kind")
        if kind == "property" and "property" not in e:
            raise ctx.err(f"{where}: a property parameter needs 'property' (e.g. \"E\", \"rho\", \"t\")")
        sub = e["substructure"]
        name = e.get("name") or {"stiffness_factor": f"K_{sub}", "mass_factor": f"M_{sub}"}.get(kind) or \
            f"{e['property']}_{sub}"
        lo, hi = e.get("lower"), e.get("upper")
        if lo is not None and hi is not None and not lo < hi:
            raise ctx.err(f"{where}: lower = {lo} must be below upper = {hi}")
        specs.append(ParameterSpec(name, sub, kind, matrix=e.get("matrix"),
                                   pieces=tuple(e["pieces"]) if "pieces" in e else None,
                                   property_name=e.get("property"),
                                   value=None if e.get("value") is None else float(e["value"]),
                                   exponent=float(e.get("exponent", 1.0)),
                                   lower=None if lo is None else float(lo), upper=None if hi is None else float(hi),
                                   unit=e.get("unit", "")))
    return specs


def _apply_parameter_overrides(ctx, model, entries):
    """For an example model: [[parameters]] restrict to / re-bound the example's own parameters."""
    params = {p.name: p for p in model.parameters}
    out = dict(params)
    for i, e in enumerate(entries):
        _check_table(ctx, e, SCHEMA["parameters"], f"parameters[{i + 1}]")
        for k in e:
            if k not in EXAMPLE_PARAMETER_KEYS:
                raise ctx.err(f"key 'parameters[{i + 1}].{k}' does not apply to model.source = 'example' (its "
                              f"[[parameters]] take {', '.join(EXAMPLE_PARAMETER_KEYS)}); remove it")
        n = e.get("name")
        if n not in params:
            near = difflib.get_close_matches(str(n), list(params), n=3)
            raise ctx.err(f"parameters[{i + 1}].name = '{n}' is not a parameter of the example"
                          + (f"; did you mean {near}?" if near else ""))
        try:
            out[n] = dataclasses.replace(params[n], **{k: float(e[k]) for k in ("lower", "upper", "value") if k in e})
        except InputError as exc:
            raise ctx.err(f"parameters[{i + 1}]: {exc}") from None
    try:
        return dataclasses.replace(model, parameters=tuple(out[p.name] for p in model.parameters))
    except InputError as exc:
        raise ctx.err(str(exc)) from None


def _bdf_model(ctx: _Ctx, m: dict, params: list | None):
    """The BdfResult of a Nastran deck (``model.path``, substructures, SPC set, mass, dampers)."""
    if "path" not in m:
        raise ctx.err("model.path is required for source = 'bdf'")
    from .io.bdf import read_bdf

    subs = m.get("substructures")
    if subs is not None:
        for k, v in subs.items():
            if not isinstance(v, list) or not all(isinstance(x, int) for x in v):
                raise ctx.err(f"model.substructures.{k} must be an array of element ids")
    dampers = _choice(ctx, m.get("dampers", "factors"), ("factors", "fixed", "none"), "model.dampers")
    return read_bdf(ctx.resolve(m["path"], "model.path"), substructures=subs, spc_id=m.get("spc_id"),
                    mass=m.get("mass"), parameters=_parameter_specs(ctx, params) if params else None,
                    dampers=dampers)


def _matrices_model(ctx: _Ctx, m: dict, params: list | None):
    """The model of matrix files (``model.k``, ``model.m``, optional ``k0``/``m0``, C and D, DOF labels);
    an error about a matrix names its file."""
    if "k" not in m or "m" not in m and "m0" not in m:
        raise ctx.err("model.k and model.m are required for source = 'matrices'")
    from .model.from_matrices import model_from_matrices
    from .io.matrices import read_dof_labels, read_matrix

    sources = {}  # matrix label (as model_from_matrices names it) -> its file, for the error messages

    def mat(v, key, label):
        p = str(v)
        var = None
        if ":" in p and not _exists(ctx.dir / p) and not _exists(Path(p)):
            p, var = p.rsplit(":", 1)
        path = ctx.resolve(p, key)
        sources[label] = str(path) + (f":{var}" if var else "")
        return read_matrix((path, var))

    def pieces(key):  # model.m/c/d: one file (whole) or a table substructure -> file
        v, fam = m[key], key.upper()
        return {s: mat(x, f"model.{key}.{s}", f"{fam} {s}") for s, x in v.items()} if isinstance(v, dict) else \
            mat(v, f"model.{key}", fam)

    def whole(key):
        return mat(m[key], f"model.{key}", key.upper()) if key in m else None

    kk = m["k"] if isinstance(m["k"], dict) else {"all": m["k"]}
    kp = {s: mat(v, f"model.k.{s}", f"K {s}") for s, v in kk.items()}
    mp = pieces("m") if "m" in m else None
    n = next(iter(kp.values())).shape[0]
    lab = None if "dof_labels" not in m else read_dof_labels(ctx.resolve(m["dof_labels"], "model.dof_labels"), n)
    try:
        return model_from_matrices(kp, mp, dof_labels=lab, k0=whole("k0"), m0=whole("m0"),
                                   parameters=_parameter_specs(ctx, params) if params else None,
                                   name=Path(ctx.path).stem, c_pieces=pieces("c") if "c" in m else None,
                                   d_pieces=pieces("d") if "d" in m else None, c0=whole("c0"), d0=whole("d0"),
                                   sources=sources)
    except InputError as exc:
        raise exc if exc.source else ctx.err(f"[model]: {exc}") from None


def _example_model(ctx: _Ctx, m: dict, params: list | None):
    """A bundled example (``model.example``), its parameters restricted or re-bounded by [[parameters]]."""
    from .examples.registry import load_example

    if "example" not in m:
        raise ctx.err("model.example is required for source = 'example'")
    try:
        example = load_example(m["example"])
    except InputError as exc:
        raise ctx.err(f"model.example: {exc}") from None
    model = example.model
    if params:
        model = _apply_parameter_overrides(ctx, model, params)
    return model, example


def _load_model(ctx: _Ctx, m: dict, params: list | None):
    """(model, BdfResult or None, example or None, length unit) of the [model] table."""
    _check_table(ctx, m, SCHEMA["model"], "model")
    src = _choice(ctx, m.get("source", "bdf" if "path" in m else "example" if "example" in m else None),
                  ("bdf", "matrices", "example"), "model.source")
    _check_applies(ctx, m, "model", src)
    bdf = example = None
    if src == "bdf":
        bdf = _bdf_model(ctx, m, params)
        model = bdf.model
    elif src == "matrices":
        model = _matrices_model(ctx, m, params)
    else:
        model, example = _example_model(ctx, m, params)
    unit = _choice(ctx, m.get("length_unit", "m"), tuple(LENGTH_UNITS), "model.length_unit")
    return model, bdf, example, unit


def _csv_sensors(ctx, t: dict, model, what: str):
    """The channels of a csv test: ``test.sensors`` (a table file) or ``test.dofs`` (1-based indices)."""
    from .io.matrices import read_array, sensors_from_dofs

    if "sensors" in t:
        return _read_sensor_table(ctx, ctx.resolve(t["sensors"], "test.sensors"))
    if "dofs" in t:
        if isinstance(t["dofs"], list):
            dofs, dsrc = _number_list(ctx, t["dofs"], "test.dofs", integer=True), str(ctx.path)
        else:
            dsrc = ctx.resolve(t["dofs"], "test.dofs")
            dofs = read_array(dsrc)
        return sensors_from_dofs(model, np.asarray(dofs), source=str(dsrc))
    raise ctx.err(f"{what} needs test.sensors (a file) or test.dofs (1-based indices)")

def _read_sensor_table(ctx, path: Path) -> Sensors:
    from .io.sensor_map import parse_direction

    labels, nodes, dirs = [], [], []
    try:
        text = path.read_text(errors="replace")
    except OSError as exc:
        raise InputError(f"cannot read: {exc.strerror or type(exc).__name__}", source=str(path)) from None
    for i, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        toks = [t.strip() for t in line.replace(";", ",").split(",")] if "," in line or ";" in line else line.split()
        if len(toks) not in (3, 5):
            raise InputError("expected 'label, node, direction' or 'label, node, dx, dy, dz'", source=str(path),
                             line=i)
        try:
            node = int(toks[1])
        except ValueError:
            if not labels:
                continue  # header line
            raise InputError(f"node {toks[1][:16]!r} is not an integer", source=str(path), line=i) from None
        try:
            d = parse_direction(toks[2] if len(toks) == 3 else toks[2:])
        except (InputError, ValueError) as exc:
            raise InputError(str(exc), source=str(path), line=i) from None
        if toks[0] in labels:
            raise InputError(f"duplicate channel {toks[0][:16]!r}", source=str(path), line=i)
        labels.append(toks[0])
        nodes.append(node)
        dirs.append(d)
    if not labels:
        raise InputError("no sensor line", source=str(path))
    return Sensors(np.array(labels), np.array(nodes), np.array(dirs))


def _npz_array(arrays: dict, key: str, p: Path, ndim: tuple[int, ...], kinds: str, what: str) -> np.ndarray:
    """One array of a test npz, checked: its dimensions and kind (InputError naming the file and key)."""
    a = arrays[key]
    if a.ndim not in ndim:
        raise InputError(f"array '{key}' has shape {a.shape}; expected {what}", source=str(p))
    if a.dtype.kind not in kinds:
        raise InputError(f"array '{key}' holds {a.dtype} values; expected {what}", source=str(p))
    if a.dtype.kind in "fc" and not np.all(np.isfinite(a)):
        bad = tuple(int(i) for i in np.argwhere(~np.isfinite(a))[0])
        raise InputError(f"array '{key}' has a non-finite value at index {bad}", source=str(p))
    return a


#: the most a test-data npz may declare (its arrays' headers, before anything is decompressed)
NPZ_TEST_MAX_BYTES = 1 << 30


def _check_npz_sizes(z, p: Path) -> None:
    """Refuse an npz whose arrays declare more than NPZ_TEST_MAX_BYTES (a zip bomb), from the headers only."""
    from numpy.lib import format as npf

    total = 0
    for name in z.zip.namelist():
        with z.zip.open(name) as f:
            try:
                version = npf.read_magic(f)
                shape, _, dtype = (npf.read_array_header_1_0(f) if version == (1, 0) else npf.read_array_header_2_0(f))
            except (ValueError, OSError, EOFError):
                continue  # not an .npy member: np.load reports it
        n = 1
        for dim in shape:
            n *= int(dim)
        total += n * dtype.itemsize
        if total > NPZ_TEST_MAX_BYTES:
            raise InputError(f"array {shown(name.removesuffix('.npy'))} declares shape {shown(shape)}: the test data "
                             f"would take over {NPZ_TEST_MAX_BYTES >> 30} GiB (a damaged or hostile file?)",
                             source=str(p))


def _npz_test(p: Path, model) -> tuple[np.ndarray, np.ndarray, Sensors, np.ndarray | None]:
    """Frequencies, shapes, sensors and reading std (or None) of a test .npz (docs/study-file.md); errors
    name the file and key."""
    from .io.matrices import sensors_from_dofs

    try:
        with np.load(p, allow_pickle=False) as z:
            if hasattr(z, "zip"):
                _check_npz_sizes(z, p)
            arrays = {k: z[k] for k in z.files}
    except InputError:
        raise
    except Exception as exc:
        raise InputError(f"cannot read: {shown(str(exc), 120)}", source=str(p)) from None
    for k in ("frequencies_hz", "shapes"):
        if k not in arrays:
            raise InputError(f"array '{k}' is missing (it has {sorted(arrays)})", source=str(p))
    known = {"frequencies_hz", "shapes", "sensor_nodes", "sensor_directions", "sensor_labels", "sensor_rotational",
             "dofs", "std", "damping_ratios"}
    extra = sorted(set(arrays) - known)
    if extra:
        near = difflib.get_close_matches(extra[0], sorted(known), n=1, cutoff=0.5)
        raise InputError(f"unknown array '{extra[0]}'" + (f"; did you mean '{near[0]}'?" if near else
                                                           f" (valid: {', '.join(sorted(known))})"), source=str(p))
    freqs = _npz_array(arrays, "frequencies_hz", p, (1,), "fiu", "one frequency [Hz] per mode, shape (n,)")
    shapes = _npz_array(arrays, "shapes", p, (1, 2), "fciu", "(sensors, modes) real or complex numbers")
    if "sensor_nodes" in arrays:
        if "dofs" in arrays:
            raise InputError("give 'sensor_nodes' and 'sensor_directions', or 'dofs', not both", source=str(p))
        nodes = _npz_array(arrays, "sensor_nodes", p, (1,), "iu", "integer FE node ids, shape (m,)")
        m = nodes.shape[0]
        if "sensor_directions" not in arrays:
            raise InputError("array 'sensor_directions' (m, 3) is missing: 'sensor_nodes' needs it", source=str(p))
        d = _npz_array(arrays, "sensor_directions", p, (2,), "fiu", f"({m}, 3) direction cosines")
        lab = arrays.get("sensor_labels")
        lab = np.array([str(i + 1) for i in range(m)]) if lab is None else \
            _npz_array(arrays, "sensor_labels", p, (1,), "UiuS", f"({m},) channel labels")
        rot = arrays.get("sensor_rotational")
        if rot is not None:
            rot = _npz_array(arrays, "sensor_rotational", p, (1,), "biu", f"({m},) booleans")
        for key, a, want in (("sensor_directions", d, (m, 3)), ("sensor_labels", lab, (m,)),
                             ("sensor_rotational", rot, (m,))):
            if a is not None and a.shape != want:
                raise InputError(f"array '{key}' has shape {a.shape}; expected {want} for {m} 'sensor_nodes'",
                                 source=str(p))
        try:
            sensors = Sensors(lab.astype(str), nodes, d, rot)
        except InputError as exc:
            raise InputError(str(exc), source=str(p)) from None
    elif "dofs" in arrays:
        dofs = _npz_array(arrays, "dofs", p, (1, 2), "iuf", "1-based DOF indices (m,) or (node, component) (m, 2)")
        sensors = sensors_from_dofs(model, dofs, source=str(p))
    else:
        raise InputError("give 'sensor_nodes' and 'sensor_directions', or 'dofs' (1-based)", source=str(p))
    std = None if "std" not in arrays else _npz_array(arrays, "std", p, (0, 1, 2), "fiu",
                                                      "standard deviations, a number or one per reading")
    zeta = None if "damping_ratios" not in arrays else _npz_array(arrays, "damping_ratios", p, (1,), "fiu",
                                                                  "one damping ratio per mode, shape (n,)")
    return freqs, shapes, sensors, (std, zeta)


@dataclass(frozen=True)
class _TestArgs:
    """What the readers of a ``[test]`` table share: the tables, the source, the model, the units.

    ``strict`` is the UFF reader's choice, ``unit`` the test's length unit (the model's), ``fscale``
    turns the test's frequencies into Hz and ``quantity`` is ``test.quantity`` for modes (default
    displacement; an FRF reader takes ``t.get("quantity")``).
    """

    t: dict
    sens: dict
    src: str
    model: Any
    bdf: Any
    example: Any
    strict: bool
    unit: str
    fscale: float
    quantity: str


def _in_displacement_axes(bdf, s: Sensors) -> Sensors:
    """Sensors whose directions are given in basic axes, in their grids' displacement axes (CD)."""
    if bdf is None:
        return s
    fr = bdf.node_frames[bdf.model.dofmap.node_index(s.nodes)]
    return s if np.allclose(fr, np.eye(3)) else dataclasses.replace(s, directions=np.einsum("nji,nj->ni", fr,
                                                                                              s.directions))


def _check_uff_units(ctx: _Ctx, content, unit: str) -> None:
    """The UFF file's dataset 164 length unit (when given) must be the study's."""
    if content.units is not None and content.units.get("length"):
        f = float(content.units["length"])
        if abs(f / LENGTH_UNITS[unit] - 1) > 1e-6:
            raise ctx.err(f"units do not match: the test file's dataset 164 gives lengths in units of {f:g} m, "
                          f"but test.length_unit = '{unit}'")


def _node_map(ctx: _Ctx, sens: dict) -> dict[int, int]:
    """``sensors.node_map``: test node id -> FE node id."""
    node_map = {}
    for k, v in sens.get("node_map", {}).items():
        try:
            node_map[int(k)] = int(v)
        except (TypeError, ValueError):
            raise ctx.err(f"sensors.node_map: '{k}' = {v!r} must map a test node id to an FE node id") from None
    return node_map


def _mapping(ctx: _Ctx, sens: dict) -> str:
    """``sensors.mapping`` (``"id"`` or ``"nearest"``), its ``tolerance`` checked positive."""
    mapping = _choice(ctx, sens.get("mapping", "id"), ("id", "nearest"), "sensors.mapping")
    if "tolerance" in sens and not sens["tolerance"] > 0:
        raise ctx.err(f"sensors.tolerance = {sens['tolerance']} must be a positive distance")
    return mapping


# ----------------------------------------------------------------------------- FRF tests
def _example_frf(ctx: _Ctx, a: _TestArgs):
    """The FRFs of an FRF example (every measured line), None for a modal example."""
    from .measurement.frf_data import FRFData

    example, quantity = a.example, a.t.get("quantity")
    if example is None or not isinstance(example.data, FRFData):
        return None
    if quantity is not None and quantity != example.data.quantity:
        raise ctx.err(f"test.quantity = '{quantity}' but the example's FRFs are {example.data.quantity} per force")
    # every measured line: [frequencies] (default "auto") selects the example's own lines again
    return example.measured if example.measured is not None else example.data


def _uff_holds_frf(ctx: _Ctx, t: dict, content) -> bool:
    """Whether the FRFs (datasets 58) of a UFF file are the test (``test.data`` when it has modes too)."""
    has_frf = any(f.func_type == 4 for f in content.functions)
    kind = _choice(ctx, t["data"], ("modes", "frf"), "test.data") if "data" in t else None
    if kind is None and has_frf and content.modes:
        raise ctx.err(f"the test file holds modes (dataset 55) and FRFs (dataset 58): set test.data = \"modes\" "
                      "or \"frf\"")
    if kind == "frf" and not has_frf:
        raise ctx.err("test.data = \"frf\" but the test file has no FRF (dataset 58 of function type 4)")
    return not (kind == "modes" or not has_frf)


def _uff_frf(ctx: _Ctx, a: _TestArgs):
    """The FRFs (datasets 58) of a UFF test mapped onto the model, None when the file's test is modes."""
    t, sens = a.t, a.sens
    if "path" not in t:
        raise ctx.err("test.path is required for source = 'uff'")
    content = ctx.uff(ctx.resolve(t["path"], "test.path"), bool(a.strict))
    if not _uff_holds_frf(ctx, t, content):
        return None
    if sens.get("channels"):
        raise ctx.err("sensors.channels applies to modes; an FRF file names its channels (response node and "
                      "direction of each dataset 58)")
    _check_uff_units(ctx, content, a.unit)
    node_map = _node_map(ctx, sens)
    mapping = _mapping(ctx, sens)
    geometry = ctx.uff(ctx.resolve(t["geometry"], "test.geometry"), bool(a.strict)) if "geometry" in t else None
    from .io.uff_frf import frf_data_from_uff

    try:
        return frf_data_from_uff(content, a.bdf if a.bdf is not None else a.model, mapping=mapping,
                                 tolerance=sens.get("tolerance"), node_map=node_map or None, geometry=geometry,
                                 quantity=t.get("quantity"))
    except InputError as exc:
        raise InputError(f"{exc} (study {ctx.path.name}, [test]/[sensors])") from None


def _npz_frf(ctx: _Ctx, a: _TestArgs):
    """The FRFs of an FRF npz (arrays ``frf`` or ``frf_magnitude``/``frf_phase_deg``), else None."""
    from .io.frf_files import read_frf_npz

    if "path" not in a.t:
        raise ctx.err("test.path is required for source = 'npz'")
    p = ctx.resolve(a.t["path"], "test.path")
    try:
        with np.load(p, allow_pickle=False) as z:
            names = set(z.files)
    except Exception as exc:  # noqa: BLE001 - read again (and reported) by the modal reader
        raise InputError(f"cannot read: {exc}", source=str(p)) from None
    if not names & {"frf", "frf_magnitude", "frf_phase_deg"}:
        return None
    return read_frf_npz(p, a.model, quantity=a.t.get("quantity"))


def _csv_frf(ctx: _Ctx, a: _TestArgs):
    """The FRFs of a long csv (``test.frf``, with ``test.excitations``), None without ``test.frf``."""
    from .io.frf_files import read_frf_csv

    t = a.t
    if "frf" not in t:
        for k in ("excitations", "estimator"):
            if k in t:
                raise ctx.err(f"key 'test.{k}' applies to FRF tests only (test.frf = \"file.csv\")")
        return None
    for k in ("frequencies", "shapes"):
        if k in t:
            raise ctx.err(f"test.{k} is for modes; an FRF csv (test.frf) carries its own frequency lines")
    if "excitations" not in t:
        raise ctx.err("an FRF csv needs test.excitations (a file: 'label, node, direction' per force point)")
    sensors = _csv_sensors(ctx, t, a.model, "the FRF csv")
    excitations = _read_sensor_table(ctx, ctx.resolve(t["excitations"], "test.excitations"))
    est = _choice(ctx, t.get("estimator", "unknown"), ("H1", "H2", "Hv", "unknown"), "test.estimator")
    return read_frf_csv(ctx.resolve(t["frf"], "test.frf"), sensors, excitations,
                        quantity=t.get("quantity") or "displacement", estimator=est)


def _frf_in_model_axes(ctx: _Ctx, a: _TestArgs, data):
    """FRFs read from a file: frequencies in Hz, channels and forces in the grids' axes, no duplicate."""
    from .io.sensor_map import check_duplicates

    if a.fscale != 1.0:
        data = dataclasses.replace(data, frequencies_hz=data.frequencies_hz * a.fscale)
    if a.bdf is not None:  # directions given in basic axes -> the grids' displacement axes
        data = dataclasses.replace(data, sensors=_in_displacement_axes(a.bdf, data.sensors),
                                   excitations=_in_displacement_axes(a.bdf, data.excitations))
    for s in (data.sensors, data.excitations):
        check_duplicates(s.nodes, s.directions, s.rotational, s.labels, str(ctx.path))
    return data


_FRF_READERS = {"example": _example_frf, "uff": _uff_frf, "npz": _npz_frf, "csv": _csv_frf}


def _frf_test(ctx: _Ctx, a: _TestArgs):
    """FRFData when the test holds FRFs (a UFF with datasets 58, an FRF npz, a csv with ``test.frf``,
    an FRF example), otherwise None (modes: read by :func:`_modal_test`)."""
    data = _FRF_READERS[a.src](ctx, a)
    if data is None or a.src in ("example", "uff"):  # the example's as it is; the UFF mapped by its reader
        return data
    return _frf_in_model_axes(ctx, a, data)


# ----------------------------------------------------------------------------- modal tests
def _example_modes(ctx: _Ctx, a: _TestArgs) -> ModalData:
    if a.example is None or a.example.data is None:
        raise ctx.err("test.source = 'example' needs model.source = 'example' with test data")
    data = a.example.data
    if "quantity" in a.t and a.t["quantity"] != data.quantity:
        raise ctx.err(f"test.quantity = '{a.t['quantity']}' but the example's modes are in {data.quantity}")
    return data


def _uff_modes(ctx: _Ctx, a: _TestArgs) -> ModalData:
    """The modes (datasets 55) of a UFF test mapped onto the model (:func:`modal_data_from_uff`)."""
    from .io.sensor_map import modal_data_from_uff
    from .io.uff import read_uff

    t, sens = a.t, a.sens
    if "path" not in t:
        raise ctx.err("test.path is required for source = 'uff'")
    content = ctx.uff(ctx.resolve(t["path"], "test.path"), a.strict)
    _check_uff_units(ctx, content, a.unit)
    node_map = _node_map(ctx, sens)
    channels = None
    if sens.get("channels"):
        channels = [(c["node"], c["direction"]) + ((c["label"],) if "label" in c else ()) for c in sens["channels"]]
    geometry = read_uff(ctx.resolve(t["geometry"], "test.geometry"), strict=a.strict) if "geometry" in t else None
    mapping = _mapping(ctx, sens)
    try:
        data = modal_data_from_uff(content, a.bdf if a.bdf is not None else a.model, mapping=mapping,
                                   tolerance=sens.get("tolerance"), node_map=node_map or None, channels=channels,
                                   geometry=geometry, rotations=bool(sens.get("rotations", False)))
    except InputError as exc:
        raise InputError(f"{exc} (study {ctx.path.name}, [sensors])") from None
    if a.fscale != 1.0:
        data = dataclasses.replace(data, frequencies_hz=data.frequencies_hz * a.fscale)
    if "quantity" in t and t["quantity"] != data.quantity:
        raise ctx.err(f"test.quantity = '{t['quantity']}' but the file's modes are in {data.quantity}")
    return data


def _csv_modes(ctx: _Ctx, t: dict, model):
    """(frequencies, shapes file, sensors) of a csv test (``test.frequencies``, ``test.shapes``)."""
    from .io.matrices import read_array

    for k in ("frequencies", "shapes"):
        if k not in t:
            raise ctx.err(f"test.{k} is required for source = 'csv'")
    freqs = _number_list(ctx, t["frequencies"], "test.frequencies") if isinstance(t["frequencies"], list) \
        else read_array(ctx.resolve(t["frequencies"], "test.frequencies"))
    shapes = ctx.resolve(t["shapes"], "test.shapes")
    sensors = _csv_sensors(ctx, t, model, "the csv test")
    if np.asarray(freqs).dtype.kind not in "fiu":
        raise ctx.err(f"test.frequencies must be real numbers [Hz], got {np.asarray(freqs).dtype}")
    return freqs, shapes, sensors


def _with_readings(data: ModalData, zeta, std, data_src) -> ModalData:
    """Modes with the damping ratios (one per mode) and reading std (as the shapes) of a test npz."""
    if zeta is not None:  # identified damping ratios, one per mode
        try:
            data = dataclasses.replace(data, damping_ratios=zeta)
        except InputError as exc:
            raise InputError(f"array 'damping_ratios': {exc}", source=str(data_src)) from None
    if std is not None:  # the standard deviation of each reading, as the shapes
        try:
            data = dataclasses.replace(data, std=np.abs(np.asarray(std, dtype=float)).reshape(
                data.shapes.shape) if np.size(std) == data.shapes.size else std)
        except (InputError, ValueError, TypeError) as exc:
            raise InputError(f"array 'std': {exc}", source=str(data_src)) from None
    return data


def _array_modes(ctx: _Ctx, a: _TestArgs) -> ModalData:
    """The modes of a test npz or csv files, channels in the grids' axes, no duplicate channel."""
    from .io.matrices import read_modal_arrays
    from .io.sensor_map import check_duplicates

    zeta = std = None
    if a.src == "npz":
        if "path" not in a.t:
            raise ctx.err("test.path is required for source = 'npz'")
        data_src = ctx.resolve(a.t["path"], "test.path")
        freqs, shapes, sensors, (std, zeta) = _npz_test(data_src, a.model)
    else:
        freqs, shapes, sensors = _csv_modes(ctx, a.t, a.model)
        data_src = shapes
    freqs = np.asarray(freqs, dtype=float).reshape(-1) * a.fscale
    try:
        data = read_modal_arrays(freqs, shapes, sensors, quantity=a.quantity)
    except InputError as exc:
        raise exc if exc.source else InputError(str(exc), source=str(data_src)) from None
    data = _with_readings(data, zeta, std, data_src)
    cd = _in_displacement_axes(a.bdf, sensors)
    if cd is not sensors:
        data = dataclasses.replace(data, sensors=cd)
    check_duplicates(data.sensors.nodes, data.sensors.directions, data.sensors.rotational,
                     data.sensors.labels, str(ctx.path))
    return data


def _modal_test(ctx: _Ctx, a: _TestArgs) -> ModalData:
    """The measured modes of a test (an example, a UFF, an npz, csv files)."""
    if a.src == "example":
        return _example_modes(ctx, a)
    if a.src == "uff":
        return _uff_modes(ctx, a)
    return _array_modes(ctx, a)


# ----------------------------------------------------------------------------- the [test] table
def _test_source(ctx: _Ctx, t: dict, sens: dict) -> str:
    """``test.source``, the [test] and [sensors] keys checked for it."""
    _check_table(ctx, t, SCHEMA["test"], "test")
    _check_table(ctx, sens, SCHEMA["sensors"], "sensors")
    src = _choice(ctx, t.get("source", "uff" if "path" in t else None), ("uff", "csv", "npz", "example"),
                  "test.source")
    _check_applies(ctx, t, "test", src)
    _check_applies(ctx, sens, "sensors", src)
    if src == "uff" and t.get("frequency_unit", "Hz") != "Hz":
        raise ctx.err(f"test.frequency_unit = '{t['frequency_unit']}' does not apply to a UFF test: dataset 55 "
                      "carries its frequencies in Hz; remove the key")
    return src


def _test_units(ctx: _Ctx, t: dict, model_unit: str) -> tuple[str, str, float]:
    """(quantity, length unit, factor to Hz) of the test; its length unit must be the model's."""
    quantity = _choice(ctx, t.get("quantity", "displacement"), ("displacement", "velocity", "acceleration"),
                       "test.quantity")
    unit = _choice(ctx, t.get("length_unit", model_unit), tuple(LENGTH_UNITS), "test.length_unit")
    if unit != model_unit:
        raise ctx.err(f"units do not match: test.length_unit = '{unit}' but model.length_unit = '{model_unit}'; "
                      "convert one of them")
    funit = _choice(ctx, t.get("frequency_unit", "Hz"), FREQUENCY_UNITS, "test.frequency_unit")
    return quantity, unit, 1.0 if funit == "Hz" else 1 / (2 * np.pi)


def _check_channels(ctx: _Ctx, sens: dict) -> None:
    """Each ``sensors.channels`` entry is a table with a node and a direction."""
    for i, ch in enumerate(sens.get("channels", [])):
        if not isinstance(ch, dict):
            raise ctx.err(f"sensors.channels[{i + 1}] must be a table {{node = ..., direction = ...}}")
        _check_table(ctx, ch, CHANNEL_KEYS, f"sensors.channels[{i + 1}]")
        if "node" not in ch or "direction" not in ch:
            raise ctx.err(f"sensors.channels[{i + 1}] needs 'node' and 'direction'")
        d = ch["direction"]
        if isinstance(d, list) and (len(d) != 3 or not all(_is_number(x) for x in d)):
            raise ctx.err(f"sensors.channels[{i + 1}].direction = {d!r} must be \"+X\" .. \"-Z\" or 3 numbers")


def _complex_modes(ctx: _Ctx, t: dict, data):
    """``test.complex_modes``: keep the measured complex shapes, or their real modes."""
    if "complex_modes" not in t:
        return data
    how = _choice(ctx, t["complex_modes"], ("keep", "real"), "test.complex_modes")
    if hasattr(data, "n_excitations"):
        raise ctx.err("test.complex_modes applies to modes, not to FRFs")
    return data.realised() if how == "real" else data


def _check_excitations(ctx: _Ctx, data, model) -> None:
    """An FRF's forces must be on free DOFs of the model."""
    if hasattr(data, "n_excitations"):
        bad_exc = data.excitations.unobservable(model.dofmap)
        if bad_exc:
            label, why = bad_exc[0]
            raise ctx.err(f"[test]: excitation '{label}': {why}; an FRF needs its force on a free DOF of the model")


def _observable(ctx: _Ctx, sens: dict, data, model, drop_unobservable: bool | None):
    """The data without ``sensors.exclude``; a channel on a DOF the model lacks or constrains is an
    error, or dropped with a warning (``drop_unobservable``)."""
    if sens.get("exclude"):
        try:
            data = data.remove_sensors([str(x) for x in sens["exclude"]])
        except InputError as exc:
            raise ctx.err(f"sensors.exclude: {exc}") from None
    bad = data.sensors.unobservable(model.dofmap)
    if not bad:
        return data
    drop = sens.get("drop_unobservable", False) if drop_unobservable is None else drop_unobservable
    if not drop:
        label, why = bad[0]
        more = f" ({len(bad) - 1} more channels alike)" if len(bad) > 1 else ""
        raise ctx.err(f"[sensors]: channel '{label}': {why}{more}; exclude it (sensors.exclude = ['{label}']) "
                      "or set sensors.drop_unobservable = true")
    log.warning("%s: dropped %d channel(s) the model cannot observe: %s", ctx.path.name, len(bad),
                "; ".join(f"'{lab}' ({why})" for lab, why in bad))
    try:
        return data.remove_sensors([lab for lab, _ in bad])
    except InputError as exc:
        raise ctx.err(f"[sensors]: {exc}") from None


def _load_test(ctx: _Ctx, t: dict, sens: dict, model, bdf, example, model_unit: str,
               strict: bool | None = None, drop_unobservable: bool | None = None):
    """The test of a study (ModalData or FRFData), its [test] and [sensors] tables checked."""
    src = _test_source(ctx, t, sens)
    quantity, unit, fscale = _test_units(ctx, t, model_unit)
    _check_channels(ctx, sens)
    if "strict" in t and src != "uff":
        raise ctx.err(f"test.strict applies to source = 'uff' only (test.source = '{src}')")
    strict = bool(t.get("strict", False)) if strict is None else bool(strict)
    a = _TestArgs(t, sens, src, model, bdf, example, strict, unit, fscale, quantity)
    data = _frf_test(ctx, a)
    if data is None:
        data = _modal_test(ctx, a)
    _check_excitations(ctx, data, model)
    data = _complex_modes(ctx, t, data)
    return _observable(ctx, sens, data, model, drop_unobservable)


def _settings(ctx: _Ctx, s: dict, n_modes: int) -> StudySettings:
    _check_table(ctx, s, SCHEMA["settings"], "settings")
    if "norm" in s:  # a user matrix G cannot come from a study file
        _choice(ctx, s["norm"], tuple(n for n in NORMS if n != "user"), "settings.norm")
    kinds = SCHEMA["settings"]
    for k in ("include", "exclude", "parameters"):
        if k in s and not all(isinstance(x, str) for x in s[k]):
            raise ctx.err(f"settings.{k} must be an array of {'parameter' if k == 'parameters' else 'substructure'} "
                          "names")
    modes = s.get("modes")
    if modes is not None:
        if not modes or not all(isinstance(k, int) and not isinstance(k, bool) for k in modes):
            raise ctx.err("settings.modes must be a non-empty array of 1-based mode numbers")
        bad = [k for k in modes if not 1 <= k <= n_modes]
        if bad:
            raise ctx.err(f"settings.modes: mode {bad[0]} does not exist (the test has {n_modes} modes)")
        if len(set(modes)) != len(modes):
            raise ctx.err("settings.modes lists a mode twice")
    weights = s.get("weights")
    if weights is not None:
        n = len(modes) if modes is not None else n_modes
        if len(weights) != n or not all(_is_number(w) and w >= 0 for w in weights) or \
                not 0 < sum(weights) < float("inf"):
            raise ctx.err(f"settings.weights must be {n} non-negative numbers, not all zero")

    def value(k):
        v = s[k]
        if kinds[k] is list:
            return tuple(v)
        return float(v) if isinstance(v, int) and float in (kinds[k] if isinstance(kinds[k], tuple) else ()) else v

    try:
        cre = CRESettings(**{k: value(k) for k in CRE_KEYS if k in s})
        update = UpdateSettings(**{k: value(k) for k in UPDATE_KEYS if k in s})
    except InputError as exc:  # "setting 'r' must be in [...]": the key is settings.r
        msg = re.sub(r"^setting '(\w+)' must", lambda g: f"settings.{g[1]} = {s.get(g[1])!r} must", str(exc))
        msg = re.sub(r", got [^ ]+( \(|$)", r"\1", msg, count=1)  # the value is named already
        raise ctx.err(msg) from None
    return StudySettings(cre, update, modes=None if modes is None else tuple(modes),
                         weights=None if weights is None else tuple(float(w) for w in weights))


def check_keys(doc: dict, source: str | os.PathLike = "study.toml") -> None:
    """Check every table and key of a parsed study document (names and types only).

    Raises InputError naming ``source`` and the key, with the nearest valid key.
    """
    ctx = _Ctx(Path(source))
    _check_table(ctx, doc, SCHEMA[""], "")
    for key in ("study", "model", "test", "sensors", "settings", "outputs", "compute", "frequencies", "damping"):
        _check_table(ctx, doc.get(key, {}), SCHEMA[key], key)
    for i, e in enumerate(doc.get("parameters", [])):
        if not isinstance(e, dict):
            raise ctx.err(f"parameters[{i + 1}] must be a table ([[parameters]])")
        _check_table(ctx, e, SCHEMA["parameters"], f"parameters[{i + 1}]")
    for i, ch in enumerate(doc.get("sensors", {}).get("channels", [])):
        if not isinstance(ch, dict):
            raise ctx.err(f"sensors.channels[{i + 1}] must be a table {{node = ..., direction = ...}}")
        _check_table(ctx, ch, CHANNEL_KEYS, f"sensors.channels[{i + 1}]")


def load_study(path: str | os.PathLike, *, strict: bool | None = None,
               drop_unobservable: bool | None = None) -> Study:
    """Read and check a study file.

    Parameters
    ----------
    path : path-like
        The TOML study file.
    strict : bool, optional
        Override ``test.strict`` (refuse a UFF file with datasets recalage would skip).
    drop_unobservable : bool, optional
        Drop, with a warning listing them, the channels on a DOF the model lacks or on a
        constrained DOF (default: the study's ``sensors.drop_unobservable``, else an error).

    Returns
    -------
    Study
        With the selected modes and weights applied to ``data``.

    Raises
    ------
    InputError
        Naming the file and the key (with the nearest valid key for a misspelt one), or the data
        file and its line.
    """
    p = Path(path)
    if not p.is_file():
        raise InputError("study file does not exist", source=str(p))
    ctx = _Ctx(p.resolve())
    doc = _read_document(ctx, p)
    model, bdf, example, unit = _study_model(ctx, doc)
    data = _load_test(ctx, doc["test"], doc.get("sensors", {}), model, bdf, example, unit, strict=strict,
                      drop_unobservable=drop_unobservable)
    data = _select_lines(ctx, doc, data)
    frf = hasattr(data, "n_excitations")
    settings = _settings(ctx, doc.get("settings", {}), data.n_freq if frf else data.n_modes)
    data = _apply_settings(ctx, settings, data, model)
    out, outputs = _outputs(ctx, doc.get("outputs", {}))
    name = doc.get("study", {}).get("name", p.stem)
    return Study(name, ctx.path, model, data, settings, out, outputs, bdf,
                 _compute_table(ctx, doc.get("compute", {})))


def _read_document(ctx: _Ctx, p: Path) -> dict:
    """The study file parsed, every table and key checked, [model] and [test] present."""
    try:
        doc = tomllib.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ctx.err(f"cannot read: {exc.strerror or type(exc).__name__}") from None
    except UnicodeDecodeError as exc:
        raise ctx.err(f"not UTF-8 text: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ctx.err(f"not valid TOML: {exc}") from None
    check_keys(doc, ctx.path)
    if "model" not in doc:
        raise ctx.err("the [model] table is required")
    if "test" not in doc:
        raise ctx.err("the [test] table is required")
    return doc


def _study_model(ctx: _Ctx, doc: dict):
    """(model, BdfResult or None, example or None, length unit): [model], [[parameters]], [damping]."""
    model, bdf, example, unit = _load_model(ctx, doc["model"], doc.get("parameters"))
    if doc.get("damping"):
        from .io.frf_study import apply_damping

        model = apply_damping(ctx.err, model, doc["damping"])
        if bdf is not None:
            bdf = dataclasses.replace(bdf, model=model)
    try:
        check_parameters(model)
    except ModelError as exc:
        raise ctx.err(f"[[parameters]] {exc}") from None
    return model, bdf, example, unit


def _select_lines(ctx: _Ctx, doc: dict, data):
    """FRFs: the lines the [frequencies] table selects (settings.modes/weights refused); modes: no [frequencies]."""
    if hasattr(data, "n_excitations"):
        from .io.frf_study import select_lines

        for k in ("modes", "weights"):
            if k in doc.get("settings", {}):
                raise ctx.err(f"settings.{k} applies to modes; an FRF study chooses its lines in [frequencies] "
                              f"({'select' if k == 'modes' else 'weights'} = ...)")
        return select_lines(ctx.err, data, doc.get("frequencies", {}))
    if "frequencies" in doc:
        raise ctx.err("the [frequencies] table applies to FRF tests (dataset 58, an FRF npz or csv); this test "
                      "has modes (use settings.modes)")
    return data


def _apply_settings(ctx: _Ctx, settings: StudySettings, data, model):
    """The data with the settings' modes and weights; their substructures and parameters checked."""
    if settings.modes is not None:
        data = data.select_modes(np.asarray(settings.modes) - 1)
    if settings.weights is not None:
        data = dataclasses.replace(data, weights=np.asarray(settings.weights))
    for k in settings.include + settings.exclude:
        if k not in model.substructures:
            near = difflib.get_close_matches(k, list(model.substructures), n=3)
            raise ctx.err(f"settings include/exclude: unknown substructure '{k}'" + (f"; did you mean {near}?" if near else ""))
    if settings.parameters is not None:
        try:
            model.parameter_index(list(settings.parameters))
        except InputError as exc:
            raise ctx.err(f"settings.parameters: {exc}") from None
    return data


def _outputs(ctx: _Ctx, table: dict) -> tuple[Path, dict]:
    """(output folder, switches ``json``, ``csv``, ``vtk``, ``bdf_patch``, ``figures``) of [outputs]."""
    outputs = dict(table)
    out_dir = outputs.pop("directory", "results")
    for k, what in (("json", "result.json"), ("csv", "the CSV tables")):
        if outputs.get(k, True) is False:  # always written: a switch that did nothing is an error
            raise ctx.err(f"outputs.{k} = false is not supported: {what} are always written "
                          f"(remove the key, or set it to true)")
    out = Path(os.path.expanduser(out_dir))
    out = out if out.is_absolute() else ctx.dir / out
    return out, {k: outputs.get(k, True) for k in ("json", "csv", "vtk", "bdf_patch", "figures")}


def _compute_table(ctx: _Ctx, c: dict) -> dict:
    """The [compute] table, within what a study file received from someone else may ask of this machine.

    A study file never names a Dask scheduler: the scheduler and its workers run the computation
    and send results back as pickles, so connecting to one is the user's choice on the command line
    (``--scheduler``), not the file's. Local workers and their threads are capped at four times the
    machine's cores (a file asking for 10,000 processes is an error, not a fork bomb).
    """
    if "scheduler" in c:
        raise ctx.err("compute.scheduler: a study file may not name a Dask scheduler (it would run the computation "
                      "and send back pickled results); give --scheduler ADDRESS on the command line")
    cap = 4 * (os.cpu_count() or 1)
    for k in ("workers", "threads_per_worker"):
        if k in c and isinstance(c[k], int) and not 1 <= c[k] <= cap:
            raise ctx.err(f"compute.{k} = {c[k]} must be in [1, {cap}] (4 x this machine's {cap // 4} cores); "
                          f"give --workers on the command line for more")
    return dict(c)


# ----------------------------------------------------------------------------- examples
def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return repr(float(v)) if isinstance(v, float) else str(v)


#: the files an exported example writes into its folder
EXPORTED = ("study.toml", "test.npz", "test.uff")


def _export_folder(d: Path, force: bool) -> None:
    """The folder to export into: created; an existing file, or files of :data:`EXPORTED` already
    there (unless ``force``), are errors naming them."""
    if d.exists() and not d.is_dir():
        raise InputError("is an existing file; give a directory to export into", source=str(d))
    there = [n for n in EXPORTED if (d / n).exists()]
    if there and not force:
        raise InputError(f"{', '.join(there)} already there; not overwritten (give --force to replace them)",
                         source=str(d))
    d.mkdir(parents=True, exist_ok=True)


def _study_lines(name: str, description: str, doc: str, test_comment: str, quantity: str,
                 extra: list[str] = ()) -> list[str]:
    """The lines of an exported example's study.toml up to its ``[settings]`` header (``extra``
    tables before [sensors])."""
    return [
        f"# recalage study: example '{name}' ({description})",
        f"# Edit the sources to use your own model and test; see {doc}.",
        "", "[study]", f"name = {_toml_value(name)}", "",
        "[model]", 'source = "example"', f"example = {_toml_value(name)}", 'length_unit = "m"', "",
        "[test]", f'source = "npz"            # {test_comment}',
        'path = "test.npz"', f"quantity = {_toml_value(quantity)}", 'length_unit = "m"', "",
        *extra,
        "[sensors]", "exclude = []             # e.g. [\"10\"] to drop a defective sensor", "",
        "[settings]",
    ]


def _write_study(d: Path, lines: list[str], settings: StudySettings, keys) -> list[Path]:
    """study.toml: ``lines`` (up to ``[settings]``), the ``keys`` of the settings, an [outputs] table."""
    from .io.atomic import write_text

    lines = lines + [f"{k} = {_toml_value(getattr(settings, k))}" for k in keys]
    lines += ["", "[outputs]", 'directory = "results"', "json = true", "csv = true", "vtk = true", ""]
    write_text(d / "study.toml", "\n".join(lines))
    return [d / n for n in EXPORTED]


def export_example(name: str, directory: str | os.PathLike, *, force: bool = False) -> list[Path]:
    """Write a bundled example as a study file plus its data files (atomically, never overwriting inputs).

    Parameters
    ----------
    name : str
        Example name (``"beam"``, ``"beam-remark"``; see ``recalage example list``).
    directory : path-like
        Created if needed.
    force : bool
        Overwrite ``study.toml``, ``test.npz`` and ``test.uff`` when they exist (default: an
        InputError naming them, so that an edited study is never lost).

    Returns
    -------
    list of Path
        Files written: ``study.toml``, ``test.npz`` (exact data), ``test.uff`` (the same modes as
        UFF 15 + 55, for other tools).
    """
    from .examples.registry import load_example
    from .io.atomic import atomic_path
    from .io.uff import write_uff

    ex = load_example(name)
    if ex.data is None:
        raise InputError(f"example '{name}' has no test data to export")
    if hasattr(ex.data, "n_excitations"):
        return _export_frf_example(ex, Path(directory), force)
    d = Path(directory)
    _export_folder(d, force)
    data = ex.data
    s = data.sensors
    with atomic_path(d / "test.npz") as tmp:
        with open(tmp, "wb") as f:
            np.savez(f, frequencies_hz=data.frequencies_hz, shapes=data.shapes, sensor_labels=s.labels,
                     sensor_nodes=s.nodes, sensor_directions=s.directions, sensor_rotational=s.rotational)
    write_uff(d / "test.uff", data, model=ex.model)
    settings = StudySettings(update=ex.update or UpdateSettings())
    lines = _study_lines(name, ex.description, "docs/study-file.md",
                         "exact data; test.uff holds the same modes (UFF 15 + 55)", data.quantity)
    return _write_study(d, lines, settings, ("r", "gamma", "norm", "delta", "xi_0", "max_iterations", "min_progress"))


def _export_frf_example(ex, d: Path, force: bool) -> list[Path]:
    """An FRF example as study.toml, test.npz (every measured line, exact, with the noise std) and
    test.uff (the same FRFs as UFF 15 + 58); ``[frequencies] select = "auto"`` picks the example's lines."""
    from .io.frf_files import write_frf_npz
    from .io.uff_frf import write_frf_uff

    _export_folder(d, force)
    full = ex.measured if ex.measured is not None else ex.data
    write_frf_npz(d / "test.npz", full)
    dm = ex.model.dofmap
    nodes = np.unique(np.concatenate([full.sensors.nodes, full.excitations.nodes]))
    write_frf_uff(d / "test.uff", full, {int(n): dm.coords[dm.node_index(n)[0]] for n in nodes})
    settings = StudySettings(update=ex.update or UpdateSettings())
    lines = _study_lines(ex.name, ex.description, "docs/study-file.md (FRF studies)",
                         "exact FRFs with their noise std; test.uff holds the same (UFF 15 + 58)", full.quantity,
                         ["[frequencies]", 'select = "auto"          # resonances and half-power points; or "all", '
                          'or [f1, f2, ...] Hz', ""])
    return _write_study(d, lines, settings, ("r", "gamma", "norm", "delta", "xi_0", "max_iterations", "min_progress",
                                             "cumulative", "prune"))
