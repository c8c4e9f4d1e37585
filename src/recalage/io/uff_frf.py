"""FRFs of UFF dataset 58 (ASCII and 58b binary) as :class:`~recalage.measurement.FRFData` on a model.

Every dataset 58 of function type 4 (FRF) is one (response, reference) pair; the pairs must share
one abscissa (the analyser's lines, Hz). Responses become channels (test node and signed direction
``rsp_dir``: 1..3 = +X..+Z of the node's displacement axes, negative for the opposite sense;
4..6 rotations), references the excitations. The ordinate's specific data type (8, 11, 12 over
13 = force) gives the quantity; an ``H1``/``H2``/``Hv`` in the ID lines the estimator. Test nodes
are mapped onto FE nodes as for modes (:mod:`recalage.io.sensor_map`). A missing pair (a response
channel without an FRF for some reference) is an error naming it: no FRF is read as zero.
"""

from __future__ import annotations

import re
from typing import Mapping

import numpy as np

from ..errors import InputError
from ..measurement.frf_data import FRFData
from ..measurement.modal_data import Sensors
from .sensor_map import check_duplicates, map_nodes, node_axes

QUANTITY_OF_ORDINATE = {8: "displacement", 11: "velocity", 12: "acceleration"}
FORCE = 13


def _estimator(ids) -> str:
    text = " ".join(ids).upper()
    for name in ("H1", "H2", "HV"):
        if re.search(rf"\b{name}\b", text):
            return "Hv" if name == "HV" else name
    return "unknown"


def _direction(code: int, where: str, source: str) -> tuple[int, float, bool]:
    c = int(code)
    if c == 0 or abs(c) > 6:
        raise InputError(f"{where}: direction code {c} is not one of +-1..+-6", source=source)
    return (abs(c) - 1) % 3, float(np.sign(c)), abs(c) > 3


def _frf_functions(content, source) -> list:
    """The FRFs (datasets 58 of function type 4) of a file: one set of lines, each over a force."""
    funcs = [f for f in content.functions if f.func_type == 4]
    if not funcs:
        raise InputError("the file has no FRF (dataset 58 of function type 4)", source=source)
    x0 = funcs[0].x
    for k, f in enumerate(funcs):
        if f.x.shape != x0.shape or not np.allclose(f.x, x0, rtol=1e-9, atol=0):
            raise InputError(f"{f.where()}, FRF {k + 1} (response {f.response_node}:{f.response_dir}, reference "
                             f"{f.reference_node}:{f.reference_dir}) has other frequency lines than FRF 1 "
                             f"({funcs[0].where()})", source=source, line=f.line or None)
        if f.denominator_type not in (0, FORCE):
            raise InputError(f"{f.where()}, FRF {k + 1}: the denominator is data type {f.denominator_type}, not a "
                             "force (13)", source=source, line=f.line or None)
    return funcs


def _frf_quantity(funcs, quantity: str | None, source) -> str:
    """What the FRFs measure per force: their ordinate data type, else the caller's ``quantity``."""
    kinds = {QUANTITY_OF_ORDINATE.get(f.ordinate_type) for f in funcs if f.ordinate_type}
    if None in kinds:
        bad = next(f for f in funcs if f.ordinate_type and f.ordinate_type not in QUANTITY_OF_ORDINATE)
        raise InputError(f"{bad.where()}: FRF ordinate data type {bad.ordinate_type} is not displacement (8), "
                         "velocity (11) or acceleration (12)", source=source, line=bad.line or None)
    if len(kinds) > 1:
        raise InputError(f"the FRFs mix quantities {sorted(kinds)}", source=source)
    q = kinds.pop() if kinds else quantity
    if q is None:
        raise InputError("the FRFs do not say what they measure (ordinate data type 0): give quantity=",
                         source=source)
    if quantity is not None and q != quantity:
        raise InputError(f"the FRFs are {q} per force, not {quantity}", source=source)
    return q


def _frf_matrix(funcs, source):
    """(responses, references, H (n_responses, n_references, n_lines)): one FRF for every pair."""
    rsp = sorted({(f.response_node, f.response_dir) for f in funcs})
    ref = sorted({(f.reference_node, f.reference_dir) for f in funcs})
    H = np.full((len(rsp), len(ref), funcs[0].x.size), np.nan, dtype=complex)
    ri = {r: i for i, r in enumerate(rsp)}
    fi = {r: i for i, r in enumerate(ref)}
    for f in funcs:
        i, e = ri[(f.response_node, f.response_dir)], fi[(f.reference_node, f.reference_dir)]
        if not np.all(np.isnan(H[i, e])):
            raise InputError(f"{f.where()}: a second FRF for response {f.response_node}:{f.response_dir} and "
                             f"reference {f.reference_node}:{f.reference_dir}", source=source, line=f.line or None)
        H[i, e] = f.data
    missing = np.argwhere(np.isnan(H[:, :, 0].real))
    if missing.size:
        i, e = missing[0]
        raise InputError(f"no FRF for response {rsp[i][0]}:{rsp[i][1]} and reference {ref[e][0]}:{ref[e][1]} "
                         f"({len(missing)} pairs missing of {len(rsp) * len(ref)})", source=source)
    return rsp, ref, H


def _channels(pairs, prefix: str, geo, transform, dm, F, mapping, tolerance, node_map, source) -> Sensors:
    """Sensors of (test node, direction code) pairs mapped onto the FE nodes (labels ``prefix`` node:dir)."""
    nodes = np.array(sorted({n for n, _ in pairs}), dtype=np.int64)
    R, tf, txyz, _ = node_axes(geo, nodes, transform, source)
    fe = map_nodes(nodes, txyz, dm.node_ids, dm.coords, method=mapping, tolerance=tolerance,
                   node_map=node_map, source=source)
    pos = {int(n): i for i, n in enumerate(nodes)}
    fidx = dm.node_index(fe)
    lab, nod, dirs, rot = [], [], [], []
    for n, code in pairs:
        c, sign, is_rot = _direction(code, f"{prefix} {n}", source)
        i = pos[int(n)]
        d_glob = sign * (R @ tf[i][:, c])
        lab.append(f"{prefix}{int(n)}:{'-' if sign < 0 else ''}{'R' if is_rot else ''}{'XYZ'[c]}")
        nod.append(fe[i])
        dirs.append(F[fidx[i]].T @ d_glob)
        rot.append(is_rot)
    dirs = np.array(dirs)
    check_duplicates(nod, dirs, rot, lab, source)
    return Sensors(np.array(lab), np.array(nod, dtype=np.int64), dirs, np.array(rot))


def frf_data_from_uff(uff, model, *, mapping: str = "id", tolerance: float | None = None,
                      node_map: Mapping[int, int] | None = None, frames: np.ndarray | None = None,
                      geometry=None, transform=None, quantity: str | None = None) -> FRFData:
    """FRFs of UFF datasets 58 as FRFData on a model's nodes.

    Parameters
    ----------
    uff : UffContent or path-like
    model : Model or BdfResult
    mapping, tolerance, node_map, frames, geometry, transform
        As :func:`recalage.io.sensor_map.modal_data_from_uff`.
    quantity : {"displacement", "velocity", "acceleration"}, optional
        For files that do not say (ordinate data type 0); an error when the file says otherwise.

    Returns
    -------
    FRFData
    """
    from .bdf import model_and_frames
    from .uff import UffContent, read_uff

    content = uff if isinstance(uff, UffContent) else read_uff(uff)
    source = content.source
    funcs = _frf_functions(content, source)
    q = _frf_quantity(funcs, quantity, source)
    x0 = funcs[0].x
    keep = x0 > 0
    if not np.any(keep):
        raise InputError("the FRF lines are not at positive frequencies", source=source)
    rsp, ref, H = _frf_matrix(funcs, source)
    model, frames = model_and_frames(model, frames)
    dm = model.dofmap
    geo = content if geometry is None else (geometry if isinstance(geometry, UffContent) else read_uff(geometry))
    F = np.tile(np.eye(3), (len(dm.node_ids), 1, 1)) if frames is None else np.asarray(frames, float)
    sens = _channels(rsp, "", geo, transform, dm, F, mapping, tolerance, node_map, source)
    exc = _channels(ref, "F", geo, transform, dm, F, mapping, tolerance, node_map, source)
    try:
        return FRFData(x0[keep], H[:, :, keep], sens, exc, quantity=q, estimator=_estimator(funcs[0].ids))
    except InputError as exc_:
        raise InputError(str(exc_), source=source) from None


SPEC_OF_QUANTITY = {v: k for k, v in QUANTITY_OF_ORDINATE.items()}


def _code(direction: np.ndarray, rotational: bool, label: str) -> int:
    d = np.asarray(direction, float)
    c = int(np.argmax(np.abs(d)))
    if abs(abs(d[c]) - 1) > 1e-9:
        raise InputError(f"channel '{label}' is oblique: dataset 58 needs a direction along an axis")
    return int(np.sign(d[c])) * (c + 1 + (3 if rotational else 0))


def write_frf_uff(path, data: FRFData, node_xyz: dict | None = None, *, binary: bool = False):
    """Write FRF data as UFF datasets 15 (nodes) and 58 (one per response/reference pair), atomically.

    Channel directions must lie along the global axes (dataset 58 stores a signed axis code).

    Parameters
    ----------
    path : path-like
    data : FRFData
    node_xyz : dict of int to (3,), optional
        Node coordinates (default zeros).
    binary : bool
        Write dataset 58b (binary) instead of ASCII 58.

    Returns
    -------
    Path
    """
    import pyuff

    from .uff import write_sets

    nodes = np.unique(np.concatenate([data.sensors.nodes, data.excitations.nodes]))
    xyz = np.array([np.asarray(node_xyz[int(n)], float) if node_xyz else np.zeros(3) for n in nodes])
    sets = [pyuff.prepare_15(node_nums=nodes.astype(int), def_cs=np.zeros(len(nodes), int),
                             disp_cs=np.zeros(len(nodes), int), color=np.ones(len(nodes), int),
                             x=xyz[:, 0], y=xyz[:, 1], z=xyz[:, 2])]
    spec = SPEC_OF_QUANTITY[data.quantity]
    f = data.frequencies_hz
    even = f.size > 1 and np.allclose(np.diff(f), f[1] - f[0], rtol=1e-9)
    for e in range(data.n_excitations):
        ref_code = _code(data.excitations.directions[e], data.excitations.rotational[e], data.excitations.labels[e])
        for s in range(data.sensors.n):
            rsp_code = _code(data.sensors.directions[s], data.sensors.rotational[s], data.sensors.labels[s])
            sets.append(pyuff.prepare_58(
                binary=1 if binary else 0, id1=f"recalage FRF {data.estimator}", id2=str(data.sensors.labels[s]),
                id3=str(data.excitations.labels[e]), id4="", id5="", func_type=4, ver_num=0, load_case_id=0,
                rsp_ent_name="NONE", rsp_node=int(data.sensors.nodes[s]), rsp_dir=rsp_code, ref_ent_name="NONE",
                ref_node=int(data.excitations.nodes[e]), ref_dir=ref_code, ord_data_type=6,
                num_pts=int(f.size), abscissa_spacing=1 if even else 0,
                abscissa_min=float(f[0]) if even else 0.0, abscissa_inc=float(f[1] - f[0]) if even else 0.0,
                z_axis_value=0.0, abscissa_spec_data_type=18, ordinate_spec_data_type=spec,
                orddenom_spec_data_type=FORCE, z_axis_spec_data_type=0,
                data=np.asarray(data.frf[s, e], complex), x=np.asarray(f, float)))
    return write_sets(path, sets)
