"""Universal File Format (UFF/UNV) through pyuff: nodes, coordinate systems, modes, tracelines, FRFs.

``read_uff(path)`` returns a :class:`UffContent` with

- ``nodes`` from datasets 15 and 2411, positioned in the global system through the coordinate
  systems of datasets 18 and 2420 (cartesian, cylindrical, spherical), with each node's
  displacement axes (its displacement coordinate system at the node);
- ``modes`` from dataset 55 (normal modes, analysis type 2; complex modes, types 3 and 7), in
  displacement, velocity or acceleration (specific data type 8, 11, 12), components in the nodes'
  displacement systems; and normal modes of FE results in dataset 2414 (data at nodes);
- ``tracelines`` (82) and ``frfs`` (58) as arrays, for later use.

Known dialects (Fortran D exponents, fields without separating spaces) are repaired
(:mod:`recalage.io.uff_text`); pyuff's debug printing is silenced. Anything unreadable raises
:class:`~recalage.errors.InputError` naming the file, the dataset and its line.
"""

from __future__ import annotations

import contextlib
import io as _io
import logging
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from .uff_text import Block, needs_repair, repair, split_blocks

log = logging.getLogger(__name__)

QUANTITY_OF_SPEC = {8: "displacement", 11: "velocity", 12: "acceleration"}
SPEC_OF_QUANTITY = {v: k for k, v in QUANTITY_OF_SPEC.items()}


@dataclass(frozen=True)
class UffNodes:
    """Test geometry.

    Attributes
    ----------
    ids : ndarray of int, shape (n,)
    xyz : ndarray, shape (n, 3)
        Global coordinates (after the definition coordinate systems).
    frames : ndarray, shape (n, 3, 3)
        Displacement axes of each node (columns) in global axes: u_global = F @ u_node.
    def_cs, disp_cs : ndarray of int, shape (n,)
    """

    ids: np.ndarray
    xyz: np.ndarray
    frames: np.ndarray
    def_cs: np.ndarray
    disp_cs: np.ndarray

    def index(self, ids, source: str | None = None) -> np.ndarray:
        pos = {int(n): i for i, n in enumerate(self.ids)}
        out = []
        for n in np.atleast_1d(ids):
            if int(n) not in pos:
                raise InputError(f"test node {int(n)} has no coordinates (dataset 15/2411)", source=source)
            out.append(pos[int(n)])
        return np.asarray(out, dtype=np.int64)


@dataclass(frozen=True)
class UffMode:
    """One dataset 55.

    Attributes
    ----------
    number : int
        Mode number of the dataset.
    frequency_hz : float
        Natural frequency [Hz] (complex modes: |lambda| / 2 pi).
    damping_ratio : float
        Viscous damping ratio (complex modes: -Re(lambda) / |lambda|; normal modes: from the dataset).
    node_ids : ndarray of int, shape (n,)
    values : ndarray, shape (n, 3) or (n, 6), real or complex
        Components in each node's displacement system (translations, then rotations).
    quantity : {"displacement", "velocity", "acceleration"}
    complex : bool
    label : str
    """

    number: int
    frequency_hz: float
    damping_ratio: float
    node_ids: np.ndarray
    values: np.ndarray
    quantity: str
    complex: bool
    label: str = ""


@dataclass(frozen=True)
class UffTraceline:
    """Dataset 82: a display line through test nodes (0 = pen up)."""

    number: int
    label: str
    nodes: np.ndarray


@dataclass(frozen=True)
class UffFunction:
    """Dataset 58 (FRF or another function of one abscissa).

    Attributes
    ----------
    func_type : int
        UFF function type (4 = FRF, 1 = time response, ...).
    response_node, response_dir, reference_node, reference_dir : int
    x : ndarray, shape (n,)
        Abscissa (Hz for an FRF).
    data : ndarray, shape (n,), real or complex
    label : str
    """

    func_type: int
    response_node: int
    response_dir: int
    reference_node: int
    reference_dir: int
    x: np.ndarray
    data: np.ndarray
    label: str = ""


@dataclass(frozen=True)
class UffContent:
    """What a UFF file holds (the datasets recalage uses)."""

    source: str
    nodes: UffNodes | None
    modes: tuple = ()
    tracelines: tuple = ()
    functions: tuple = ()
    coordinate_systems: dict = field(default_factory=dict)
    dataset_types: tuple = ()
    units: dict | None = None


# ------------------------------------------------------------------------------ pyuff access
def _pyuff_read(path: str) -> list[dict]:
    import pyuff

    with contextlib.redirect_stdout(_io.StringIO()), contextlib.redirect_stderr(_io.StringIO()):
        u = pyuff.UFF(path)
        types = list(u.get_set_types())
        if not types:
            return []
        sets = u.read_sets()
    return [sets] if isinstance(sets, dict) else list(sets)


def _read_block(block: Block, directory: Path) -> list[dict]:
    fd, tmp = tempfile.mkstemp(suffix=".uff", dir=directory if os.access(directory, os.W_OK) else None)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(block.text)
        return _pyuff_read(tmp)
    finally:
        with contextlib.suppress(OSError):
            os.unlink(tmp)


def read_datasets(path: str | os.PathLike) -> list[dict]:
    """pyuff datasets of a file, repairing the known dialects dataset by dataset when needed."""
    p = Path(path)
    if not p.is_file():
        raise InputError("file does not exist", source=str(p))
    try:
        text = p.read_text(errors="replace")
    except OSError as exc:
        raise InputError(f"cannot read: {exc}", source=str(p)) from None
    blocks = split_blocks(text)
    if not blocks:
        raise InputError("no UFF dataset (no '-1' delimiter line)", source=str(p))
    dialect = [needs_repair(b) for b in blocks]
    if not any(dialect):
        try:
            return _pyuff_read(str(p))
        except Exception as exc:  # pyuff raises many types on a malformed file
            log.info("%s: pyuff failed on the file (%s); reading dataset by dataset", p, exc)
    tmpdir = Path(tempfile.gettempdir())
    out = []
    for k, b in enumerate(blocks):
        if b.type is None:
            raise InputError(f"dataset {k + 1} has no type number", source=str(p), line=b.line)
        if not dialect[k]:
            try:
                out += _read_block(b, tmpdir)
                continue
            except Exception:
                pass
        try:
            out += _read_block(Block(b.type, repair(b), b.line), tmpdir)
            log.info("%s: dataset %d (type %d) read after repairing its dialect", p, k + 1, b.type)
        except Exception as exc:
            msg = str(exc).splitlines()[0][:200] if str(exc) else type(exc).__name__
            raise InputError(f"dataset {k + 1} (type {b.type}) cannot be read: {msg}", source=str(p),
                             line=b.line) from None
    return out


# ------------------------------------------------------------------------------ coordinate systems
@dataclass(frozen=True)
class CoordinateSystem:
    """A test coordinate system: kind 0 cartesian, 1 cylindrical, 2 spherical; global origin and axes (rows)."""

    number: int
    kind: int
    origin: np.ndarray
    axes: np.ndarray


def _cs_from_points(o, xp, xzp) -> np.ndarray:
    ex = np.asarray(xp, float) - o
    w = np.asarray(xzp, float) - o
    nx = np.linalg.norm(ex)
    if nx == 0:
        raise InputError("coordinate system: the point on the X axis is the origin")
    ex = ex / nx
    ez = w - (w @ ex) * ex
    nz = np.linalg.norm(ez)
    if nz == 0:
        raise InputError("coordinate system: the XZ-plane point lies on the X axis")
    ez /= nz
    return np.vstack([ex, np.cross(ez, ex), ez])


def coordinate_systems(datasets: list[dict], source: str) -> dict[int, CoordinateSystem]:
    """Coordinate systems of datasets 18 (origin, X point, XZ point) and 2420 (transformation matrix)."""
    raw: dict[int, tuple] = {}
    for d in datasets:
        if d.get("type") == 18:
            for i, num in enumerate(np.atleast_1d(d["cs_num"])):
                raw[int(num)] = ("18", int(np.atleast_1d(d["cs_type"])[i]), int(np.atleast_1d(d["ref_cs_num"])[i]),
                                 np.atleast_2d(d["ref_o"])[i], np.atleast_2d(d["x_point"])[i],
                                 np.atleast_2d(d["xz_point"])[i])
        elif d.get("type") == 2420:
            for i, num in enumerate(np.atleast_1d(d["CS_sys_labels"])):
                m = np.asarray(d["CS_matrices"][i], float)
                raw[int(num)] = ("2420", int(np.atleast_1d(d["CS_types"])[i]), 0, m[3], m[:3], None)
    out = {0: CoordinateSystem(0, 0, np.zeros(3), np.eye(3))}

    def resolve(num, depth=0):
        if num in out:
            return out[num]
        if num not in raw or depth > 20:
            raise InputError(f"coordinate system {num} is not defined (or defined circularly)", source=source)
        kind, cs_type, ref, o, a, b = raw[num]
        if not np.all(np.isfinite(np.asarray(o, float))) or not np.all(np.isfinite(np.asarray(a, float))):
            raise InputError(f"coordinate system {num} has non-finite values", source=source)
        if kind == "18":
            r = resolve(ref, depth + 1)
            to_g = lambda p: r.origin + np.asarray(p, float) @ r.axes  # noqa: E731 (ref cartesian)
            if r.kind != 0:
                raise InputError(f"coordinate system {num} refers to a non-cartesian system {ref}", source=source)
            og = to_g(o)
            try:
                axes = _cs_from_points(og, to_g(a), to_g(b))
            except InputError as exc:
                raise InputError(f"coordinate system {num}: {exc}", source=source) from None
        else:
            og, axes = np.asarray(o, float), np.asarray(a, float)
        if cs_type not in (0, 1, 2):
            raise InputError(f"coordinate system {num} has an unknown type {cs_type}", source=source)
        out[num] = CoordinateSystem(num, cs_type, og, axes)
        return out[num]

    for num in list(raw):
        resolve(num)
    return out


def _to_global(cs: CoordinateSystem, p: np.ndarray) -> np.ndarray:
    """Points (n, 3) given in a system (cartesian x y z; cylindrical r theta[deg] z; spherical r theta phi[deg])."""
    p = np.asarray(p, float)
    if cs.kind == 0:
        loc = p
    elif cs.kind == 1:
        t = np.deg2rad(p[:, 1])
        loc = np.column_stack([p[:, 0] * np.cos(t), p[:, 0] * np.sin(t), p[:, 2]])
    else:
        t, f = np.deg2rad(p[:, 1]), np.deg2rad(p[:, 2])
        loc = np.column_stack([p[:, 0] * np.sin(t) * np.cos(f), p[:, 0] * np.sin(t) * np.sin(f), p[:, 0] * np.cos(t)])
    return cs.origin + loc @ cs.axes


def _frames(cs: CoordinateSystem, xyz: np.ndarray) -> np.ndarray:
    from .bdf_frames import local_basis

    return local_basis("RCS"[cs.kind], cs.origin, cs.axes, xyz)


# ------------------------------------------------------------------------------ reading
def _nodes(datasets, systems, source) -> UffNodes | None:
    ids, xyz, dcs, ucs = [], [], [], []
    for d in datasets:
        if d.get("type") in (15, 2411):
            n = np.atleast_1d(np.asarray(d["node_nums"]))
            ids.append(n)
            xyz.append(np.column_stack([np.atleast_1d(d[k]) for k in ("x", "y", "z")]).astype(float))
            dcs.append(np.atleast_1d(np.asarray(d.get("def_cs", np.zeros(len(n))))))
            ucs.append(np.atleast_1d(np.asarray(d.get("disp_cs", np.zeros(len(n))))))
    if not ids:
        return None
    try:
        ids = np.concatenate(ids).astype(np.int64)
        xyz = np.concatenate(xyz)
        dcs = np.concatenate(dcs).astype(np.int64)
        ucs = np.concatenate(ucs).astype(np.int64)
    except (ValueError, TypeError) as exc:
        raise InputError(f"node dataset has malformed values: {exc}", source=source) from None
    if xyz.shape != (len(ids), 3) or not np.all(np.isfinite(xyz)):
        raise InputError("node coordinates are missing or not finite (dataset 15/2411)", source=source)
    u, c = np.unique(ids, return_counts=True)
    if np.any(c > 1):
        raise InputError(f"test node {int(u[c > 1][0])} is defined {int(c[c > 1][0])} times", source=source)
    g = np.empty_like(xyz)
    frames = np.empty((len(ids), 3, 3))
    for num in np.unique(dcs):
        rows = dcs == num
        if int(num) not in systems:
            raise InputError(f"test node {int(ids[rows][0])}: coordinate system {int(num)} is not defined",
                             source=source)
        g[rows] = _to_global(systems[int(num)], xyz[rows])
    for num in np.unique(ucs):
        rows = ucs == num
        if int(num) not in systems:
            raise InputError(f"test node {int(ids[rows][0])}: displacement coordinate system {int(num)} "
                             "is not defined", source=source)
        frames[rows] = _frames(systems[int(num)], g[rows])
    return UffNodes(ids, g, frames, dcs, ucs)


def _mode(d: dict, source: str, k: int) -> UffMode:
    at = int(d.get("analysis_type", 0))
    if at not in (2, 3, 7):
        raise InputError(f"dataset 55 number {k + 1}: analysis type {at} is not a mode (2, 3 or 7)", source=source)
    npn = int(d.get("n_data_per_node", 3))
    if npn not in (3, 6):
        raise InputError(f"dataset 55 number {k + 1}: {npn} values per node (3 or 6 expected)", source=source)
    nodes = np.atleast_1d(np.asarray(d.get("node_nums", []))).astype(np.int64)
    if nodes.size == 0:
        raise InputError(f"dataset 55 number {k + 1} (mode {d.get('mode_n')}) has no node: an empty mode",
                         source=source)
    vals = np.column_stack([np.atleast_1d(np.asarray(d[f"r{i + 1}"])) for i in range(npn)])
    if vals.shape[0] != nodes.size or not np.all(np.isfinite(vals)):
        raise InputError(f"dataset 55 number {k + 1} (mode {d.get('mode_n')}): values missing or not finite "
                         "(NaN)", source=source)
    u, c = np.unique(nodes, return_counts=True)
    if np.any(c > 1):
        raise InputError(f"dataset 55 number {k + 1}: node {int(u[c > 1][0])} appears twice", source=source)
    spec = int(d.get("spec_data_type", 8))
    quantity = QUANTITY_OF_SPEC.get(spec)
    if quantity is None:
        if spec in (0, 1):
            quantity = "displacement"
            log.info("%s: dataset 55 number %d has specific data type %d; taken as displacement", source, k + 1, spec)
        else:
            raise InputError(f"dataset 55 number {k + 1}: specific data type {spec} is not displacement (8), "
                             "velocity (11) or acceleration (12)", source=source)
    if at == 2:
        f = d.get("freq")
        zeta = float(d.get("modal_damp_vis") or 0.0)
        cplx = np.iscomplexobj(vals)
    else:
        lam = complex(d.get("eig") or 0)
        f = abs(lam) / (2 * np.pi)
        zeta = -lam.real / abs(lam) if abs(lam) > 0 else 0.0
        cplx = True
        vals = vals.astype(complex)
    if f is None or not np.isfinite(f) or f <= 0:
        raise InputError(f"dataset 55 number {k + 1} (mode {d.get('mode_n')}): frequency {f} is not positive",
                         source=source)
    if not np.any(vals != 0):
        raise InputError(f"dataset 55 number {k + 1} (mode {d.get('mode_n')}): all values are zero (an empty mode)",
                         source=source)
    return UffMode(int(d.get("mode_n", k + 1) or 0), float(f), float(zeta), nodes, vals, quantity, bool(cplx),
                   str(d.get("id1", "")).strip())


def _mode_2414(d: dict, source: str, k: int) -> UffMode:
    """A normal mode from dataset 2414 (analysis data at nodes; frequency in record 12 field 2)."""
    spec = int(d.get("result_type", 8))
    quantity = QUANTITY_OF_SPEC.get(spec)
    if quantity is None:
        raise InputError(f"dataset 2414 number {k + 1}: result type {spec} is not a displacement, velocity or "
                         "acceleration", source=source)
    nodes = np.atleast_1d(np.asarray(d.get("node_nums", []))).astype(np.int64)
    vals = np.atleast_2d(np.asarray(d.get("data_at_node", [])))
    if nodes.size == 0 or vals.shape[0] != nodes.size or vals.shape[1] not in (3, 6):
        raise InputError(f"dataset 2414 number {k + 1}: no node or malformed values", source=source)
    if not np.all(np.isfinite(vals)) or not np.any(vals != 0):
        raise InputError(f"dataset 2414 number {k + 1}: values not finite or all zero", source=source)
    f = float(d.get("record12_field2", 0.0))
    if not np.isfinite(f) or f <= 0:
        raise InputError(f"dataset 2414 number {k + 1}: frequency {f} is not positive", source=source)
    return UffMode(int(d.get("record10_field6", k + 1)), f, 0.0, nodes, vals, quantity, bool(np.iscomplexobj(vals)),
                   str(d.get("id5", "")).strip())


def read_uff(path: str | os.PathLike) -> UffContent:
    """Read the datasets recalage uses from a UFF file.

    Parameters
    ----------
    path : path-like

    Returns
    -------
    UffContent

    Raises
    ------
    InputError
        Unreadable datasets, undefined coordinate systems, NaN, empty modes, duplicate nodes.
    """
    source = str(path)
    datasets = read_datasets(path)
    try:
        systems = coordinate_systems(datasets, source)
        nodes = _nodes(datasets, systems, source)
        modes, lines, funcs = [], [], []
        units = None
        for k, d in enumerate(datasets):
            t = d.get("type")
            if t == 55:
                modes.append(_mode(d, source, len(modes)))
            elif t == 2414 and int(d.get("analysis_type", 0)) == 2 and int(d.get("dataset_location", 0)) == 1:
                modes.append(_mode_2414(d, source, len(modes)))
            elif t == 82:
                tn = np.atleast_1d(np.asarray(d["nodes"])).astype(np.int64)
                nn = int(d.get("n_nodes", tn.size))
                lines.append(UffTraceline(int(d.get("trace_num", 0)), str(d.get("id", "")).strip(), tn[:nn]))
            elif t == 58:
                x = np.asarray(d.get("x", []), float)
                y = np.asarray(d.get("data", []))
                if x.shape != y.shape or not np.all(np.isfinite(y)):
                    raise InputError(f"dataset 58 number {len(funcs) + 1}: abscissa and data do not match or "
                                     "are not finite", source=source)
                funcs.append(UffFunction(int(d.get("func_type", 0)), int(d.get("rsp_node", 0)),
                                         int(d.get("rsp_dir", 0)), int(d.get("ref_node", 0)), int(d.get("ref_dir", 0)),
                                         x, y, str(d.get("id1", "")).strip()))
            elif t == 164:
                units = {k2: d.get(k2) for k2 in ("units_code", "units_description", "length", "force", "temp")}
    except InputError:
        raise
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise InputError(f"malformed dataset content ({type(exc).__name__}: {exc})", source=source) from None
    return UffContent(source, nodes, tuple(modes), tuple(lines), tuple(funcs), systems,
                      tuple(d.get("type") for d in datasets), units)


# ------------------------------------------------------------------------------ writing
def write_uff(path: str | os.PathLike, modal, node_xyz: dict | None = None, *, model=None,
              frames: np.ndarray | None = None) -> Path:
    """Write modal data as UFF datasets 15 (nodes) and 55 (one per mode), atomically.

    Parameters
    ----------
    path : path-like
    modal : ModalData
        Each sensor's reading is written as ``value * direction`` in global axes (the components
        of several sensors on one node add up); rotational sensors go to r4..r6.
    node_xyz : dict of int to (3,), optional
        Coordinates of the sensor nodes. Default: from ``model.dofmap`` (a Model) when given,
        otherwise zeros.
    model : Model or BdfResult, optional
    frames : ndarray, shape (n_model_nodes, 3, 3), optional
        DOF axes of the model's nodes (a BdfResult's CD frames are used by default): sensor
        directions are given in them and written in global (basic) axes.

    Returns
    -------
    Path
    """
    import pyuff

    from .atomic import atomic_path
    from .bdf import model_and_frames

    model, frames = model_and_frames(model, frames)
    sens = modal.sensors
    dirs = sens.directions
    if frames is not None:
        if model is None:
            raise InputError("write_uff: frames need the model (its node order)")
        F = np.asarray(frames, float)[model.dofmap.node_index(sens.nodes)]
        dirs = np.einsum("sij,sj->si", F, dirs)
    nodes = np.unique(sens.nodes)
    pos = {int(n): i for i, n in enumerate(nodes)}
    if node_xyz is None and model is not None:
        dm = model.dofmap
        node_xyz = {int(n): dm.coords[dm.node_index(n)[0]] for n in nodes}
    xyz = np.array([np.asarray(node_xyz[int(n)], float) if node_xyz else np.zeros(3) for n in nodes])
    rot = np.any(sens.rotational)
    npn = 6 if rot else 3
    shapes = modal.shapes
    cplx = np.iscomplexobj(shapes)
    vals = np.zeros((len(nodes), npn, modal.n_modes), dtype=shapes.dtype)
    for i in range(sens.n):
        o = 3 if sens.rotational[i] else 0
        vals[pos[int(sens.nodes[i])], o: o + 3] += dirs[i][:, None] * shapes[i][None, :]
    spec = SPEC_OF_QUANTITY[modal.quantity]
    sets = [pyuff.prepare_15(node_nums=nodes.astype(int), def_cs=np.zeros(len(nodes), int),
                             disp_cs=np.zeros(len(nodes), int), color=np.ones(len(nodes), int),
                             x=xyz[:, 0], y=xyz[:, 1], z=xyz[:, 2])]
    for j in range(modal.n_modes):
        r = {f"r{c + 1}": vals[:, c, j] for c in range(npn)}
        common = dict(id1=f"recalage mode {modal.mode_labels[j]}", model_type=1, data_ch=3, spec_data_type=spec,
                      n_data_per_node=npn, load_case=1, mode_n=j + 1, node_nums=nodes.astype(int), **r)
        if cplx:
            sets.append(pyuff.prepare_55(analysis_type=3, data_type=5,
                                         eig=complex(0.0, 2 * np.pi * modal.frequencies_hz[j]),
                                         modal_a=0j, modal_b=0j, **common))
        else:
            sets.append(pyuff.prepare_55(analysis_type=2, data_type=2, freq=float(modal.frequencies_hz[j]),
                                         modal_m=0.0, modal_damp_vis=0.0, modal_damp_his=0.0, **common))
    with atomic_path(path) as tmp:
        tmp.unlink()
        with contextlib.redirect_stdout(_io.StringIO()):
            u = pyuff.UFF(str(tmp))
            u.write_sets(sets, mode="overwrite")
    return Path(path)
