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

from ..correlation.correlate import correlate
from ..cre.problem import CostResult, CREProblem, CREResult
from ..cre.settings import CRESettings
from ..errors import InputError, ModelError
from ..fe.eigen import modes
from ..fe.linalg import single_thread_blas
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
                 progress: Callable[[int, int], None] | None = None, _stacks: tuple | None = None):
        if not isinstance(model, ReducedModel) or model.full is None:
            raise InputError("ReducedCREProblem needs a ReducedModel (from recalage.reduction.reduce)")
        s = settings or CRESettings()
        if norms is None:
            norms = full_norms(model.full, data, s) if s.norm != "user" else None
            if norms is None:
                raise InputError("norm 'user' needs a user matrix G")
        super().__init__(model, data, s, norms=norms, executor=executor, progress=progress)
        r = model.n_dof
        if _stacks is None:
            _stacks = (np.stack([p.matrix.toarray() for p in model.k_pieces]).reshape(len(model.k_pieces), r * r),
                       np.stack([p.matrix.toarray() for p in model.m_pieces]).reshape(len(model.m_pieces), r * r))
        self._Pk, self._Pm = _stacks
        self._Pi = self.Pi.toarray()

    def with_data(self, data: ModalData) -> "ReducedCREProblem":
        """The same reduced model with other data; norms recomputed on the full model."""
        return ReducedCREProblem(self.model, data, self.settings, executor=self.executor, progress=self.progress,
                                 _stacks=(self._Pk, self._Pm))

    def with_model(self, model: ReducedModel) -> "ReducedCREProblem":
        """Another reduced model (e.g. an enriched basis) with the same data and norms."""
        return ReducedCREProblem(model, self.data, self.settings, norms=self.G, executor=self.executor,
                                 progress=self.progress)

    def cost(self, values=None) -> CostResult:
        """J(k) and its exact gradient for the reduced functional (dense LAPACK, one BLAS thread:
        these r x r problems are too small to gain from threads, and lose much under load)."""
        with single_thread_blas():
            return self._cost(values)

    def evaluate(self, values=None, *, n_model_modes: int | None = None) -> CREResult:
        """All indicators at the given parameters, as :meth:`CREProblem.evaluate` (dense path).

        Fields U, V, W are in reduced coordinates (``model.expand`` gives full-order fields);
        element maps come from the expanded fields and the element stacks.
        """
        with single_thread_blas():
            return self._evaluate(values, n_model_modes)

    # ------------------------------------------------------------------ dense machinery
    def _matrices(self, v):
        m = self.model
        th = m.theta(v)
        r = m.n_dof
        return th, (th.k @ self._Pk).reshape(r, r), (th.m @ self._Pm).reshape(r, r)

    def _solve_dense(self, K, M, adjoint: bool) -> list[dict]:
        """Fields of every mode: X1 = U - V, U, V, W, and the adjoint (l1, l2) when asked."""
        r = self.model.n_dof
        s = self.settings
        g, c = s.gamma, s.c
        a = g / (1 - g)
        cg = c / g
        Pi = self._Pi
        out = []
        for j in range(self.data.n_modes):
            w2 = float(self.data.omega[j]) ** 2
            G = self.G[j]
            ut = self.ut[:, j]
            Z = K - w2 * M
            B = K + a * w2 * M
            A = np.block([[-B, Z], [Z, cg * (Pi.T @ G @ Pi)]])
            f = Pi.T @ (G @ ut)
            d = np.abs(np.diag(A))
            rowmax = np.abs(A).max(axis=1)
            ref = np.where(d > 1e-12 * rowmax, d, rowmax)
            if np.any(ref == 0):
                raise ModelError("reduced CRE system has an empty row")
            sc = 1.0 / np.sqrt(ref)
            lu = sla.lu_factor(A * sc[:, None] * sc[None, :], check_finite=False)
            x = sc * sla.lu_solve(lu, sc * np.concatenate([np.zeros(r, dtype=f.dtype), cg * f]), check_finite=False)
            X1, U = x[:r], x[r:]
            V, W = U - X1, U + a * X1
            res = Pi @ U - ut
            KU, MU = K @ U, M @ U
            sol = {"w2": w2, "X1": X1, "U": U, "V": V, "W": W, "UW": U - W, "res": res,
                   "data": float(np.real(np.vdot(res, G @ res))),
                   "xi2": float(np.real(g / 2 * np.vdot(X1, K @ X1) + (1 - g) / 2 * w2 * a * a * np.vdot(X1, M @ X1))),
                   "D2": float(np.real(g / 2 * np.vdot(U, KU) + (1 - g) / 2 * w2 * np.vdot(U, MU))),
                   "sensor": np.real(np.diag(G)) * np.abs(res) ** 2}
            sol["e2"] = sol["xi2"] + c / 2 * sol["data"]
            if adjoint:
                HU = g * KU + (1 - g) * w2 * MU
                lam = sc * sla.lu_solve(lu, sc * np.concatenate([np.zeros(r, dtype=HU.dtype), HU]), check_finite=False)
                sol["l1"], sol["l2"] = lam[:r], lam[r:]
            out.append(sol)
        return out

    def _cost(self, values) -> CostResult:
        m = self.model
        v = m._values(values)
        th, K, M = self._matrices(v)
        r = m.n_dof
        s = self.settings
        g = s.gamma
        a = g / (1 - g)
        z = self.data.weights
        sols = self._solve_dense(K, M, adjoint=True)
        e2 = np.array([q["e2"] for q in sols])
        D2 = np.array([q["D2"] for q in sols])
        xi2 = np.array([q["xi2"] for q in sols])
        Ck = np.zeros((r, r))
        Cm = np.zeros((r, r))
        for j, q in enumerate(sols):
            w2, X1, U, V, W, l1, l2 = q["w2"], q["X1"], q["U"], q["V"], q["W"], q["l1"], q["l2"]
            al = z[j] / D2[j]
            be = z[j] * e2[j] / D2[j] ** 2
            UU = _outer_re(U, U)
            l1X1, l1U, l2X1 = _outer_re(l1, X1), _outer_re(l1, U), _outer_re(l2, X1)
            Ck += al * g / 2 * (UU - _outer_re(V, V)) - be * (g / 2 * UU + l1X1 - l1U - l2X1)
            Cm += al * (1 - g) / 2 * w2 * (UU - _outer_re(W, W)) - be * (
                (1 - g) / 2 * w2 * UU + a * w2 * l1X1 + w2 * l1U + w2 * l2X1)
        grad = th.dk.T @ (self._Pk @ Ck.ravel()) + th.dm.T @ (self._Pm @ Cm.ravel())
        J = float(z @ (e2 / D2))
        xi_T = float(100 * np.sqrt(max(float(z @ (xi2 / D2)), 0.0)))
        return CostResult(J, grad, xi_T, e2, D2, xi2)

    def _evaluate(self, values, n_model_modes) -> CREResult:
        m = self.model
        v = m._values(values)
        th, K, M = self._matrices(v)
        g = self.settings.gamma
        sols = self._solve_dense(K, M, adjoint=False)
        N = len(sols)
        D2 = np.array([q["D2"] for q in sols])
        w2 = np.array([q["w2"] for q in sols])
        pk = np.column_stack([g / 2 * th.k * (self._Pk @ _outer_re(q["X1"], q["X1"]).ravel()) for q in sols])
        pm = np.column_stack([(1 - g) / 2 * q["w2"] * th.m * (self._Pm @ _outer_re(q["UW"], q["UW"]).ravel())
                              for q in sols])
        sub = (m.substructure_sum(pk, "K") + m.substructure_sum(pm, "M")) / D2
        X1 = np.column_stack([q["X1"] for q in sols])
        UW = np.column_stack([q["UW"] for q in sols])
        if m.elements is not None:
            elem = (g / 2 * m.element_energies(X1, th.k, "K")
                    + (1 - g) / 2 * w2[None, :] * m.element_energies(UW, th.m, "M")) / D2
            eids = m.elements.ids
        else:
            elem, eids = np.zeros((0, N)), np.zeros(0, dtype=np.int64)
        sens = np.column_stack([q["sensor"] for q in sols]) / D2
        n_mod = self.data.n_modes + max(4, self.data.n_modes // 2) if n_model_modes is None else n_model_modes
        corr = None
        if n_mod:
            mm = modes(K, M, min(n_mod, m.n_dof), dense=True)
            corr = correlate(self._Pi @ mm.shapes, mm.frequencies_hz, self.data)
        return CREResult(
            mode_labels=self.data.mode_labels, f_test=self.data.frequencies_hz, weights=self.data.weights,
            xi2=np.array([q["xi2"] for q in sols]), e2=np.array([q["e2"] for q in sols]), D2=D2,
            substructures=m.substructures, substructure=sub, element_ids=eids, element=elem,
            sensor_labels=self.data.sensors.labels, sensor=sens,
            U=np.column_stack([q["U"] for q in sols]), V=np.column_stack([q["V"] for q in sols]),
            W=np.column_stack([q["W"] for q in sols]), correlation=corr,
            parameters={p.name: float(x) for p, x in zip(m.parameters, v)},
        )
