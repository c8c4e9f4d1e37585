"""CSV tables and a ParaView (VTK) error map of one CRE evaluation; strict, finite JSON.

No result is written unless finite: :func:`strict_json` (used for result.json and ``--json``)
refuses NaN and infinities naming the key, and :func:`check_finite_result` checks an evaluation
before its CSV tables, VTK map or figures are written.
"""

from __future__ import annotations

import csv
import json
import math
import numbers
from pathlib import Path

import numpy as np

from ..cre.problem import CREResult
from ..errors import InputError
from ..io.atomic import atomic_open


def _first_non_finite(obj, path: str = ""):
    """(path, value) of the first NaN or infinity in a JSON-like object, or None."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            hit = _first_non_finite(v, f"{path}.{k}" if path else str(k))
            if hit:
                return hit
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            hit = _first_non_finite(v, f"{path}[{i}]")
            if hit:
                return hit
    elif isinstance(obj, np.ndarray):
        if obj.dtype.kind in "fc" and obj.size and not np.all(np.isfinite(obj)):
            return path, obj[~np.isfinite(obj)].ravel()[0]
    elif isinstance(obj, numbers.Number) and not isinstance(obj, bool):
        if not math.isfinite(abs(complex(obj))):
            return path, obj
    return None


def check_finite(obj, what: str) -> None:
    """Raise InputError naming ``what`` and the key of the first non-finite number in ``obj``."""
    hit = _first_non_finite(obj)
    if hit:
        raise InputError(f"{what}: '{hit[0]}' is not finite ({hit[1]}); nothing written: an input is out of "
                         "range (the data's scale, a setting or a parameter value)")


def strict_json(obj, what: str = "result", **kw) -> str:
    """``json.dumps`` that refuses NaN and infinities (strict JSON), naming the key."""
    check_finite(obj, what)
    return json.dumps(obj, allow_nan=False, **kw)


def check_finite_result(result: CREResult, what: str = "result") -> None:
    """Every indicator, field and table entry of an evaluation finite (before anything is written)."""
    for name in ("xi2", "e2", "D2", "substructure", "element", "sensor", "U", "V", "W"):
        check_finite({name: np.asarray(getattr(result, name))}, what)
    check_finite(result.to_dict(), what)


def _cell(v):
    """A text cell a spreadsheet would run as a formula (``=...``, ``+``, ``-``, ``@``, tab, CR) gets a
    leading ``'`` (labels come from the user's files: a CSV opened in a spreadsheet runs no input);
    numbers and texts that read as numbers are left as they are."""
    if isinstance(v, str) and v[:1] in ("=", "+", "-", "@", "\t", "\r"):
        try:
            float(v)
        except ValueError:
            return "'" + v
    return v


def _csv(path: Path, header: list[str], rows) -> Path:
    with atomic_open(path, newline="") as fh:
        w = csv.writer(fh)
        w.writerow([_cell(h) for h in header])
        w.writerows([_cell(c) for c in r] for r in rows)
    return path


def write_evaluation(result: CREResult, model, out: str | Path, *, prefix: str = "", vtk: bool = True,
                     bdf=None) -> list[Path]:
    """Write ``modes.csv``, ``substructures.csv``, ``sensors.csv``, ``elements.csv`` and ``cre_map.vtu``.

    Parameters
    ----------
    result : CREResult
    model : Model
        The model the result was computed with (element table and DOF map for the VTK file).
    out : path
        Directory (created).
    prefix : str
        Prefix of the file names (e.g. ``"final_"``).
    vtk : bool
        Also write the VTK file (needs meshio).
    bdf : BdfResult, optional
        When the model comes from a Nastran deck (its node frames are used).

    Returns
    -------
    list of Path
    """
    check_finite_result(result, f"{prefix}evaluation")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = []
    rows = [[r["mode"], r["f_test"], r["f_model"], r["delta_f"], r["mac"], r["xi"]] for r in result.mode_table_rows()]
    files.append(_csv(out / f"{prefix}modes.csv", ["mode", "f_test_hz", "f_model_hz", "delta_f_percent", "mac",
                                                   "xi_percent"], rows))
    N = result.f_test.shape[0]
    mode_cols = [f"mode_{l}" for l in result.mode_labels]
    files.append(_csv(out / f"{prefix}substructures.csv", ["substructure", "contribution"] + mode_cols,
                      [[s, result.substructure_T[i], *result.substructure[i]] for i, s in enumerate(result.substructure_names)]))
    files.append(_csv(out / f"{prefix}sensors.csv", ["sensor", "contribution"] + mode_cols,
                      [[s, result.sensor_T[i], *result.sensor[i]] for i, s in enumerate(result.sensor_labels)]))
    if result.element.size:
        files.append(_csv(out / f"{prefix}elements.csv", ["element", "kind", "contribution"] + mode_cols,
                          [[int(e), model.elements.kind[i], result.element_T[i], *result.element[i]]
                           for i, e in enumerate(result.element_ids)]))
    if vtk and model.elements is not None:
        from ..io.vtk import write_vtu

        ev = {"cre_contribution": result.element_T}
        for j in range(N):
            ev[f"cre_mode_{result.mode_labels[j]}"] = result.element[:, j]
        files.append(write_vtu(out / f"{prefix}cre_map.vtu", bdf if bdf is not None else model,
                               element_values=ev, fields={"U": np.real(result.U)}))
    return files
