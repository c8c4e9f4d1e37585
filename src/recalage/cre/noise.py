"""The noise level of a test and the noise floor of xi_T (notes: noise-and-uncertainty.md, s. 1-2).

At fixed parameters the optimal CRE of mode j is a quadratic form in its measured shape,
xi_j^2 = Ut^H R^H A R Ut (the fields are linear in Ut, :mod:`recalage.cre.responses`). With
Ut = Ut0 + eps, eps = E zeta, zeta ~ N(0, I) (E E^H = Sigma, the noise covariance), and a model
that would be exact on noise-free data (xi_j^2(Ut0) = 0):

    xi_j^2 = zeta^T Q_j zeta,   Q_j = gamma/2 Re(X1_E^H B X1_E)   (X1_E: the fields U - V of E),

so xi_T^2 = sum_j z_j xi_j^2 / D_j^2 (D_j^2 held at its value on the data) is a weighted sum of
chi-square variables: E[xi_T^2] = sum_j (z_j/D_j^2) tr Q_j, Var = 2 sum_j (z_j/D_j^2)^2 ||Q_j||_F^2.
The floor is sqrt(E[xi_T^2]) and its 90 % band the 5 % and 95 % quantiles of a scaled chi-square
with these two moments (Satterthwaite). One factorisation per mode and one solve per sensor.

The noise level comes, in this order, from the user (:class:`NoiseModel`), from the data
(``ModalData.std``), or from the data themselves: at a fitted model the sensor residuals
r = Pi U - Ut are the noise filtered by the field fit, E[r^H G r] = tr((I - Hh)^H G (I - Hh) Sigma)
with Hh the hat matrix of the fit (the same solves), from which sigma^2 follows; the corrected
parameters remove about p more degrees of freedom. A model-form error inflates that estimate:
the floor's ``source`` says which was used.

A parametric bootstrap (noise drawn on the model's own predicted shapes Pi U*, xi_T evaluated by
the problem itself) is the check and the fallback (``method="bootstrap"``).
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .responses import mode_responses

log = logging.getLogger(__name__)

KINDS = ("peak", "reading", "channel", "mode", "line", "absolute")


@dataclass(frozen=True)
class NoiseModel:
    """Standard deviation of the noise on the measured shapes.

    Attributes
    ----------
    kind : {"peak", "reading", "channel", "mode", "absolute"}
        "peak": ``level`` is a fraction of each mode's largest amplitude (scalar or shape (N,));
        "reading": a fraction of each reading's magnitude (scalar, (m,) or (m, N));
        "channel": absolute standard deviation per channel, shape (m,); "mode": per mode, shape
        (N,); "line": per frequency line of FRF data, shape (n_freq,) (per mode for modal data);
        "absolute": per reading, shape (m, N). Absolute values are in the units of
        ``ModalData.shapes`` (of ``FRFData.frf`` for FRFs, whose "modes" are the (line,
        excitation) cases, :class:`recalage.cre.forced.FRFCases`).
    level : float or ndarray or None
        None (with "peak" or "reading"): the level is to be estimated from the data, with
        this shape (:meth:`estimated`).
    source : str
        Where the level comes from, in words (reported with the floor).
    dof : float or None
        Degrees of freedom of an estimated level (:func:`estimate_noise`: the Satterthwaite count
        of the residuals' weighted sum of squares, less the fitted parameters); None for a level
        that is known (given, or carried by the data). The intervals of
        :func:`recalage.updating.uncertainty.parameter_uncertainty` then take Student's t quantile
        with these degrees of freedom instead of the normal one: they account for the level's own
        sampling error.

    Examples
    --------
    >>> NoiseModel.of_peak(0.01).kind
    'peak'
    """

    kind: str
    level: object
    source: str = "given by the user"
    dof: float | None = None

    def __post_init__(self):
        if self.kind not in KINDS:
            raise InputError(f"noise kind must be one of {KINDS}, got {self.kind!r}")
        if self.level is None:
            if self.kind not in ("peak", "reading"):
                raise InputError("a noise level to be estimated must be of kind 'peak' or 'reading'")
            return
        lv = np.asarray(self.level, dtype=float)
        if not np.all(np.isfinite(lv)) or np.any(lv < 0):
            raise InputError(f"noise level must be finite and non-negative, got {self.level!r}")
        if self.dof is not None and not (np.isfinite(self.dof) and self.dof > 0):
            raise InputError(f"noise 'dof' must be a positive number or None, got {self.dof!r}")

    @classmethod
    def of_peak(cls, level, source: str = "given by the user") -> "NoiseModel":
        """``level`` times each mode's largest amplitude (the bundled examples' definition)."""
        return cls("peak", level, source)

    @classmethod
    def of_reading(cls, level, source: str = "given by the user") -> "NoiseModel":
        """``level`` times each reading's magnitude ("1 % of each reading")."""
        return cls("reading", level, source)

    @classmethod
    def estimated(cls, shape: str = "peak") -> "NoiseModel":
        """A level to be estimated from the residuals, the noise proportional to each mode's peak
        or to each reading (:func:`estimate_noise`)."""
        return cls(shape, None, "to be estimated from the data")

    @classmethod
    def from_data(cls, data) -> "NoiseModel":
        """The standard deviations the data carry (``ModalData.std``)."""
        if data.std is None:
            raise InputError("the modal data carry no standard deviations ('std')")
        return cls("absolute", data.std, "carried by the data (standard deviation of each reading)")

    def std(self, data) -> np.ndarray:
        """Standard deviation of every reading, shape (m, N), in the units of ``data.shapes``."""
        m, N = data.shapes.shape
        if self.level is None:
            raise InputError("this noise level is to be estimated first (recalage.cre.noise.estimate_noise)")
        lv = np.asarray(self.level, dtype=float)
        amp = np.abs(data.shapes)
        try:
            if self.kind == "peak":
                return np.broadcast_to(np.broadcast_to(lv, (N,)) * amp.max(axis=0), (m, N)).copy()
            if self.kind == "reading":
                lv2 = lv[:, None] if lv.ndim == 1 else lv
                return np.broadcast_to(lv2, (m, N)) * amp
            if self.kind == "channel":
                return np.broadcast_to(lv.reshape(m, 1), (m, N)).copy()
            if self.kind == "mode":
                return np.broadcast_to(lv.reshape(1, N), (m, N)).copy()
            if self.kind == "line":
                line = getattr(data, "case_line", np.arange(N))
                if lv.size != int(line.max()) + 1:
                    raise ValueError
                return np.broadcast_to(lv.reshape(-1)[line][None, :], (m, N)).copy()
            return np.broadcast_to(lv, (m, N)).copy()
        except ValueError:
            raise InputError(f"noise level of kind '{self.kind}' has shape {lv.shape}, which does not fit "
                             f"{m} channels and {N} modes") from None

    def displacement_std(self, data) -> np.ndarray:
        """Standard deviation in displacement units (velocity / w, acceleration / w^2), (m, N)."""
        sd = self.std(data)
        if data.quantity == "velocity":
            return sd / data.omega[None, :]
        if data.quantity == "acceleration":
            return sd / data.omega[None, :] ** 2
        return sd

    def scaled(self, factor: float, source: str | None = None) -> "NoiseModel":
        """The same shape of noise with every standard deviation times ``factor``."""
        return NoiseModel(self.kind, np.asarray(self.level, float) * factor, source or self.source, self.dof)

    def describe(self) -> str:
        """The level in words, e.g. "0.94 % of each mode's peak, estimated from ..."."""
        what = "each mode's peak" if self.kind == "peak" else "each reading"
        if self.level is None:
            return f"proportional to {what}, {self.source}"
        lv = np.asarray(self.level, float)
        if self.kind in ("peak", "reading") and lv.size == 1:
            return f"{100 * float(lv):.3g} % of {what}, {self.source}"
        return f"{self.kind} standard deviations, {self.source}"

    def to_dict(self) -> dict:
        if self.level is None:
            return {"kind": self.kind, "level": None, "source": self.source}
        lv = np.asarray(self.level, float)
        return {"kind": self.kind, "level": float(lv) if lv.size == 1 else lv.tolist(), "source": self.source,
                **({} if self.dof is None else {"dof": float(self.dof)})}


def noise_directions(noise: NoiseModel, data) -> list[np.ndarray]:
    """Square roots E_j of the per-mode noise covariances (Sigma_j = E_j E_j^H), shape (m, q_j).

    Real data: E_j = diag(sigma_j) (zero columns dropped); complex data: circular noise, real and
    imaginary parts each of variance sigma^2 / 2: E_j = [diag(s), i diag(s)] / sqrt(2).
    """
    sd = noise.displacement_std(data)
    cplx = np.iscomplexobj(data.shapes)
    out = []
    for j in range(sd.shape[1]):
        keep = np.nonzero(sd[:, j] > 0)[0]
        E = np.zeros((sd.shape[0], keep.size))
        E[keep, np.arange(keep.size)] = sd[keep, j]
        if cplx:
            E = np.concatenate([E, 1j * E], axis=1) / np.sqrt(2)
        out.append(E)
    return out


@dataclass(frozen=True)
class NoiseFloor:
    """The part of xi_T that measurement noise alone explains.

    Attributes
    ----------
    value : float
        sqrt(E[xi_T^2]) under noise alone [%].
    low, high : float
        Its 90 % band (5 % and 95 % quantiles of xi_T) [%].
    per_mode : ndarray, shape (N,)
        sqrt(E[xi_j^2 / D_j^2]) per mode [%].
    source : str
        Where the noise level comes from, in words.
    noise : NoiseModel
        The noise level used.
    method : {"analytic", "bootstrap"}
    mode_labels : ndarray of str, shape (N,)
    """

    value: float
    low: float
    high: float
    per_mode: np.ndarray
    source: str
    noise: NoiseModel
    method: str = "analytic"
    mode_labels: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, str))

    def quantile(self, p: float) -> float:
        """The p-quantile of xi_T under noise alone [%], from the scaled chi-square of the floor's
        mean (``value``) and 95 % point (``high``), as the band (Satterthwaite).

        >>> f = NoiseFloor(0.085, 0.060, 0.109, np.zeros(1), "", NoiseModel.of_peak(0.01))
        >>> round(f.quantile(0.95), 3), round(f.quantile(0.9999), 3)
        (0.109, 0.144)
        """
        from scipy.optimize import brentq
        from scipy.stats import chi2

        if not (self.value > 0 and self.high > self.value):
            return float(self.high)
        r = (self.high / self.value) ** 2            # chi2.ppf(0.95, nu) / nu, decreasing in nu

        def f(lnu):
            nu = np.exp(lnu)
            return chi2.ppf(0.95, nu) / nu - r

        lo, hi = np.log(0.5), np.log(1e7)   # the ratio decreases in nu from 5.5 at 0.5 to 1
        if f(hi) > 0:
            return float(self.high)
        nu = np.exp(brentq(f, lo, hi)) if f(lo) > 0 else np.exp(lo)
        return float(self.value * np.sqrt(chi2.ppf(p, nu) / nu))

    def verdict(self, xi_T: float) -> str:
        """"at the noise floor", "above it by ..." or "below its band ...", in words."""
        if xi_T <= self.high and xi_T >= self.low:
            return (f"at the noise floor (xi_T {xi_T:.3f} % within its 90 % band "
                    f"{self.low:.3f}-{self.high:.3f} %)")
        if xi_T > self.high:
            return (f"above the noise floor by {xi_T - self.value:.3f} percentage points "
                    f"(xi_T {xi_T:.3f} % against {self.value:.3f} %, band {self.low:.3f}-{self.high:.3f} %): "
                    "more than noise explains, a remaining model error")
        return (f"below the noise floor's band (xi_T {xi_T:.3f} % < {self.low:.3f} %): the fit follows the "
                "noise, or the noise level is overestimated")

    def to_dict(self) -> dict:
        return {"value": float(self.value), "low": float(self.low), "high": float(self.high),
                "source": self.source, "method": self.method, "noise": self.noise.to_dict(),
                "per_mode": {str(l): float(v) for l, v in zip(self.mode_labels, self.per_mode)}}


def _forced(problem) -> bool:
    """True for a forced-vibration (FRF) problem (:mod:`recalage.cre.forced_noise`)."""
    return hasattr(problem, "n_cases") and hasattr(problem, "cases")


def _weights(problem, resp) -> np.ndarray:
    """z_j / D_j^2 with D_j^2 = Re(U^H H U) / 2 from the data's fields."""
    D2 = np.array([0.5 * float(np.real(np.vdot(r.U[:, 0], r.HU[:, 0]))) for r in resp])
    return problem.data.weights / D2


def estimate_noise(problem, values=None, *, shape: str = "peak", n_parameters: int = 0) -> NoiseModel:
    """Noise level estimated from the scatter of the sensor residuals at ``values``.

    Parameters
    ----------
    problem : CREProblem
    values : array_like, optional
        A fitted model's parameter values (default the model's).
    shape : {"peak", "reading"}
        Assumed shape of the noise: a common fraction of each mode's peak, or of each reading.
    n_parameters : int
        Parameters fitted to these data (each removes about one more degree of freedom).

    Returns
    -------
    NoiseModel
        ``kind=shape``, level sigma_hat; an upper bound where the model has errors.
    """
    if _forced(problem):
        from .forced_noise import estimate_forced_noise

        return estimate_forced_noise(problem, values, shape=shape, n_parameters=n_parameters)
    if shape not in ("peak", "reading"):
        raise InputError(f"noise shape must be 'peak' or 'reading', got {shape!r}")
    level, dof, n_eff = residual_scale(problem, values, NoiseModel(shape, 1.0, "unit"), n_parameters=n_parameters)
    log.info("noise estimated from the residuals: %.4g (%s), %.1f residual degrees of freedom, %d parameters",
             level, shape, n_eff, n_parameters)
    return NoiseModel(shape, level, f"estimated from the scatter of the sensor residuals ({n_eff:.0f} degrees of "
                      "freedom; an upper bound if the model has errors)", dof)


def scatter_terms(w: float, G: np.ndarray, r0: np.ndarray, rE: np.ndarray, E: np.ndarray) -> tuple[float, float, float, float]:
    """One mode's (or FRF case's) share of the residual-scatter estimate (:func:`residual_scale`,
    :func:`recalage.cre.forced_noise.estimate_forced_noise`): (obs, expc, frob, n_eff).

    ``r0`` (m,): the residual Pi U - Ut at the data; ``rE`` (m, q): the residuals' response to the
    noise directions ``E`` (m, q); ``w`` the case's weight z_j / D_j^2, ``G`` its norm (m, m).
    obs = w r0^H G r0, expc = w tr Re(rE^H G rE), frob = w^2 ||Re(rE^H G rE)||_F^2 and n_eff the
    channels that carry noise less the trace of the hat matrix (Pi U_E = E + r_E = Hh E; halved
    for complex readings: two real numbers each).
    """
    obs = w * float(np.real(np.vdot(r0, G @ r0)))
    A = np.real(rE.conj().T @ (G @ rE))
    expc = w * float(np.trace(A))
    frob = w ** 2 * float(np.sum(A * A.T))
    PU = rE + E
    nz = np.abs(E).max(axis=0) > 0
    q = E.shape[1]
    tr = float(np.real(np.sum([PU[:, k] @ E[:, k].conj() / (E[:, k] @ E[:, k].conj()) for k in range(q)
                               if nz[k]])))
    if np.iscomplexobj(E):
        tr /= 2
    return obs, expc, frob, np.count_nonzero(np.abs(E).sum(axis=1)) - tr


def fit_correction(obs: float, expc: float, n_eff: float, n_parameters: int, what: str) -> float:
    """The factor on the expected scatter for the ``n_parameters`` fitted (each about one residual
    degree of freedom, at most half of them); InputError when nothing is left to estimate from."""
    if expc <= 0 or obs < 0:
        raise InputError(f"the noise level cannot be estimated from {what} (no residual degrees of freedom)")
    return max(n_eff - n_parameters, 0.5 * n_eff) / n_eff if n_eff > 0 else 1.0


def residual_scale(problem, values, noise: NoiseModel, *, n_parameters: int = 0) -> tuple[float, float | None, float]:
    """How many times ``noise`` the scatter of the sensor residuals at ``values`` is: (factor, dof, n_eff).

    At a fitted model the residuals r = Pi U - Ut are the noise filtered by the field fit,
    E[r^H G r] = tr((I - Hh)^H G (I - Hh) Sigma); with Sigma = f^2 Sigma_noise, f^2 follows (the
    fitted parameters counted as ``n_parameters`` more degrees of freedom). ``dof``: the
    Satterthwaite degrees of freedom of f^2 (f^2 ~ chi2(dof) / dof under the noise alone); n_eff
    the residual degrees of freedom (channels less the trace of the hat matrix).
    """
    dirs = noise_directions(noise, problem.data)
    resp = mode_responses(problem, problem.model.parse(values), dirs)
    w = _weights(problem, resp)
    obs = expc = 0.0
    n_eff = 0.0
    frob = 0.0  # sum_j w_j^2 ||A_j||_F^2, A_j = Re(r_E^H G r_E): Var(obs) = 2 f^4 frob
    for j, (r, E) in enumerate(zip(resp, dirs)):
        o, e, f, n = scatter_terms(w[j], problem.G[j], r.residual[:, 0], r.residual[:, 1:], E)
        obs, expc, frob, n_eff = obs + o, expc + e, frob + f, n_eff + n
    corr = fit_correction(obs, expc, n_eff, n_parameters, "these data")
    # Satterthwaite: obs ~ f^2 expc chi2(nu) / nu with nu = 2 E^2 / Var = expc^2 / frob, less the
    # parameters fitted (as the level's correction)
    dof = float(expc**2 / frob * corr) if frob > 0 else None
    return float(np.sqrt(obs / (expc * corr))), dof, float(n_eff)


#: a stated noise level is reported as not explaining the residuals below this probability
NOISE_CHECK_LEVEL = 1e-3


def check_stated_noise(problem, values, noise: NoiseModel, *, n_parameters: int = 0,
                       level: float = NOISE_CHECK_LEVEL) -> str:
    """In words, when a stated noise level (given, or carried by the data) does not explain the scatter
    of the sensor residuals at ``values``; "" when it does or when the level was estimated.

    The residuals' scale against the stated noise, f (:func:`residual_scale`), is f^2 ~ chi2(dof) / dof
    under the stated noise alone: a two-sided probability below ``level`` is reported, with f.

    >>> from recalage.cre import CREProblem
    >>> from recalage.examples.beam import beam_reference
    >>> from recalage.examples.beam_data import beam_measurements
    >>> p = CREProblem(beam_reference(), beam_measurements(bad_sensor=None))       # 1 % of each peak
    >>> check_stated_noise(p, None, NoiseModel.of_peak(0.01))
    ''
    >>> check_stated_noise(p, None, NoiseModel.of_peak(0.005))[:62]
    'the sensor residuals scatter 1.9 times the stated noise (0.5 %'
    """
    from scipy.stats import chi2

    if noise is None or noise.level is None or noise.dof is not None or _forced(problem) \
            or noise.source.startswith("estimated"):
        return ""
    f, dof, _ = residual_scale(problem, values, noise, n_parameters=n_parameters)
    if dof is None:
        return ""
    p = 2 * min(chi2.sf(f**2 * dof, dof), chi2.cdf(f**2 * dof, dof))
    if p >= level:
        return ""
    what = noise.describe()
    if f > 1:
        return (f"the sensor residuals scatter {f:.2g} times the stated noise ({what}; noise alone gives that "
                f"with probability {p:.1g}): the noise is larger than stated, or a model error remains that no "
                "free parameter represents; the noise floor, the stopping target and the intervals use the "
                "stated level and are then too small (give the noise level of the test, or let recalage "
                "estimate it)")
    return (f"the sensor residuals scatter only {f:.2g} times the stated noise ({what}; noise alone gives that "
            f"with probability {p:.1g}): the noise is smaller than stated; the noise floor, the stopping target "
            "and the intervals use the stated level and are then too large")


def resolve_noise(problem, values=None, noise: NoiseModel | None = None, *, n_parameters: int = 0) -> NoiseModel:
    """The noise level to use: the given one, else the data's ``std``, else estimated."""
    if _forced(problem):
        from .forced_noise import resolve_forced_noise

        return resolve_forced_noise(problem, values, noise, n_parameters=n_parameters)
    if noise is not None and noise.level is None:
        return estimate_noise(problem, values, shape=noise.kind, n_parameters=n_parameters)
    if noise is not None:
        return noise
    if getattr(problem.data, "std", None) is not None:
        return NoiseModel.from_data(problem.data)
    return estimate_noise(problem, values, n_parameters=n_parameters)


def _band(E2: float, var: float, band: float) -> tuple[float, float]:
    """Quantiles of a scaled chi-square with mean E2 and variance var (Satterthwaite)."""
    from scipy.stats import chi2

    if E2 <= 0:
        return 0.0, 0.0
    if var <= 0:
        return E2, E2
    scale = var / (2 * E2)
    nu = 2 * E2**2 / var
    a = (1 - band) / 2
    return float(scale * chi2.ppf(a, nu)), float(scale * chi2.ppf(1 - a, nu))


def noise_floor(problem, values=None, noise: NoiseModel | None = None, *, band: float = 0.90,
                n_parameters: int = 0, method: str = "analytic", n_draws: int = 200, seed: int = 0) -> NoiseFloor:
    """The noise floor of xi_T at ``values``: its expectation under noise alone and its band.

    Parameters
    ----------
    problem : CREProblem
        Full or reduced problem (its frozen norms are used).
    values : array_like, optional
        Parameter values (default the model's).
    noise : NoiseModel, optional
        Default: the data's ``std`` if they carry it, else estimated from the residuals at
        ``values`` (:func:`estimate_noise`).
    band : float
        Probability of the band (0.90: from the 5 % to the 95 % quantile).
    n_parameters : int
        Parameters fitted to the data (for the estimate of the noise level).
    method : {"analytic", "bootstrap"}
        The quadratic-form moments (default), or a parametric bootstrap of ``n_draws`` draws on
        the model's predicted shapes, each evaluated by the problem.

    Returns
    -------
    NoiseFloor
    """
    v = problem.model.parse(values)
    nm = resolve_noise(problem, v, noise, n_parameters=n_parameters)
    if method == "bootstrap":
        return bootstrap_floor(problem, v, nm, band=band, n_draws=n_draws, seed=seed)
    if method != "analytic":
        raise InputError(f"noise floor method must be 'analytic' or 'bootstrap', got {method!r}")
    if _forced(problem):
        from .forced_noise import forced_noise_floor

        return forced_noise_floor(problem, v, nm, band=band)
    g = problem.settings.gamma
    dirs = noise_directions(nm, problem.data)
    resp = mode_responses(problem, v, dirs)
    w = _weights(problem, resp)
    E2 = np.zeros(len(resp))
    var = 0.0
    for j, r in enumerate(resp):
        Q = g / 2 * np.real(r.X1[:, 1:].conj().T @ r.B_X1[:, 1:])
        Q = 0.5 * (Q + Q.T)
        E2[j] = w[j] * np.trace(Q)
        var += 2 * w[j] ** 2 * float(np.sum(Q * Q))
    tot = float(E2.sum())
    lo, hi = _band(tot, var, band)
    z = problem.data.weights
    per_mode = 100 * np.sqrt(np.where(z > 0, E2 / np.where(z > 0, z, 1), 0.0))
    return NoiseFloor(100 * np.sqrt(tot), 100 * np.sqrt(lo), 100 * np.sqrt(hi), per_mode, nm.source, nm,
                      "analytic", problem.data.mode_labels)


def with_shapes(problem, ut: np.ndarray):
    """The same problem (model, settings, frozen norms) on other displacement shapes, shape (m, N)."""
    data = dataclasses.replace(problem.data, shapes=ut, quantity="displacement", std=None)
    s = problem.settings
    G = problem.G / s.scale if s.norm == "user" else problem.G
    return type(problem)(problem.model, data, s, norms=G, executor=problem.executor)


def bootstrap_floor(problem, values, noise: NoiseModel, *, band: float = 0.90, n_draws: int = 200,
                    seed: int = 0) -> NoiseFloor:
    """Parametric bootstrap of the floor: noise drawn on the predicted shapes Pi U*, xi_T evaluated."""
    if _forced(problem):
        from .forced_noise import forced_bootstrap_floor

        return forced_bootstrap_floor(problem, values, noise, band=band, n_draws=n_draws, seed=seed)
    v = problem.model.parse(values)
    base = problem.evaluate(v, n_model_modes=0, element_maps=False)
    pred = problem.Pi @ base.U
    dirs = noise_directions(noise, problem.data)
    rng = np.random.default_rng(seed)
    xt = np.zeros(n_draws)
    xj = np.zeros((n_draws, problem.data.n_modes))
    for d in range(n_draws):
        ut = pred + np.column_stack([E @ rng.standard_normal(E.shape[1]) for E in dirs])
        res = with_shapes(problem, ut).evaluate(v, n_model_modes=0, element_maps=False)
        xt[d], xj[d] = res.xi_T, res.xi
    a = (1 - band) / 2
    return NoiseFloor(float(np.sqrt(np.mean(xt**2))), float(np.quantile(xt, a)), float(np.quantile(xt, 1 - a)),
                      np.sqrt(np.mean(xj**2, axis=0)), noise.source, noise, "bootstrap", problem.data.mode_labels)
