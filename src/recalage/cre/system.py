"""The per-mode CRE problem: admissible fields (U, V, W) for one measured mode.

Symmetric form of the paper's system (21)-(24) (docs/method.md section 1), x = (U - V, U):

    [ -B      Z          ] [ U - V ]   [       0      ]
    [  Z   (c/gamma) P   ] [   U   ] = [ (c/gamma) f  ]

with Z = K - w^2 M, B = K + gamma/(1-gamma) w^2 M, P = Pi^T G Pi, f = Pi^T G Ut. It is scaled
symmetrically before factorising (K and c G differ by many orders of magnitude).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..fe.linalg import factorize, symmetric_scaling


@dataclass(frozen=True)
class ModeSolution:
    """Fields and energies of one measured mode (unnormalised: divide by D2 for relative values).

    Attributes
    ----------
    U, V, W : ndarray, shape (n,)
        Kinematic, stress-defining and inertia-defining displacement fields.
    xi2, e2, D2 : float
        CRE, modified CRE (with c/2 on the data term), normaliser (eq. 10).
    residual : ndarray, shape (m,)
        Pi U - Ut at the sensors.
    sensor : ndarray, shape (m,)
        G_ss |residual_s|^2.
    piece_k, piece_m : ndarray, shape (n_k_pieces,), (n_m_pieces,)
        theta_q-weighted CRE of every stiffness and mass piece; they add up to xi2.
    element : ndarray, shape (n_elem,) or (0,)
        CRE of every element (when requested and the model has element matrices).
    grad_e2, grad_D2 : ndarray, shape (n_par,) or (0,)
        Exact parameter derivatives of e2 and D2 (when requested).
    """

    U: np.ndarray
    V: np.ndarray
    W: np.ndarray
    xi2: float
    e2: float
    D2: float
    residual: np.ndarray
    sensor: np.ndarray
    piece_k: np.ndarray
    piece_m: np.ndarray
    element: np.ndarray
    grad_e2: np.ndarray
    grad_D2: np.ndarray


def _forms(pieces, a_list, b_list):
    """Re(a^H A_q b) for each piece q and each (a, b) pair; shape (n_pieces, n_pairs)."""
    out = np.zeros((len(pieces), len(a_list)))
    bs = np.column_stack(b_list)
    for q, p in enumerate(pieces):
        Ab = p.matrix @ bs
        for i, a in enumerate(a_list):
            out[q, i] = np.real(np.vdot(a, Ab[:, i]))
    return out


def solve_mode(model, theta, K, M, Pi, G, ut, omega: float, c: float, gamma: float, *, form: str = "saddle",
               solver: str = "auto", gradient: bool = False, elements: bool = False) -> ModeSolution:
    """Solve the CRE problem of one measured mode.

    Parameters
    ----------
    model : Model
        Gives the affine pieces (local contributions and gradients).
    theta : ThetaValues
        Piece coefficients at the current parameters.
    K, M : csr_matrix, shape (n, n)
        Stiffness and mass at the current parameters.
    Pi : csr_matrix, shape (m, n)
        Observation matrix.
    G : ndarray, shape (m, m)
        Measurement norm of this mode.
    ut : ndarray, shape (m,)
        Measured shape (displacement units), real or complex.
    omega : float
        Measured circular frequency [rad/s].
    c, gamma : float
        Data weight r/(1-r) and the strain/kinetic split.
    form : {"saddle", "schur"}
    gradient : bool
        Also compute d e2/dk and d D2/dk (envelope theorem + one adjoint solve).
    elements : bool
        Also compute per-element CRE.
    """
    n = K.shape[0]
    w2 = omega**2
    a = gamma / (1 - gamma)
    Z = (K - w2 * M).tocsr()
    B = (K + a * w2 * M).tocsr()
    P = (Pi.T @ sp.csr_matrix(G) @ Pi).tocsr()
    f = Pi.T @ (G @ ut)
    cg = c / gamma
    fac = None
    if form == "saddle" or gradient:
        A = sp.bmat([[-B, Z], [Z, cg * P]], format="csr")
        s = symmetric_scaling(A)
        As = sp.diags(s) @ A @ sp.diags(s)
        fac = factorize(As.tocsr(), symmetric=True, positive=False, solver=solver)
        rhs = np.concatenate([np.zeros(n, dtype=f.dtype), cg * f])
        x = _refined_solve(fac, As, s, rhs)
        X1, U = x[:n], x[n:]
    if form == "schur":
        U, X1 = _solve_schur(Z, B, P, f, cg, solver)
    V = U - X1
    W = U + a * X1
    d = Pi @ U - ut
    Gd = G @ d
    sensor = np.real(np.diag(G)) * np.abs(d) ** 2
    data = float(np.real(np.vdot(d, Gd)))
    # local contributions: gamma/2 X1^H K_q X1 and (1-gamma)/2 w^2 (U-W)^H M_q (U-W)
    UW = U - W
    if gradient:
        HU = gamma * (K @ U) + (1 - gamma) * w2 * (M @ U)
        g = np.concatenate([np.zeros(n, dtype=HU.dtype), HU])
        lam = _refined_solve(fac, As, s, g)
        l1, l2 = lam[:n], lam[n:]
        fk = _forms(model.k_pieces, [X1, U, V, l1, l1, l2], [X1, U, V, X1, U, X1])
        fm = _forms(model.m_pieces, [UW, U, W, l1, l1, l2], [UW, U, W, X1, U, X1])
    else:
        fk = _forms(model.k_pieces, [X1], [X1])
        fm = _forms(model.m_pieces, [UW], [UW])
    piece_k = gamma / 2 * theta.k * fk[:, 0]
    piece_m = (1 - gamma) / 2 * w2 * theta.m * fm[:, 0]
    xi2 = float(piece_k.sum() + piece_m.sum())
    e2 = xi2 + c / 2 * data
    D2 = float(np.real(gamma / 2 * np.vdot(U, K @ U) + (1 - gamma) / 2 * w2 * np.vdot(U, M @ U)))
    element = np.zeros(0)
    if elements and model.elements is not None:
        element = gamma / 2 * model.element_energies(X1, theta.k, "K") + \
            (1 - gamma) / 2 * w2 * model.element_energies(UW, theta.m, "M")
    grad_e2 = grad_D2 = np.zeros(0)
    if gradient:
        # envelope theorem: d e2/dp = g/2 (U'K_pU - V'K_pV) + (1-g)/2 w^2 (U'M_pU - W'M_pW)
        ek = gamma / 2 * (fk[:, 1] - fk[:, 2])
        em = (1 - gamma) / 2 * w2 * (fm[:, 1] - fm[:, 2])
        grad_e2 = theta.dk.T @ ek + theta.dm.T @ em
        # dD2/dp = 1/2 U'H_pU - Re(lam' A_p x), A_p = [[-B_p, Z_p], [Z_p, 0]]
        adj_k = -fk[:, 3] + fk[:, 4] + fk[:, 5]
        adj_m = -a * w2 * fm[:, 3] - w2 * fm[:, 4] - w2 * fm[:, 5]
        dk = gamma / 2 * fk[:, 1] - adj_k
        dm = (1 - gamma) / 2 * w2 * fm[:, 1] - adj_m
        grad_D2 = theta.dk.T @ dk + theta.dm.T @ dm
    return ModeSolution(U, V, W, xi2, float(e2), D2, d, sensor, piece_k, piece_m, element, grad_e2, grad_D2)


def _refined_solve(fac, As, s, b, steps: int = 3):
    """Solve A x = b with the factorised scaled matrix As = S A S, plus iterative refinement.

    Refinement recovers the accuracy that pivot perturbation (PARDISO) or the conditioning of the
    saddle system costs; it stops once the residual no longer decreases.
    """
    bs = s * b
    y = fac.solve(bs)
    r = bs - As @ y
    rn = np.linalg.norm(r)
    for _ in range(steps):
        if rn <= 1e-15 * np.linalg.norm(bs):
            break
        y2 = y + fac.solve(r)
        r2 = bs - As @ y2
        rn2 = np.linalg.norm(r2)
        if rn2 >= rn:
            break
        y, r, rn = y2, r2, rn2
    return s * y


def _solve_schur(Z, B, P, f, cg, solver):
    """(Z B^-1 Z + (c/gamma) P) U = (c/gamma) f, then U - V = B^-1 Z U."""
    n = Z.shape[0]
    facB = factorize(B, symmetric=True, positive=True, solver=solver)
    if n <= 3000:
        BiZ = facB.solve(Z.toarray())
        S = Z.T @ BiZ + cg * P.toarray()
        S = 0.5 * (S + S.T)
        U = np.linalg.solve(S, cg * f)
    else:
        op = spla.LinearOperator((n, n), matvec=lambda u: Z @ facB.solve(Z @ u) + cg * (P @ u),
                                 dtype=np.result_type(f, float))
        U, info = spla.cg(op, cg * f, rtol=1e-12, maxiter=20 * n)
        if info != 0:
            raise RuntimeError(f"Schur-form CG did not converge (info={info})")
    X1 = facB.solve(Z @ U)
    return U, X1
