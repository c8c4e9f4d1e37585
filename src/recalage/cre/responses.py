"""Linear responses of the CRE fields to the measured shapes (one factorisation per mode).

At fixed parameters the fields of mode j solve a linear system whose right-hand side is linear
in the measured shape Ut_j (docs/method.md section 1):

    [ -B      Z          ] [ U - V ]   [       0      ]
    [  Z   (c/gamma) P   ] [   U   ] = [ (c/gamma) f  ],   f = Pi^T G Ut,

so every field (and the adjoint field of the gradient of D^2) is a linear map of Ut. This module
factorises the system of each mode once and solves it for the data and for a set of directions
E (m x q) in shape space: the columns of the noise's square root, eps = E zeta, zeta ~ N(0, I_q).
The noise floor (``recalage.cre.noise``) and the sensitivity of the gradient of J to the data
(``recalage.updating.uncertainty``) are quadratic and bilinear forms of these fields.

It works for a full :class:`~recalage.cre.CREProblem` (sparse factorisation) and for a reduced
one (the reduced model's pieces are small dense matrices: dense LAPACK through the same call).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..fe.linalg import factorize, symmetric_scaling


@dataclass(frozen=True)
class ModeResponse:
    """Fields of one mode for the data (column 0) and for q directions (columns 1..q).

    Attributes
    ----------
    X1, U : ndarray, shape (n, 1 + q)
        U - V and U.
    l1, l2 : ndarray, shape (n, 1 + q) or None
        The adjoint field of D^2 (A lambda = (0, H U)), when asked.
    residual : ndarray, shape (m, 1 + q)
        Pi U - Ut for the data; Pi U_E - E for the directions.
    B_X1 : ndarray, shape (n, 1 + q)
        B (U - V), B = K + gamma/(1-gamma) w^2 M.
    HU : ndarray, shape (n, 1 + q)
        gamma K U + (1 - gamma) w^2 M U.
    """

    X1: np.ndarray
    U: np.ndarray
    l1: np.ndarray | None
    l2: np.ndarray | None
    residual: np.ndarray
    B_X1: np.ndarray
    HU: np.ndarray


def _as_matrix(a):
    return a if sp.issparse(a) else sp.csr_matrix(np.asarray(a))


def _refined(fac, As, s, b, steps: int = 3):
    """Solve (S A S) y = S b for a block of right-hand sides, with iterative refinement."""
    bs = s[:, None] * b
    y = fac.solve(bs)
    y = y.reshape(bs.shape)
    r = bs - As @ y
    rn = np.linalg.norm(r)
    ref = np.linalg.norm(bs)
    for _ in range(steps):
        if rn <= 1e-15 * ref:
            break
        y2 = y + fac.solve(r).reshape(bs.shape)
        r2 = bs - As @ y2
        rn2 = np.linalg.norm(r2)
        if rn2 >= rn:
            break
        y, r, rn = y2, r2, rn2
    return s[:, None] * y


def mode_responses(problem, values, directions: list[np.ndarray], *, adjoint: bool = False) -> list[ModeResponse]:
    """Fields of every mode for its data and for the given directions in shape space.

    Parameters
    ----------
    problem : CREProblem
        Full or reduced; its frozen norms G_j, observation Pi and settings are used.
    values : array_like, shape (n_par,)
        Parameter values.
    directions : list of ndarray, shape (m, q_j) per mode
        Perturbations of the displacement shape of each mode (real or complex).
    adjoint : bool
        Also solve the adjoint systems A lambda = (0, H U) (for the gradient's sensitivity).

    Returns
    -------
    list of ModeResponse, one per mode
    """
    model = problem.model
    v = model.parse(values)
    K = _as_matrix(model.stiffness(v))
    M = _as_matrix(model.mass(v))
    Pi = problem.Pi
    s = problem.settings
    g, c = s.gamma, s.c
    a = g / (1 - g)
    cg = c / g
    n = K.shape[0]
    out = []
    for j in range(problem.data.n_modes):
        w2 = float(problem.data.omega[j]) ** 2
        G = problem.G[j]
        Z = (K - w2 * M).tocsr()
        B = (K + a * w2 * M).tocsr()
        P = (Pi.T @ sp.csr_matrix(G) @ Pi).tocsr()
        A = sp.bmat([[-B, Z], [Z, cg * P]], format="csr")
        sc = symmetric_scaling(A)
        As = (sp.diags(sc) @ A @ sp.diags(sc)).tocsr()
        dense = n <= 3000 and A.nnz > 0.2 * A.shape[0] ** 2
        fac = factorize(As.toarray() if dense else As, symmetric=True, positive=False,
                        solver="dense" if dense else s.solver)
        ut = problem.ut[:, j]
        E = np.asarray(directions[j])
        data = np.column_stack([ut, E])                     # (m, 1 + q)
        dtype = np.result_type(data, float)
        rhs = np.zeros((2 * n, data.shape[1]), dtype=dtype)
        rhs[n:] = cg * (Pi.T @ (G @ data))
        x = _solve(fac, As, sc, rhs)
        X1, U = x[:n], x[n:]
        HU = g * (K @ U) + (1 - g) * w2 * (M @ U)
        l1 = l2 = None
        if adjoint:
            rhs2 = np.zeros((2 * n, data.shape[1]), dtype=np.result_type(HU, float))
            rhs2[n:] = HU
            lam = _solve(fac, As, sc, rhs2)
            l1, l2 = lam[:n], lam[n:]
        out.append(ModeResponse(X1, U, l1, l2, Pi @ U - data, B @ X1, HU))
    return out


def _solve(fac, As, sc, rhs):
    """Real and imaginary parts solved separately (the factorisations are real)."""
    if np.iscomplexobj(rhs):
        return _refined(fac, As, sc, rhs.real) + 1j * _refined(fac, As, sc, rhs.imag)
    return _refined(fac, As, sc, rhs)
