"""CSV tables and a ParaView (VTK) error map of one CRE evaluation."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from ..cre.problem import CREResult
from ..io.atomic import atomic_open


def _csv(path: Path, header: list[str], rows) -> Path:
    with atomic_open(path, newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(rows)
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
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = []
    rows = [[r["mode"], r["f_test"], r["f_model"], r["delta_f"], r["mac"], r["xi"]] for r in result.mode_table_rows()]
    files.append(_csv(out / f"{prefix}modes.csv", ["mode", "f_test_hz", "f_model_hz", "delta_f_percent", "mac",
                                                   "xi_percent"], rows))
    N = result.f_test.shape[0]
    mode_cols = [f"mode_{l}" for l in result.mode_labels]
    files.append(_csv(out / f"{prefix}substructures.csv", ["substructure", "contribution"] + mode_cols,
                      [[s, result.substructure_T[i], *result.substructure[i]] for i, s in enumerate(result.substructures)]))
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
