"""The forced-vibration CRE cost as a sum of squares, its exact Jacobian and the Gauss-Newton matrix.

J(k) = sum_j z_j e_j^2 / D_j^2 over the (line, excitation) cases j (:mod:`recalage.cre.forced`),
with e^2 = 1/2 lambda^H H lambda + c/2 |Pi U - Ut|_G^2 + c_F/2 |f - f~|_GF^2 and
H = sum_A h_A A over the affine matrices A in {K, M, C, D} (h_K = 1/a_K, h_M = w^2/a_M,
h_C = w/a_C, h_D = 1/a_C at the line's w), is a sum of squares of weighted field residuals:

    r_Aq = s_j sqrt(h_A/2) sqrt(theta_q) L_q^T lambda        (every piece q of every matrix A)
    r_d  = s_j sqrt(c/2) G^(1/2) (Pi U - Ut)                  (data)
    r_f  = s_j sqrt(c_F/2) G_F^(1/2) (f - f~)                 (force)

with s_j = sqrt(z_j) / D_j (L_q L_q^T = A_q; the square roots are never formed). The field
sensitivities d(lambda, U, f)/dk_p = -S^-1 (dS/dk_p) (lambda, U, f) of the Hermitian line system
S (the same factorisation as the fields, one block solve with n_free x n_exc right-hand sides),
dS/dk_p = [[-H_p, Z_p, 0], [Z_p^H, 0, 0], [0, 0, 0]], H_p = sum_A h_A dA/dk_p and
Z_p = sum_A z_A dA/dk_p, give, with ratio_p = dD_j/dk_p / D_j and Y_p = dlambda_p - ratio_p lambda,

    (J_r^H J_r)_pp' = s^2 sum_A h_A/2 [ sum_q dtheta_qp dtheta_qp' f_q / (4 theta_q)
                                         + Re(lambda^H A_p Y_p' + lambda^H A_p' Y_p) / 2 + Re(Y_p^H A Y_p') ]
                      + s^2 c/2 Re(drho_p^H G drho_p') + s^2 c_F/2 Re(dphi_p^H G_F dphi_p')
    drho_p = Pi dU_p - ratio_p (Pi U - Ut),   dphi_p = df_p - ratio_p (f - f~),
    f_q = lambda^H A_q lambda,

and J_r^H r = dJ/dk / 2 (tested equal to the adjoint gradient of :meth:`ForcedCREProblem.cost`).
The same formula as the modal one (:mod:`recalage.cre.gauss_newton`), with complex fields, every
damping family and the force term; one code for the full-order and the reduced (dense) problem.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .forced import ForcedLine, family_coefficients, forced_system, line_operator
from .gauss_newton import GaussNewtonTerms


def _re(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Re(a^H b) over the first axis: (r, p) x (r, q) -> (p, q); (r,) x (r, q) -> (q,)."""
    return np.real(np.tensordot(a.conj(), b, axes=(0, 0)))


def _derivative(A, column: np.ndarray, dense: bool):
    """dA/dk_p = sum_q (d theta_q / dk_p) A_q, dense for a reduced model, CSR otherwise."""
    return A.dense(column) if dense else A.assemble(column)


def forced_gauss_newton(problem, values, free) -> GaussNewtonTerms:
    """J, its exact gradient and the Gauss-Newton matrix 2 Re(J_r^H J_r) of a
    :class:`~recalage.cre.forced.ForcedCREProblem` (full order or on a reduced model) over the
    parameters ``free``.

    Parameters
    ----------
    problem : ForcedCREProblem
    values : array_like, shape (n_par,)
    free : array_like of int, shape (n_free,)
        Indices of the free parameters.

    Returns
    -------
    GaussNewtonTerms
        ``gradient`` (n_free,) and ``gauss_newton`` (n_free, n_free) in the parameters' own units;
        ``e2``, ``D2``, ``xi2`` per case (N,).
    """
    m = problem.model
    v = m.parse(values)
    free = np.asarray(free, dtype=np.int64)
    theta = m.theta(v)
    system = forced_system(problem, theta)
    ops = m.matrices
    dense = all(hasattr(A, "dense") for A in ops.values())
    nf = free.size
    # dA/dk_p of every family, for the free parameters (zero columns skipped)
    deriv = {name: [(_derivative(A, theta.jacobians[name][:, p], dense) if np.any(theta.jacobians[name][:, p])
                     else None) for p in free] for name, A in ops.items()}
    Pi, PiF, GF = system.Pi, system.PiF, system.GF
    n, ne = Pi.shape[1], PiF.shape[0]
    c, cF = system.c, system.cF
    ut = problem.data.displacement_frf()
    ft = np.eye(ne, dtype=complex)
    z_case = problem.weights
    e2s, D2s, xi2s = [], [], []
    half_grad = np.zeros(nf)
    JtJ = np.zeros((nf, nf))
    for k in range(problem.data.n_freq):
        w = float(problem.data.omega[k])
        line = ForcedLine(w, problem.G_lines[k], ut[:, :, k], ft)
        op = line_operator(system, line)
        rhs = np.zeros((2 * n + ne, ne), dtype=complex)
        rhs[n:2 * n] = c * (Pi.T @ (line.G @ line.ut))
        rhs[2 * n:] = cF * (GF @ line.ft)
        x = op.solve(rhs)
        lam, U, f = x[:n], x[n:2 * n], x[2 * n:]
        coef = {name: family_coefficients(name, w, system.aK, system.aM, system.aC) for name in ops}
        # products with dA/dk_p (per family) and the right-hand sides of the sensitivities
        ApL = {name: np.zeros((n, nf, ne), dtype=complex) for name in ops}
        ApU = {name: np.zeros((n, nf, ne), dtype=complex) for name in ops}
        srhs = np.zeros((2 * n + ne, nf, ne), dtype=complex)
        for name in ops:
            h, zc, _ = coef[name]
            for a, Ap in enumerate(deriv[name]):
                if Ap is None:
                    continue
                ApL[name][:, a] = Ap @ lam
                ApU[name][:, a] = Ap @ U
                srhs[:n, a] += h * ApL[name][:, a] - zc * ApU[name][:, a]
                srhs[n:2 * n, a] -= np.conj(zc) * ApL[name][:, a]
        dx = op.solve(srhs.reshape(2 * n + ne, nf * ne)).reshape(2 * n + ne, nf, ne)
        dlam, dU, df = dx[:n], dx[n:2 * n], dx[2 * n:]
        Gl = line.G
        for e in range(ne):
            j = k * ne + e
            le, ue = lam[:, e], U[:, e]
            res = Pi @ ue - line.ut[:, e]
            resf = f[:, e] - line.ft[:, e]
            Gres, GFres = Gl @ res, GF @ resf
            data = float(np.real(np.vdot(res, Gres)))
            fdata = float(np.real(np.vdot(resf, GFres)))
            xi2 = 0.0
            D2 = 0.0
            dD2 = np.zeros(nf)
            AL, AU, AdU = {}, {}, {}
            for name, A in ops.items():
                h, _, nu = coef[name]
                Am = system.matrices[name]
                AL[name], AU[name] = Am @ le, Am @ ue
                xi2 += h / 2 * float(np.real(np.vdot(le, AL[name])))
                D2 += nu * float(np.real(np.vdot(ue, AU[name])))
                dD2 += nu * (_re(ue, ApU[name][:, :, e]) + 2 * _re(AU[name], dU[:, :, e]))
            e2 = xi2 + c / 2 * data + cF / 2 * fdata
            s2 = float(z_case[j]) / D2
            ratio = dD2 / (2 * D2)
            Y = dlam[:, :, e] - le[:, None] * ratio[None, :]
            drho = Pi @ dU[:, :, e] - res[:, None] * ratio[None, :]
            dphi = df[:, :, e] - resf[:, None] * ratio[None, :]
            hg = s2 * c / 2 * _re(Gres, drho) + s2 * cF / 2 * _re(GFres, dphi)
            JJ = s2 * c / 2 * _re(drho, Gl @ drho) + s2 * cF / 2 * _re(dphi, GF @ dphi)
            for name, A in ops.items():
                h = coef[name][0]
                Am = system.matrices[name]
                aA = s2 * h / 2
                th = theta.coefficients[name]
                dth = theta.jacobians[name][:, free]
                AY = Am @ Y
                hg = hg + aA * (0.5 * _re(le, ApL[name][:, :, e]) + _re(AL[name], Y))
                fq = A.forms(le[:, None], le[:, None])[:, 0]
                with np.errstate(divide="ignore", invalid="ignore"):
                    wq = np.where(th > 0, fq / (4 * th), 0.0)
                cc = _re(ApL[name][:, :, e], Y)   # (p, p'): Re(lambda^H A_p Y_p')
                JJ = JJ + aA * ((dth * wq[:, None]).T @ dth + 0.5 * (cc + cc.T) + _re(Y, AY))
            half_grad += hg
            JtJ += 0.5 * (JJ + JJ.T)
            e2s.append(e2)
            D2s.append(D2)
            xi2s.append(xi2)
    e2a, D2a, xi2a = np.array(e2s), np.array(D2s), np.array(xi2s)
    J = float(z_case @ (e2a / D2a))
    xi_T = float(100 * np.sqrt(max(float(z_case @ (xi2a / D2a)), 0.0)))
    return GaussNewtonTerms(J, 2 * half_grad, 2 * JtJ, xi_T, e2a, D2a, xi2a)
