"""Vectors of a reduced basis for the CRE fields and their orthonormalisation (docs/method.md, section 4).

The exact CRE optimum satisfies U - V in span{Z^-1 Pi^T} and U in span{Z^-1 B Z^-1 Pi^T}: besides
the low eigenmodes, the static responses to unit loads at the sensors (K^-1 Pi^T) are the natural
basis vectors; K^-1 M K^-1 Pi^T and the responses to the affine pieces K^-1 K_q Phi enrich it.
"""

from __future__ import annotations

import logging
from typing import Sequence

import numpy as np
import scipy.sparse as sp

from ..errors import InputError, ModelError
from ..fe.eigen import modes
from ..fe.linalg import Factorization, factorize, pardiso_available, single_thread_blas
from ..model.model import Model

log = logging.getLogger(__name__)

ENRICHMENTS = ("sensors", "mass", "parameters")


def positive_shift(K: sp.spmatrix, M: sp.spmatrix) -> float:
    """A small shift s making ``K + s M`` positive definite for a free-free model [rad^2/s^2]."""
    kd = float(np.abs(K.diagonal()).max())
    md = float(np.abs(M.diagonal()).max())
    return 1e-6 * kd / md if md > 0 else 0.0


def sparse_solver(solver: str, n: int) -> str:
    """The factorisation used for the full-order SPD solves of the reduction: PARDISO when it is
    installed and the matrix is not small (shell stiffnesses fill badly under SuperLU's ordering)."""
    if solver == "auto" and n > 1200 and pardiso_available():
        return "pardiso"
    return solver


def shifted_stiffness(K: sp.spmatrix, M: sp.spmatrix, solver: str = "auto") -> tuple[Factorization, sp.csr_matrix]:
    """Factorisation of ``A = K + s M`` (SPD) and A itself, shape (n, n)."""
    A = (K + positive_shift(K, M) * M).tocsr()
    name = sparse_solver(solver, A.shape[0])
    try:
        return factorize(A, symmetric=True, positive=True, solver=name), A
    except ModelError:  # nearly singular (parameters far out): the indefinite factorisation copes
        log.warning("K + s M is not numerically positive definite; using an indefinite factorisation")
        return factorize(A, symmetric=True, positive=False, solver=name), A


def orthonormalize(X: np.ndarray, A: sp.spmatrix, *, tol: float = 1e-10,
                   previous: np.ndarray | None = None) -> np.ndarray:
    """A-orthonormal basis of span(X) (and of ``previous``, kept first), with rank truncation.

    Parameters
    ----------
    X : ndarray, shape (n, k)
        Candidate vectors (any scale).
    A : sparse, shape (n, n)
        Symmetric positive definite inner product (K + s M, or M when it is definite).
    tol : float
        Directions whose Gram eigenvalue is below ``tol`` times the largest (columns scaled to unit
        A-norm first) are dropped: the retained vectors are independent to about sqrt(tol).
    previous : ndarray, shape (n, p), optional
        An A-orthonormal basis to extend: X is first made A-orthogonal to it (twice, classical
        Gram-Schmidt), so the old directions are kept exactly.

    Returns
    -------
    ndarray, shape (n, r)
        V with V^T A V = I (to round-off), r <= k (+ p).
    """
    X = np.asarray(X, dtype=float)
    if X.ndim != 2:
        raise InputError(f"array 'X' must be 2-D (n, k), got shape {X.shape}")
    # each sparse product A @ X (n x k, single-threaded) is reused where the same X is multiplied
    # again: 4 products with ``previous``, 2 without
    AX = A @ X
    if previous is not None and previous.size:
        before = np.sqrt(np.clip(np.einsum("ij,ij->j", X, AX), 0, None))
        for i in range(2):
            X = X - previous @ (previous.T @ AX)
            AX = A @ X
    norms = np.sqrt(np.clip(np.einsum("ij,ij->j", X, AX), 0, None))
    ref = norms.max() if norms.size else 0.0
    keep = norms > 1e-13 * max(ref, 1e-300)
    if previous is not None and previous.size:
        keep &= norms > 1e-7 * before  # already in span(previous) (relative: X may have any scale)
    X = X[:, keep] / norms[keep]
    AX = AX[:, keep] / norms[keep]
    if X.shape[1] == 0:
        return previous if previous is not None else X
    for i in range(2):  # second pass restores orthogonality lost by the Gram route
        if i:
            AX = A @ X
        S = X.T @ AX
        S = 0.5 * (S + S.T)
        with single_thread_blas():  # k x k dense: threads only cost
            lam, Q = np.linalg.eigh(S)
        big = lam > tol * lam.max()
        X = X @ (Q[:, big] / np.sqrt(lam[big]))
        tol = 1e-14
    X = X[:, ::-1]  # strongest directions first
    if previous is not None:
        X = np.column_stack([previous, X])
    return X


def pod_extend(X: np.ndarray, A: sp.spmatrix, previous: np.ndarray, *, eps: float,
               tol: float = 1e-10) -> tuple[np.ndarray, np.ndarray]:
    """POD (proper orthogonal decomposition) of the snapshots ``X`` beyond span(``previous``).

    Each column of X is a snapshot, scaled to unit A-norm; its part A-orthogonal to ``previous``
    is decomposed, Y = sum_k sigma_k u_k q_k^T (the A-orthonormal u_k from the eigenpairs of the
    Gram matrix Y^T A Y = Q diag(sigma^2) Q^T), and the directions with sigma_k > ``eps`` are kept.
    Snapshot i is then represented in [previous, kept] with relative A-norm error
    sqrt(sum_{dropped} sigma_k^2 q_ik^2) <= the largest dropped sigma_k <= eps: a bound on every
    snapshot, not only on their sum.

    Parameters
    ----------
    X : ndarray, shape (n, k)
        Snapshots (any scale).
    A : sparse, shape (n, n)
        SPD inner product of the basis (K + s M).
    previous : ndarray, shape (n, p)
        A-orthonormal basis kept first (exactly).
    eps : float
        Largest relative A-norm error allowed on any snapshot (0 < eps < 1).
    tol : float
        Rank truncation as in :func:`orthonormalize` (relative to the largest sigma^2).

    Returns
    -------
    V : ndarray, shape (n, p + j)
        ``previous`` followed by the j kept directions, strongest first, A-orthonormal.
    sigma : ndarray, shape (k,)
        All singular values of the snapshots' new part, decreasing (to report what was dropped).
    """
    if not 0 < eps < 1:
        raise InputError(f"POD tolerance 'eps' must be in (0, 1), got {eps}")
    X = np.asarray(X, dtype=float)
    if X.ndim != 2:
        raise InputError(f"array 'X' must be 2-D (n, k), got shape {X.shape}")
    norms = np.sqrt(np.clip(np.einsum("ij,ij->j", X, A @ X), 0, None))
    ok = norms > 1e-300
    Y = X[:, ok] / norms[ok]
    for _ in range(2):
        Y = Y - previous @ (previous.T @ (A @ Y))
    if Y.shape[1] == 0:
        return previous, np.zeros(0)
    S = Y.T @ (A @ Y)
    with single_thread_blas():  # k x k dense: threads only cost
        lam, Q = np.linalg.eigh(0.5 * (S + S.T))
    lam, Q = lam[::-1], Q[:, ::-1]
    sigma = np.sqrt(np.clip(lam, 0, None))
    keep = (sigma > eps) & (lam > tol * max(lam[0], 1e-300))
    if not keep.any():
        return previous, sigma
    U = Y @ (Q[:, keep] / sigma[keep])
    # one more pass against round-off (U is already A-orthonormal to about 1e-8 / sigma_min)
    return orthonormalize(U, A, tol=1e-14, previous=previous), sigma


def _static_chunk(A: sp.spmatrix, M: sp.spmatrix, PiT: sp.spmatrix, enrich: tuple, solver: str) -> dict:
    """Worker task of :func:`static_responses`: factorise ``A`` here, solve one block of columns."""
    fac = factorize(A, symmetric=True, positive=True, solver=solver)
    return static_responses(fac, PiT.T.tocsr(), M, enrich)


def static_responses(fac: Factorization, Pi: sp.spmatrix, M: sp.spmatrix,
                     enrich: Sequence[str], *, executor=None, A: sp.spmatrix | None = None,
                     solver: str = "auto", n_chunks: int | None = None) -> dict[str, np.ndarray]:
    """The "sensors" (K^-1 Pi^T) and "mass" (K^-1 M K^-1 Pi^T) families asked for in ``enrich``.

    Parameters
    ----------
    fac : Factorization
        Of K + s M, shape (n, n).
    Pi : sparse, shape (m, n)
    M : sparse, shape (n, n)
    executor : concurrent.futures.Executor, optional
        With ``A``: the sensors are split into ``n_chunks`` blocks (default 2), each solved by a
        task that factorises ``A`` itself (``A`` and ``M`` are shipped once per worker by
        :class:`recalage.compute.DaskExecutor`); the columns are those of the one-process solve.
    A : sparse, shape (n, n), optional
        K + s M (what ``fac`` factorises), for the tasks.
    solver : str
        Factorisation of the tasks.

    Returns
    -------
    dict
        Arrays of shape (n, m), only the families asked for.
    """
    if executor is not None and A is not None and ("sensors" in enrich or "mass" in enrich):
        from ..executors import run_all

        PiT = Pi.T.tocsc()
        k = max(1, min(int(n_chunks or 2), PiT.shape[1]))
        cuts = np.array_split(np.arange(PiT.shape[1]), k)
        parts = run_all(executor, _static_chunk, [(A, M, PiT[:, c], tuple(enrich), solver) for c in cuts])
        return {f: np.column_stack([p[f] for p in parts]) for f in parts[0]}
    out: dict[str, np.ndarray] = {}
    if "sensors" in enrich or "mass" in enrich:
        n = M.shape[0]
        Xs = np.asarray(fac.solve(Pi.T.tocsc())).reshape(n, -1)  # sparse right-hand sides: no dense copy
        if "sensors" in enrich:
            out["sensors"] = Xs
        if "mass" in enrich:
            out["mass"] = np.asarray(fac.solve(M @ Xs)).reshape(n, -1)
    return out


def _solve_chunk(A: sp.spmatrix, B: np.ndarray, solver: str) -> np.ndarray:
    """Worker task of :func:`parameter_responses`: factorise ``A`` (SPD) here and solve ``A X = B``."""
    fac = factorize(A, symmetric=True, positive=True, solver=solver)
    return np.asarray(fac.solve(B)).reshape(A.shape[0], -1)


def parameter_responses(model: Model, fac: Factorization, Phi: np.ndarray, w2: np.ndarray, parameters,
                        *, values=None, executor=None, A: sp.spmatrix | None = None, solver: str = "auto",
                        n_chunks: int | None = None) -> np.ndarray:
    """K^-1 (dK/dk_p) Phi and K^-1 (dM/dk_p) Phi w^2 for the parameter indices ``parameters``.

    Parameters
    ----------
    model : Model
    fac : Factorization
        Of K + s M at ``values``.
    Phi : ndarray, shape (n, k)
        Modes multiplied by the pieces.
    w2 : ndarray, shape (k,)
        Their squared circular frequencies [rad^2/s^2] (non-negative).
    parameters : sequence of int
    executor : concurrent.futures.Executor, optional
        With ``A``: the loads (made here) are split into ``n_chunks`` blocks of columns (default
        2), each solved by a task that factorises ``A`` itself (``A`` shipped once per worker by
        :class:`recalage.compute.DaskExecutor`); the columns agree with the one-process solve to
        round-off (a block of right-hand sides may round differently from another: 1e-15).
    A : sparse, shape (n, n), optional
        K + s M (what ``fac`` factorises), for the tasks.
    solver : str
        Factorisation of the tasks.

    Returns
    -------
    ndarray, shape (n, j)
        j = k per stiffness and per mass dependence of the parameters (0 columns when none).
    """
    th = model.theta(values)
    loads = []
    for p in parameters:
        if np.any(th.dk[:, p] != 0):
            loads.append(model.stiffness_derivative(int(p), theta=th) @ Phi)
        if np.any(th.dm[:, p] != 0):
            loads.append((model.mass_derivative(int(p), theta=th) @ Phi) * w2)
    if not loads:
        return np.zeros((model.n_dof, 0))
    B = np.column_stack(loads)
    if executor is not None and A is not None:
        from ..executors import run_all

        k = max(1, min(int(n_chunks or 2), B.shape[1]))
        cuts = np.array_split(np.arange(B.shape[1]), k)
        parts = run_all(executor, _solve_chunk, [(A, np.ascontiguousarray(B[:, c]), solver) for c in cuts])
        return np.column_stack(parts)
    return np.asarray(fac.solve(B)).reshape(model.n_dof, -1)


def candidate_vectors(model: Model, Pi: sp.spmatrix, *, values=None, n_modes: int = 20,
                      enrich: Sequence[str] = ("sensors",), parameters: Sequence[str] | None = None,
                      n_parameter_modes: int | None = None, solver: str = "auto",
                      factorization: Factorization | None = None, executor=None) -> dict[str, np.ndarray]:
    """The candidate basis vectors by family, each of shape (n, k).

    Parameters
    ----------
    model : Model
        Full-order model.
    Pi : sparse, shape (m, n)
        Observation matrix of the sensors.
    values : array_like or dict, optional
        Parameter values where K and M are taken (default: the model's).
    n_modes : int
        Lowest eigenmodes Phi.
    enrich : sequence of {"sensors", "mass", "parameters"}
        "sensors": K^-1 Pi^T; "mass": K^-1 M K^-1 Pi^T; "parameters": K^-1 (dK/dk_p) Phi and
        K^-1 (dM/dk_p) Phi w^2 for the named parameters (responses to the substructure pieces).
    parameters : sequence of str, optional
        Parameters for the "parameters" family (default: all).
    n_parameter_modes : int, optional
        Modes multiplied by the parameter pieces (default: all ``n_modes``).
    factorization : Factorization, optional
        A factorisation of K + s M at ``values`` to reuse.
    executor : concurrent.futures.Executor, optional
        Runs the static responses to the sensor loads and the parameter responses in blocks
        (:func:`static_responses`, :func:`parameter_responses`).

    Returns
    -------
    dict
        ``{"modes": Phi, "sensors": ..., ...}`` (only the families asked for).
    """
    bad = [e for e in enrich if e not in ENRICHMENTS]
    if bad:
        raise InputError(f"unknown enrichment {bad[0]!r}; expected some of {ENRICHMENTS}")
    K, M = model.stiffness(values), model.mass(values)
    if factorization is not None:
        fac, A = factorization, None
    else:
        fac, A = shifted_stiffness(K, M, solver)
    out: dict[str, np.ndarray] = {}
    # shift-invert around -s with the factorisation of K + s M the static responses use: one
    # factorisation for the whole basis (eigenvalues agree with a separate one to solver tolerance)
    md = modes(K, M, min(n_modes, model.n_dof - 1),
               solver=sparse_solver(solver if solver != "dense" else "auto", model.n_dof),
               sigma=-positive_shift(K, M), factorization=fac)
    out["modes"] = md.shapes
    if executor is not None and A is None:
        A = (K + positive_shift(K, M) * M).tocsr()
    out.update(static_responses(fac, Pi, M, enrich, executor=executor, A=A,
                                solver=sparse_solver(solver if solver != "dense" else "auto", model.n_dof)))
    if "parameters" in enrich:
        idx = np.arange(len(model.parameters)) if parameters is None else model.parameter_index(list(parameters))
        nm = md.shapes.shape[1] if n_parameter_modes is None else min(n_parameter_modes, md.shapes.shape[1])
        X = parameter_responses(model, fac, md.shapes[:, :nm], np.clip(md.omega2[:nm], 0, None), idx,
                                values=values, executor=executor, A=A,
                                solver=sparse_solver(solver if solver != "dense" else "auto", model.n_dof))
        if X.shape[1]:
            out["parameters"] = X
    for k, v in out.items():
        if not np.all(np.isfinite(v)):
            raise ModelError(f"basis family '{k}' has non-finite entries (singular stiffness?)")
    log.info("candidate vectors: %s", {k: v.shape[1] for k, v in out.items()})
    return out
