"""Close or double modes: a measured shape against the span of a group of model modes.

For a double (or nearly double) model mode, any combination of the pair is an eigenvector, and
the test may see any of them. The plain MAC against each model mode then understates the
agreement; the subspace MAC compares the measured shape with its best approximation in the span:

    MAC_S(a, B) = max_c MAC(a, B c) = (a^H W B (B^H W B)^-1 B^H W a) / (a^H W a),

reached at ``c = (B^H W B)^-1 B^H W a``. Rotating the group's modes by a unitary matrix whose first
column is ``c / |c|`` gives, as first rotated mode, the model shape that matches the measurement;
if the group's modes are mass-orthonormal, the rotated ones are too.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ..errors import InputError, check_array
from .mac import _apply, _shapes, _weight, mac_matrix
from ..text import text_table


@dataclass(frozen=True)
class SubspaceMatch:
    """One measured shape against the span of a group of model modes.

    Attributes
    ----------
    group : ndarray of int, shape (p,)
        Model modes (0-based) spanning the subspace.
    mac : float
        Subspace MAC, in [0, 1]: the largest MAC of the shape with any combination of the group.
    plain_mac : ndarray, shape (p,)
        MAC of the shape with each model mode of the group.
    coefficients : ndarray, shape (p,)
        Unit-norm combination ``c`` of the group's modes that matches the shape best (the first
        unit vector when the shape is orthogonal to the span, MAC 0).
    rotation : ndarray, shape (p, p)
        Unitary (real orthogonal for real data) matrix with first column ``coefficients``: the
        group rotated within its span is ``Phi_group @ rotation`` (at the sensors or on the full
        FE DOFs), and its first column matches the measured shape.
    rotated : ndarray, shape (m, p)
        The group's shapes at the sensors after the rotation.
    """

    group: np.ndarray
    mac: float
    plain_mac: np.ndarray
    coefficients: np.ndarray
    rotation: np.ndarray
    rotated: np.ndarray

    def __post_init__(self):
        g = check_array("group", self.group, (None,), "iu").astype(np.int64)
        p = g.shape[0]
        check_array("plain_mac", self.plain_mac, (p,), "f")
        check_array("coefficients", self.coefficients, (p,), "fc")
        check_array("rotation", self.rotation, (p, p), "fc")
        check_array("rotated", self.rotated, (None, p), "fc")
        if not 0.0 <= self.mac <= 1.0:
            raise InputError(f"subspace MAC {self.mac} is outside [0, 1]")
        object.__setattr__(self, "group", g)

    @property
    def angle_deg(self) -> float:
        """For a pair of real modes: rotation angle [deg] that maps the first mode to the best match."""
        if self.group.shape[0] != 2 or np.iscomplexobj(self.rotation):
            raise InputError("a rotation angle is defined for a real pair of modes only")
        return float(np.degrees(np.arctan2(self.rotation[1, 0], self.rotation[0, 0])))

    def table(self) -> str:
        """Plain-text summary: plain MAC with each mode of the group, then the subspace MAC."""
        rows = [[f"mode {int(j) + 1}", f"{c:.3f}", f"{np.abs(w):.3f}"]
                for j, c, w in zip(self.group, self.plain_mac, self.coefficients)]
        rows.append(["span", f"{self.mac:.3f}", ""])
        return text_table(["model", "MAC", "|coef|"], rows)

    def to_dict(self) -> dict:
        """JSON-ready form (coefficients as magnitudes and phases in degrees)."""
        return {
            "group": [int(j) for j in self.group],
            "subspace_mac": float(self.mac),
            "plain_mac": [float(v) for v in self.plain_mac],
            "coefficient_magnitude": [float(v) for v in np.abs(self.coefficients)],
            "coefficient_phase_deg": [float(v) for v in np.degrees(np.angle(self.coefficients))],
        }


def _complete_basis(c: np.ndarray) -> np.ndarray:
    """Unitary matrix (p, p) whose first column is the unit vector ``c`` (Householder reflector).

    For real ``c`` with p = 2 a proper rotation is returned (determinant +1).
    """
    p = c.shape[0]
    a0 = abs(c[0])
    ph = c[0] / a0 if a0 > 1e-150 else np.ones((), dtype=c.dtype)
    x = c / ph                      # x[0] = |c[0]| >= 0, |x| = 1
    v = x.copy()
    v[0] += 1.0                     # reflector onto -e1: no cancellation, |v| >= 1
    H = np.eye(p, dtype=c.dtype) - 2.0 * np.outer(v, v.conj()) / np.real(np.vdot(v, v))
    Q = -H * ph                     # H e1 = -x, so Q e1 = c
    if p == 2 and not np.iscomplexobj(Q) and np.linalg.det(Q) < 0:
        Q[:, 1] = -Q[:, 1]
    return Q


def subspace_mac(shape, group_shapes, *, group=None, weight=None) -> SubspaceMatch:
    """MAC of a measured shape against the span of a group of model shapes.

    Parameters
    ----------
    shape : array_like, shape (m,), real or complex
        The measured (test) shape at ``m`` channels.
    group_shapes : array_like, shape (m, p)
        The group's model shapes at the same channels (e.g. the two modes of a double mode).
    group : array_like of int, shape (p,), optional
        Model mode numbers of the columns (0-based), kept in the result (default 0..p-1).
    weight : array_like, shape (m,) or (m, m), optional
        Channel weighting, as in :func:`mac_matrix`.

    Returns
    -------
    SubspaceMatch

    Raises
    ------
    InputError
        Mismatched channels, or group shapes that are linearly dependent at the channels (the
        sensors cannot tell the modes apart, so the span is ill defined).
    """
    a = _shapes("shape", shape)
    if a.shape[1] != 1:
        raise InputError(f"array 'shape' must be a single shape (m,), got shape {np.shape(shape)}")
    B = _shapes("group_shapes", group_shapes, a.shape[0])
    p = B.shape[1]
    g = np.arange(p) if group is None else np.asarray(group)
    g = check_array("group", g, (p,), "iu")
    w = _weight(weight, a.shape[0])
    a = a[:, 0]
    peak = np.abs(a).max()
    if not peak > 0:
        raise InputError("array 'shape' is zero at every channel; its MAC is undefined")
    a = a / peak  # MAC and coefficients do not depend on the scale; round-off does
    # column scaling: MAC does not depend on it, conditioning does
    Bs = B / np.linalg.norm(B, axis=0)[None, :].clip(1e-300)
    WB = _apply(w, Bs)
    G = Bs.conj().T @ WB                        # (p, p) Gram matrix in the W metric
    s = np.linalg.eigvalsh(G)
    if not s[0] > 1e-10 * s[-1]:
        raise InputError(f"the {p} model shapes of the group are linearly dependent at the channels "
                         f"(Gram matrix condition {s[-1] / max(s[0], 1e-300):.2e}); add sensors or use fewer modes")
    r = WB.conj().T @ a                        # B^H W a
    y = sla.solve(G, r, assume_a="her")
    aWa = float(np.real(np.vdot(a, _apply(w, a[:, None])[:, 0])))
    if not aWa > 0:
        raise InputError("array 'shape' has a zero weighted norm; its MAC is undefined")
    value = float(np.clip(np.real(np.vdot(r, y)) / aWa, 0.0, 1.0))
    # coefficients on the original (unscaled) columns, unit norm
    c = y / np.linalg.norm(B, axis=0)
    if not np.iscomplexobj(a) and not np.iscomplexobj(B):
        c = np.real(c)
    nc = np.linalg.norm(c)
    if not nc > 0:  # the shape is orthogonal to the span: MAC 0, any combination is as good
        c = np.zeros(p, dtype=c.dtype)
        c[0] = 1.0
        nc = 1.0
    c = c / nc
    # fix the sign/phase: largest coefficient real and positive
    k = int(np.argmax(np.abs(c)))
    c = c * (abs(c[k]) / c[k])
    if not np.iscomplexobj(a) and not np.iscomplexobj(B):
        c = np.real(c)
    Q = _complete_basis(c)
    rotated = B @ Q
    plain = mac_matrix(a, B, weight=weight)[0]
    return SubspaceMatch(g, value, plain, c, Q, rotated)


def close_groups(f_model, rel_tol: float = 0.02) -> list[np.ndarray]:
    """Groups of consecutive model modes whose frequencies lie within ``rel_tol`` of each other.

    Parameters
    ----------
    f_model : array_like, shape (n_model,)
        Model frequencies [Hz], ascending.
    rel_tol : float
        Two neighbouring modes are close when ``|f2 - f1| <= rel_tol * max(f1, f2)``.

    Returns
    -------
    list of ndarray of int
        Groups of two or more modes (0-based indices); isolated modes are not listed.
    """
    f = check_array("f_model", np.atleast_1d(f_model), (None,), "fiu").astype(float)
    if np.any(np.diff(f) < 0):
        raise InputError("model frequencies must be in ascending order to find close modes")
    groups, cur = [], [0] if f.size else []
    for j in range(1, f.size):
        if abs(f[j] - f[j - 1]) <= rel_tol * max(abs(f[j]), abs(f[j - 1])):
            cur.append(j)
        else:
            if len(cur) > 1:
                groups.append(np.asarray(cur))
            cur = [j]
    if len(cur) > 1:
        groups.append(np.asarray(cur))
    return groups
