"""Measurement norms G on sensor space (docs/method.md section 5, docs/measurement-norm.md)."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..errors import InputError
from ..fe.linalg import factorize
from ..measurement.modal_data import Sensors
from ..model.model import Model


def _rigid_translation(model: Model, direction: np.ndarray) -> np.ndarray:
    """Free-space field of a unit rigid translation along ``direction`` (rotations zero)."""
    labels = model.dofmap.free_labels()
    r = np.zeros(model.n_dof)
    for c in range(3):
        r[labels[:, 1] == c] = direction[c]
    return r


def sensor_mass(model: Model, sensors: Sensors, Pi: sp.csr_matrix, how: str, values=None,
                solver: str = "auto") -> np.ndarray:
    """Mass matrix M_s on sensor space, shape (m, m) [kg].

    Parameters
    ----------
    how : {"uniform", "tributary", "condensed"}
        "uniform": for each distinct measured direction, the structure's mass moving with a rigid
        translation along it (r^T M r) shared equally among the sensors of that direction;
        "tributary": each node's lumped (row-sum) mass in the sensor direction assigned to the
        nearest sensor of that direction; "condensed": Guyan condensation of M on the sensor DOFs,
        Psi^T M Psi with Psi = K^-1 Pi^T (Pi K^-1 Pi^T)^-1.
    """
    M = model.mass(values)
    m = sensors.n
    if how == "condensed":
        K = model.stiffness(values)
        shift = _free_free_shift(K, M)
        fac = factorize((K + shift * M).tocsr(), symmetric=True, positive=True, solver=solver)
        X = fac.solve(Pi.T.toarray())  # (n, m)
        S = Pi @ X
        Psi = X @ np.linalg.inv(S)
        Ms = Psi.T @ (M @ Psi)
        return 0.5 * (Ms + Ms.T)
    dirs = np.round(np.abs(sensors.directions), 6)
    out = np.zeros(m)
    keys = [tuple(d) + (bool(r),) for d, r in zip(dirs, sensors.rotational)]
    if how == "uniform":
        for key in set(keys):
            idx = [i for i, k in enumerate(keys) if k == key]
            if key[3]:
                # rotation channels: the rotary inertia on that axis (diagonal of M) shared equally
                labels = model.dofmap.free_labels()
                md = M.diagonal()
                tot = sum(key[c] ** 2 * md[labels[:, 1] == 3 + c].sum() for c in range(3))
                out[idx] = tot / len(idx)
                continue
            rt = _rigid_translation(model, np.asarray(key[:3]))
            out[idx] = float(rt @ (M @ rt)) / len(idx)
        return np.diag(out)
    if how == "tributary":
        labels = model.dofmap.free_labels()
        lump = np.asarray(abs(M).sum(axis=1)).ravel()
        coords = model.dofmap.coords[model.dofmap.node_index(labels[:, 0])]
        snode = model.dofmap.coords[model.dofmap.node_index(sensors.nodes)]
        for key in set(keys):
            idx = np.array([i for i, k in enumerate(keys) if k == key])
            comp_mass = np.zeros(len(labels))
            for c in range(3):
                sel = labels[:, 1] == c + (3 if key[3] else 0)
                comp_mass[sel] = lump[sel] * key[c] ** 2
            has = comp_mass > 0
            d2 = ((coords[has][:, None, :] - snode[idx][None, :, :]) ** 2).sum(axis=2)
            nearest = np.argmin(d2, axis=1)
            np.add.at(out, idx[nearest], comp_mass[has])
        if np.any(out <= 0):
            raise InputError(f"sensor '{sensors.labels[int(np.argmin(out))]}' has no tributary mass")
        return np.diag(out)
    raise InputError(f"unknown sensor mass '{how}'")


def _free_free_shift(K: sp.spmatrix, M: sp.spmatrix) -> float:
    """A small positive shift so that K + shift M is positive definite for a free-free model."""
    kd = np.abs(K.diagonal()).max()
    md = np.abs(M.diagonal()).max()
    return 1e-6 * kd / md if md > 0 else 0.0


def measurement_norms(model: Model, sensors: Sensors, Pi: sp.csr_matrix, omega: np.ndarray, settings,
                      values=None, user: np.ndarray | None = None) -> np.ndarray:
    """The norm matrix G_j of every measured mode, shape (n_modes, m, m).

    The norms are computed once at the given parameter values and then held fixed, so the cost
    function and its gradient refer to the same G.
    """
    m = sensors.n
    n_modes = omega.shape[0]
    scale = settings.scale
    if settings.norm == "kinetic":
        Ms = sensor_mass(model, sensors, Pi, settings.norm_mass, values, settings.solver)
        return scale * omega[:, None, None] ** 2 * Ms[None]
    if settings.norm == "stiffness":
        K = model.stiffness(values)
        M = model.mass(values)
        fac = factorize((K + _free_free_shift(K, M) * M).tocsr(), symmetric=True, positive=True,
                        solver=settings.solver)
        S = Pi @ fac.solve(Pi.T.toarray())
        G = np.linalg.inv(0.5 * (S + S.T))
        return scale * np.broadcast_to(G, (n_modes, m, m)).copy()
    if settings.norm == "identity":
        return scale * np.broadcast_to(np.eye(m), (n_modes, m, m)).copy()
    if user is None:
        raise InputError("norm 'user' needs a user matrix G")
    G = np.asarray(user, dtype=float)
    if G.shape == (m, m):
        G = np.broadcast_to(G, (n_modes, m, m))
    if G.shape != (n_modes, m, m):
        raise InputError(f"array 'G' has shape {G.shape}, expected ({m}, {m}) or ({n_modes}, {m}, {m})")
    if not np.allclose(G, np.swapaxes(G, 1, 2)) or np.any(np.linalg.eigvalsh(G) <= 0):
        raise InputError("user norm G must be symmetric positive definite")
    return scale * G.copy()
