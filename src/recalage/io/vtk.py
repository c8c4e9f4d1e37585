"""ParaView output: a VTK unstructured grid (.vtu, meshio) with error maps, mode shapes and CRE fields.

Cells: every element of the model (beams and two-node springs as lines, shells as quads and
triangles, masses and grounded springs as vertices) with cell data ``element_id``,
``substructure`` (index into ``model.substructures``) and the per-element values given (e.g. the
CRE error map). Points: the model's nodes with point data from free-DOF vectors, each written as
``<name>_T`` (translations, 3 components) and ``<name>_R`` (rotations), in basic axes (``frames``
converts a deck's CD axes); complex fields as ``<name>_re`` / ``<name>_im`` pairs. A model built
from matrices has no elements: its nodes are written as vertices.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Mapping

import numpy as np

from ..errors import InputError

CELL_TYPES = {1: "vertex", 2: "line", 3: "triangle", 4: "quad"}


def _nodal(model, x: np.ndarray, frames) -> np.ndarray:
    from .bdf_frames import to_basic

    nodal = model.dofmap.nodal(x)
    return nodal if frames is None else to_basic(nodal, frames)


def _point_fields(model, name: str, x, frames) -> dict:
    x = np.asarray(x)
    if x.shape[0] != model.n_dof:
        raise InputError(f"field '{name}' has {x.shape[0]} rows, the model has {model.n_dof} free DOF")
    if not np.all(np.isfinite(x)):
        raise InputError(f"field '{name}' has a non-finite value")
    cols = [x] if x.ndim == 1 else [x[:, j] for j in range(x.shape[1])]
    out = {}
    for j, c in enumerate(cols):
        base = name if len(cols) == 1 else f"{name}_{j + 1}"
        parts = [("", c)] if not np.iscomplexobj(c) else [("_re", c.real), ("_im", c.imag)]
        for suffix, v in parts:
            nod = _nodal(model, np.asarray(v, float), frames)
            out[f"{base}{suffix}_T"] = nod[:, :3]
            out[f"{base}{suffix}_R"] = nod[:, 3:]
    return out


def write_vtu(path: str | os.PathLike, model, *, element_values: Mapping[str, np.ndarray] | None = None,
              fields: Mapping[str, np.ndarray] | None = None, mode_shapes: np.ndarray | None = None,
              frames: np.ndarray | None = None) -> Path:
    """Write a model and results for ParaView (atomically).

    Parameters
    ----------
    path : path-like
        Output ``.vtu`` file.
    model : Model or BdfResult
    element_values : mapping of str to ndarray, shape (n_elem,), optional
        Per-element values in the order of ``model.elements`` (e.g. ``"cre_share"``).
    fields : mapping of str to ndarray, shape (n_dof,) or (n_dof, k), optional
        Free-DOF vectors (e.g. the CRE fields U of each mode, ``{"U": U}``), real or complex.
    mode_shapes : ndarray, shape (n_dof, k), optional
        Model mode shapes, written as ``mode_1_T``, ``mode_1_R``, ...
    frames : ndarray, shape (n_nodes, 3, 3), optional
        DOF axes of the nodes (taken from a BdfResult).

    Returns
    -------
    Path
    """
    import meshio

    from .atomic import atomic_path
    from .bdf import model_and_frames

    model, frames = model_and_frames(model, frames)
    dm = model.dofmap
    pts = np.asarray(dm.coords, float)
    et = model.elements
    blocks, order, cell_ids, cell_sub = [], [], [], []
    if et is None or et.n == 0:
        blocks.append(("vertex", np.arange(len(pts)).reshape(-1, 1)))
        cell_ids.append(dm.node_ids.copy())
        cell_sub.append(np.full(len(pts), -1))
        order.append(None)
    else:
        counts = np.array([len(n) for n in et.nodes])
        for nn in sorted(set(counts.tolist())):
            rows = np.nonzero(counts == nn)[0]
            if nn not in CELL_TYPES:
                raise InputError(f"elements with {nn} nodes cannot be written to VTK")
            conn = dm.node_index(np.array([et.nodes[r] for r in rows]).ravel()).reshape(len(rows), nn)
            blocks.append((CELL_TYPES[nn], conn))
            cell_ids.append(et.ids[rows])
            cell_sub.append(et.substructure[rows])
            order.append(rows)
    cell_data = {"element_id": [np.asarray(c, np.int64) for c in cell_ids],
                 "substructure": [np.asarray(c, np.int64) for c in cell_sub]}
    for name, v in (element_values or {}).items():
        v = np.asarray(v, float)
        if et is None or v.shape != (et.n,):
            raise InputError(f"element values '{name}' have shape {v.shape}, expected ({0 if et is None else et.n},)")
        cell_data[name] = [v[rows] for rows in order]
    point_data = {}
    for name, x in (fields or {}).items():
        point_data.update(_point_fields(model, name, x, frames))
    if mode_shapes is not None:
        point_data.update(_point_fields(model, "mode", np.atleast_2d(np.asarray(mode_shapes).T).T, frames))
    mesh = meshio.Mesh(pts, blocks, point_data=point_data, cell_data=cell_data)
    with atomic_path(path, suffix=".vtu") as tmp:
        mesh.write(str(tmp), file_format="vtu")
    return Path(path)
