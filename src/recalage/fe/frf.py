"""Forced harmonic response: direct (one complex factorisation per frequency) and modal superposition.

For a load ``F`` (a column per load case) and a circular frequency w, the steady-state amplitude
``X`` solves the dynamic stiffness system

    (K - w^2 M + i w C + i D) X = F,

with ``C`` a viscous damping matrix [N s/m] and ``D`` a structural (hysteretic) damping matrix [N/m]
(``D = sum_q eta_q K_q`` for loss factors eta_q per piece; ``D = eta K`` for one loss factor).
The response per unit load is the receptance [m/N]; velocity and acceleration per unit load are
i w X and -w^2 X.

Two solvers:

- :func:`direct_response`: a complex sparse factorisation per frequency (PARDISO through the real
  2n equivalent, or SuperLU in complex arithmetic), one task per frequency through an executor;
- :func:`modal_response`: superposition of mass-normalised modes with modal damping (viscous
  ratios or loss factors), plus the residual flexibility of the truncated modes
  (K^-1 - Phi diag(1/w_r^2) Phi^T) F, one static solve for all frequencies.

Doctest: a single degree of freedom, k = 4 N/m, m = 1 kg, c = 0.4 N s/m, at 1 rad/s:

>>> import numpy as np, scipy.sparse as sp
>>> K, M, C = (sp.csr_matrix([[v]]) for v in (4.0, 1.0, 0.4))
>>> r = direct_response(K, M, np.ones((1, 1)), [1 / (2 * np.pi)], C=C)
>>> complex(np.round(r.response[0, 0, 0], 6)), complex(np.round(1 / (4 - 1 + 0.4j), 6))
((0.327511-0.043668j), (0.327511-0.043668j))
"""

from __future__ import annotations

import functools
import logging
from concurrent.futures import Executor
from dataclasses import dataclass
from typing import Callable

import numpy as np
import scipy.sparse as sp

from ..errors import InputError, ModelError, check_array
from ..executors import run_all
from ..progress import ProgressHooks
from .eigen import Modes
from .linalg import factorize, factorize_complex

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class FrequencyResponse:
    """Harmonic responses per unit load.

    Attributes
    ----------
    frequencies_hz : ndarray, shape (n_freq,)
        Excitation frequencies [Hz].
    response : ndarray, complex, shape (n_out, n_load, n_freq)
        Displacement amplitude per unit load [m/N] (receptance) at the observed DOFs (all free DOFs
        when no observation matrix was given).
    """

    frequencies_hz: np.ndarray
    response: np.ndarray

    def __post_init__(self):
        f = check_array("frequencies_hz", self.frequencies_hz, (None,), "fiu").astype(float)
        r = check_array("response", self.response, (None, None, f.shape[0]), "fciu")
        object.__setattr__(self, "frequencies_hz", f)
        object.__setattr__(self, "response", np.asarray(r, complex))

    @property
    def omega(self) -> np.ndarray:
        """Circular frequencies [rad/s]."""
        return 2 * np.pi * self.frequencies_hz

    def in_units(self, quantity: str) -> np.ndarray:
        """The response as displacement, velocity or acceleration per unit load, same shape."""
        w = self.omega[None, None, :]
        if quantity == "displacement":
            return self.response
        if quantity == "velocity":
            return 1j * w * self.response
        if quantity == "acceleration":
            return -(w ** 2) * self.response
        raise InputError(f"quantity '{quantity}' is not displacement, velocity or acceleration")


def _frequencies(frequencies_hz) -> np.ndarray:
    f = np.atleast_1d(np.asarray(frequencies_hz, dtype=float))
    if f.ndim != 1 or f.size == 0:
        raise InputError("frequencies_hz must be a non-empty list of frequencies [Hz]")
    if not np.all(np.isfinite(f)) or np.any(f < 0):
        raise InputError("frequencies_hz must be finite and non-negative")
    return f


def _loads(F, n: int) -> np.ndarray:
    F = F.toarray() if sp.issparse(F) else np.asarray(F)
    if F.ndim == 1:
        F = F[:, None]
    if F.ndim != 2 or F.shape[0] != n:
        raise InputError(f"array 'loads' has shape {F.shape}, expected ({n}, n_load)")
    if not np.all(np.isfinite(F)):
        raise InputError("array 'loads' holds non-finite values")
    return F


def dynamic_stiffness(K, M, omega: float, C=None, D=None) -> sp.csr_matrix:
    """K - w^2 M + i w C + i D, complex sparse, shape (n, n)."""
    A = sp.csr_matrix(K, dtype=complex) - omega**2 * sp.csr_matrix(M)
    if C is not None:
        A = A + 1j * omega * sp.csr_matrix(C)
    if D is not None:
        A = A + 1j * sp.csr_matrix(D)
    return A.tocsr()


def _solve_frequency(K, M, C, D, F, observe, solver: str, omega: float) -> np.ndarray:
    """One frequency of :func:`direct_response`: (n_out, n_load)."""
    A = dynamic_stiffness(K, M, omega, C, D)
    if C is None and D is None:
        fac = factorize(A.real.tocsr(), symmetric=True, positive=False, solver=solver)
    else:
        fac = factorize_complex(A, symmetric=True, solver=solver)
    X = np.asarray(fac.solve(F.astype(complex)))
    X = X.reshape(A.shape[0], -1)
    return np.asarray(observe @ X) if observe is not None else X


def direct_response(K, M, loads, frequencies_hz, *, C=None, D=None, observe=None, solver: str = "auto",
                    executor: Executor | None = None,
                    progress=None) -> FrequencyResponse:
    """Harmonic response by a factorisation of the dynamic stiffness at every frequency.

    Parameters
    ----------
    K, M : sparse, shape (n, n)
        Stiffness [N/m] and mass [kg] (free DOFs).
    loads : array_like or sparse, shape (n,) or (n, n_load)
        Load vectors [N] (unit loads at the excitation points give FRFs).
    frequencies_hz : array_like, shape (n_freq,)
    C : sparse, shape (n, n), optional
        Viscous damping [N s/m].
    D : sparse, shape (n, n), optional
        Structural damping [N/m] (imaginary part of the complex stiffness).
    observe : sparse or ndarray, shape (n_out, n), optional
        Observation matrix (sensors); default: all DOFs.
    solver : {"auto", "pardiso", "superlu", "dense"}
    executor : concurrent.futures.Executor, optional
        One task per frequency (sequential by default).
    progress : ProgressHooks or callable, optional
        The hooks' ``frequencies`` counter ``(done, total)`` as each frequency completes; a callable
        ``progress(text)`` receives them as lines (:mod:`recalage.progress`).

    Returns
    -------
    FrequencyResponse
    """
    f = _frequencies(frequencies_hz)
    K = sp.csr_matrix(K)
    n = K.shape[0]
    F = _loads(loads, n)
    obs = None if observe is None else (sp.csr_matrix(observe) if sp.issparse(observe) else np.asarray(observe))
    task = functools.partial(_solve_frequency, K, sp.csr_matrix(M), None if C is None else sp.csr_matrix(C),
                             None if D is None else sp.csr_matrix(D), F, obs, solver)
    hooks = ProgressHooks.of(progress, legacy="modes")
    out = run_all(executor, task, [(float(2 * np.pi * fk),) for fk in f], on_done=hooks.frequencies or hooks.modes)
    return FrequencyResponse(f, np.stack(out, axis=-1))


def modal_response(modes: Modes, loads, frequencies_hz, *, damping_ratio=None, loss_factor=None, K=None,
                   observe=None, solver: str = "auto") -> FrequencyResponse:
    """Harmonic response by modal superposition, with the residual flexibility of the truncated modes.

        X(w) = sum_r phi_r phi_r^T F / (w_r^2 - w^2 + 2 i zeta_r w_r w + i eta_r w_r^2)
               + (K^-1 F - sum_r phi_r phi_r^T F / w_r^2)          (when K is given)

    Parameters
    ----------
    modes : Modes
        Mass-normalised modes (Phi^T M Phi = I), all with w_r > 0 when K is given.
    loads : array_like, shape (n,) or (n, n_load)
    frequencies_hz : array_like, shape (n_freq,)
    damping_ratio : float or array_like, shape (n_modes,), optional
        Viscous modal damping ratios zeta_r.
    loss_factor : float or array_like, shape (n_modes,), optional
        Modal loss factors eta_r (structural damping).
    K : sparse, shape (n, n), optional
        Stiffness of the free DOFs for the residual flexibility (non-singular: a constrained
        structure). Without it, the truncated modes are simply left out.
    observe : sparse or ndarray, shape (n_out, n), optional
    solver : str
        Factorisation of K for the residual flexibility.

    Returns
    -------
    FrequencyResponse
    """
    f = _frequencies(frequencies_hz)
    Phi = modes.shapes
    n, r = Phi.shape
    F = _loads(loads, n)
    w2r = np.asarray(modes.omega2, float)
    zeta = np.broadcast_to(np.asarray(0.0 if damping_ratio is None else damping_ratio, float), (r,))
    eta = np.broadcast_to(np.asarray(0.0 if loss_factor is None else loss_factor, float), (r,))
    if np.any(zeta < 0) or np.any(eta < 0):
        raise InputError("damping ratios and loss factors must be non-negative")
    obs = None if observe is None else (sp.csr_matrix(observe) if sp.issparse(observe) else np.asarray(observe))
    PhiO = Phi if obs is None else np.asarray(obs @ Phi)
    q = Phi.T @ F                                        # (r, n_load) modal loads
    w = 2 * np.pi * f
    wr = np.sqrt(np.clip(w2r, 0, None))
    den = w2r[:, None] - w[None, :] ** 2 + 2j * zeta[:, None] * wr[:, None] * w[None, :] + 1j * eta[:, None] * w2r[:, None]
    if np.any(den == 0):
        raise ModelError("an excitation frequency equals an undamped natural frequency")
    resp = np.einsum("or,rl,rf->olf", PhiO, q, 1.0 / den)
    if K is not None:
        if np.any(w2r <= 0):
            raise ModelError("residual flexibility needs a constrained structure (a mode has w_r = 0)")
        fac = factorize(sp.csr_matrix(K), symmetric=True, positive=True, solver=solver)
        static = np.asarray(fac.solve(F)).reshape(n, -1)
        resid = static - Phi @ (q / w2r[:, None])
        resid = resid if obs is None else np.asarray(obs @ resid)
        resp = resp + resid[:, :, None]
    return FrequencyResponse(f, resp)
