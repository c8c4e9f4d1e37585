"""Structured shell meshes for tests, verification and examples (plates, cylinders, cones).

Every generator returns a :class:`ShellMesh`: node ids and coordinates, quadrilateral
connectivity, and the grid indices of each node so that edges can be selected.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError


@dataclass(frozen=True)
class ShellMesh:
    """A structured quadrilateral mesh.

    Attributes
    ----------
    node_ids : ndarray, shape (n_nodes,)
    coords : ndarray, shape (n_nodes, 3) [m]
    quads : ndarray, shape (n_quads, 4)
        Node ids, counter-clockwise about the normal.
    grid : ndarray, shape (n_nodes, 2)
        (i, j) grid indices of each node (i along the first direction).
    shape : tuple of int
        (n1, n2) elements in the two directions.
    """

    node_ids: np.ndarray
    coords: np.ndarray
    quads: np.ndarray
    grid: np.ndarray
    shape: tuple

    def quad_coords(self) -> np.ndarray:
        """Coordinates of the quadrilaterals' nodes, shape (n_quads, 4, 3)."""
        return self.coords[np.searchsorted(self.node_ids, self.quads)]

    def triangles(self, pattern: str = "alternate") -> np.ndarray:
        """Each quadrilateral cut into two triangles, shape (2 n_quads, 3).

        ``pattern``: "alternate" (union-jack-like, alternating diagonals) or "same" (1-3 diagonal).
        """
        q = self.quads
        if pattern == "same":
            flip = np.zeros(len(q), bool)
        elif pattern == "alternate":
            n1 = self.shape[0]
            idx = np.arange(len(q))
            flip = ((idx % n1) + (idx // n1)) % 2 == 1
        else:
            raise InputError(f"pattern must be 'alternate' or 'same', not {pattern!r}")
        a = np.where(flip[:, None], q[:, [0, 1, 3]], q[:, [0, 1, 2]])
        b = np.where(flip[:, None], q[:, [1, 2, 3]], q[:, [0, 2, 3]])
        return np.concatenate([a, b])

    def nodes_where(self, i=None, j=None) -> np.ndarray:
        """Node ids with grid index i and/or j (e.g. ``i=0`` for the first edge)."""
        mask = np.ones(len(self.node_ids), bool)
        if i is not None:
            mask &= self.grid[:, 0] == (i if i >= 0 else self.grid[:, 0].max() + 1 + i)
        if j is not None:
            mask &= self.grid[:, 1] == (j if j >= 0 else self.grid[:, 1].max() + 1 + j)
        return self.node_ids[mask]


def _grid(n1: int, n2: int, periodic2: bool = False):
    if n1 < 1 or n2 < 1:
        raise InputError(f"a mesh needs at least one element per direction, got ({n1}, {n2})")
    m2 = n2 if periodic2 else n2 + 1
    i, j = np.meshgrid(np.arange(n1 + 1), np.arange(m2), indexing="xy")
    i, j = i.ravel(), j.ravel()
    ids = j * (n1 + 1) + i + 1
    ei, ej = np.meshgrid(np.arange(n1), np.arange(n2), indexing="xy")
    ei, ej = ei.ravel(), ej.ravel()
    jn = (ej + 1) % m2 if periodic2 else ej + 1

    def nid(a, b):
        return b * (n1 + 1) + a + 1

    quads = np.stack([nid(ei, ej), nid(ei + 1, ej), nid(ei + 1, jn), nid(ei, jn)], axis=1)
    return ids, np.stack([i, j], axis=1), quads


def plate(a: float, b: float, n1: int, n2: int, *, skew_deg: float = 0.0) -> ShellMesh:
    """A flat plate in the x-y plane, ``a`` along x, ``b`` along the second side.

    With ``skew_deg`` the plate is a parallelogram whose second side makes ``90 - skew_deg``...
    precisely: the second side direction is (sin(skew), cos(skew)) (a rhombus for a = b).
    """
    ids, grid, quads = _grid(n1, n2)
    s = grid[:, 0] / n1 * a
    t = grid[:, 1] / n2 * b
    sk = np.deg2rad(skew_deg)
    xyz = np.column_stack([s + t * np.sin(sk), t * np.cos(sk), np.zeros(len(s))])
    return ShellMesh(ids, xyz, quads, grid, (n1, n2))


def tapered_plate(length: float, root: float, tip: float, n1: int, n2: int) -> ShellMesh:
    """A trapezoidal plate in x-y: x in [0, length], width ``root`` at x = 0 tapering symmetrically
    to ``tip`` at x = length."""
    ids, grid, quads = _grid(n1, n2)
    x = grid[:, 0] / n1 * length
    w = root + (tip - root) * x / length
    y = (grid[:, 1] / n2 - 0.5) * w
    return ShellMesh(ids, np.column_stack([x, y, np.zeros(len(x))]), quads, grid, (n1, n2))


def cone(r0: float, r1: float, length: float, n_axial: int, n_circ: int) -> ShellMesh:
    """A cone (a cylinder when r0 = r1) about the z axis, z in [0, length], radius r0 -> r1.

    Grid index i runs along the axis (0..n_axial), j around (periodic); normals point outwards.
    """
    ids, grid, quads = _grid(n_axial, n_circ, periodic2=True)
    z = grid[:, 0] / n_axial * length
    r = r0 + (r1 - r0) * z / length
    th = 2 * np.pi * grid[:, 1] / n_circ
    xyz = np.column_stack([r * np.cos(th), r * np.sin(th), z])
    # with i along z and j around, (e_z x e_theta) = -e_r: reverse so normals point outwards
    return ShellMesh(ids, xyz, quads[:, ::-1].copy(), grid, (n_axial, n_circ))


def cylinder(radius: float, length: float, n_axial: int, n_circ: int) -> ShellMesh:
    """A circular cylinder about the z axis (see :func:`cone`)."""
    return cone(radius, radius, length, n_axial, n_circ)


def mesh_block(mesh: ShellMesh, section, group="shell", *, triangles: str | None = None, first_id: int = 1,
               **kwargs):
    """Shell elements on a structured mesh: ``shell_quad4`` (default) or ``shell_tria3``.

    Parameters
    ----------
    mesh : ShellMesh
    section : ShellSection
    group : str
        Substructure label of every element.
    triangles : {"alternate", "same"}, optional
        Cut every quadrilateral into two triangles with this pattern (see :meth:`ShellMesh.triangles`).
    first_id : int
        Id of the first element.
    kwargs
        Passed to the element routine (``lumped``, ``drilling``, ``material_axis``, ``split``,
        ``bending``, ...).

    Returns
    -------
    ElementBlock
    """
    from .shell_quad4 import shell_quad4
    from .shell_tria3 import shell_tria3

    conn = mesh.quads if triangles is None else mesh.triangles(triangles)
    xyz = mesh.coords[np.searchsorted(mesh.node_ids, conn)]
    ids = np.arange(first_id, first_id + len(conn))
    fn = shell_quad4 if triangles is None else shell_tria3
    return fn(ids, conn, xyz, section, group, **kwargs)
