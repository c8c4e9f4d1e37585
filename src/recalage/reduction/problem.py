"""The CRE problem of a reduced model: dense back-ends for the fields of all modes at once.

``ReducedCREProblem`` is a :class:`~recalage.cre.CREProblem` on a :class:`ReducedModel`: norms
come from the full model; ``cost`` and ``evaluate`` solve the r-dimensional systems of all modes
with dense LAPACK and pass the fields to :mod:`recalage.cre.formulas`, the same energies,
indicators and gradient as at full order. The affine matrices are packed
(:class:`~recalage.reduction.packed.PackedAffineMatrix`): the gradient is one contraction per
matrix over all modes and pieces,

    dJ/dk_p = sum_q dtheta_q/dk_p <A_q, C>_F,   C = sum_j (z_j / D_j^2) dE_j - (z_j e_j^2 / D_j^4) dD_j,

where dE_j and dD_j are the (real parts of the) outer products of the fields that the envelope
theorem and the adjoint give for mode j.

**Modal Schur back-end** (``method="modal"``). At each parameter value the reduced pencil is
diagonalised once for all modes, M Phi = A Phi diag(mu) with A = K + s M (s > 0 small, so a
free-free K or a semi-definite M are fine) and Phi^T A Phi = I: then Phi^T K Phi = diag(kappa),
kappa = 1 - s mu, Phi^T M Phi = diag(mu), and Z = K - w^2 M, B = K + gamma/(1-gamma) w^2 M are
diagonal, z = kappa - w^2 mu, b = kappa + gamma/(1-gamma) w^2 mu. The first block row of the
saddle system (method.md section 1) gives X1 = U - V = B^-1 Z U exactly, and the second becomes,
with U = Phi y,

    (diag(z^2 / b) + (c/gamma) Phi^T P_j Phi) y = (c/gamma) Phi^T f_j,

symmetric positive (semi-)definite when b > 0: one r x r Cholesky per mode, shared by the field
and the adjoint solves. P_j = c_j W_g^T W_g is stored per problem as a square-root factor W_g of
the frozen norm (one per group of modes whose norms are multiples of each other: the kinetic norm
w_j^2 M_s is one group), f_j = Pi^T G_j Ut_j once; then X1 = Phi diag(z / b) y. The residual of
the block system in the original coordinates is checked (r^2 work per mode); above
``REFINE_ABOVE`` one step of iterative refinement is made, so the fields are those of the block
system to round-off. The adjoint A lambda = (0, H U) reuses the factorisations.

**Block LU back-end** (``method="block"``): one scaled LU of the 2r x 2r saddle matrix per mode.
``method="auto"`` uses it where the modal form does not apply: b <= 0, a Cholesky fails, a norm is
not symmetric positive semi-definite or K + s M is not positive definite.
"""

from __future__ import annotations

import dataclasses
import logging
from concurrent.futures import Executor
from dataclasses import dataclass
from typing import Callable

import numpy as np
import scipy.linalg as sla

from ..correlation.correlate import Correlation, correlate
from ..cre import formulas
from ..cre.checks import check_energies
from ..cre.problem import CostResult, CREProblem, CREResult
from ..cre.settings import CRESettings
from ..errors import InputError, ModelError
from ..fe.eigen import modes
from ..fe.linalg import single_thread_blas
from ..measurement.modal_data import ModalData
from .check import full_norms
from .modal_schur import REFINE_ABOVE, solve_modal  # noqa: F401 - REFINE_ABOVE: named in the docstring
from .reduced import ReducedModel

log = logging.getLogger(__name__)

#: the dense back-ends: "auto" (modal Schur, block LU where it does not apply), "modal" (raises
#: LinAlgError where it does not apply), "block"
METHODS = ("auto", "modal", "block")


@dataclass(frozen=True)
class _Norms:
    """Frozen measurement norms of a problem in reduced coordinates.

    ``P_j = Pi^T G_j Pi = scale_j W[group_j]^T W[group_j]``; ``W`` is None when some G_j is not
    symmetric positive semi-definite (then only the block path is used).
    """

    F: np.ndarray                       # (r, N) Pi^T G_j Ut_j
    W: tuple | None                     # per group, (k_g, r)
    group: np.ndarray                   # (N,) int
    scale: np.ndarray                   # (N,) > 0


def _norm_factors(G: np.ndarray, Pi: np.ndarray, ut: np.ndarray) -> _Norms:
    """Right-hand sides and square-root factors of the frozen norms in reduced coordinates.

    Parameters
    ----------
    G : ndarray, shape (N, m, m)
        Measurement norm of each mode.
    Pi : ndarray, shape (m, r)
        Observation of the reduced coordinates.
    ut : ndarray, shape (m, N)
        Measured displacement shapes (real or complex).
    """
    N, r = G.shape[0], Pi.shape[1]
    F = np.column_stack([Pi.T @ (G[j] @ ut[:, j]) for j in range(N)])
    reps: list[int] = []
    group = np.zeros(N, dtype=np.int64)
    scale = np.ones(N)
    for j in range(N):
        for gi, j0 in enumerate(reps):
            G0 = G[j0]
            c = float(np.vdot(G0, G[j]) / np.vdot(G0, G0))
            if c > 0 and np.abs(G[j] - c * G0).max() <= 1e-13 * np.abs(G[j]).max():
                group[j], scale[j] = gi, c
                break
        else:
            group[j] = len(reps)
            reps.append(j)
    W = []
    for j0 in reps:
        G0 = G[j0]
        amax = np.abs(G0).max()
        if amax == 0 or np.abs(G0 - G0.T).max() > 1e-13 * amax:
            return _Norms(F, None, group, scale)
        off = G0 - np.diag(np.diag(G0))
        if not off.any():
            d = np.diag(G0)
            if d.min() < 0:
                return _Norms(F, None, group, scale)
            w = np.sqrt(d)[:, None] * Pi
        else:
            e, E = np.linalg.eigh(G0)
            if e.min() < -1e-12 * np.abs(e).max():
                return _Norms(F, None, group, scale)
            w = np.sqrt(np.clip(e, 0, None))[:, None] * (E.T @ Pi)
        if w.shape[0] > r:  # more channels than coordinates: an r x r square root of W^T W
            e, E = np.linalg.eigh(w.T @ w)
            w = np.sqrt(np.clip(e, 0, None))[:, None] * E.T
        W.append(np.ascontiguousarray(w))
    return _Norms(F, tuple(W), group, scale)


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
        As for :class:`CREProblem` (the dense solves of all modes run at once: ``progress`` is
        called once with (N, N)).

    Examples
    --------
    >>> from recalage.examples.beam import beam_initial
    >>> from recalage.examples.beam_data import beam_measurements
    >>> from recalage.reduction import reduce
    >>> data = beam_measurements(n_modes=4)
    >>> red = reduce(beam_initial(), data.sensors, n_modes=10)
    >>> p = ReducedCREProblem(red, data)
    >>> round(p.cost().xi_T, 3), round(CREProblem(red.full, data).cost().xi_T, 3)
    (0.739, 0.739)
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
        self._Pi = self.Pi.toarray()
        with single_thread_blas():  # m x m eigh of the norms: small, dense
            self._norms = _norm_factors(self.G, self._Pi, self.ut_normalised)
        self._P_block: np.ndarray | None = None   # (N, r, r) Pi^T G_j Pi, made on the block path's first use

    def with_data(self, data: ModalData) -> "ReducedCREProblem":
        """The same reduced model with other data; norms recomputed on the full model."""
        return ReducedCREProblem(self.model, data, self.settings, executor=self.executor, progress=self.hooks)

    def with_model(self, model: ReducedModel) -> "ReducedCREProblem":
        """Another reduced model (e.g. an enriched basis) with the same data and norms."""
        return ReducedCREProblem(model, self.data, self.settings, norms=self.G, executor=self.executor,
                                 progress=self.hooks)

    def cost(self, values=None, *, method: str = "auto") -> CostResult:
        """J(k) and its exact gradient for the reduced functional.

        Dense LAPACK with one BLAS thread (these r x r problems are too small to gain from threads,
        and lose much under load); ``method`` chooses the back-end (:data:`METHODS`).
        """
        with single_thread_blas():
            v, theta, K, M, f, e, _ = self._energies(values, adjoint=True, method=method)
            z = self.data.weights
            alpha, beta = formulas.cost_weights(z, e)
            grad = formulas.gradient(f, self.model.matrices, theta, alpha, beta)
            self._done()
            return CostResult.of(z, e, grad)

    def evaluate(self, values=None, *, n_model_modes: int | None = None, element_maps: bool = True,
                 method: str = "auto") -> CREResult:
        """All indicators at the given parameters, as :meth:`CREProblem.evaluate` (dense back-ends).

        Fields U, V, W are in reduced coordinates (``model.expand`` gives full-order fields);
        element maps come from the expanded fields and the element stacks (skipped, ``element``
        of shape (0, N), with ``element_maps=False``). ``method`` as for :meth:`cost`.
        """
        with single_thread_blas():
            v, theta, K, M, f, e, sensor = self._energies(values, adjoint=False, method=method)
            pieces = formulas.piece_energies(f, self.model.matrices, theta)
            self._done()
            return self._result(v, theta, f, e, pieces, sensor, K, M, n_model_modes, element_maps)

    def _energies(self, values, *, adjoint: bool, method: str):
        """(v, theta, K, M, fields, energies, sensor indicator) at ``values``: what cost and evaluate share."""
        v, theta, K, M = self.assemble(values)
        f, prods = self.fields(K, M, adjoint=adjoint, method=method)
        data, sensor = formulas.data_terms(f.residual, self.G, batched=True)
        e = formulas.energies(f, {"K": K, "M": M}, data, self.settings.c, prods, batched=True)
        check_energies(e.xi2, e.e2, e.D2, self.data, v, self.model)
        return v, theta, K, M, f, e, sensor

    def _done(self):
        if self.progress is not None:
            self.progress(self.data.n_modes, self.data.n_modes)

    def _correlation(self, K, M, n_modes: int) -> Correlation:
        mm = modes(K, M, min(n_modes, self.model.n_dof), dense=True)
        return correlate(self._Pi @ mm.shapes, mm.frequencies_hz, self.data)

    # ------------------------------------------------------------------ dense back-ends
    def assemble(self, values=None):
        """Parameter vector, ThetaValues and the dense reduced K and M (r, r) at ``values``."""
        v = self.model.parse(values)
        theta = self.model.theta(v)
        ops = self.model.matrices
        return v, theta, ops["K"].dense(theta.k), ops["M"].dense(theta.m)

    def fields(self, K, M, *, adjoint: bool, method: str = "auto") -> tuple[formulas.ModeFields, dict]:
        """The fields of every mode (and the adjoint solution when asked) and the products
        {name: (A X1, A U)}: modal Schur back-end, block LU where it does not apply (``method``)."""
        if method not in METHODS:
            raise InputError(f"method must be one of {METHODS}, got {method!r}")
        out = None
        if method != "block":
            try:
                out = self._solve_modal(K, M)
            except np.linalg.LinAlgError as exc:
                if method == "modal":
                    raise
                log.debug("modal Schur path not applicable (%s): block LU", exc)
        X1, U, prods, adjoint_solve = out if out is not None else self._solve_block(K, M)
        if prods is None:
            prods = {"K": (K @ X1, K @ U), "M": (M @ X1, M @ U)}
        w2 = np.asarray(self.data.omega, float) ** 2
        f = formulas.ModeFields(w2, self.settings.gamma, U, X1, self._Pi @ U - self.ut_normalised)
        if adjoint:
            f = dataclasses.replace(f, adjoint=adjoint_solve(formulas.adjoint_rhs(f, prods)))
        return f, prods

    def _solve_modal(self, K, M):
        """The modal Schur form (:func:`recalage.reduction.modal_schur.solve_modal`); raises
        LinAlgError where it does not apply.

        Returns X1 = U - V and U (r, N), the products {name: (A X1, A U)} (or None) and the adjoint
        solver ``HU -> (l1, l2)``."""
        return solve_modal(K, M, self._norms, np.asarray(self.data.omega, float) ** 2, self.settings.gamma,
                           self.settings.c)

    def _solve_block(self, K, M):
        """The reference path: one scaled LU of the 2r x 2r block system per mode (as _solve_modal)."""
        r = self.model.n_dof
        s = self.settings
        g, c = s.gamma, s.c
        cg = c / g
        a = g / (1 - g)
        N = self.data.n_modes
        w2 = np.asarray(self.data.omega, float) ** 2
        F = self._norms.F
        if self._P_block is None:
            self._P_block = np.stack([self._Pi.T @ self.G[j] @ self._Pi for j in range(N)])
        X1 = np.zeros((r, N), dtype=F.dtype)
        U = np.zeros((r, N), dtype=F.dtype)
        lus = []
        for j in range(N):
            Z = K - w2[j] * M
            B = K + a * w2[j] * M
            A = np.block([[-B, Z], [Z, cg * self._P_block[j]]])
            d = np.abs(np.diag(A))
            rowmax = np.abs(A).max(axis=1)
            ref = np.where(d > 1e-12 * rowmax, d, rowmax)
            if np.any(ref == 0):
                raise ModelError("reduced CRE system has an empty row")
            sc = 1.0 / np.sqrt(ref)
            lu = sla.lu_factor(A * sc[:, None] * sc[None, :], check_finite=False)
            x = sc * sla.lu_solve(lu, sc * np.concatenate([np.zeros(r, dtype=F.dtype), cg * F[:, j]]),
                                  check_finite=False)
            X1[:, j], U[:, j] = x[:r], x[r:]
            lus.append((lu, sc))

        def adjoint_solve(HU):
            l1, l2 = np.zeros_like(HU), np.zeros_like(HU)
            for j, (lu, sc) in enumerate(lus):
                lam = sc * sla.lu_solve(lu, sc * np.concatenate([np.zeros(r, dtype=HU.dtype), HU[:, j]]),
                                        check_finite=False)
                l1[:, j], l2[:, j] = lam[:r], lam[r:]
            return l1, l2

        def block_solve(j, r1, r2):
            lu, sc = lus[j]
            x = sc[:, None] * sla.lu_solve(lu, sc[:, None] * np.concatenate([r1, r2]), check_finite=False)
            return x[:r], x[r:]

        adjoint_solve.block_solve = block_solve
        return X1, U, None, adjoint_solve
