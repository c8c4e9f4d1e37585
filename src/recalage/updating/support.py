"""Which corrections do the data support? A significance test on the corrected parameters.

After a correction over many parameters (several substructures, or ``cumulative`` updating),
some parameters have moved although the measurements hardly depend on them: their values are
then set by the noise and by compensation, not by the structure. For each corrected parameter p
this module estimates how much J would rise if p alone went back to its initial value while the
others re-adjust, from the quadratic model of J at the optimum in the optimiser's variables
x = log(k / k_initial):

    Delta J_p = x_p^2 / (2 (H^-1)_pp),

with H the Hessian of J by central differences of the exact gradient (2 n cost evaluations; or,
with ``curvature="gauss-newton"``, the Gauss-Newton matrix 2 J_x^T J_x of the residual form from
the exact Jacobian, one evaluation, :mod:`recalage.cre.gauss_newton`), and
for a set S of parameters going back together Delta J_S = x_S^T ((H^-1)_SS)^-1 x_S / 2 (parameters
that compensate each other are worth more together than one by one). Backward elimination on this
quadratic model puts back, one at a time, the parameter whose return costs least, as long as the
set put back is worth less than ``threshold`` times J: those corrections are not supported by the
data, and the parameters keep their initial values (:func:`recalage.updating.update`,
``UpdateSettings.prune``).

That threshold is a fraction of J, not a statistic: a correction the noise alone explains can be
worth more than 1 % of J (on the beam at 1 % noise, corrections of groups the noise made look
wrong were kept at 2-3 standard deviations and fell outside their 95 % intervals). With a noise
level (``noise``, ``level``), a second, statistical elimination follows on what is left: the
sandwich covariance C of the corrected log-parameters (:mod:`recalage.updating.uncertainty`, the
same noise the intervals use) gives each one's z = x / std; the parameter with the smallest |z|
is put back while |z| is below the Bonferroni critical value of a family-wise ``level`` over the
``n_family`` parameters that could have been selected, the others' x and C updated to first
order (x_R' = x_R - B x_S, B = (H^-1)_RS ((H^-1)_SS)^-1). What is kept then differs from "no
change" at that level, so a parameter that was not in error is kept in fewer than ``level`` of
the noise draws, over all the parameters together.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from ..cre.problem import CREProblem
from ..errors import InputError

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Support:
    """Significance of the corrections of some parameters.

    Attributes
    ----------
    names : tuple of str
    shift : ndarray, shape (n,)
        x_p = log(k_p / k_p,initial) (or the scaled change for parameters that may be <= 0).
    delta_J : ndarray, shape (n,)
        Estimated rise of J when p alone goes back to its initial value, the others re-adjusted.
    J : float
        J at the corrected values.
    threshold : float
        The parameters put back are together worth less than threshold * J.
    supported : ndarray of bool, shape (n,)
        False for the parameters the backward elimination puts back.
    delta_J_dropped : float
        Estimated rise of J when all of them go back together.
    z : ndarray, shape (n,) or None
        x / std of each parameter in the statistical elimination (at the step it was put back,
        or at the end for those kept); None without a noise level.
    z_critical : float or None
        The Bonferroni critical value it was compared with.
    """

    names: tuple
    shift: np.ndarray
    delta_J: np.ndarray
    J: float
    threshold: float
    supported: np.ndarray
    delta_J_dropped: float = 0.0
    z: np.ndarray | None = None
    z_critical: float | None = None

    @property
    def dropped(self) -> list[str]:
        return [n for n, s in zip(self.names, self.supported) if not s]

    def to_dict(self) -> dict:
        out = {n: {"shift": float(x), "delta_J_over_J": float(d / self.J) if self.J > 0 else None,
                   "supported": bool(s)}
               for n, x, d, s in zip(self.names, self.shift, self.delta_J, self.supported)}
        if self.z is not None:
            for n, z in zip(self.names, self.z):
                out[n]["z"] = float(z) if np.isfinite(z) else None
                out[n]["z_critical"] = float(self.z_critical)
        return out


CURVATURES = ("gauss-newton", "finite-differences")


def correction_support(problem: CREProblem, names, values, initial, *, threshold: float = 0.01,
                       step: float = 1e-3, curvature: str = "finite-differences", noise=None,
                       level: float | None = None, n_family: int | None = None) -> Support:
    """Test the corrections of ``names`` (now at ``values``, started from ``initial``).

    Parameters
    ----------
    problem : CREProblem
    names : sequence of str
        Corrected parameters.
    values : array_like, shape (n_par,)
        All parameter values after the correction.
    initial : array_like, shape (n_par,)
        The values the parameters would go back to (the initial model's).
    threshold : float
        Fraction of J the parameters put back may be worth together (default 0.01, about 0.5 %
        of xi_T: on SYLDA at 28k DOF, 0.005 and 0.01 put back exactly the twelve corrected
        parameters that were not planted, 0.02 the planted ACU beam too).
    step : float
        Finite-difference step in x = log(k / k_initial) (``curvature="finite-differences"``).
    curvature : {"finite-differences", "gauss-newton"}
        The Hessian H: central differences of the exact gradient (default, 2 n evaluations), or
        the Gauss-Newton matrix from the exact Jacobian (one evaluation). The Gauss-Newton matrix
        neglects the second-order residual terms (J is not zero at the optimum): on SYLDA at 28k
        DOF it put back the planted ACU beam (worth about 0.3 % of J alone, near the threshold)
        where the finite-difference Hessian keeps it, so it is not the default.
    noise : NoiseModel, optional
        Noise level of the statistical elimination (default: the data's ``std``, else estimated
        from the residuals at ``values``, :func:`recalage.cre.noise.resolve_noise`).
    level : float, optional
        Family-wise level of the statistical elimination (e.g. 0.05); None: no statistical
        elimination (the fraction-of-J test alone).
    n_family : int, optional
        Parameters the test is corrected for (Bonferroni): those that could have been selected
        (default: ``len(names)``).
    """
    if curvature not in CURVATURES:
        raise InputError(f"curvature must be one of {', '.join(CURVATURES)}, not {curvature!r}")
    model = problem.model
    idx = model.parameter_index(list(names))
    if idx.size == 0:
        raise InputError("no parameter to test")
    v = np.asarray(values, float).copy()
    v0 = np.asarray(initial, float)
    k, k0 = v[idx], v0[idx]
    logscale = (k > 0) & (k0 > 0)
    scale = np.where(logscale, k, np.where(np.abs(k0) > 0, np.abs(k0), 1.0))  # dk/dx at the optimum
    with np.errstate(divide="ignore", invalid="ignore"):
        x = np.where(logscale, np.log(np.where(logscale, k / k0, 1.0)), (k - k0) / scale)
    n = idx.size
    if curvature == "gauss-newton":
        from .correct import gauss_newton_terms

        c = gauss_newton_terms(problem, v, idx)
        H = c.gauss_newton * scale[:, None] * scale[None, :]
    else:
        c = problem.cost(v)
        H = _fd_hessian(problem, v, idx, k, logscale, scale, step)
    lam, Q = np.linalg.eigh(H)
    # directions J hardly depends on (or, away from a strict minimum, curves down along) get a
    # tiny curvature: moving along them costs nothing, so their parameters can go back for free
    tiny = max(lam.max(), 1e-300) * 1e-10
    inv = (Q / np.maximum(lam, tiny)) @ Q.T
    diag = np.diag(inv)
    with np.errstate(divide="ignore", invalid="ignore"):
        dJ = np.where(diag > 0, 0.5 * x**2 / diag, 0.0)
    dropped, worth = backward_elimination(inv, x, threshold * c.J)
    z = zc = None
    if level is not None and len(dropped) < n:
        from ..cre.noise import resolve_noise
        from .uncertainty import gradient_sensitivity

        nm = resolve_noise(problem, v, noise, n_parameters=n)
        ME = scale[:, None] * gradient_sensitivity(problem, list(names), v, nm)   # d(grad_x J)/d zeta
        C = inv @ (ME @ ME.T) @ inv
        held = [i for i in range(n) if _at_a_bound(model, idx[i], v[idx[i]])]  # no quadratic model there
        zc = z_critical(level, max(int(n_family or n), n))
        dropped, z = wald_elimination(inv, C, x, dropped, zc, keep=held)
        worth = set_worth(inv, x, dropped)
    ok = np.ones(n, dtype=bool)
    ok[dropped] = False
    log.info("support of the corrections (%s curvature): %s; put back %s (worth %.3g J)", curvature,
             {nm: f"{d / c.J:.3g}" for nm, d in zip(names, dJ)}, [names[i] for i in dropped],
             worth / c.J if c.J > 0 else 0.0)
    return Support(tuple(model.parameters[i].name for i in idx), x, dJ, float(c.J), float(threshold), ok,
                   float(worth), z, None if zc is None else float(zc))


def _at_a_bound(model, i, k, rtol: float = 1e-6) -> bool:
    p = model.parameters[i]
    return any(np.isfinite(b) and abs(k - b) <= rtol * max(abs(b), abs(k), 1e-300) for b in (p.lower, p.upper))


def z_critical(level: float, n: int) -> float:
    """Two-sided Bonferroni critical value: |z| above it for one of ``n`` parameters with
    probability ``level`` at most, when none of them is in error.

    >>> round(z_critical(0.05, 18), 2)
    2.99
    """
    from scipy.stats import norm

    return float(norm.isf(level / (2 * max(int(n), 1))))


def wald_elimination(Hinv: np.ndarray, C: np.ndarray, x: np.ndarray, start, zc: float, keep=()) -> tuple:
    """Backward elimination on z = x / std: from the set ``start`` already put back, put back one
    at a time the parameter with the smallest |z| while |z| < ``zc``, the others' x and covariance
    updated to first order for the parameters put back (x_R' = x_R - B x_S, B = (H^-1)_RS
    ((H^-1)_SS)^-1, Cov = [I, -B] C [I, -B]^T). ``keep``: indices never put back.

    Returns (indices put back, z of shape (n,): each one's z when it was put back, the kept ones'
    at the end)."""
    n = x.shape[0]
    S = list(start)
    zs = np.full(n, np.nan)

    def current(S):
        R = [i for i in range(n) if i not in S]
        if not S:
            return R, x[R], C[np.ix_(R, R)]
        B = Hinv[np.ix_(R, S)] @ np.linalg.pinv(Hinv[np.ix_(S, S)])
        T = np.zeros((len(R), n))
        T[np.arange(len(R)), R] = 1.0
        T[:, S] = -B
        return R, T @ x, T @ C @ T.T

    while True:
        R, xr, Cr = current(S)
        if not R:
            break
        with np.errstate(divide="ignore", invalid="ignore"):
            zr = xr / np.sqrt(np.clip(np.diag(Cr), 0, None))
        zr = np.where(np.isnan(zr), 0.0, zr)
        zs[R] = zr
        free = [t for t, i in enumerate(R) if i not in set(keep)]
        if not free:
            break
        t = min(free, key=lambda t: abs(zr[t]))
        if abs(zr[t]) >= zc:
            break
        S.append(R[t])
    return S, zs


def _fd_hessian(problem, v, idx, k, logscale, scale, step) -> np.ndarray:
    """Hessian of J in x by central differences of the exact gradient (2 n cost evaluations)."""
    n = idx.size
    H = np.zeros((n, n))
    for i in range(n):
        g = []
        for sgn in (1.0, -1.0):
            w = v.copy()
            w[idx[i]] = k[i] * np.exp(sgn * step) if logscale[i] else k[i] + sgn * step * scale[i]
            gi = problem.cost(w).gradient[idx]
            # gradient in x at the perturbed point: dJ/dx_j = dJ/dk_j dk_j/dx_j
            dkdx = np.where(logscale, w[idx], scale)
            g.append(gi * dkdx)
        H[i] = (g[0] - g[1]) / (2 * step)
    return 0.5 * (H + H.T)


def set_worth(Hinv: np.ndarray, x: np.ndarray, S) -> float:
    """Quadratic-model rise of J when the parameters S go back together: x_S^T ((H^-1)_SS)^-1 x_S / 2."""
    S = np.asarray(S, dtype=np.int64)
    if S.size == 0:
        return 0.0
    A = Hinv[np.ix_(S, S)]
    try:
        return float(0.5 * x[S] @ np.linalg.solve(A, x[S]))
    except np.linalg.LinAlgError:
        return float(0.5 * x[S] @ np.linalg.pinv(A) @ x[S])


def backward_elimination(Hinv: np.ndarray, x: np.ndarray, budget: float) -> tuple[list[int], float]:
    """Greedy: put back, one at a time, the parameter whose return raises the set's worth least,
    while the set stays worth less than ``budget``. Returns (indices put back, their worth)."""
    n = x.shape[0]
    S: list[int] = []
    worth = 0.0
    while len(S) < n:
        trials = [(set_worth(Hinv, x, S + [p]), p) for p in range(n) if p not in S]
        w, p = min(trials)
        if w > budget:
            break
        S.append(p)
        worth = w
    return S, worth
