"""Constraints by elimination: fixed DOFs and rigid links (one master, many slaves, as RBE2)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..errors import InputError
from .masses import skew


@dataclass(frozen=True)
class RigidLink:
    """A rigid link: the slave components follow the master's rigid-body motion.

    Attributes
    ----------
    master : int
        Master node id (independent, all six components).
    slaves : tuple of int
        Slave node ids.
    components : tuple of int
        Dependent components of each slave, 0..5 (Nastran's CM, minus one).
    """

    master: int
    slaves: tuple
    components: tuple = (0, 1, 2, 3, 4, 5)


def rigid_rows(master_xyz: np.ndarray, slave_xyz: np.ndarray, comps) -> np.ndarray:
    """Rows expressing slave components through the master's six DOF.

    u_s = u_m + theta_m x (x_s - x_m), theta_s = theta_m. Returns shape (len(comps), 6).
    """
    r = np.asarray(slave_xyz, float) - np.asarray(master_xyz, float)
    full = np.zeros((6, 6))
    full[:3, :3] = np.eye(3)
    full[:3, 3:] = -skew(r)
    full[3:, 3:] = np.eye(3)
    return full[list(comps)]


def transformation(raw: np.ndarray, node_ids: np.ndarray, coords: np.ndarray, fixed: np.ndarray,
                   links: list[RigidLink]) -> tuple[np.ndarray, sp.csr_matrix]:
    """Free DOFs and the transformation ``u_raw = T u_free``.

    Parameters
    ----------
    raw : ndarray, shape (n_raw,)
        Sorted DOF codes ``6 * node_index + component``.
    node_ids, coords : ndarray
        Node table.
    fixed : ndarray, shape (n_fixed,)
        Codes of fixed DOFs (each must be in ``raw``; codes absent from it are ignored).
    links : list of RigidLink

    Returns
    -------
    free : ndarray, shape (n_free,)
        Raw index of each free DOF.
    T : csr_matrix, shape (n_raw, n_free)
    """
    n_raw = raw.shape[0]
    pos = {int(c): i for i, c in enumerate(raw)}
    dependent: dict[int, list[tuple[int, float]]] = {}
    fixed_set = {int(c) for c in fixed if int(c) in pos}
    idx = {int(v): i for i, v in enumerate(node_ids)}
    for link in links:
        if link.master not in idx:
            raise InputError(f"rigid link: master node {link.master} does not exist")
        mi = idx[link.master]
        for s in link.slaves:
            if s not in idx:
                raise InputError(f"rigid link on master {link.master}: slave node {s} does not exist")
            si = idx[s]
            if si == mi:
                raise InputError(f"rigid link: node {s} is both master and slave")
            rows = rigid_rows(coords[mi], coords[si], link.components)
            for c, row in zip(link.components, rows):
                code = 6 * si + c
                if code not in pos:
                    continue
                if code in dependent:
                    raise InputError(f"node {s} component {c + 1} is a slave of two rigid links")
                terms = []
                for mc in range(6):
                    if row[mc] != 0:
                        mcode = 6 * mi + mc
                        if mcode not in pos:
                            raise InputError(
                                f"rigid link: master node {link.master} lacks component {mc + 1}; "
                                "the builder adds master DOFs, so this is an internal error"
                            )
                        terms.append((mcode, row[mc]))
                dependent[code] = terms
    for code in dependent:
        for mcode, _ in dependent[code]:
            if mcode in dependent:
                raise InputError(
                    f"rigid links are chained (a master DOF of node {int(node_ids[mcode // 6])} is a slave); "
                    "merge them into one link"
                )
    free_codes = [int(c) for c in raw if int(c) not in dependent and int(c) not in fixed_set]
    col = {c: j for j, c in enumerate(free_codes)}
    free = np.array([pos[c] for c in free_codes], dtype=np.int64)
    r, cc, v = [pos[c] for c in free_codes], list(range(len(free_codes))), [1.0] * len(free_codes)
    for code, terms in dependent.items():
        for mcode, val in terms:
            if mcode in col:  # a fixed master component contributes nothing
                r.append(pos[code])
                cc.append(col[mcode])
                v.append(val)
    T = sp.csr_matrix((v, (r, cc)), shape=(n_raw, len(free_codes)))
    return free, T
