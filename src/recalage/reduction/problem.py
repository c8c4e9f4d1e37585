"""The CRE problem of a reduced model, with a dense fast path for the cost and its gradient.

``ReducedCREProblem`` is a :class:`~recalage.cre.CREProblem` on a :class:`ReducedModel`:
``evaluate`` is the generic one (indicators, element maps through the expanded fields), norms
come from the full model, and ``cost`` solves the r-dimensional systems with dense LAPACK and
accumulates the gradient over all modes and all pieces as one matrix per piece family:

    dJ/dk_p = sum_q dtheta_q/dk_p <A_q, C>_F,   C = sum_j (z_j / D_j^2) dE_j - (z_j e_j^2 / D_j^4) dD_j,

where dE_j and dD_j are the (real parts of the) outer products of the fields that the envelope
theorem and the adjoint give for mode j (the same formulas as cre/system.py), so a cost with its
gradient costs one LU of a 2r x 2r matrix per mode plus one pass over the projected pieces.
"""

from __future__ import annotations

import logging
from concurrent.futures import Executor
from typing import Callable

import numpy as np
import scipy.linalg as sla

from ..cre.problem import CostResult, CREProblem
from ..cre.settings import CRESettings
from ..errors import InputError, ModelError
from ..measurement.modal_data import ModalData
from .check import full_norms
from .reduced import ReducedModel

log = logging.getLogger(__name__)


def _outer_re(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Re(conj(a) b^T), shape (r, r): <A, it>_F = Re(a^H A b) for a real A."""
    if np.iscomplexobj(a) or np.iscomplexobj(b):
        return np.outer(a.real, b.real) + np.outer(np.imag(a), np.imag(b))
    return np.outer(a, b)


class ReducedCREProblem(CREProblem):
    """A reduced model paired with modal data; norms are computed on the full model.

    Parameters
    ----------
    model : ReducedModel
    data : ModalData
    settings : CRESettings, optional
    norms : ndarray, shape (m, m) or (N, m, m), optional
        Measurement norms; default: computed on ``model.full`` at its parameter values (as a
        full-order :class:`CREProblem` would), so reduced and full functionals are the same one.
    executor, progress
        As for :class:`CREProblem` (used by ``evaluate``).
    """

    def __init__(self, model: ReducedModel, data: ModalData, settings: CRESettings | None = None, *,
                 norms: np.ndarray | None = None, executor: Executor | None = None,
                 progress: Callable[[int, int], None] | None = None):
        if not isinstance(model, ReducedModel) or model.full is None:
            raise InputError("ReducedCREProblem needs a ReducedModel (from recalage.reduction.reduce)")
        s = settings or CRESettings()
        if norms is None:
            norms = full_norms(model.full, data, s) if s.norm != "user" else None
            if norms is None:
                raise InputError("norm 'user' needs a user matrix G")
        super().__init__(model, data, s, norms=norms, executor=executor, progress=progress)
        r = model.n_dof
        self._Pk = np.stack([p.matrix.toarray() for p in model.k_pieces]).reshape(len(model.k_pieces), r * r)
        self._Pm = np.stack([p.matrix.toarray() for p in model.m_pieces]).reshape(len(model.m_pieces), r * r)
        self._Pi = self.Pi.toarray()

    def with_data(self, data: ModalData) -> "ReducedCREProblem":
        """The same reduced model with other data; norms recomputed on the full model."""
        return ReducedCREProblem(self.model, data, self.settings, executor=self.executor, progress=self.progress)

    def with_model(self, model: ReducedModel) -> "ReducedCREProblem":
        """Another reduced model (e.g. an enriched basis) with the same data and norms."""
        return ReducedCREProblem(model, self.data, self.settings, norms=self.G, executor=self.executor,
                                 progress=self.progress)

    def cost(self, values=None) -> CostResult:
        """J(k) and its exact gradient for the reduced functional (dense LAPACK)."""
        m = self.model
        v = m._values(values)
        th = m.theta(v)
        r = m.n_dof
        K = (th.k @ self._Pk).reshape(r, r)
        M = (th.m @ self._Pm).reshape(r, r)
        s = self.settings
        g, c = s.gamma, s.c
        a = g / (1 - g)
        cg = c / g
        Pi = self._Pi
        z = self.data.weights
        N = self.data.n_modes
        e2, D2, xi2 = np.zeros(N), np.zeros(N), np.zeros(N)
        fields = []
        for j in range(N):
            w2 = float(self.data.omega[j]) ** 2
            G = self.G[j]
            ut = self.ut[:, j]
            Z = K - w2 * M
            B = K + a * w2 * M
            P = Pi.T @ G @ Pi
            f = Pi.T @ (G @ ut)
            A = np.block([[-B, Z], [Z, cg * P]])
            d = np.abs(np.diag(A))
            rowmax = np.abs(A).max(axis=1)
            ref = np.where(d > 1e-12 * rowmax, d, rowmax)
            if np.any(ref == 0):
                raise ModelError("reduced CRE system has an empty row")
            sc = 1.0 / np.sqrt(ref)
            As = A * sc[:, None] * sc[None, :]
            lu = sla.lu_factor(As, check_finite=False)
            rhs = np.concatenate([np.zeros(r, dtype=f.dtype), cg * f])
            x = sc * sla.lu_solve(lu, sc * rhs, check_finite=False)
            X1, U = x[:r], x[r:]
            V = U - X1
            W = U + a * X1
            UW = U - W
            dres = Pi @ U - ut
            data_term = float(np.real(np.vdot(dres, G @ dres)))
            xi2[j] = float(np.real(g / 2 * np.vdot(X1, K @ X1) + (1 - g) / 2 * w2 * np.vdot(UW, M @ UW)))
            e2[j] = xi2[j] + c / 2 * data_term
            KU, MU = K @ U, M @ U
            D2[j] = float(np.real(g / 2 * np.vdot(U, KU) + (1 - g) / 2 * w2 * np.vdot(U, MU)))
            HU = g * KU + (1 - g) * w2 * MU
            lam = sc * sla.lu_solve(lu, sc * np.concatenate([np.zeros(r, dtype=HU.dtype), HU]), check_finite=False)
            fields.append((w2, X1, U, V, W, UW, lam[:r], lam[r:]))
        Ck = np.zeros((r, r))
        Cm = np.zeros((r, r))
        for j, (w2, X1, U, V, W, UW, l1, l2) in enumerate(fields):
            al = z[j] / D2[j]
            be = z[j] * e2[j] / D2[j] ** 2
            UU = _outer_re(U, U)
            adj = _outer_re(l1, X1) - _outer_re(l1, U) - _outer_re(l2, X1)
            Ck += al * g / 2 * (UU - _outer_re(V, V)) - be * (g / 2 * UU + adj)
            adj_m = a * w2 * _outer_re(l1, X1) + w2 * _outer_re(l1, U) + w2 * _outer_re(l2, X1)
            Cm += al * (1 - g) / 2 * w2 * (UU - _outer_re(W, W)) - be * ((1 - g) / 2 * w2 * UU + adj_m)
        grad = th.dk.T @ (self._Pk @ Ck.ravel()) + th.dm.T @ (self._Pm @ Cm.ravel())
        J = float(z @ (e2 / D2))
        xi_T = float(100 * np.sqrt(max(float(z @ (xi2 / D2)), 0.0)))
        return CostResult(J, grad, xi_T, e2, D2, xi2)
