"""A-posteriori check of a reduced CRE against the full-order one, and basis adaptation.

The reduced functional is a Galerkin approximation: with a fixed basis its error grows as the
parameters move away from the values the basis was built at. :func:`check_reduction` measures it
at given parameters (one full-order evaluation); :func:`adapt_basis` enriches the basis with the
full-order fields and with the responses to the pieces of the moving parameters, or rebuilds it
at the current values, until the check passes.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..cre.problem import CREProblem
from ..cre.settings import CRESettings
from ..measurement.modal_data import ModalData
from ..model.model import Model
from .basis import candidate_vectors, shifted_stiffness
from .reduced import ReducedModel, enrich, reduce

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ReductionCheck:
    """Reduced against full CRE at some parameter values.

    Attributes
    ----------
    xi_T_reduced, xi_T_full : float
        Global CRE [%].
    J_reduced, J_full : float
        Cost sum_j z_j e_j^2 / D_j^2.
    relative_error : float
        |xi_T_reduced - xi_T_full| / xi_T_full. The reduced CRE may lie on either side: the
        Galerkin projection of the CRE system restricts the fields but imposes the equilibrium
        (K V = w^2 M W) only weakly, so it is not an upper bound.
    n_basis : int
    passed : bool
        relative_error <= tol.
    tol : float
    """

    xi_T_reduced: float
    xi_T_full: float
    J_reduced: float
    J_full: float
    relative_error: float
    n_basis: int
    passed: bool
    tol: float

    def to_dict(self) -> dict:
        return {k: (float(v) if isinstance(v, (float, np.floating)) else v) for k, v in self.__dict__.items()}


def full_norms(model: Model, data: ModalData, settings: CRESettings | None = None, values=None) -> np.ndarray:
    """Measurement norms G_j computed on the full model, shape (N, m, m), to pass to reduced problems."""
    m = model.full if isinstance(model, ReducedModel) else model
    if values is not None:
        m = m.with_values(values)
    return CREProblem(m, data, settings).G


def check_reduction(reduced: ReducedModel, data: ModalData, values=None, *, settings: CRESettings | None = None,
                    norms: np.ndarray | None = None, tol: float = 0.01,
                    full_problem: CREProblem | None = None) -> ReductionCheck:
    """Compare the reduced and full-order CRE at the given parameters.

    Parameters
    ----------
    reduced : ReducedModel
    data : ModalData
    values : array_like or dict, optional
        Parameters (default: the reduced model's).
    norms : ndarray, shape (N, m, m), optional
        Measurement norms (default: computed on the full model at its own values).
    tol : float
        Relative tolerance on xi_T.
    """
    v = reduced.parse(values)
    G = full_norms(reduced.full, data, settings) if norms is None else norms
    pf = full_problem or CREProblem(reduced.full, data, settings, norms=G)
    pr = CREProblem(reduced, data, settings, norms=G)
    cf, cr = pf.cost(v), pr.cost(v)
    err = abs(cr.xi_T - cf.xi_T) / max(cf.xi_T, 1e-300)
    out = ReductionCheck(cr.xi_T, cf.xi_T, cr.J, cf.J, float(err), reduced.n_basis, bool(err <= tol), tol)
    log.info("reduction check: xi_T reduced %.5g%%, full %.5g%%, rel. error %.2e (r = %d)",
             cr.xi_T, cf.xi_T, err, reduced.n_basis)
    return out


def adapt_basis(reduced: ReducedModel, data: ModalData, values=None, *, parameters: Sequence[str] | None = None,
                settings: CRESettings | None = None, norms: np.ndarray | None = None, tol: float = 0.01,
                max_rounds: int = 2, n_parameter_modes: int | None = None,
                solver: str = "auto") -> tuple[ReducedModel, list[ReductionCheck]]:
    """Check the reduced CRE at ``values``; enrich (then rebuild) the basis until it passes.

    Round 1 adds, at the current parameters, the full-order CRE fields (U and U - V of every mode)
    and the responses K^-1 (dK/dk_p) Phi to the pieces of ``parameters``; round 2 rebuilds the basis
    at the current parameters (modes, sensor statics, pieces) and keeps the old vectors.

    Returns
    -------
    reduced : ReducedModel
        At ``values`` (its ``full`` too), possibly with a new basis.
    checks : list of ReductionCheck
        The first check and one after every change of basis.
    """
    v = reduced.parse(values)
    red = reduced.with_values(v)
    full = red.full
    G = full_norms(full, data, settings) if norms is None else norms
    pf = CREProblem(full, data, settings, norms=G)
    checks = [check_reduction(red, data, v, settings=settings, norms=G, tol=tol, full_problem=pf)]
    rounds = 0
    while not checks[-1].passed and rounds < max_rounds:
        rounds += 1
        if rounds == 1:
            res = pf.evaluate(v, n_model_modes=0)
            vecs = [np.real(res.U), np.imag(res.U), np.real(res.U - res.V), np.imag(res.U - res.V)]
            K, M = full.stiffness(), full.mass()
            fac, _ = shifted_stiffness(K, M, solver)
            Pi = data.sensors.observation(full.dofmap)
            fam = candidate_vectors(full, Pi, n_modes=red.families.get("modes", 20),
                                    enrich=("parameters",), parameters=parameters,
                                    n_parameter_modes=n_parameter_modes, solver=solver, factorization=fac)
            vecs += [fam["modes"]] + ([fam["parameters"]] if "parameters" in fam else [])
            X = np.column_stack([x for x in vecs if np.any(x)])
            red = enrich(red, X)
            log.info("basis enriched to %d vectors", red.n_basis)
        else:
            red = reduce(full, data.sensors, n_modes=red.families.get("modes", 20), enrich=("sensors", "parameters"),
                         parameters=parameters, n_parameter_modes=n_parameter_modes, solver=solver,
                         extra=red.basis)
            log.info("basis rebuilt: %d vectors", red.n_basis)
        checks.append(check_reduction(red, data, v, settings=settings, norms=G, tol=tol, full_problem=pf))
    return red, checks


@dataclass(frozen=True)
class ErrorEstimate:
    """A-posteriori estimate of the reduced functional's error, without a full-order CRE solve.

    The reduced fields x_r = (U - V, U) of mode j, expanded to the full DOF space, leave a residual
    R_j = b_j - A_j x_r in the full saddle system (method.md section 1). Since the stationary value
    of the quadratic Lagrangian is what e_j^2 is, the Galerkin error of e_j^2 is quadratic in R_j:
    exactly half its norm in the inverse of the (indefinite) saddle matrix. The estimate replaces
    that inverse by the SPD block-diagonal diag((K + s M)^-1, (K + s M)^-1) through the
    factorisation the reduced basis already holds (one solve with 2N right-hand sides, a few sparse
    products: well under one full-order cost, which factorises N saddle matrices of size 2n):

        eta_j = (R1_j^T A^-1 R1_j + R2_j^T A^-1 R2_j) / (2 D_j^2),   A = K + s M,

    in units of e_j^2 / D_j^2, and ``J_relative = sum_j z_j eta_j / J``: an estimate of
    |J_reduced - J_full| / J_full. Measured on the beam (tests/verification/test_error_estimate.py,
    bases of 10 to 70 vectors, nominal and far parameters, one parameter moved by 6-50 %): 2 to
    170 times the true error where that is above 1e-5 (conservative: the SPD surrogate ignores the
    cancellation the saddle inverse makes in the range of Z, so it over-weights the equilibrium
    residual), below 1e-4 where the true error is at round-off (its own floor comes from the
    basis's conditioning); it ranks bases as the true error does.

    Attributes
    ----------
    per_mode : ndarray, shape (N,)
        eta_j.
    J_relative : float
        Estimated relative error of J.
    xi_T_relative : float
        Estimated relative error of xi_T (half of J's, as xi_T is a square root).
    n_basis : int
    """

    per_mode: np.ndarray
    J_relative: float
    xi_T_relative: float
    n_basis: int

    def to_dict(self) -> dict:
        return {"J_relative": float(self.J_relative), "xi_T_relative": float(self.xi_T_relative),
                "n_basis": int(self.n_basis), "per_mode": [float(x) for x in self.per_mode]}


def estimate_error(problem, values=None, factorization=None) -> ErrorEstimate:
    """:class:`ErrorEstimate` of a ``ReducedCREProblem`` at ``values`` (default: the model's).

    Parameters
    ----------
    problem : ReducedCREProblem
    values : array_like, optional
    factorization : Factorization, optional
        Of K + s M of the full model (at the basis's values: ``AdaptiveBasis`` passes its own);
        default: one made here (then the estimate costs one sparse SPD factorisation).
    """
    from ..fe.linalg import single_thread_blas

    red = problem.model
    full = red.full
    with single_thread_blas():
        v, th, Kr, Mr = problem.assemble(values)
        f, _ = problem.fields(Kr, Mr, adjoint=False)
    g_ = problem.settings.gamma
    w2 = f.omega2
    Ur = f.U
    D2 = np.real(g_ / 2 * np.einsum("ij,ij->j", Ur.conj(), Kr @ Ur)
                 + (1 - g_) / 2 * w2 * np.einsum("ij,ij->j", Ur.conj(), Mr @ Ur))
    xr = f.X1
    xi2 = np.real(g_ / 2 * np.einsum("ij,ij->j", xr.conj(), Kr @ xr)
                  + (1 - g_) / 2 * w2 * (g_ / (1 - g_)) ** 2 * np.einsum("ij,ij->j", xr.conj(), Mr @ xr))
    Gr = np.matmul(problem.G, f.residual.T[:, :, None])[:, :, 0].T
    e2 = xi2 + problem.settings.c / 2 * np.real(np.einsum("ij,ij->j", f.residual.conj(), Gr))
    K, M = full.stiffness(v), full.mass(v)
    if factorization is None:
        factorization = shifted_stiffness(K, M)[0]
    s = problem.settings
    g, c = s.gamma, s.c
    a, cg = g / (1 - g), c / g
    X1, U = red.basis @ f.X1, red.basis @ f.U
    KX1, MX1, KU, MU = K @ X1, M @ X1, K @ U, M @ U
    Pf = problem.data.sensors.observation(full.dofmap)   # problem.Pi is the reduced one, (m, r)
    PU = Pf @ U
    GPU = np.matmul(problem.G, PU.T[:, :, None])[:, :, 0].T            # (m, N)
    Gut = np.matmul(problem.G, problem.ut_normalised.T[:, :, None])[:, :, 0].T
    R1 = KX1 + a * w2 * MX1 - KU + w2 * MU                             # -(first row of A x): B X1 - Z U
    R2 = cg * (Pf.T @ (Gut - GPU)) - (KX1 - w2 * MX1)                  # (c/g) f - Z X1 - (c/g) P U
    R = np.concatenate([R1, R2], axis=1)
    S = np.asarray(factorization.solve(np.real(R))).reshape(R.shape)
    if np.iscomplexobj(R):
        S = S + 1j * np.asarray(factorization.solve(np.imag(R))).reshape(R.shape)
    N = w2.shape[0]
    quad = np.real(np.einsum("ij,ij->j", R.conj(), S))
    eta = (quad[:N] + quad[N:]) / (2 * D2)
    z = problem.data.weights
    J = float(z @ (e2 / D2))
    Jrel = float(z @ eta) / max(J, 1e-300)
    return ErrorEstimate(eta, Jrel, 0.5 * Jrel, red.n_basis)
