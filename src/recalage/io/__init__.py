"""Readers and writers of real inputs and outputs: Nastran BDF, UFF, matrices, study files, VTK.

The submodules import their optional third-party packages (pyNastran, pyuff, meshio) inside the
functions that need them; importing :mod:`recalage.io` itself costs nothing.
"""

from .atomic import atomic_open, atomic_path, write_bytes, write_text

__all__ = ["atomic_open", "atomic_path", "write_bytes", "write_text"]
