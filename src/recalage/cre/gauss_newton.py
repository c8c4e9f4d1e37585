"""The CRE cost as a sum of squares, its exact Jacobian and the Gauss-Newton Hessian.

J(k) = sum_j z_j e_j^2 / D_j^2 is a sum of squares of weighted field residuals (method.md s. 1-2).
With K = sum_q theta_q K_q, M = sum_q theta_q^M M_q (pieces symmetric positive semi-definite,
L_q L_q^T = K_q), X1 = U - V and U - W = -a X1 (a = gamma / (1 - gamma)), the residuals of mode j are

    r_Kq = s_j sqrt(gamma/2) sqrt(theta_q) L_q^T X1                        (strain, per piece)
    r_Mq = s_j sqrt((1-gamma)/2) w_j a sqrt(theta^M_q) L^M_q^T X1           (kinetic, per piece)
    r_d  = s_j sqrt(c/2) G_j^(1/2) (Pi U - Ut_j)                            (data)

with s_j = sqrt(z_j) / D_j: their squares add up to z_j e_j^2 / D_j^2 exactly. The Jacobian follows
from the field sensitivities dx/dk_p = -A^-1 (dA/dk_p) x of the saddle system A x = b (one solve per
mode with n_free right-hand sides, through the factorisation the fields used) and from
dD_j/dk_p. The square roots L_q are never formed: every entry of J_r^T J_r and J_r^T r is a sum over
pieces of bilinear forms, which reduce to products with K, M, dK/dk_p and dM/dk_p and to one
per-piece form f_q = X1^T K_q X1:

    Y_p = dX1/dk_p - (dD/dk_p / D) X1
    (J_r^T J_r)_pp' = s^2 gamma/2 [ sum_q dtheta_qp dtheta_qp' f_q / (4 theta_q)
                                    + (X1^T K_p Y_p' + X1^T K_p' Y_p) / 2 + Y_p^T K Y_p' ]
                      + the same with M (factor (1-gamma)/2 w^2 a^2) + s^2 c/2 Re(drho_p^H G drho_p')
    drho_p = Pi dU/dk_p - (dD/dk_p / D) (Pi U - Ut)

and J_r^T r = dJ/dk / 2 (the same field sensitivities; tested equal to the adjoint gradient).
Pieces with theta_q <= 0 contribute only through the last two terms of their bracket (no real
square root: the Gauss-Newton matrix is then an approximation there, the gradient stays exact).

This module holds the formula, shared by the full-order problem (:func:`full_gauss_newton`, one
sparse factorisation per mode) and the reduced one
(:func:`recalage.reduction.gauss_newton.reduced_gauss_newton`, dense, in the modal Schur form).

The residual-form formula itself is :func:`mode_terms` (the energy form, indicators and gradient
are in :mod:`recalage.cre.formulas`); the two back-ends only gather fields and products.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..fe.linalg import factorize, symmetric_scaling


@dataclass(frozen=True)
class GaussNewtonTerms:
    """J, its exact gradient and the Gauss-Newton matrix over some free parameters.

    Attributes
    ----------
    J : float
        sum_j z_j e_j^2 / D_j^2 (= r^T r).
    gradient : ndarray, shape (n_free,)
        dJ/dk_p = 2 (J_r^T r)_p, in the parameters' own units.
    gauss_newton : ndarray, shape (n_free, n_free)
        2 J_r^T J_r: the Gauss-Newton approximation of the Hessian of J (parameters' units).
    xi_T : float
        Global CRE [%].
    e2, D2, xi2 : ndarray, shape (N,)
    """

    J: float
    gradient: np.ndarray
    gauss_newton: np.ndarray
    xi_T: float
    e2: np.ndarray
    D2: np.ndarray
    xi2: np.ndarray


def _re(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Re(a^H b) over the first axis: (r, ...) x (r, ...) -> contracted."""
    return np.real(np.tensordot(a.conj(), b, axes=(0, 0)))


def mode_terms(*, z: float, w2: float, gamma: float, c: float, X1, U, res, dX1, dU, KX1, MX1, KU, MU,
               KpX1, MpX1, KpU, MpU, KdX1, MdX1, Pi_dU, G, fk, fm, dth_k, dth_m, th_k, th_m):
    """One mode's share of (J, J_r^T r, J_r^T J_r) from its fields and their sensitivities.

    Parameters
    ----------
    z, w2 : float
        Mode weight z_j and squared measured circular frequency [rad^2/s^2].
    gamma, c : float
    X1, U : ndarray, shape (n,)
        U - V and U.
    res : ndarray, shape (m,)
        Pi U - Ut.
    dX1, dU : ndarray, shape (n, p)
        Their derivatives with respect to the p free parameters.
    KX1, MX1, KU, MU : ndarray, shape (n,)
        K X1, M X1, K U, M U.
    KpX1, MpX1, KpU, MpU : ndarray, shape (n, p)
        dK/dk_p X1, dM/dk_p X1, dK/dk_p U, dM/dk_p U.
    KdX1, MdX1 : ndarray, shape (n, p)
        K dX1, M dX1.
    Pi_dU : ndarray, shape (m, p)
    G : ndarray, shape (m, m)
    fk, fm : ndarray, shape (n_k_pieces,), (n_m_pieces,)
        X1^H K_q X1 and X1^H M_q X1 per piece.
    dth_k, dth_m : ndarray, shape (n_pieces, p)
        dtheta_q / dk_p of the free parameters.
    th_k, th_m : ndarray, shape (n_pieces,)

    Returns
    -------
    e2, D2, xi2 : float
    half_grad : ndarray, shape (p,)
        J_r^T r for this mode.
    JtJ : ndarray, shape (p, p)
    """
    g = gamma
    a = g / (1 - g)
    xk = float(np.real(np.vdot(X1, KX1)))
    xm = float(np.real(np.vdot(X1, MX1)))
    xi2 = g / 2 * xk + (1 - g) / 2 * w2 * a * a * xm
    Gres = G @ res
    data = float(np.real(np.vdot(res, Gres)))
    e2 = xi2 + c / 2 * data
    D2 = float(np.real(g / 2 * np.vdot(U, KU) + (1 - g) / 2 * w2 * np.vdot(U, MU)))
    s2 = z / D2
    dD2 = (g / 2 * (_re(U, KpU) + 2 * _re(KU, dU)) + (1 - g) / 2 * w2 * (_re(U, MpU) + 2 * _re(MU, dU)))
    ratio = dD2 / (2 * D2)                                   # dD/dk_p / D, shape (p,)
    # K Y and M Y with Y = dX1 - ratio X1 (no K Y product needed beyond K dX1)
    Y = dX1 - X1[:, None] * ratio[None, :]
    KY = KdX1 - KX1[:, None] * ratio[None, :]
    MY = MdX1 - MX1[:, None] * ratio[None, :]
    drho = Pi_dU - res[:, None] * ratio[None, :]
    aK = s2 * g / 2
    aM = s2 * (1 - g) / 2 * w2 * a * a
    aD = s2 * c / 2
    # J_r^T r
    half_grad = (aK * (0.5 * _re(X1, KpX1) + _re(X1, KY)) + aM * (0.5 * _re(X1, MpX1) + _re(X1, MY))
                 + aD * _re(Gres, drho))
    # J_r^T J_r
    with np.errstate(divide="ignore", invalid="ignore"):
        wk = np.where(th_k > 0, fk / (4 * th_k), 0.0)
        wm = np.where(th_m > 0, fm / (4 * th_m), 0.0)
    ck = _re(KpX1, Y)   # (p, p): X1^T K_p Y_p'
    cm = _re(MpX1, Y)
    JtJ = (aK * ((dth_k * wk[:, None]).T @ dth_k + 0.5 * (ck + ck.T) + _re(Y, KY))
           + aM * ((dth_m * wm[:, None]).T @ dth_m + 0.5 * (cm + cm.T) + _re(Y, MY))
           + aD * _re(drho, G @ drho))
    return e2, D2, xi2, half_grad, 0.5 * (JtJ + JtJ.T)


def combine(parts, z) -> GaussNewtonTerms:
    """Sum the per-mode shares of :func:`mode_terms` (a list of their return tuples)."""
    e2 = np.array([p[0] for p in parts])
    D2 = np.array([p[1] for p in parts])
    xi2 = np.array([p[2] for p in parts])
    hg = sum(p[3] for p in parts)
    JtJ = sum(p[4] for p in parts)
    J = float(np.asarray(z) @ (e2 / D2))
    xi_T = float(100 * np.sqrt(max(float(np.asarray(z) @ (xi2 / D2)), 0.0)))
    return GaussNewtonTerms(J, 2 * hg, 2 * JtJ, xi_T, e2, D2, xi2)


def full_gauss_newton(problem, values, free) -> GaussNewtonTerms:
    """:class:`GaussNewtonTerms` of a full-order :class:`~recalage.cre.CREProblem`.

    Each mode: one factorisation of the scaled saddle matrix (as ``CREProblem.cost``), the fields,
    then the n_free field sensitivities as one multi-right-hand-side solve with the same factor.

    Parameters
    ----------
    problem : CREProblem
    values : array_like, shape (n_par,)
    free : array_like of int, shape (n_free,)
        Indices of the free parameters.
    """
    from .system import _refined_solve

    m = problem.model
    v = m.parse(values)
    free = np.asarray(free, dtype=np.int64)
    th = m.theta(v)
    K, M = m.stiffness(v), m.mass(v)
    Kp = [m.stiffness_derivative(int(p), theta=th) for p in free]
    Mp = [m.mass_derivative(int(p), theta=th) for p in free]
    s = problem.settings
    g, c = s.gamma, s.c
    a = g / (1 - g)
    cg = c / g
    Pi = problem.Pi
    n = K.shape[0]
    parts = []
    for j in range(problem.data.n_modes):
        w2 = float(problem.data.omega[j]) ** 2
        G = problem.G[j]
        ut = problem.ut_normalised[:, j]
        Z = (K - w2 * M).tocsr()
        B = (K + a * w2 * M).tocsr()
        P = (Pi.T @ sp.csr_matrix(G) @ Pi).tocsr()
        f = Pi.T @ (G @ ut)
        A = sp.bmat([[-B, Z], [Z, cg * P]], format="csr")
        sc = symmetric_scaling(A)
        As = (sp.diags(sc) @ A @ sp.diags(sc)).tocsr()
        fac = factorize(As, symmetric=True, positive=False, solver=s.solver)
        x = _refined_solve(fac, As, sc, np.concatenate([np.zeros(n, dtype=f.dtype), cg * f]))
        X1, U = x[:n], x[n:]
        KpX1 = np.column_stack([k @ X1 for k in Kp])
        MpX1 = np.column_stack([mm @ X1 for mm in Mp])
        KpU = np.column_stack([k @ U for k in Kp])
        MpU = np.column_stack([mm @ U for mm in Mp])
        r1 = KpX1 + a * w2 * MpX1 - KpU + w2 * MpU      # -(dA/dk_p x), first block: B_p X1 - Z_p U
        r2 = -(KpX1 - w2 * MpX1)                         # second block: -Z_p X1
        dx = _refined_solve(fac, As, sc[:, None], np.concatenate([r1, r2]))
        dX1, dU = dx[:n], dx[n:]
        del fac
        parts.append(mode_terms(
            z=float(problem.data.weights[j]), w2=w2, gamma=g, c=c, X1=X1, U=U, res=Pi @ U - ut, dX1=dX1, dU=dU,
            KX1=K @ X1, MX1=M @ X1, KU=K @ U, MU=M @ U, KpX1=KpX1, MpX1=MpX1, KpU=KpU, MpU=MpU,
            KdX1=K @ dX1, MdX1=M @ dX1, Pi_dU=Pi @ dU, G=G, fk=m.matrices["K"].forms(X1[:, None], X1[:, None])[:, 0],
            fm=m.matrices["M"].forms(X1[:, None], X1[:, None])[:, 0], dth_k=th.dk[:, free], dth_m=th.dm[:, free], th_k=th.k, th_m=th.m))
    return combine(parts, problem.data.weights)
