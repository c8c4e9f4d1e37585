"""Uncertainty of the corrected parameters: the sandwich covariance (notes, section 3).

At the optimum grad_k J(k_hat, Ut) = 0. Noise on the shapes, eps = E zeta with zeta ~ N(0, I),
moves it to first order by dk = -H^-1 M E zeta, H = d^2 J / dk^2 and M = d(grad_k J) / d Ut, so

    Cov(k_hat) ~ H^-1 (M Sigma M^T) H^-1.

J is not a likelihood (G is not Sigma^-1): sigma^2 H^-1 alone would be off by an unknown factor,
the sandwich is not. Everything is computed in the optimiser's variables x = log(k) for positive
parameters (the intervals are then asymmetric in k), x = k / scale otherwise.

- M: every field of mode j is linear in Ut_j (:mod:`recalage.cre.responses`), and grad_k e_j^2,
  grad_k D_j^2 (docs/method.md section 3) are bilinear forms of the fields; their derivatives along
  the noise directions are the same bilinear forms with one field replaced by the direction's
  field. One factorisation per mode, 2 (1 + q) solves (fields and adjoints), checked against
  finite differences of the gradient in tests/verification/test_uncertainty.py.
- H: central differences of the exact gradient (2 p cost evaluations), or a given Hessian
  (a Gauss-Newton one where the correction has it).

Parameters at a bound are held there (no interval is reported for them); a near-singular
curvature names the combination the data do not determine (its smallest eigenvector).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from ..cre.noise import NoiseModel, noise_directions, resolve_noise
from ..cre.responses import mode_responses
from ..errors import InputError
from .identifiability import scale_invariance, scale_warning

log = logging.getLogger(__name__)

#: quantile of the standard normal distribution for the 95 % two-sided interval
Z95 = 1.959963984540054
#: relative curvature (smallest / largest eigenvalue of the correlation-scaled H) below which
#: a parameter combination is reported as not identifiable
IDENTIFIABLE_BELOW = 1e-6
#: |correlation| above which two parameters are reported as hard to separate
CORRELATION_WARN = 0.98
#: relative noise level (of the peak or of each reading) from which the intervals were measured to
#: under-cover because the localisation picks a compensating parameter (docs/uncertainty.md: beam,
#: 3 % of the peak: 69 % of the 95 % intervals held the truth, E_7's 96 % when it was corrected)
FIRST_ORDER_NOISE = 0.02


@dataclass(frozen=True)
class ParameterUncertainty:
    """Standard deviations, 95 % intervals and correlations of corrected parameters.

    Attributes
    ----------
    names : tuple of str
    values : ndarray, shape (p,)
        Corrected values [parameter units].
    std : ndarray, shape (p,)
        Standard deviation [parameter units] (first order: k * std of log k for positive
        parameters); nan for a parameter at a bound.
    low, high : ndarray, shape (p,)
        95 % interval [parameter units]; k exp(-+q s) for positive parameters (s: the std of
        log k), k -+ q std otherwise (q: ``quantile``, 1.96 for a known noise level); nan at a bound.
    log_std : ndarray, shape (p,)
        Standard deviation of the optimiser's variable (log k for positive parameters).
    correlation : ndarray, shape (p, p)
        Correlation matrix of the free parameters (nan rows and columns at a bound).
    at_bound : tuple of str
        Parameters that ended at a bound ("lower" or "upper" in ``bounds``).
    bounds : dict
        name -> "lower" / "upper" for the parameters at a bound.
    warnings : tuple of str
        Identifiability and bound warnings, in words.
    noise : NoiseModel
        The noise level the intervals are scaled by.
    quantile : float
        The multiplier of the standard deviation in the 95 % interval: the normal 1.96 for a known
        noise level, Student's t with the estimate's degrees of freedom (``noise.dof``) for one
        estimated from the data (about 1.98 for the beam's 108).
    """

    names: tuple
    values: np.ndarray
    std: np.ndarray
    low: np.ndarray
    high: np.ndarray
    log_std: np.ndarray
    correlation: np.ndarray
    at_bound: tuple = ()
    bounds: dict = field(default_factory=dict)
    warnings: tuple = ()
    noise: NoiseModel | None = None
    quantile: float = Z95

    def interval(self, name: str) -> tuple[float, float]:
        """The 95 % interval of one parameter."""
        i = self.names.index(name)
        return float(self.low[i]), float(self.high[i])

    def contains(self, name: str, value: float) -> bool:
        lo, hi = self.interval(name)
        return bool(lo <= value <= hi)

    def to_dict(self) -> dict:
        """{name: {std, low, high}} (null for a parameter at a bound, with ``at_bound``)."""
        out = {}
        for i, n in enumerate(self.names):
            if n in self.bounds:
                out[n] = {"std": None, "low": None, "high": None, "at_bound": self.bounds[n]}
            else:
                out[n] = {"std": _finite(self.std[i]), "low": _finite(self.low[i]), "high": _finite(self.high[i])}
        return out

    def correlation_dict(self) -> dict:
        """{name: {name: correlation}} of the free parameters."""
        free = [i for i, n in enumerate(self.names) if n not in self.bounds]
        return {self.names[i]: {self.names[k]: _finite(self.correlation[i, k]) for k in free} for i in free}


def _finite(x) -> float | None:
    """A float for JSON, None where it is not finite."""
    x = float(x)
    return x if np.isfinite(x) else None


def gradient_sensitivity(problem, names, values, noise: NoiseModel) -> np.ndarray:
    """M E: the derivative of grad_k J along each noise direction, stacked over modes, shape (p, sum q_j).

    ``grad_k`` in the parameters' own units; M Sigma M^T = (M E)(M E)^T. FRF problems:
    :func:`recalage.cre.forced_noise.forced_gradient_sensitivity`.
    """
    from ..cre.forced_noise import forced_gradient_sensitivity, is_forced

    if is_forced(problem):
        return forced_gradient_sensitivity(problem, names, values, noise)
    model = problem.model
    v = model.parse(values)
    idx = model.parameter_index(list(names))
    th = model.theta(v)
    s = problem.settings
    g, c = s.gamma, s.c
    a = g / (1 - g)
    dirs = noise_directions(noise, problem.data)
    resp = mode_responses(problem, v, dirs, adjoint=True)
    dk = th.dk[:, idx]
    dm = th.dm[:, idx]
    blocks = []
    for j, (r, E) in enumerate(zip(resp, dirs)):
        w2 = float(problem.data.omega[j]) ** 2
        zj = float(problem.data.weights[j])
        G = problem.G[j]
        X1, U, l1, l2 = r.X1, r.U, r.l1, r.l2
        V = U - X1
        W = U + a * X1
        x1, u, v_, w_, L1, L2 = X1[:, 0], U[:, 0], V[:, 0], W[:, 0], l1[:, 0], l2[:, 0]
        X1d, Ud, Vd, Wd, L1d, L2d = X1[:, 1:], U[:, 1:], V[:, 1:], W[:, 1:], l1[:, 1:], l2[:, 1:]
        uw = u - w_
        # value and gradient of e2 and D2 at the data (as cre/system.py)
        res0 = r.residual[:, 0]
        data = float(np.real(np.vdot(res0, G @ res0)))
        xi2 = g / 2 * float(np.real(np.vdot(x1, r.B_X1[:, 0])))
        e2 = xi2 + c / 2 * data
        D2 = 0.5 * float(np.real(np.vdot(u, r.HU[:, 0])))

        def re(A, B):  # Re(A^H B) columnwise pairs -> (q,)
            return np.real(np.einsum("iq,i->q", A.conj(), B)) if A.ndim == 2 else float(np.real(np.vdot(A, B)))

        nk, nmm = len(model.k_pieces), len(model.m_pieces)
        q = E.shape[1]
        fk = np.zeros((nk, 6))
        dfk = np.zeros((nk, 6, q))
        for i, pc in enumerate(model.k_pieces):
            Ku, Kv, Kx, Kl1, Kl2 = (pc.matrix @ y for y in (u, v_, x1, L1, L2))
            fk[i] = [re(x1, Kx), re(u, Ku), re(v_, Kv), re(L1, Kx), re(L1, Ku), re(L2, Kx)]
            dfk[i, 1] = 2 * re(Ud, Ku)
            dfk[i, 2] = 2 * re(Vd, Kv)
            dfk[i, 3] = re(L1d, Kx) + re(X1d, Kl1)
            dfk[i, 4] = re(L1d, Ku) + re(Ud, Kl1)
            dfk[i, 5] = re(L2d, Kx) + re(X1d, Kl2)
        fm = np.zeros((nmm, 6))
        dfm = np.zeros((nmm, 6, q))
        for i, pc in enumerate(model.m_pieces):
            Mu, Mw, Mx, Ml1, Ml2 = (pc.matrix @ y for y in (u, w_, x1, L1, L2))
            fm[i] = [re(uw, pc.matrix @ uw), re(u, Mu), re(w_, Mw), re(L1, Mx), re(L1, Mu), re(L2, Mx)]
            dfm[i, 1] = 2 * re(Ud, Mu)
            dfm[i, 2] = 2 * re(Wd, Mw)
            dfm[i, 3] = re(L1d, Mx) + re(X1d, Ml1)
            dfm[i, 4] = re(L1d, Mu) + re(Ud, Ml1)
            dfm[i, 5] = re(L2d, Mx) + re(X1d, Ml2)

        def grads(f_k, f_m):
            ek = g / 2 * (f_k[:, 1] - f_k[:, 2])
            em = (1 - g) / 2 * w2 * (f_m[:, 1] - f_m[:, 2])
            ge = dk.T @ ek + dm.T @ em
            adj_k = -f_k[:, 3] + f_k[:, 4] + f_k[:, 5]
            adj_m = -a * w2 * f_m[:, 3] - w2 * f_m[:, 4] - w2 * f_m[:, 5]
            gd = dk.T @ (g / 2 * f_k[:, 1] - adj_k) + dm.T @ ((1 - g) / 2 * w2 * f_m[:, 1] - adj_m)
            return ge, gd

        ge, gD = grads(fk, fm)                                    # (p,)
        dge, dgD = grads(dfk, dfm)                                 # (p, q) (linear in the forms)
        de2 = -c * np.real(res0.conj() @ (G @ E))                 # envelope theorem, (q,)
        dD2 = np.real(np.einsum("iq,i->q", Ud.conj(), r.HU[:, 0]))
        num = ge * D2 - e2 * gD
        dnum = dge * D2 + ge[:, None] * dD2[None, :] - gD[:, None] * de2[None, :] - e2 * dgD
        blocks.append(zj * (dnum / D2**2 - 2 * num[:, None] * dD2[None, :] / D2**3))
    return np.concatenate(blocks, axis=1)


def _hessian(problem, idx, v, logscale, scale, step: float = 1e-3) -> np.ndarray:
    """H of J in the variables x (dk/dx = k for log variables, ``scale`` otherwise), central
    differences of the exact gradient."""
    n = idx.size
    H = np.zeros((n, n))
    for i in range(n):
        gs = []
        for sgn in (1.0, -1.0):
            w = v.copy()
            w[idx[i]] = v[idx[i]] * np.exp(sgn * step) if logscale[i] else v[idx[i]] + sgn * step * scale[i]
            gk = problem.cost(w).gradient[idx]
            gs.append(gk * np.where(logscale, w[idx], scale))
        H[i] = (gs[0] - gs[1]) / (2 * step)
    return 0.5 * (H + H.T)


def _at_bound(model, idx, v, rtol: float = 1e-6) -> dict:
    out = {}
    for i in idx:
        p = model.parameters[i]
        k = v[i]
        if np.isfinite(p.lower) and abs(k - p.lower) <= rtol * max(abs(p.lower), abs(k), 1e-300):
            out[p.name] = "lower"
        elif np.isfinite(p.upper) and abs(k - p.upper) <= rtol * max(abs(p.upper), abs(k), 1e-300):
            out[p.name] = "upper"
    return out


def parameter_uncertainty(problem, names, values, noise: NoiseModel | None = None, *,
                          hessian: np.ndarray | None = None, n_parameters: int | None = None,
                          step: float = 1e-3, gains=()) -> ParameterUncertainty:
    """Standard deviation, 95 % interval and correlation of the corrected parameters ``names``.

    Parameters
    ----------
    problem : CREProblem
        Full or reduced; the same problem the correction minimised J on.
    names : sequence of str
        Corrected parameters.
    values : array_like, shape (n_par,)
        All parameter values at the optimum.
    noise : NoiseModel, optional
        Noise level (default: the data's ``std``, else estimated from the residuals at
        ``values``, :func:`recalage.cre.noise.estimate_noise`).
    hessian : ndarray, shape (p, p), optional
        d^2 J / dx^2 in the optimiser's variables (x = log k for positive parameters), e.g. a
        Gauss-Newton Hessian; default: central differences of the exact gradient.
    n_parameters : int, optional
        Parameters fitted, for the noise estimate (default len(names)).
    step : float
        Finite-difference step in x.
    gains : sequence of str
        Channels whose readings were multiplied by a factor estimated from these data (the sensor
        check's gain corrections): the factor's own scatter is propagated to the parameters
        (:func:`gain_covariance`), so the intervals account for it.

    Returns
    -------
    ParameterUncertainty
    """
    model = problem.model
    names = list(names)
    if not names:
        raise InputError("no parameter to give an uncertainty for")
    v = np.asarray(model.parse(values), float).copy()
    idx = model.parameter_index(names)
    names = [model.parameters[i].name for i in idx]
    nm = resolve_noise(problem, v, noise, n_parameters=len(names) if n_parameters is None else n_parameters)
    bounds = _at_bound(model, idx, v)
    free = np.array([i for i, n in enumerate(names) if n not in bounds], dtype=np.int64)
    p = len(names)
    k = v[idx]
    logscale = k > 0
    scale = np.where(np.abs(k) > 0, np.abs(k), 1.0)
    out = _Intervals.empty(p, interval_quantile(nm))
    warnings = _bound_warnings(bounds, names, v, idx)
    if free.size:
        H = _curvature(problem, hessian, p, free, idx, v, logscale, scale, step)
        ME = gradient_sensitivity(problem, [names[i] for i in free], v, nm)      # (p_free, q) in k units
        dkdx = np.where(logscale[free], k[free], scale[free])
        MEx = dkdx[:, None] * ME
        Hinv, ident = _inverse_curvature(H, [names[i] for i in free], logscale[free])
        warnings += ident + _scale_warnings(problem, [names[i] for i in free], v, logscale[free])
        C = Hinv @ (MEx @ MEx.T) @ Hinv
        if gains and not _forced_problem(problem):
            C = C + gain_covariance(problem, [names[i] for i in free], v, nm, gains, Hinv, step)
        out.fill(C, free, k, logscale, scale)
        warnings += _correlation_warnings(out.correlation, names, free)
    warnings += _noise_warnings(nm)
    log.info("parameter uncertainty (%s): %s", nm.describe(),
             {n: f"{s_:.3g}" for n, s_ in zip(names, out.std)})
    return ParameterUncertainty(tuple(names), k.copy(), out.std, out.low, out.high, out.log_std, out.correlation,
                                tuple(bounds), bounds, tuple(warnings), nm, out.quantile)


def interval_quantile(noise: NoiseModel) -> float:
    """The multiplier of the std in a 95 % interval: 1.96, or Student's t with ``noise.dof`` degrees of
    freedom when the level was estimated (the estimate's own scatter widens the interval).

    >>> round(interval_quantile(NoiseModel.of_peak(0.01)), 3), round(interval_quantile(NoiseModel("peak", 0.01, "", 100.0)), 3)
    (1.96, 1.984)
    """
    dof = getattr(noise, "dof", None)
    if dof is None:
        return Z95
    from scipy.stats import t

    return float(t.ppf(0.975, dof))


def _forced_problem(problem) -> bool:
    from ..cre.forced_noise import is_forced

    return is_forced(problem)


def gain_covariance(problem, names, values, noise: NoiseModel, gains, Hinv, step: float = 1e-3) -> np.ndarray:
    """Covariance of the log-parameters ``names`` from estimated channel gains, shape (p, p).

    A gain correction multiplies a channel's readings by a = 1 / g_hat, estimated from the same
    readings (:func:`recalage.updating.sensors.fit_factor`: a weighted least-squares match of the
    channel to the model's prediction without it). To first order its relative error is
    d log a = -sum_j w_j m_j dm_j / sum_j w_j m_j^2 over the channel's readings m_j (corrected
    units) with noise dm_j of std sigma_j, so Var(log a) = sum_j w_j^2 m_j^2 sigma_j^2 / (sum_j w_j
    m_j^2)^2; it moves the parameters by dx = -H^-1 d(grad_x J)/d(log a) d log a (central
    differences of the exact gradient with the channel scaled by exp(+-step)). The prediction
    comes from the other channels, so the factor's error is taken as independent of theirs.
    """
    from ..updating.sensors import gain_weights

    model = problem.model
    v = np.asarray(values, float)
    idx = model.parameter_index(list(names))
    k = v[idx]
    dxk = np.where(k > 0, k, np.where(k != 0, np.abs(k), 1.0))
    data = problem.data
    sd = noise.displacement_std(data)        # in the units of problem.ut
    out = np.zeros((idx.size, idx.size))
    for label in gains:
        i = data.sensors.index([label])[0]
        w = gain_weights(problem, data, label, v)
        m = np.abs(problem.ut[i])
        den = float(np.sum(w * m**2))
        if not den > 0:
            continue
        var = float(np.sum(w**2 * m**2 * sd[i] ** 2)) / den**2
        g = []
        for sgn in (1.0, -1.0):
            p2 = problem.with_data(data.scale_sensors([label], [np.exp(sgn * step)]))
            g.append(p2.cost(v).gradient[idx] * dxk)
        dgrad = (g[0] - g[1]) / (2 * step)
        dx = -Hinv @ dgrad
        out += var * np.outer(dx, dx)
    return out


def _bound_warnings(bounds: dict, names: list, v: np.ndarray, idx: np.ndarray) -> list[str]:
    """One warning in words per parameter at a bound."""
    return [f"{n} ended at its {b} bound ({v[idx[names.index(n)]]:.6g}): the data ask for more than the "
            "allowed range (a modelling error of another kind, or a wrong bound); no interval is given"
            for n, b in bounds.items()]


def _curvature(problem, hessian, p: int, free, idx, v, logscale, scale, step: float) -> np.ndarray:
    """d^2 J / dx^2 of the free parameters: the given ``hessian`` (p x p or free x free), else central
    differences of the exact gradient."""
    if hessian is None:
        return _hessian(problem, idx[free], v, logscale[free], scale[free], step)
    H = np.asarray(hessian, float)
    if H.shape != (p, p) and H.shape != (free.size, free.size):
        raise InputError(f"array 'hessian' has shape {H.shape}, expected ({p}, {p})")
    return H[np.ix_(free, free)] if H.shape == (p, p) else H


def _inverse_curvature(H: np.ndarray, names: list, logscale) -> tuple[np.ndarray, list[str]]:
    """(H^-1 restricted to the identifiable directions, warnings naming the others).

    The eigen-analysis is scale-free (H with unit diagonal): a direction whose relative curvature is
    below IDENTIFIABLE_BELOW is named (its eigenvector) and left out of the inverse.
    """
    warnings = []
    d = np.sqrt(np.clip(np.diag(H), 1e-300, None))
    Hn = H / d[:, None] / d[None, :]
    lam, Q = np.linalg.eigh(Hn)
    rel = lam / max(lam.max(), 1e-300)
    if lam.max() <= 0:
        warnings.append("J has no positive curvature in these parameters at the optimum: none is "
                        "determined by the data")
    for ev, vec in zip(rel, Q.T):
        if ev < IDENTIFIABLE_BELOW:
            warnings.append(f"the data do not determine the combination {_combination(vec, names, logscale)} "
                            f"(relative curvature {ev:.1e}): these parameters are not separately identifiable; "
                            "their intervals are not meaningful")
    Hinv = (Q / np.where(rel >= IDENTIFIABLE_BELOW, lam, np.inf)) @ Q.T / d[:, None] / d[None, :]
    return Hinv, warnings


def _scale_warnings(problem, names: list, v, logscale) -> list[str]:
    """The warning of a common stiffness-and-mass scale among ``names`` (modal data only)."""
    from ..cre.forced_noise import is_forced

    d = None if is_forced(problem) else scale_invariance(problem.model, names, v)
    return [] if d is None else [scale_warning(d, names, logscale)]


def _combination(vec, names: list, logscale) -> str:
    """A direction in the optimiser's variables in words, largest components first ("+0.71 log E_7 ...")."""
    return " ".join(f"{c:+.2f} {'log ' if logscale[t] else ''}{names[t]}"
                    for t, c in sorted(enumerate(vec), key=lambda tc: -abs(tc[1])) if abs(c) > 0.05)


@dataclass
class _Intervals:
    """The arrays of a ParameterUncertainty under construction (nan where not determined)."""

    std: np.ndarray
    log_std: np.ndarray
    low: np.ndarray
    high: np.ndarray
    correlation: np.ndarray
    quantile: float = Z95

    @classmethod
    def empty(cls, p: int, quantile: float = Z95) -> "_Intervals":
        return cls(*(np.full(p, np.nan) for _ in range(4)), np.full((p, p), np.nan), quantile)

    def fill(self, C: np.ndarray, free, k, logscale, scale) -> None:
        """std, intervals and correlations of the free parameters from their covariance C in x."""
        sx = np.sqrt(np.clip(np.diag(C), 0, None))
        with np.errstate(invalid="ignore", divide="ignore"):
            self.correlation[np.ix_(free, free)] = C / sx[:, None] / sx[None, :]
        for t, i in enumerate(free):
            self.log_std[i] = sx[t]
            if logscale[i]:
                self.std[i] = k[i] * sx[t]
                q = self.quantile * sx[t]
                self.low[i], self.high[i] = k[i] * np.exp(-q), k[i] * np.exp(q)
            else:
                self.std[i] = scale[i] * sx[t]
                self.low[i], self.high[i] = k[i] - self.quantile * self.std[i], k[i] + self.quantile * self.std[i]


def _correlation_warnings(corr: np.ndarray, names: list, free) -> list[str]:
    """The pairs of free parameters correlated beyond CORRELATION_WARN, in words."""
    out = []
    for a_, i in enumerate(free):
        for j in free[a_ + 1:]:
            if abs(corr[i, j]) > CORRELATION_WARN:
                out.append(f"{names[i]} and {names[j]} are correlated at {corr[i, j]:+.3f}: "
                           "the data determine mainly a combination of the two")
    return out


def _noise_warnings(nm: NoiseModel) -> list[str]:
    """The warning of a noise level at which the first-order intervals were measured to under-cover."""
    if not (nm.kind in ("peak", "reading") and nm.level is not None and np.max(nm.level) >= FIRST_ORDER_NOISE):
        return []
    what = "each mode peak" if nm.kind == "peak" else "each reading"
    return [f"the noise is {100 * float(np.max(nm.level)):.3g} % of {what}: "
            "the intervals are first-order and hold only if the corrected parameters are where the "
            "model's error is; at this level the localisation was measured to pick a parameter that "
            "compensates an error elsewhere (beam, 3 % of the peak: in 39 of 200 draws a density of "
            "another group instead of the erroneous stiffness, its interval excluding the truth; 69 % "
            "of the 95 % intervals held it); reduce the noise or check the result on other data"]
