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

from ..errors import InputError, shown
from .uff_text import FUSED_PART, Block, bad_token, needs_repair, repair, split_blocks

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
    dataset: int = 0
    line: int = 0

    def where(self) -> str:
        """``dataset K (type 55)`` of the file, for messages (with the line through InputError)."""
        return f"mode {self.number} (dataset {self.dataset})" if self.dataset else f"mode {self.number}"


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
    ordinate_type, denominator_type : int
        Specific data types of the ordinate numerator and denominator (8 displacement,
        11 velocity, 12 acceleration, 13 force; 0 unknown).
    ids : tuple of str
        The five ID lines (an estimator such as "H1" is often named there).
    dataset, line : int
        1-based index of the dataset in the file and its first line (0: not from a file).
    """

    func_type: int
    response_node: int
    response_dir: int
    reference_node: int
    reference_dir: int
    x: np.ndarray
    data: np.ndarray
    label: str = ""
    ordinate_type: int = 0
    denominator_type: int = 0
    ids: tuple = ()
    dataset: int = 0
    line: int = 0

    def where(self) -> str:
        """``dataset K (type 58)`` of the file, for messages (with the line through InputError)."""
        return f"dataset {self.dataset} (type 58)" if self.dataset else "dataset 58"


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
    skipped: tuple = ()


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
        with os.fdopen(fd, "wb") as f:
            f.write(block.text.encode("latin-1"))
        return _pyuff_read(tmp)
    finally:
        with contextlib.suppress(OSError):
            os.unlink(tmp)


#: Dataset types recalage uses; a dataset of another type that cannot be read is skipped with a
#: warning listing it (an error with ``strict=True``).
USED_TYPES = (15, 18, 55, 58, 82, 164, 2411, 2414, 2420)
EXPECTED = {
    15: "node records (4I10, 3E13.5)",
    18: "system records (ids; name; origin, X and XZ points)",
    55: "5 ID lines, 3 parameter records, node/values pairs",
    58: "6 ID lines, 5 parameter records, data",
    82: "traceline records (ids; name; nodes)",
    164: "units records (code, name; 3 factors)",
    2411: "node records (4I10; 3D25.16)",
    2414: "13 records, then node/values pairs",
    2420: "system records (label; name; 4 x 3 matrix)",
}


def _values_per_node(block: Block) -> tuple[int, int] | None:
    """(values expected per node, first data line index) of a dataset 55 block, from its record 6."""
    lines = block.text.splitlines()
    if len(lines) < 10:
        return None
    rec6 = lines[7].split()
    if len(rec6) != 6 or not all(t.lstrip("-").isdigit() for t in rec6):
        return None
    data_type, ndv = int(rec6[4]), int(rec6[5])
    return ndv * (2 if data_type == 5 else 1), 10


def check_block(block: Block, k: int, source: str) -> None:
    """The raw checks of one dataset (before pyuff): closed, numbers, dataset 55 node records complete."""
    where = f"dataset {k + 1} (type {block.type})"
    if not block.closed:
        raise InputError(f"{where} is truncated: the file ends before its closing '-1' line", source=source,
                         line=block.line)
    bad = bad_token(block)
    if bad is not None:
        raise InputError(f"{where}: {bad[1][:16]!r} is not a number (expected numbers in this record)",
                         source=source, line=bad[0])
    if block.type != 55:
        return
    spec = _values_per_node(block)
    if spec is None:
        raise InputError(f"{where}: record 6 must hold 6 integers (model, analysis, data character, specific "
                         "data type, data type, values per node)", source=source, line=block.line + 7)
    need, first = spec
    lines = block.text.splitlines()[:-1]
    node, have, node_line = None, 0, 0

    def close(at: int) -> None:
        if node is not None and have != need:
            raise InputError(f"{where}: node {node} has {have} value(s), expected {need}", source=source,
                             line=node_line)

    for i in range(first, len(lines)):
        toks = lines[i].split()
        if not toks:
            continue
        if len(toks) == 1 and toks[0].lstrip("+-").isdigit():  # a node record (values are reals)
            close(i)
            node, have, node_line = int(toks[0]), 0, block.line + i
            continue
        if node is None:
            raise InputError(f"{where}: a node number (one integer) was expected before the values", source=source,
                             line=block.line + i)
        have += sum(max(1, len(FUSED_PART.findall(t))) for t in toks)
    close(len(lines))


def _annotate(d: dict, k: int, block: Block) -> dict:
    d["_dataset"], d["_line"] = k + 1, block.line
    return d


def read_datasets(path: str | os.PathLike, *, strict: bool = False, skipped: list | None = None) -> list[dict]:
    """pyuff datasets of a file, checked against a raw scan of the file, dialects repaired.

    Every dataset found by the scan (from ``-1`` to ``-1``) is either read or reported: a
    truncated dataset, text outside the datasets (a missing or corrupted ``-1``), a token that is
    not a number in a numeric record, a dataset 55 node with too few values, or a used dataset
    (:data:`USED_TYPES`) pyuff cannot read are errors naming the file, the dataset (its index in
    the file and type) and the line. A dataset of another type that pyuff cannot read, or does
    not know, is skipped with a warning listing it (``strict=True``: an error).

    Parameters
    ----------
    path : path-like
    strict : bool
        Refuse any skipped dataset.
    skipped : list, optional
        Receives ``(dataset index, type, line)`` of each skipped dataset.

    Returns
    -------
    list of dict
        pyuff's dictionaries, each with ``_dataset`` (1-based index in the file) and ``_line``.
    """
    p = Path(path)
    src = str(p)
    if not p.is_file():
        raise InputError("file does not exist", source=src)
    try:
        text = p.read_bytes().decode("latin-1")   # byte for byte: binary datasets 58b keep their length
    except OSError as exc:
        raise InputError(f"cannot read: {exc.strerror or type(exc).__name__}", source=src) from None
    stray: list[int] = []
    blocks = split_blocks(text, stray)
    if not blocks:
        raise InputError("no UFF dataset (no '-1' delimiter line)", source=src)
    if stray:
        after = [k for k, b in enumerate(blocks) if b.line < stray[0]]
        t_near = blocks[after[-1]].type if after else None
        near = (f" after dataset {after[-1] + 1}" + (f" (type {t_near})" if t_near is not None else "")) if after else ""
        raise InputError(f"text outside the datasets{near}: a '-1' delimiter line is missing or corrupted",
                         source=src, line=stray[0])
    for k, b in enumerate(blocks):
        if b.type is None:
            raise InputError(f"dataset {k + 1} has no type number (expected an integer after its '-1' line)",
                             source=src, line=b.line + 1)
        check_block(b, k, src)
    dialect = [needs_repair(b) for b in blocks]
    if not any(dialect):
        try:
            sets = _pyuff_read(src)
            if len(sets) == len(blocks) and all(d.get("type") == b.type for d, b in zip(sets, blocks)):
                return _drop_unknown([_annotate(d, k, b) for k, (d, b) in enumerate(zip(sets, blocks))], [], src,
                                     strict, skipped)
            log.info("%s: pyuff found %d datasets, the scan %d; reading dataset by dataset", p, len(sets), len(blocks))
        except Exception as exc:  # pyuff raises many types on a malformed file
            log.info("%s: pyuff failed on the file (%s); reading dataset by dataset", p, type(exc).__name__)
    tmpdir = Path(tempfile.gettempdir())
    out, dropped = [], []
    for k, b in enumerate(blocks):
        got = None
        if not dialect[k]:
            with contextlib.suppress(Exception):
                got = _read_block(b, tmpdir)
        if got is None:
            with contextlib.suppress(Exception):
                got = _read_block(Block(b.type, repair(b), b.line), tmpdir)
                log.info("%s: dataset %d (type %d) read after repairing its dialect", p, k + 1, b.type)
        ok = got is not None and len(got) == 1 and got[0].get("type") == b.type
        if ok:
            out.append(_annotate(got[0], k, b))
        elif b.type in USED_TYPES:
            raise InputError(f"dataset {k + 1} (type {b.type}) cannot be read; expected "
                             f"{EXPECTED.get(b.type, 'its records')}", source=src, line=b.line)
        else:
            dropped.append((k + 1, b.type, b.line))
    return _drop_unknown(out, dropped, src, strict, skipped)


def _pyuff_types() -> set:
    try:
        from pyuff.pyuff import _SUPPORTED_SETS
    except ImportError:  # pragma: no cover - other pyuff layouts
        return set()
    return {int(t) for t in _SUPPORTED_SETS if str(t).isdigit()}


def _drop_unknown(out: list, dropped: list, src: str, strict: bool, skipped: list | None) -> list:
    """Datasets pyuff does not know (an empty shell) join the skipped ones; warn or refuse."""
    known = _pyuff_types()
    if known:
        keep = []
        for d in out:
            if d.get("type") in USED_TYPES or d.get("type") in known:
                keep.append(d)
            else:
                dropped.append((d["_dataset"], d.get("type"), d["_line"]))
        out = keep
    dropped.sort()
    if dropped:
        listing = ", ".join(f"dataset {k} (type {t}, line {ln})" for k, t, ln in dropped[:5])
        more = f" and {len(dropped) - 5} more" if len(dropped) > 5 else ""
        if strict:
            raise InputError(f"{listing}{more} cannot be read (not used by recalage; strict refuses skipping)",
                             source=src, line=dropped[0][2])
        log.warning("%s: skipped %d dataset(s) recalage does not use and cannot read: %s%s", src, len(dropped),
                    listing, more)
        if skipped is not None:
            skipped.extend(dropped)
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
    try:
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
    except (OverflowError, ValueError, TypeError, IndexError, KeyError):  # NaN/inf numbers, short records
        raise InputError("dataset 18 or 2420: a coordinate system number or type is not a finite integer, "
                         "or its record is short", source=source) from None
    out = {0: CoordinateSystem(0, 0, np.zeros(3), np.eye(3))}

    def resolve(num, depth=0):
        if num in out:
            return out[num]
        if num not in raw or depth > 20:
            raise InputError(f"coordinate system {shown(num, 16)} is not defined (or defined circularly)", source=source)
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
            raise InputError(f"coordinate system {shown(num, 16)} has an unknown type {shown(cs_type, 16)}", source=source)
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
    ids, xyz, dcs, ucs, where = [], [], [], [], []
    for d in datasets:
        if d.get("type") in (15, 2411):
            n = np.atleast_1d(np.asarray(d["node_nums"]))
            ids.append(n)
            where += [(d.get("_dataset"), d.get("type"), d.get("_line"))] * len(n)
            xyz.append(np.column_stack([np.atleast_1d(d[k]) for k in ("x", "y", "z")]).astype(float))
            dcs.append(np.atleast_1d(np.asarray(d.get("def_cs", np.zeros(len(n))))))
            ucs.append(np.atleast_1d(np.asarray(d.get("disp_cs", np.zeros(len(n))))))
    if not ids:
        return None
    for name, arrs in (("node number", ids), ("coordinate system", dcs), ("displacement coordinate system", ucs)):
        flat = np.concatenate(arrs) if arrs else np.zeros(0)
        k = _bad_integer(flat) if flat.size else None
        if k is not None:
            ds, t, ln = where[k] if len(where) == len(flat) else (None, None, None)
            at = f"dataset {ds} (type {t}): " if ds else ""
            raise InputError(f"{at}{name} {str(flat[k])[:16]!r} is not an integer", source=source, line=ln)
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
        dup = int(u[c > 1][0])
        k, t, ln = where[int(np.nonzero(ids == dup)[0][1])] if len(where) == len(ids) else (None, None, None)
        at = f"dataset {k} (type {t}): " if k else ""
        raise InputError(f"{at}test node {dup} is defined {int(c[c > 1][0])} times", source=source, line=ln)
    g = np.empty_like(xyz)
    frames = np.empty((len(ids), 3, 3))
    for num in np.unique(dcs):
        rows = dcs == num
        if int(num) not in systems:
            k, t, ln = where[int(np.nonzero(rows)[0][0])] if len(where) == len(ids) else (None, None, None)
            at = f"dataset {k} (type {t}): " if k else ""
            raise InputError(f"{at}test node {int(ids[rows][0])}: coordinate system {int(num)} is not defined",
                             source=source, line=ln)
        g[rows] = _to_global(systems[int(num)], xyz[rows])
    for num in np.unique(ucs):
        rows = ucs == num
        if int(num) not in systems:
            k, t, ln = where[int(np.nonzero(rows)[0][0])] if len(where) == len(ids) else (None, None, None)
            at = f"dataset {k} (type {t}): " if k else ""
            raise InputError(f"{at}test node {int(ids[rows][0])}: displacement coordinate system {int(num)} "
                             "is not defined", source=source, line=ln)
        frames[rows] = _frames(systems[int(num)], g[rows])
    return UffNodes(ids, g, frames, dcs, ucs)


def _err(d: dict, message: str, source: str) -> InputError:
    return InputError(message, source=source, line=d.get("_line"))


def _bad_integer(values) -> int | None:
    """Index of the first value that is not an integer (NaN, 1.5, 1e300), or None: a cast to int64
    would make a garbage or another node's number of it."""
    a = np.atleast_1d(np.asarray(values))
    if a.dtype.kind in "iub":
        return None
    try:
        f = a.astype(float)
    except (TypeError, ValueError):
        return 0
    bad = ~np.isfinite(f) | (f != np.round(f)) | (np.abs(f) > 2.0**53)
    return int(np.argmax(bad)) if bad.any() else None


def _ints(values, what: str, d: dict, where: str, source: str) -> np.ndarray:
    """``values`` as int64, or an InputError naming the dataset, the line and the first bad value."""
    a = np.atleast_1d(np.asarray(values))
    k = _bad_integer(a)
    if k is not None:
        raise _err(d, f"{where}: {what} {str(a.flat[k])[:16]!r} is not an integer", source)
    return a.astype(np.int64)


def _loc(d: dict, t: int, k: int) -> str:
    return f"dataset {d.get('_dataset', '?')} (type {t}, mode {k + 1})"


def _mode(d: dict, source: str, k: int) -> UffMode:
    at = int(d.get("analysis_type", 0))
    if at not in (2, 3, 7):
        raise _err(d, f"{_loc(d, 55, k)}: analysis type {at} is not a mode (2, 3 or 7)", source)
    npn = int(d.get("n_data_per_node", 3))
    if npn not in (3, 6):
        raise _err(d, f"{_loc(d, 55, k)}: {npn} values per node (3 or 6 expected)", source)
    nodes = _ints(d.get("node_nums", []), "node number", d, _loc(d, 55, k), source)
    if nodes.size == 0:
        raise _err(d, f"{_loc(d, 55, k)} has no node: an empty mode", source)
    vals = np.column_stack([np.atleast_1d(np.asarray(d[f"r{i + 1}"])) for i in range(npn)])
    if vals.shape[0] != nodes.size or not np.all(np.isfinite(vals)):
        raise _err(d, f"{_loc(d, 55, k)}: values missing or not finite "
                         "(NaN)", source)
    u, c = np.unique(nodes, return_counts=True)
    if np.any(c > 1):
        raise _err(d, f"{_loc(d, 55, k)}: node {int(u[c > 1][0])} appears twice", source)
    spec = int(d.get("spec_data_type", 8))
    quantity = QUANTITY_OF_SPEC.get(spec)
    if quantity is None:
        if spec in (0, 1):
            quantity = "displacement"
            log.info("%s: dataset 55 number %d has specific data type %d; taken as displacement", source, k + 1, spec)
        else:
            raise _err(d, f"{_loc(d, 55, k)}: specific data type {spec} is not displacement (8), "
                             "velocity (11) or acceleration (12)", source)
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
        raise _err(d, f"{_loc(d, 55, k)}: frequency {f} is not positive", source)
    if not np.any(vals != 0):
        raise _err(d, f"{_loc(d, 55, k)}: all values are zero (an empty mode)", source)
    return UffMode(int(d.get("mode_n", k + 1) or 0), float(f), float(zeta), nodes, vals, quantity, bool(cplx),
                   str(d.get("id1", "")).strip(), int(d.get("_dataset", 0)), int(d.get("_line", 0)))


def _mode_2414(d: dict, source: str, k: int) -> UffMode:
    """A normal mode from dataset 2414 (analysis data at nodes; frequency in record 12 field 2)."""
    spec = int(d.get("result_type", 8))
    quantity = QUANTITY_OF_SPEC.get(spec)
    if quantity is None:
        raise _err(d, f"{_loc(d, 2414, k)}: result type {spec} is not a displacement, velocity or "
                         "acceleration", source)
    nodes = _ints(d.get("node_nums", []), "node number", d, _loc(d, 2414, k), source)
    vals = np.atleast_2d(np.asarray(d.get("data_at_node", [])))
    if nodes.size == 0 or vals.shape[0] != nodes.size or vals.shape[1] not in (3, 6):
        raise _err(d, f"{_loc(d, 2414, k)}: no node or malformed values", source)
    if not np.all(np.isfinite(vals)) or not np.any(vals != 0):
        raise _err(d, f"{_loc(d, 2414, k)}: values not finite or all zero", source)
    f = float(d.get("record12_field2", 0.0))
    if not np.isfinite(f) or f <= 0:
        raise _err(d, f"{_loc(d, 2414, k)}: frequency {f} is not positive", source)
    return UffMode(int(d.get("record10_field6", k + 1)), f, 0.0, nodes, vals, quantity, bool(np.iscomplexobj(vals)),
                   str(d.get("id5", "")).strip(), int(d.get("_dataset", 0)), int(d.get("_line", 0)))


def read_uff(path: str | os.PathLike, *, strict: bool = False) -> UffContent:
    """Read the datasets recalage uses from a UFF file.

    Parameters
    ----------
    path : path-like
    strict : bool
        Refuse a file with a dataset recalage would skip (of a type it does not use and that
        cannot be read); by default such datasets are skipped with a warning listing them
        (``UffContent.skipped``). A partial or corrupt dataset of a used type is always an error.

    Returns
    -------
    UffContent

    Raises
    ------
    InputError
        Truncated or corrupt datasets, text outside the datasets, a token that is not a number,
        undefined coordinate systems, NaN, empty modes, duplicate nodes (file, dataset, line).
    """
    source = str(path)
    skipped: list = []
    datasets = read_datasets(path, strict=strict, skipped=skipped)
    try:
        systems = coordinate_systems(datasets, source)
        nodes = _nodes(datasets, systems, source)
    except InputError:
        raise
    except (KeyError, TypeError, ValueError, IndexError):
        raise InputError("malformed node or coordinate system dataset (15, 18, 2411 or 2420)",
                         source=source) from None
    modes, lines, funcs = [], [], []
    units = None
    for d in datasets:
        t = d.get("type")
        try:
            if t == 55:
                modes.append(_mode(d, source, len(modes)))
            elif t == 2414 and int(d.get("analysis_type", 0)) == 2 and int(d.get("dataset_location", 0)) == 1:
                modes.append(_mode_2414(d, source, len(modes)))
            elif t == 82:
                tn = _ints(d["nodes"], "trace line node", d, f"dataset {d.get('_dataset')} (type 82)", source)
                nn = int(d.get("n_nodes", tn.size))
                lines.append(UffTraceline(int(d.get("trace_num", 0)), str(d.get("id", "")).strip(), tn[:nn]))
            elif t == 58:
                x = np.asarray(d.get("x", []), float)
                y = np.asarray(d.get("data", []))
                if x.shape != y.shape or not np.all(np.isfinite(y)):
                    raise _err(d, f"dataset {d.get('_dataset')} (type 58): abscissa and data do not match or are not "
                                  "finite", source)
                funcs.append(UffFunction(int(d.get("func_type", 0)), int(d.get("rsp_node", 0)),
                                         int(d.get("rsp_dir", 0)), int(d.get("ref_node", 0)), int(d.get("ref_dir", 0)),
                                         x, y, str(d.get("id1", "")).strip(),
                                         int(d.get("ordinate_spec_data_type", 0) or 0),
                                         int(d.get("orddenom_spec_data_type", 0) or 0),
                                         tuple(str(d.get(f"id{i}", "")).strip() for i in range(1, 6)),
                                         int(d.get("_dataset", 0)), int(d.get("_line", 0))))
            elif t == 164:
                units = {k2: d.get(k2) for k2 in ("units_code", "units_description", "length", "force", "temp")}
        except InputError:
            raise
        except (KeyError, TypeError, ValueError, IndexError, OverflowError):
            raise _err(d, f"dataset {d.get('_dataset')} (type {t}): malformed content; expected "
                          f"{EXPECTED.get(t, 'its records')}", source) from None
    return UffContent(source, nodes, tuple(modes), tuple(lines), tuple(funcs), systems,
                      tuple(d.get("type") for d in datasets), units, tuple(skipped))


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
    zeta = np.zeros(modal.n_modes) if getattr(modal, "damping_ratios", None) is None else modal.damping_ratios
    for j in range(modal.n_modes):
        r = {f"r{c + 1}": vals[:, c, j] for c in range(npn)}
        common = dict(id1=f"recalage mode {modal.mode_labels[j]}", model_type=1, data_ch=3, spec_data_type=spec,
                      n_data_per_node=npn, load_case=1, mode_n=j + 1, node_nums=nodes.astype(int), **r)
        if cplx:  # the pole lambda = -zeta w + i w sqrt(1 - zeta^2), |lambda| = w (what the reader inverts)
            w, z = 2 * np.pi * modal.frequencies_hz[j], float(zeta[j])
            sets.append(pyuff.prepare_55(analysis_type=3, data_type=5, eig=complex(-z * w, w * np.sqrt(1 - z * z)),
                                         modal_a=0j, modal_b=0j, **common))
        else:
            sets.append(pyuff.prepare_55(analysis_type=2, data_type=2, freq=float(modal.frequencies_hz[j]),
                                         modal_m=0.0, modal_damp_vis=float(zeta[j]), modal_damp_his=0.0, **common))
    return write_sets(path, sets)


def write_sets(path: str | os.PathLike, sets: list) -> Path:
    """Write pyuff datasets (``pyuff.prepare_*`` dictionaries) to ``path`` atomically, pyuff's printing silenced."""
    import pyuff

    from .atomic import atomic_path

    with atomic_path(path) as tmp:
        tmp.unlink()
        with contextlib.redirect_stdout(_io.StringIO()):
            pyuff.UFF(str(tmp)).write_sets(sets, mode="overwrite")
    return Path(path)
