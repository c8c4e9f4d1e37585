"""Nastran coordinate systems: displacement frames of grids (CD) and rotation of element blocks.

A grid's six DOFs are expressed in its displacement coordinate system CD (rectangular,
cylindrical or spherical, CORD1/2R/C/S). recalage computes every element matrix in the basic
system and rotates it into the CD axes of its grids, ``k_cd = T^T k_basic T`` with
``u_basic = Lambda u_cd`` per translation or rotation triad. Constraints (SPC, GRID PS), scalar
springs (CELAS) and the model's DOFs are then in the CD axes, as in Nastran; nodal results are
brought back to basic axes with :func:`to_basic`.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..errors import InputError
from ..fe.block import ElementBlock


def local_basis(kind: str, origin, axes, xyz) -> np.ndarray:
    """Unit vectors of a coordinate system at points, as columns, in basic axes.

    Parameters
    ----------
    kind : {"R", "C", "S"}
        Rectangular, cylindrical (r, theta, z) or spherical (r, theta from the z axis, phi azimuth).
    origin : array_like, shape (3,)
        Origin in basic coordinates.
    axes : array_like, shape (3, 3)
        Rows: the system's i, j, k unit vectors in basic axes.
    xyz : ndarray, shape (n, 3)
        Points in basic coordinates.

    Returns
    -------
    ndarray, shape (n, 3, 3)
        ``Lambda`` with ``u_basic = Lambda @ u_local`` (columns: the local unit vectors). On the
        axis of a cylindrical or spherical system the azimuth is taken as 0.
    """
    e = np.asarray(axes, dtype=float)
    x = np.atleast_2d(np.asarray(xyz, dtype=float))
    n = x.shape[0]
    out = np.empty((n, 3, 3))
    if kind == "R":
        out[:] = e.T
        return out
    p = (x - np.asarray(origin, dtype=float)) @ e.T
    phi = np.arctan2(p[:, 1], p[:, 0])
    c, s = np.cos(phi), np.sin(phi)
    i, j, k = e
    if kind == "C":
        out[:, :, 0] = c[:, None] * i + s[:, None] * j
        out[:, :, 1] = -s[:, None] * i + c[:, None] * j
        out[:, :, 2] = k
        return out
    if kind == "S":
        th = np.arctan2(np.hypot(p[:, 0], p[:, 1]), p[:, 2])
        ct, st = np.cos(th)[:, None], np.sin(th)[:, None]
        cp, sp_ = c[:, None], s[:, None]
        out[:, :, 0] = st * cp * i + st * sp_ * j + ct * k
        out[:, :, 1] = ct * cp * i + ct * sp_ * j - st * k
        out[:, :, 2] = -sp_ * i + cp * j
        return out
    raise InputError(f"coordinate system kind '{kind}' is not R, C or S")


def coord_basis(coord, xyz) -> np.ndarray:
    """:func:`local_basis` of a pyNastran coordinate card (CORD1/2R/C/S) at points (n, 3)."""
    kind = str(coord.type)[-1]
    return local_basis(kind, coord.origin, np.vstack([coord.i, coord.j, coord.k]), xyz)


def rotate_block(block: ElementBlock, frames: np.ndarray) -> ElementBlock:
    """Express a block's matrices in the displacement axes of its nodes.

    Parameters
    ----------
    block : ElementBlock
        Matrices in basic axes.
    frames : ndarray, shape (n_elem, n_nodes_e, 3, 3)
        ``Lambda`` of each element node (identity for a grid with CD = 0).

    Returns
    -------
    ElementBlock
        The same elements; a translation or rotation triad that was partly present is completed
        (rotation mixes its components).
    """
    n = block.n_elem
    if np.allclose(frames, np.eye(3)):
        return block
    triads = sorted({(int(j), int(c) // 3) for j, c in zip(block.dof_node, block.dof_comp)})
    new_node = np.repeat([j for j, _ in triads], 3)
    new_comp = np.concatenate([3 * t + np.arange(3) for _, t in triads])
    pos = {(int(j), int(c)): i for i, (j, c) in enumerate(zip(new_node, new_comp))}
    old = np.array([pos[(int(j), int(c))] for j, c in zip(block.dof_node, block.dof_comp)], dtype=np.int64)
    nd = new_node.shape[0]
    T = np.zeros((n, nd, nd))
    for b, (j, _) in enumerate(triads):
        T[:, 3 * b: 3 * b + 3, 3 * b: 3 * b + 3] = frames[:, j]

    def tr(a):
        full = np.zeros((n, nd, nd))
        full[:, old[:, None], old[None, :]] = a
        return np.einsum("eji,ejk,ekl->eil", T, full, T)

    return dataclasses.replace(block, dof_node=new_node, dof_comp=new_comp,
                               k={k: tr(a) for k, a in block.k.items()}, m={k: tr(a) for k, a in block.m.items()})


def to_basic(nodal: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """Nodal 6-vectors from displacement (CD) axes to basic axes.

    Parameters
    ----------
    nodal : ndarray, shape (n_nodes, 6[, n_vec])
        As returned by :meth:`recalage.fe.DofMap.nodal`.
    frames : ndarray, shape (n_nodes, 3, 3)

    Returns
    -------
    ndarray, same shape
    """
    out = np.empty_like(nodal)
    for t in (0, 3):
        out[:, t: t + 3] = np.einsum("nij,nj...->ni...", frames, nodal[:, t: t + 3])
    return out
