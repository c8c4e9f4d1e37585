"""The modal Schur back-end of the reduced CRE problem (:mod:`recalage.reduction.problem`).

The reduced pencil is diagonalised once for all modes (M Phi = (K + s M) Phi diag(mu)); each
measured mode's block system then reduces to one r x r Cholesky factorisation of its Schur
complement, shared by the fields, the adjoint and the Gauss-Newton sensitivities. The derivation
is in the docstring of :mod:`recalage.reduction.problem`.
"""

from __future__ import annotations

import logging

import numpy as np
import scipy.linalg as sla

log = logging.getLogger(__name__)

#: relative block residual of the modal Schur fields above which one step of iterative refinement
#: (on the block system, r^2 work per mode) is made, for the fields and the adjoint
REFINE_ABOVE = 1e-13


class ModalSchur:
    """The block systems of all modes in the modal basis of the reduced pencil.

    Parameters
    ----------
    K, M : ndarray, shape (r, r)
        Reduced stiffness and mass.
    norms : _Norms
        The problem's frozen measurement norms (``W`` square-root factors per group, ``scale``,
        ``group``, ``F``).
    w2 : ndarray, shape (N,)
        Squared measured circular frequencies [rad^2/s^2].
    gamma, c : float
        The CRE's split and data weight (:class:`~recalage.cre.CRESettings`).

    Raises
    ------
    numpy.linalg.LinAlgError
        Where the modal form does not apply (a norm not symmetric positive semi-definite,
        K + s M not positive definite, B not positive definite, a Schur complement not
        positive definite).
    """

    def __init__(self, K, M, norms, w2, gamma: float, c: float):
        if norms.W is None:
            raise np.linalg.LinAlgError("a measurement norm is not symmetric positive semi-definite")
        self.K, self.M, self.norms, self.w2 = K, M, norms, w2
        self.a = gamma / (1 - gamma)
        self.cg = c / gamma
        kd, md = float(np.abs(np.diag(K)).max()), float(np.abs(np.diag(M)).max())
        shift = 1e-6 * kd / md if md > 0 else 0.0
        mu, self.Phi = sla.eigh(M, K + shift * M, driver="gvd", check_finite=False)
        kappa = 1.0 - shift * mu
        self.z = kappa[:, None] - w2[None, :] * mu[:, None]                # (r, N)
        self.b = kappa[:, None] + self.a * w2[None, :] * mu[:, None]
        if not np.all(self.b > 1e-12 * np.abs(self.b).max()):
            raise np.linalg.LinAlgError("B = K + gamma/(1-gamma) w^2 M is not positive definite")
        self.zb = self.z / self.b
        Q = [y.T @ y for y in (wg @ self.Phi for wg in norms.W)]
        self.facs = []
        for j in range(len(w2)):
            S = (self.cg * norms.scale[j]) * Q[norms.group[j]]
            S.flat[::S.shape[0] + 1] += self.z[:, j] * self.zb[:, j]
            self.facs.append(sla.cho_factor(S, overwrite_a=True, check_finite=False))   # LinAlgError if not PD

    def schur(self, rho2):
        """Solve each mode's Schur system for the columns of ``rho2`` (r, N), real or complex."""
        y = np.empty_like(rho2)
        for j, fac in enumerate(self.facs):
            if np.iscomplexobj(rho2):
                t = sla.cho_solve(fac, np.column_stack([rho2[:, j].real, rho2[:, j].imag]), check_finite=False)
                y[:, j] = t[:, 0] + 1j * t[:, 1]
            else:
                y[:, j] = sla.cho_solve(fac, rho2[:, j], check_finite=False)
        return y

    def apply_P(self, x):
        """P_j x_j for every mode j (the measurement norms in reduced coordinates)."""
        nm = self.norms
        out = np.zeros_like(x)
        for gi, wg in enumerate(nm.W):
            idx = np.nonzero(nm.group == gi)[0]
            out[:, idx] = wg.T @ ((wg @ x[:, idx]) * nm.scale[idx])
        return out

    def residual(self, rhs2, x1, x2, Kx1, Mx1, Kx2, Mx2):
        """The two block rows' residuals of (x1, x2) for the right-hand side (0, rhs2)."""
        w2, a = self.w2, self.a
        r1 = (Kx1 + a * w2 * Mx1) - (Kx2 - w2 * Mx2)
        r2 = rhs2 - (Kx1 - w2 * Mx1) - self.cg * self.apply_P(x2)
        return r1, r2

    def correct(self, x1, x2, r1, r2):
        """One step of iterative refinement of (x1, x2) from its residuals."""
        Phi = self.Phi
        rho1 = Phi.T @ r1
        y = self.schur(Phi.T @ r2 + self.zb * rho1)
        return x1 + Phi @ ((self.z * y - rho1) / self.b), x2 + Phi @ y

    def first(self, rhs2):
        """(x1, x2) of the block systems with right-hand sides (0, rhs2), without refinement."""
        y = self.schur(self.Phi.T @ rhs2)
        return self.Phi @ (self.zb * y), self.Phi @ y

    def block_solve(self, j, r1, r2):
        """Mode j's block system for right-hand sides (r, k), no refinement: sensitivities."""
        Phi, z, b = self.Phi, self.z, self.b
        rho1 = Phi.T @ r1
        y = sla.cho_solve(self.facs[j], Phi.T @ r2 + self.zb[:, j:j + 1] * rho1, check_finite=False)
        return Phi @ ((z[:, j:j + 1] * y - rho1) / b[:, j:j + 1]), Phi @ y


def solve_modal(K, M, norms, w2, gamma: float, c: float):
    """The fields of every mode by the modal Schur form, refined once when the residual is above round-off.

    Returns
    -------
    X1, U : ndarray, shape (r, N)
        X1 = U - V and U.
    products : dict or None
        {"K": (K X1, K U), "M": (M X1, M U)} (None when the fields were refined).
    adjoint_solve : callable
        ``HU -> (l1, l2)``, with attribute ``block_solve(j, r1, r2)`` (the Gauss-Newton Jacobian,
        :mod:`recalage.reduction.gauss_newton`).

    Raises
    ------
    numpy.linalg.LinAlgError
        Where the modal form does not apply (:class:`ModalSchur`).
    """
    ms = ModalSchur(K, M, norms, w2, gamma, c)
    rhs = ms.cg * norms.F
    X1, U = ms.first(rhs)
    prods = (K @ X1, M @ X1, K @ U, M @ U)
    r1, r2 = ms.residual(rhs, X1, U, *prods)
    scale = np.linalg.norm(rhs, axis=0) + np.linalg.norm(prods[2], axis=0) + np.linalg.norm(prods[0], axis=0)
    eta = float(np.max((np.linalg.norm(r1, axis=0) + np.linalg.norm(r2, axis=0)) / scale))
    refine = eta > REFINE_ABOVE
    log.debug("modal Schur path: block residual %.1e%s", eta, " (refined)" if refine else "")
    if refine:
        X1, U = ms.correct(X1, U, r1, r2)
        prods = None

    def adjoint_solve(HU):
        l1, l2 = ms.first(HU)
        if refine:
            l1, l2 = ms.correct(l1, l2, *ms.residual(HU, l1, l2, K @ l1, M @ l1, K @ l2, M @ l2))
        return l1, l2

    adjoint_solve.block_solve = ms.block_solve
    products = None if prods is None else {"K": (prods[0], prods[2]), "M": (prods[1], prods[3])}
    return X1, U, products, adjoint_solve
