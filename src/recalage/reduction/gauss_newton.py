"""Gauss-Newton terms of the reduced CRE cost (dense, through the modal Schur factorisation).

The formula is :mod:`recalage.cre.gauss_newton`'s; here the fields come from
``ReducedCREProblem._solve_modal`` (or ``_solve_block``) and the n_free field sensitivities of mode j from the same
r x r Cholesky factor (``block_solve`` of the adjoint solver), so one residual + Jacobian evaluation costs about two
cost + gradient evaluations (the adjoint is not needed: the gradient comes from the sensitivities).
"""

from __future__ import annotations

import numpy as np

from ..cre.gauss_newton import GaussNewtonTerms, combine, mode_terms
from ..fe.linalg import single_thread_blas
from .packed import outer_dual


def reduced_gauss_newton(problem, values, free) -> GaussNewtonTerms:
    """:class:`~recalage.cre.gauss_newton.GaussNewtonTerms` of a ``ReducedCREProblem``.

    Parameters
    ----------
    problem : ReducedCREProblem
    values : array_like, shape (n_par,)
    free : array_like of int, shape (n_free,)
    """
    with single_thread_blas():
        return _terms(problem, values, np.asarray(free, dtype=np.int64))


def _fields(problem, K, M):
    """X1, U (r, N) and the per-mode block solver, modal Schur form or block LU as ``fields``."""
    try:
        X1, U, _, adj = problem._solve_modal(K, M)
    except np.linalg.LinAlgError:
        X1, U, _, adj = problem._solve_block(K, M)
    return X1, U, adj.block_solve


def _derivative_products(op, d: np.ndarray, X: np.ndarray) -> np.ndarray:
    """(dA/dk_p) X for the p columns of ``d`` = dtheta/dk (n_pieces, p), shape (r, k, p); only the
    pieces and parameters with a non-zero dtheta are summed (zero for a parameter A does not
    depend on: the mass of a stiffness parameter)."""
    out = np.zeros(X.shape + (d.shape[1],), dtype=np.result_type(X, float))
    cols = np.flatnonzero(np.any(d != 0, axis=0))
    if cols.size:
        used = np.flatnonzero(np.any(d[op.rows][:, cols] != 0, axis=1))   # stored pieces acting on them
        if used.size == 0:
            return out
        stack = op.packed if used.size == op.rows.size else op.packed[used]
        for p, x in zip(cols, d[op.rows[used]][:, cols].T @ stack):   # one pass over the used pieces
            out[:, :, p] = op.packing.unpack(x) @ X
    return out


def _forms_on(op, X: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Re(x_j^H A_q x_j) for the pieces q some free parameter acts on (a non-zero row of ``d``),
    zero for the others (the Gauss-Newton matrix weighs them by dtheta_q/dk_p), shape (n_pieces, k)."""
    out = np.zeros((len(op.pieces), X.shape[1]))
    used = np.flatnonzero(np.any(d[op.rows] != 0, axis=1))   # stored (non-zero) pieces with a dtheta
    if used.size:
        stack = op.packed if used.size == op.rows.size else op.packed[used]
        out[op.rows[used]] = stack @ outer_dual(op.packing, X, X)
    return out


def _terms(problem, values, free) -> GaussNewtonTerms:
    m = problem.model
    v, th, K, M = problem.assemble(values)
    X1a, Ua, solve = _fields(problem, K, M)
    s = problem.settings
    g, c = s.gamma, s.c
    a = g / (1 - g)
    N = Ua.shape[1]
    w2s = np.asarray(problem.data.omega, float) ** 2
    res = problem._Pi @ Ua - problem.ut_normalised
    opK, opM = m.matrices["K"], m.matrices["M"]
    X = np.concatenate([X1a, Ua], axis=1)                         # (r, 2N)
    KpX = _derivative_products(opK, th.dk[:, free], X)            # (r, 2N, p)
    MpX = _derivative_products(opM, th.dm[:, free], X)
    fk = _forms_on(opK, X1a, th.dk[:, free])                      # (n_k_pieces, N)
    fm = _forms_on(opM, X1a, th.dm[:, free])
    KX1, MX1, KU, MU = K @ X1a, M @ X1a, K @ Ua, M @ Ua
    parts = []
    for j in range(N):
        w2 = w2s[j]
        KpX1, KpU = KpX[:, j], KpX[:, N + j]
        MpX1, MpU = MpX[:, j], MpX[:, N + j]
        r1 = KpX1 + a * w2 * MpX1 - KpU + w2 * MpU
        r2 = -(KpX1 - w2 * MpX1)
        if np.iscomplexobj(Ua):
            d1r, d2r = solve(j, r1.real, r2.real)
            d1i, d2i = solve(j, r1.imag, r2.imag)
            dX1, dU = d1r + 1j * d1i, d2r + 1j * d2i
        else:
            dX1, dU = solve(j, r1, r2)
        parts.append(mode_terms(
            z=float(problem.data.weights[j]), w2=float(w2), gamma=g, c=c, X1=X1a[:, j], U=Ua[:, j],
            res=res[:, j], dX1=dX1, dU=dU, KX1=KX1[:, j], MX1=MX1[:, j], KU=KU[:, j], MU=MU[:, j],
            KpX1=KpX1, MpX1=MpX1, KpU=KpU, MpU=MpU, KdX1=K @ dX1, MdX1=M @ dX1, Pi_dU=problem._Pi @ dU,
            G=problem.G[j], fk=fk[:, j], fm=fm[:, j], dth_k=th.dk[:, free], dth_m=th.dm[:, free],
            th_k=th.k, th_m=th.m))
    return combine(parts, problem.data.weights)
