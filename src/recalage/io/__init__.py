"""Readers and writers of real inputs and outputs: Nastran BDF, UFF, matrices, VTK.

The submodules import their third-party packages (pyNastran, pyuff, meshio) inside the functions
that need them; importing :mod:`recalage.io` costs nothing. The main entry points are available
here lazily: ``read_bdf``, ``write_bdf_patch``, ``write_bdf_updated``, ``read_uff``, ``write_uff``,
``modal_data_from_uff``, ``load_matrix_model``, ``write_vtu``. The study-file loader lives
one layer up, in :mod:`recalage.study` (it builds update settings and bundled examples).
"""

from __future__ import annotations

import importlib

from .atomic import atomic_open, atomic_path, write_bytes, write_text

_LAZY = {
    "read_bdf": "bdf", "BdfResult": "bdf", "write_bdf_patch": "bdf_write", "write_bdf_updated": "bdf_write",
    "read_uff": "uff", "write_uff": "uff", "modal_data_from_uff": "sensor_map", "load_matrix_model": "matrices",
    "read_matrix": "matrices", "sensors_from_dofs": "matrices", "read_modal_arrays": "matrices",
    "write_vtu": "vtk",
}

__all__ = ["atomic_open", "atomic_path", "write_bytes", "write_text", *_LAZY]


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module 'recalage.io' has no attribute '{name}'")
