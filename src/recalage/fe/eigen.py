"""Modal analysis: the first modes of (K, M), mass-normalised."""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..errors import ModelError
from .linalg import factorize, single_thread_blas

log = logging.getLogger(__name__)

DENSE_LIMIT = 600


@dataclass(frozen=True)
class Modes:
    """Eigenmodes of a model.

    Attributes
    ----------
    omega2 : ndarray, shape (n_modes,)
        Eigenvalues [rad^2/s^2], ascending.
    shapes : ndarray, shape (n_dof, n_modes)
        Mass-normalised mode shapes (Phi^T M Phi = I).
    """

    omega2: np.ndarray
    shapes: np.ndarray

    @property
    def frequencies_hz(self) -> np.ndarray:
        """Eigenfrequencies [Hz]; rigid-body modes (tiny negative round-off) give 0."""
        return np.sqrt(np.clip(self.omega2, 0.0, None)) / (2 * np.pi)

    @property
    def n_modes(self) -> int:
        return int(self.omega2.shape[0])


def modes(K, M, n_modes: int, *, shift_hz: float | None = None, solver: str = "auto",
          dense: bool | None = None, tol: float = 0.0, sigma: float | None = None,
          factorization=None) -> Modes:
    """Lowest ``n_modes`` modes of ``K phi = omega^2 M phi``.

    Parameters
    ----------
    K, M : sparse or dense, shape (n, n)
        Symmetric stiffness [N/m] and mass [kg]; M positive semi-definite.
    n_modes : int
    shift_hz : float, optional
        Spectral shift [Hz] of the shift-invert Lanczos. Default: a small negative shift
        ``-(2 pi 0.1 Hz)^2`` so free-free structures (rigid-body modes) factorise.
    solver : {"auto", "pardiso", "superlu"}
        Factorisation of ``K - sigma M``.
    dense : bool, optional
        Force the dense path (default: dense when n <= 600).
    sigma : float, optional
        The shift itself [rad^2/s^2] (instead of ``shift_hz``).
    factorization : Factorization, optional
        A factorisation of ``K - sigma M`` at this ``sigma`` to reuse (sparse path; e.g. the
        K + s M of a reduced basis with ``sigma = -s``), so no second factor is held.

    Returns
    -------
    Modes
    """
    n = K.shape[0]
    if n_modes < 1:
        raise ValueError("n_modes must be at least 1")
    if n_modes > n:
        raise ModelError(f"{n_modes} modes requested but the model has {n} DOF")
    if factorization is not None and sigma is None:
        raise ValueError("a factorization needs its shift sigma")
    if sigma is None:
        sigma = -((2 * np.pi * 0.1) ** 2) if shift_hz is None else np.sign(shift_hz) * (2 * np.pi * shift_hz) ** 2
    elif shift_hz is not None:
        raise ValueError("give shift_hz or sigma, not both")
    if dense is None:
        dense = n <= DENSE_LIMIT or n_modes >= n // 2
    if dense:
        Kd = K.toarray() if sp.issparse(K) else np.asarray(K)
        Md = M.toarray() if sp.issparse(M) else np.asarray(M)
        A = Kd - sigma * Md
        try:
            with single_thread_blas():  # small dense problems: threads only cost
                mu, phi = sla.eigh(Md, A)  # M phi = mu (K - sigma M) phi, mu = 1 / (lambda - sigma)
        except np.linalg.LinAlgError as exc:
            raise ModelError(f"K - sigma M is not positive definite (singular or mechanism): {exc}") from exc
        order = np.argsort(-mu)
        mu, phi = mu[order][:n_modes], phi[:, order][:, :n_modes]
        if np.any(mu <= 0):
            raise ModelError("fewer finite-frequency modes than requested (mass matrix rank)")
        lam = sigma + 1.0 / mu
    else:
        K = sp.csr_matrix(K)
        M = sp.csr_matrix(M)
        if factorization is not None:
            fac = factorization
        else:
            A = (K - sigma * M).tocsr()
            fac = factorize(A, symmetric=True, positive=sigma <= 0, solver=solver)
            del A  # the factorisation keeps what it needs
        op = spla.LinearOperator((n, n), matvec=lambda x: fac.solve(x), dtype=float)
        ncv = min(n, max(2 * n_modes + 1, n_modes + 20))
        # a fixed start vector: without v0 ARPACK draws one from a generator whose state lives on in the
        # process, so the same call gave modes differing within ``tol`` depending on the eigensolves made
        # before it (two identical reduced bases in one process: xi^2 apart by 2e-12); with it every
        # run and every Dask worker computes the same modes
        v0 = np.random.default_rng(20_070_301).standard_normal(n)
        try:
            with single_thread_blas():
                lam, phi = spla.eigsh(K, k=n_modes, M=M, sigma=sigma, OPinv=op, which="LM", ncv=ncv, tol=tol,
                                      v0=v0)
        except spla.ArpackError as exc:  # a singular K - sigma M that the factorisation let through
            raise ModelError(f"the eigensolver failed (n={n}); K - sigma M is probably singular: a mechanism "
                             f"(DOFs with neither stiffness to the supports nor mass). ARPACK: {exc}") from exc
        order = np.argsort(lam)
        lam, phi = lam[order], phi[:, order]
    mass = np.einsum("ij,ij->j", phi, (M @ phi))
    if np.any(mass <= 0):
        raise ModelError("a mode has zero modal mass")
    phi = phi / np.sqrt(mass)
    # deterministic sign: largest component positive
    idx = np.argmax(np.abs(phi), axis=0)
    phi = phi * np.sign(phi[idx, np.arange(phi.shape[1])])
    return Modes(omega2=np.asarray(lam, dtype=float), shapes=phi)
