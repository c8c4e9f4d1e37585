"""Test nodes onto FE nodes: sensor channels and :class:`~recalage.measurement.ModalData` from a UFF.

Mapping of a test node to an FE node: by id (``"id"``), by the nearest FE node within a tolerance
(``"nearest"``), or by an explicit table ``node_map = {test node: FE node}`` (which wins over both).
Test coordinates are the UFF's global ones; ``transform = (R, t)`` maps them to the model's basic
system (``x_model = R x_test + t``), directions with R alone.

Channels: by default one per non-zero component of the dataset (a component that is zero in every
mode is taken as not measured), along the node's displacement axes in the test; or the caller's
``channels``: ``(test node, direction)`` with a direction vector in the test's global axes or a
string ``"+X"``, ``"-Y"``, ``"Z"`` (global axes); the reading is the projection of the node's
measured vector. Directions are finally expressed in the FE node's DOF axes (``frames``, e.g. the
CD systems of a Nastran deck, :attr:`recalage.io.bdf.BdfResult.node_frames`).
"""

from __future__ import annotations

import logging
from typing import Iterable, Mapping, Sequence

import numpy as np

from ..errors import InputError
from ..measurement import ModalData, Sensors

log = logging.getLogger(__name__)

AXES = {"X": 0, "Y": 1, "Z": 2}


def parse_direction(d, where: str = "") -> np.ndarray:
    """A direction ``"+X"``, ``"-y"``, ``"Z"`` or a 3-vector, as a unit vector (3,)."""
    if isinstance(d, str):
        s = d.strip().upper()
        sign = -1.0 if s.startswith("-") else 1.0
        s = s.lstrip("+-")
        if s.startswith("T") and s[1:] in ("1", "2", "3"):
            s = "XYZ"[int(s[1]) - 1]
        if s not in AXES:
            raise InputError(f"{where}direction {d[:16]!r} is not one of +X, -X, +Y, -Y, +Z, -Z or a vector")
        v = np.zeros(3)
        v[AXES[s]] = sign
        return v
    try:
        v = np.asarray(d, dtype=float).reshape(-1)
    except (TypeError, ValueError, OverflowError):
        bad = d
        for x in (d if isinstance(d, (list, tuple)) else ()):
            try:
                float(x)
            except (TypeError, ValueError, OverflowError):
                bad = x
                break
        raise InputError(f"{where}direction: {str(bad)[:16]!r} is not a number (expected +X .. -Z or a vector of "
                         "3 numbers)") from None
    big = np.abs(v).max() if v.shape == (3,) and np.all(np.isfinite(v)) else 0.0
    if not big > 0:
        raise InputError(f"{where}direction {str(d)[:40]} is not a non-zero finite 3-vector")
    v = v / big  # scaled first: the norm of (1e308, 1e308, 0) does not overflow
    return v / np.linalg.norm(v)


def _check_same_nodes(ms, needed, source) -> None:
    """Every mode holds a value at every node used (a node missing from one mode is not a zero reading)."""
    for m in ms:
        have = set(int(n) for n in m.node_ids)
        for n in needed:
            try:
                n = int(n)
            except (TypeError, ValueError):
                continue
            if n in have:
                continue
            other = next((o for o in ms if n in set(int(x) for x in o.node_ids)), None)
            if other is None:
                continue  # in no mode at all: reported by the channel checks
            where = getattr(m, "where", lambda: f"mode {m.number}")()
            raise InputError(f"test node {n} has no value in {where} but has one in "
                             f"{getattr(other, 'where', lambda: f'mode {other.number}')()}: a missing reading is not "
                             "zero (give it, or select modes measured at the same nodes)", source=source,
                             line=getattr(m, "line", 0) or None)


def map_nodes(test_ids, test_xyz, fe_ids, fe_xyz, *, method: str = "id", tolerance: float | None = None,
              node_map: Mapping[int, int] | None = None, source: str | None = None) -> np.ndarray:
    """FE node id of each test node.

    Parameters
    ----------
    test_ids : array_like of int, shape (n,)
    test_xyz : ndarray, shape (n, 3) or None
        Test coordinates in the model's basic system (needed by ``"nearest"``).
    fe_ids : ndarray of int, shape (N,)
    fe_xyz : ndarray, shape (N, 3)
    method : {"id", "nearest"}
    tolerance : float
        Largest distance for ``"nearest"`` [model length unit]; required by it.
    node_map : mapping of int to int, optional
        Explicit pairs; they win over ``method``.

    Returns
    -------
    ndarray of int, shape (n,)
    """
    test_ids = np.atleast_1d(np.asarray(test_ids, dtype=np.int64))
    fe_ids = np.asarray(fe_ids, dtype=np.int64)
    fe_set = set(int(x) for x in fe_ids)
    out = np.empty(test_ids.shape, dtype=np.int64)
    todo = np.ones(test_ids.shape, bool)
    for i, t in enumerate(test_ids):
        if node_map is not None and int(t) in node_map:
            f = int(node_map[int(t)])
            if f not in fe_set:
                raise InputError(f"sensor map: test node {int(t)} -> FE node {f}, which does not exist in the model",
                                 source=source)
            out[i] = f
            todo[i] = False
    if method not in ("id", "nearest"):
        raise InputError(f"sensor mapping method '{method}' is not 'id' or 'nearest'", source=source)
    if method == "id":
        for i in np.nonzero(todo)[0]:
            if int(test_ids[i]) not in fe_set:
                raise InputError(f"sensor map: test node {int(test_ids[i])} is not an FE node (mapping by id)",
                                 source=source)
            out[i] = test_ids[i]
        return out
    if not np.any(todo):
        return out
    if tolerance is None or not np.isfinite(tolerance) or tolerance < 0:
        raise InputError("sensor mapping by nearest node needs a non-negative tolerance", source=source)
    if test_xyz is None:
        raise InputError("sensor mapping by nearest node needs the test node coordinates (dataset 15/2411)",
                         source=source)
    from scipy.spatial import cKDTree

    dist, idx = cKDTree(np.asarray(fe_xyz, float)).query(np.asarray(test_xyz, float)[todo])
    for k, i in enumerate(np.nonzero(todo)[0]):
        if dist[k] > tolerance:
            raise InputError(f"sensor map: test node {int(test_ids[i])} is {dist[k]:.4g} from the nearest FE node "
                             f"{int(fe_ids[idx[k]])}, more than the tolerance {tolerance:g}", source=source)
        out[i] = fe_ids[idx[k]]
    return out


def check_duplicates(fe_nodes, directions, rotational, labels, source=None) -> None:
    """InputError when two channels measure the same FE node along the same direction."""
    seen: dict[tuple, list[int]] = {}
    for i, (n, r) in enumerate(zip(fe_nodes, rotational)):
        seen.setdefault((int(n), bool(r)), []).append(i)
    for (n, r), rows in seen.items():
        for a in range(len(rows)):
            for b in range(a + 1, len(rows)):
                i, j = rows[a], rows[b]
                if abs(float(np.dot(directions[i], directions[j]))) > 1 - 1e-9:
                    raise InputError(f"duplicate channel: '{labels[i]}' and '{labels[j]}' both measure FE node {n} "
                                     f"along the same direction", source=source)


def node_axes(geo, nodes: np.ndarray, transform, source):
    """Axes and coordinates of test nodes from a UFF geometry (datasets 15/2411 and 18/2420).

    Parameters
    ----------
    geo : UffContent
        The file with the test nodes (the test file itself, or a separate geometry).
    nodes : ndarray, shape (n,)
        Test node ids.
    transform : (R (3, 3), t (3,)) or None
        Test global -> model basic (``x_model = R x_test + t``).

    Returns
    -------
    R : ndarray, shape (3, 3)
        Test global -> model basic directions.
    axes : ndarray, shape (n, 3, 3)
        Each node's displacement axes (columns) in the test's global axes (identity when unknown).
    xyz : ndarray, shape (n, 3), or None
        Coordinates in the model's basic system (NaN for a node the geometry lacks; None if all).
    have : ndarray of bool, shape (n,)
        Which nodes the geometry has.
    """
    R, t = (np.eye(3), np.zeros(3)) if transform is None else (np.asarray(transform[0], float),
                                                                np.asarray(transform[1], float))
    if geo.nodes is not None:
        known = set(int(x) for x in geo.nodes.ids)
        have = np.array([int(n) in known for n in nodes])
    else:
        have = np.zeros(len(nodes), bool)
    axes = np.tile(np.eye(3), (len(nodes), 1, 1))
    xyz = None
    if np.any(have):
        gi = geo.nodes.index(nodes[have], source)
        axes[have] = geo.nodes.frames[gi]
        xyz = np.full((len(nodes), 3), np.nan)
        xyz[have] = geo.nodes.xyz[gi] @ R.T + t
    return R, axes, xyz, have


def _selected_modes(ms, modes, source):
    """(the modes kept, in the order asked, their quantity); they may not mix quantities."""
    ms = list(ms)
    if not ms:
        raise InputError("the file has no mode (dataset 55 or 2414)", source=source)
    if modes is not None:
        sel = [int(k) for k in modes]
        bad = [k for k in sel if not 1 <= k <= len(ms)]
        if bad:
            raise InputError(f"mode {bad[0]} requested but the file has {len(ms)} modes", source=source)
        ms = [ms[k - 1] for k in sel]
    q = {m.quantity for m in ms}
    if len(q) > 1:
        raise InputError(f"the modes mix quantities {sorted(q)}", source=source)
    return ms, q.pop()


def _mode_values(ms, test_nodes: np.ndarray) -> np.ndarray:
    """(n_nodes, n_components, n_modes) values of the modes at the test nodes, real or complex."""
    cplx = any(m.complex for m in ms)
    ncomp = max(m.values.shape[1] for m in ms)
    V = np.zeros((len(test_nodes), ncomp, len(ms)), dtype=complex if cplx else float)
    for j, m in enumerate(ms):
        V[np.searchsorted(test_nodes, m.node_ids), : m.values.shape[1], j] = m.values
    return V


def _component_channels(test_nodes, V, axes, R, fe_frames, rotations: bool) -> list[tuple]:
    """One channel per component of a node that is non-zero in some mode, along the node's axes:
    (node row, label, direction in the FE node's DOF axes, rotational, values per mode)."""
    comps = [0, 1, 2] + ([3, 4, 5] if rotations and V.shape[1] == 6 else [])
    out = []
    for i, n in enumerate(test_nodes):
        for c in comps:
            if not np.any(V[i, c] != 0):
                continue
            d_glob = R @ axes[i][:, c % 3]
            out.append((i, f"{int(n)}:{'R' if c >= 3 else ''}{'XYZ'[c % 3]}", fe_frames[i].T @ d_glob, c >= 3, V[i, c]))
    return out


def _listed_channels(channels, test_nodes, V, axes, R, fe_frames, source) -> list[tuple]:
    """The caller's channels (test node, direction[, label]): the projection of each node's measured
    vector; the same tuples as :func:`_component_channels`."""
    pos = {int(n): i for i, n in enumerate(test_nodes)}
    out = []
    for k, ch in enumerate(channels):
        ch = tuple(ch)
        if len(ch) not in (2, 3):
            raise InputError(f"channel {k + 1}: expected (test node, direction[, label]), got {ch!r}",
                             source=source)
        n = int(ch[0])
        if n not in pos:
            raise InputError(f"channel {k + 1}: test node {n} has no value in the modes", source=source)
        i = pos[n]
        d = parse_direction(ch[1], f"channel {k + 1}: ")
        vec_glob = np.einsum("ij,jm->im", axes[i], V[i, :3])  # measured vector in test global axes
        label = str(ch[2]) if len(ch) == 3 else f"{n}:{ch[1] if isinstance(ch[1], str) else k + 1}"
        out.append((i, label, fe_frames[i].T @ (R @ d), False, d @ vec_glob))
    return out


def modal_data_from_uff(uff, model, *, mapping: str = "id", tolerance: float | None = None,
                        node_map: Mapping[int, int] | None = None, channels: Iterable | None = None,
                        modes: Sequence[int] | None = None, frames: np.ndarray | None = None, geometry=None,
                        transform=None, weights=None, rotations: bool = False) -> ModalData:
    """Measured modes of UFF datasets 55 (or 2414) as ModalData on a model's nodes.

    Parameters
    ----------
    uff : UffContent or path-like
        The test file (modes and, unless ``geometry`` is given, nodes).
    model : Model or BdfResult
        FE model (its DofMap gives the node ids and coordinates; a BdfResult also gives the CD frames).
    mapping : {"id", "nearest"}
    tolerance : float, optional
        For ``"nearest"``.
    node_map : mapping of int to int, optional
        Explicit test node -> FE node pairs.
    channels : iterable of (int, direction) or (int, direction, label), optional
        Channels to use instead of the dataset's components.
    modes : sequence of int, optional
        1-based positions of the modes to keep (default: all, in file order).
    frames : ndarray, shape (n_fe_nodes, 3, 3), optional
        DOF axes of the FE nodes (default identity, or the BdfResult's).
    geometry : UffContent or path-like, optional
        A separate UFF with the test nodes.
    transform : (R (3, 3), t (3,)), optional
        Test global -> model basic.
    weights : array_like, optional
        Mode weights z_j.
    rotations : bool
        Also make channels of the rotational components (r4..r6) when present.

    Returns
    -------
    ModalData
    """
    from .bdf import model_and_frames
    from .uff import UffContent, read_uff

    content = uff if isinstance(uff, UffContent) else read_uff(uff)
    source = content.source
    model, frames = model_and_frames(model, frames)
    dm = model.dofmap
    geo = content if geometry is None else (geometry if isinstance(geometry, UffContent) else read_uff(geometry))
    ms, quantity = _selected_modes(content.modes, modes, source)
    test_nodes = np.unique(np.concatenate([m.node_ids for m in ms]))
    channels = None if channels is None else list(channels)
    _check_same_nodes(ms, test_nodes if channels is None else [tuple(c)[0] for c in channels if len(tuple(c)) in (2, 3)],
                      source)
    V = _mode_values(ms, test_nodes)
    R, axes, txyz, have = node_axes(geo, test_nodes, transform, source)
    if mapping == "nearest" and not np.all(have) and not (node_map and all(int(n) in node_map for n in test_nodes[~have])):
        missing = int(test_nodes[~have][0])
        raise InputError(f"test node {missing} has no coordinates; mapping by nearest node needs them", source=source)
    fe_nodes = map_nodes(test_nodes, txyz, dm.node_ids, dm.coords, method=mapping, tolerance=tolerance,
                         node_map=node_map, source=source)
    F = np.tile(np.eye(3), (len(dm.node_ids), 1, 1)) if frames is None else np.asarray(frames, float)
    fe_frames = F[dm.node_index(fe_nodes)]
    chans = _component_channels(test_nodes, V, axes, R, fe_frames, rotations) if channels is None else \
        _listed_channels(channels, test_nodes, V, axes, R, fe_frames, source)
    if not chans:
        raise InputError("no channel: every component of every mode is zero", source=source)
    labels, nodes, rot = [c[1] for c in chans], [fe_nodes[c[0]] for c in chans], [c[3] for c in chans]
    dirs = np.array([c[2] for c in chans])
    check_duplicates(nodes, dirs, rot, labels, source)
    sens = Sensors(np.array(labels), np.array(nodes, dtype=np.int64), dirs, np.array(rot))
    shapes = np.array([c[4] for c in chans])
    try:
        zeta = np.array([m.damping_ratio for m in ms])
        return ModalData(np.array([m.frequency_hz for m in ms]), shapes, sens,
                         mode_labels=np.array([str(m.number) for m in ms]), weights=weights, quantity=quantity,
                         damping_ratios=zeta if np.any(zeta != 0) or np.iscomplexobj(V) else None)
    except InputError as exc:
        raise InputError(str(exc), source=source) from None
