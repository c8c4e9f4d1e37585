"""Checkpoints of the updating loop, so that a killed ``recalage run`` can continue (``--resume``).

After iteration 0 and after every iteration the loop keeps, :class:`Checkpoint` writes
``DIR/.recalage/checkpoint.npz`` atomically (a kill leaves the previous checkpoint or the new one):
the :class:`recalage.updating.loop.LoopState` (parameter values of every iteration, localisations,
corrections, sensor actions, the corrected data, the history) and a fingerprint of what the run
depends on (checksums of the input files, of the model's matrices and parameters, of the test data,
and the settings). A resume refuses a checkpoint whose fingerprint differs.

Format (``recalage.checkpoint/1``): an ``.npz`` read with ``allow_pickle=False`` (loading runs no
code) holding ``meta``, a JSON document, and the arrays it refers to (``{"__array__": "a3"}``).
Objects are written as ``{"__type__": name, "fields": {...}}`` for a fixed list of dataclasses;
a field missing from an older checkpoint takes its default, an unknown one is ignored, so fields
can be added to the iteration records. Iteration results (``CREResult``) are not stored: the
loop evaluates them again from the stored values, bit for bit the same computation on a
full-order model.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import math
import os
from pathlib import Path

import numpy as np

from .errors import InputError
from .io.atomic import atomic_path

log = logging.getLogger(__name__)

SCHEMA = "recalage.checkpoint/1"
FILE = "checkpoint.npz"
_SKIP = {("Iteration", "result"), ("SensorReport", "results")}
#: fields renamed since the format's first version: class -> {new name: old name}
_RENAMED = {"Iteration": {"parameters": "values"}}


def _types() -> dict:
    from .measurement.frf_data import FRFData
    from .measurement.modal_data import ModalData, Sensors
    from .updating.correct import Correction
    from .updating.localise import Localisation
    from .updating.loop import Iteration, LoopState
    from .updating.sensors import SensorAction, SensorReport, SensorScores
    from .updating.support import Support

    return {c.__name__: c for c in (LoopState, Iteration, SensorReport, SensorScores, SensorAction, ModalData, Sensors,
                                    FRFData, Localisation, Correction, Support)}


def _enc(x, arrays: dict, types: dict):
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        name = type(x).__name__
        if types.get(name) is not type(x):
            raise TypeError(f"cannot checkpoint a {name}")
        return {"__type__": name, "fields": {f.name: _enc(getattr(x, f.name), arrays, types)
                                             for f in dataclasses.fields(x) if (name, f.name) not in _SKIP}}
    if isinstance(x, np.ndarray):
        if x.dtype.kind not in "biufcU":
            raise TypeError(f"cannot checkpoint an array of dtype {x.dtype}")
        key = f"a{len(arrays)}"
        arrays[key] = x
        return {"__array__": key}
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float):
        return x if math.isfinite(x) else {"__float__": repr(x)}
    if x is None or isinstance(x, (bool, int, str)):
        return x
    if isinstance(x, tuple):
        return {"__tuple__": [_enc(v, arrays, types) for v in x]}
    if isinstance(x, list):
        return [_enc(v, arrays, types) for v in x]
    if isinstance(x, dict):
        return {"__dict__": [[_enc(k, arrays, types), _enc(v, arrays, types)] for k, v in x.items()]}
    raise TypeError(f"cannot checkpoint a {type(x).__name__}")


def _dec(x, arrays, types: dict):
    if isinstance(x, list):
        return [_dec(v, arrays, types) for v in x]
    if not isinstance(x, dict):
        return x
    if "__array__" in x:
        return np.array(arrays[str(x["__array__"])])
    if "__float__" in x:
        return float(x["__float__"])  # nan, inf, -inf: float() parses them and nothing else
    if "__tuple__" in x:
        return tuple(_dec(v, arrays, types) for v in x["__tuple__"])
    if "__dict__" in x:
        return {_dec(k, arrays, types): _dec(v, arrays, types) for k, v in x["__dict__"]}
    if "__type__" in x:
        cls = types[str(x["__type__"])]
        got = x.get("fields", {})
        for new, old in _RENAMED.get(cls.__name__, {}).items():   # checkpoints of earlier versions
            if new not in got and old in got:
                got = {**got, new: got[old]}
        obj = object.__new__(cls)  # restored as saved: no re-normalisation in __post_init__
        for f in dataclasses.fields(cls):
            if f.name in got:
                v = _dec(got[f.name], arrays, types)
            elif f.default is not dataclasses.MISSING:
                v = f.default
            elif f.default_factory is not dataclasses.MISSING:
                v = f.default_factory()
            elif (cls.__name__, f.name) in _SKIP:
                v = None
            else:
                raise KeyError(f"{cls.__name__}.{f.name}")
            object.__setattr__(obj, f.name, v)
        return obj
    raise ValueError("unknown record")


def _hash_arrays(h, *arrays) -> None:
    for a in arrays:
        a = np.ascontiguousarray(np.asarray(a))
        h.update(str((a.dtype.str, a.shape)).encode())
        h.update(a.tobytes())


def fingerprint(model, data, settings: dict, files=()) -> dict:
    """What a run depends on: checksums of ``files``, of the model and data, and the settings.

    Parameters
    ----------
    model : Model
        Its stiffness and mass matrices at the initial values, parameter names, values and bounds.
    data : ModalData
    settings : dict
        JSON-able settings (CRE and updating).
    files : iterable of path
        Input files (the study file and the files it names).
    """
    from .io.outputs import sha256

    hm = hashlib.sha256()
    theta = model.theta()
    for name, A in model.matrices.items():   # K, M and a damped model's C, D
        K = A.assemble(theta.coefficients[name]).tocsr()
        K.sort_indices()
        _hash_arrays(hm, K.data, K.indices, K.indptr)
    for p in model.parameters:
        hm.update(repr((p.name, float(p.value), float(p.lower), float(p.upper))).encode())
    hd = hashlib.sha256()
    s = data.sensors
    readings = data.shapes if hasattr(data, "shapes") else data.frf   # modes, or FRFs
    _hash_arrays(hd, data.frequencies_hz, readings, data.weights, s.labels, s.nodes, s.directions, s.rotational)
    if hasattr(data, "excitations"):
        e = data.excitations
        _hash_arrays(hd, e.labels, e.nodes, e.directions)
    hd.update(str(data.quantity).encode())
    if getattr(data, "std", None) is not None:
        _hash_arrays(hd, data.std)
    out = {"model": hm.hexdigest(), "data": hd.hexdigest(),
           "settings": json.loads(json.dumps(settings, sort_keys=True, default=str)),
           "files": {str(Path(f).resolve()): sha256(f) for f in files if Path(f).is_file()}}
    return out


def _differences(old: dict, new: dict) -> list[str]:
    what = []
    for k in ("model", "data"):
        if old.get(k) != new.get(k):
            what.append(f"the {k}")
    if old.get("settings") != new.get("settings"):
        keys = sorted(k for k in set(old.get("settings") or {}) | set(new["settings"])
                      if (old.get("settings") or {}).get(k) != new["settings"].get(k))
        what.append("settings " + ", ".join(keys) if keys else "the settings")
    of, nf = old.get("files") or {}, new["files"]
    what += [Path(f).name for f in sorted(set(of) | set(nf)) if of.get(f) != nf.get(f)]
    return what


class Checkpoint:
    """The checkpoint file of one output folder.

    Parameters
    ----------
    directory : path-like
        Where the checkpoint lives (``DIR/.recalage``, which outlives the run's staging folder).
    fingerprint : dict
        :func:`fingerprint` of the run.
    """

    def __init__(self, directory: str | os.PathLike, fingerprint: dict):
        self.path = Path(directory) / FILE
        self.fingerprint = fingerprint
        self.saved = 0

    def save(self, state) -> None:
        """Write ``state`` (a LoopState) atomically."""
        types = _types()
        arrays: dict = {}
        meta = {"schema": SCHEMA, "fingerprint": self.fingerprint, "state": _enc(state, arrays, types)}
        with atomic_path(self.path) as tmp:
            with open(tmp, "wb") as f:
                np.savez(f, meta=np.array(json.dumps(meta, allow_nan=False)), **arrays)
                f.flush()
                os.fsync(f.fileno())
        self.saved += 1

    def exists(self) -> bool:
        return self.path.is_file()

    def load(self):
        """The saved LoopState, or None when there is no checkpoint.

        Raises
        ------
        InputError
            When the checkpoint is unreadable or was written for other inputs or settings.
        """
        if not self.path.is_file():
            return None
        try:
            with np.load(self.path, allow_pickle=False) as z:
                arrays = {k: z[k] for k in z.files}
            meta = json.loads(str(arrays.pop("meta")))
            if meta.get("schema") != SCHEMA:
                raise ValueError(f"schema {meta.get('schema')!r}, expected {SCHEMA!r}")
        except Exception as exc:  # any damage: a clean message, never a traceback
            raise InputError(f"unreadable checkpoint ({type(exc).__name__}); run without --resume to start again",
                             source=str(self.path)) from None
        diff = _differences(meta.get("fingerprint") or {}, self.fingerprint)
        if diff:
            raise InputError("the checkpoint was written for other inputs (changed: " + ", ".join(diff)[:120]
                             + "); run without --resume to start again", source=str(self.path))
        try:
            state = _dec(meta["state"], arrays, _types())
            if type(state).__name__ != "LoopState" or not state.iterations:
                raise ValueError("no iteration")
            for it in state.iterations:
                if not all(math.isfinite(float(v)) for v in it.parameters.values()):
                    raise ValueError("non-finite parameter value")
        except Exception as exc:
            raise InputError(f"unreadable checkpoint ({type(exc).__name__}: {str(exc)[:60]}); run without "
                             "--resume to start again", source=str(self.path)) from None
        return state

    def clear(self) -> None:
        """Remove the checkpoint (the run it belongs to has published its outputs)."""
        try:
            self.path.unlink()
        except FileNotFoundError:
            pass
