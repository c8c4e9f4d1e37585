"""Correction step (paper eqs. 18-19): minimise J over the selected parameters only.

Two methods, in the same scaled variables (x = log(k / k_start) for positive parameters):

- ``"gauss-newton"``: a bounded trust-region Gauss-Newton (Levenberg-Marquardt-like) method on
  the residual form of J (a sum of squares of weighted field residuals,
  :mod:`recalage.cre.gauss_newton`), with the exact Jacobian from the field sensitivities.
  ``scipy.optimize.least_squares(method="dogbox")`` runs on the QR-compressed residual: at each x,
  J_r = Q R and r are replaced by R (n x n, from the eigen-decomposition of J_r^T J_r) and
  (Q^T r, |r - Q Q^T r|), which leave r^T r, J_r^T r and J_r^T J_r (everything the trust-region
  model uses) unchanged, so the residual vector (pieces x fields x modes long) is never stored;
- ``"L-BFGS-B"`` (and ``"BFGS"``): quasi-Newton on J and its adjoint gradient.

Both report the Gauss-Newton Hessian of J at the corrected values (``Correction.hessian``), which
the significance step and the parameter intervals use.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import scipy.optimize as so

from ..cre.problem import CREProblem
from ..errors import InputError
from ..progress import ProgressHooks

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Correction:
    """Result of one correction step.

    Attributes
    ----------
    names : tuple of str
        Parameters that were free.
    initial, final : ndarray, shape (n_free,)
        Their values before and after [parameter units].
    values : ndarray, shape (n_par,)
        All model parameter values after the step.
    J_initial, J_final : float
    n_evaluations : int
        Evaluations of the optimiser's function: cost + gradient (L-BFGS-B, BFGS; one factorisation
        and two solves per mode) or residual + Jacobian (Gauss-Newton; one factorisation and a
        solve with 1 + n_free right-hand sides per mode). The final Hessian is not counted.
    success : bool
    message : str
    method : str
        The optimiser that ran.
    hessian : ndarray, shape (n_free, n_free)
        Gauss-Newton Hessian of J (2 J_x^T J_x) at ``final`` in the scaled variables x
        (x = log(k / initial) for positive parameters, (k - initial) / |initial| otherwise).
    gradient : ndarray, shape (n_free,)
        dJ/dx at ``final`` (the same variables).
    """

    names: tuple
    initial: np.ndarray
    final: np.ndarray
    values: np.ndarray
    J_initial: float
    J_final: float
    n_evaluations: int
    success: bool
    message: str
    method: str = "L-BFGS-B"
    hessian: np.ndarray | None = None
    gradient: np.ndarray | None = None

    @property
    def factors(self) -> np.ndarray:
        """final / initial for each free parameter."""
        return self.final / self.initial


#: minimisers of a correction (UpdateSettings.method)
METHODS = ("gauss-newton", "L-BFGS-B", "BFGS")
#: the defaults of a correction, here and in UpdateSettings (method, ftol, gtol)
METHOD, FTOL, GTOL = "gauss-newton", 1e-9, 1e-5
#: the bounded trust-region method of scipy.optimize.least_squares the Gauss-Newton correction
#: uses: "dogbox" (active-set dogleg: a parameter the data push against its bound lands on it and
#: is held there). "trf" (reflective interior) crept towards such a bound: 200 evaluations without
#: converging on the beam with E_7 held 4x above its optimum (dogbox: 39); for interior optima
#: both take the same evaluations (whole SYLDA 3k update: 151 vs 153, parameters within 3e-8)
TRUST_REGION = "dogbox"


def gauss_newton_terms(problem: CREProblem, values, free):
    """J, dJ/dk and the Gauss-Newton matrix 2 J_r^T J_r over the parameter indices ``free``
    (:class:`recalage.cre.gauss_newton.GaussNewtonTerms`), full-order or reduced problem. A problem
    with its own residual form (a ``gauss_newton(values, free)`` method returning the same terms,
    e.g. :class:`recalage.cre.forced.ForcedCREProblem`) provides them itself."""
    own = getattr(problem, "gauss_newton", None)
    if callable(own):
        return own(values, free)
    from ..reduction.problem import ReducedCREProblem

    if isinstance(problem, ReducedCREProblem):
        from ..reduction.gauss_newton import reduced_gauss_newton

        return reduced_gauss_newton(problem, values, free)
    from ..cre.gauss_newton import full_gauss_newton

    return full_gauss_newton(problem, values, free)


def _compressed(F: float, g: np.ndarray, H: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A residual rc (n + 1,) and Jacobian Jc (n + 1, n) with rc.rc = F, Jc^T rc = g, Jc^T Jc = H
    (g on the range of H; directions of H below 1e-14 of its largest eigenvalue carry no step)."""
    lam, Q = np.linalg.eigh(0.5 * (H + H.T))
    lam = np.clip(lam, 0.0, None)
    ok = lam > 1e-14 * max(lam.max(), 1e-300)
    sq = np.sqrt(lam)
    qg = Q.T @ g
    rc = np.where(ok, qg / np.where(ok, sq, 1.0), 0.0)
    last = np.sqrt(max(F - float(rc @ rc), 0.0))
    Jc = np.vstack([sq[:, None] * Q.T, np.zeros((1, g.size))])
    return np.append(rc, last), Jc


@dataclass(frozen=True)
class _Variables:
    """The scaled variables of a correction: x = log(k / k0) for positive parameters (with a
    positive lower bound), x = (k - k0) / |k0| otherwise; ``idx`` are the free parameters."""

    idx: np.ndarray
    v0: np.ndarray
    k0: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    logscale: np.ndarray
    lin_scale: np.ndarray

    @classmethod
    def of(cls, model, names, values) -> "_Variables":
        idx = model.parameter_index(list(names))
        if idx.size == 0:
            raise InputError("no parameter selected for correction")
        v0 = model.parse(values).copy()
        k0 = v0[idx]
        lo, hi = (b[idx] for b in model.bounds())
        return cls(idx, v0, k0, lo, hi, (lo > 0) & (k0 > 0), np.where(np.abs(k0) > 0, np.abs(k0), 1.0))

    def k(self, x) -> np.ndarray:
        """The free parameters at x, clipped: exp(log(lo / k0)) may land one rounding step outside."""
        ls = self.logscale
        return np.clip(np.where(ls, self.k0 * np.exp(np.where(ls, x, 0.0)), self.k0 + x * self.lin_scale),
                       self.lo, self.hi)

    def dk_dx(self, k) -> np.ndarray:
        return np.where(self.logscale, k, self.lin_scale)

    def values(self, x) -> np.ndarray:
        """All parameter values with the free ones at x."""
        v = self.v0.copy()
        v[self.idx] = self.k(x)
        return v

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of x (infinite where the parameter has none)."""
        ls, k0, s = self.logscale, self.k0, self.lin_scale
        with np.errstate(divide="ignore"):
            blo = np.where(ls, np.log(np.where(ls, self.lo / k0, 1.0)), (self.lo - k0) / s)
            bhi = np.where(ls, np.log(np.where(ls, self.hi / k0, 1.0)), (self.hi - k0) / s)
        return blo, bhi


class _Evaluations:
    """Counts the optimiser's evaluations and reports them to the progress hook."""

    def __init__(self, progress, xi_T: float):
        self.progress = progress
        self.n = 0
        self.best = xi_T

    def __call__(self, J: float, xi_T: float) -> None:
        self.n += 1
        if self.progress is not None:
            self.best = min(self.best, xi_T)
            self.progress(self.n, J, self.best)


def _terms_in_x(problem, var: _Variables, x):
    """Gauss-Newton terms at x and the gradient and Gauss-Newton matrix of J in x."""
    k = var.k(x)
    t = gauss_newton_terms(problem, var.values(x), var.idx)
    d = var.dk_dx(k)
    return t, t.gradient * d, t.gauss_newton * d[:, None] * d[None, :]


def _by_gauss_newton(problem, var: _Variables, J0: float, counted: _Evaluations, max_iterations: int,
                     xtol: float):
    """Bounded trust-region Gauss-Newton on the compressed residual: (x, gx, Hx, J, success, message)."""
    cache: dict = {}

    def terms(x):
        key = x.tobytes()
        if key not in cache:
            if len(cache) > 2:   # the current point and the last trial: least_squares returns one of them
                cache.pop(next(iter(cache)))
            t, gx, Hx = _terms_in_x(problem, var, x)
            counted(t.J, t.xi_T)
            # least_squares minimises 1/2 |rho|^2 with rho = r / sqrt(J0): F = J/J0, J_rho^T rho = g/(2 J0)
            cache[key] = (t, gx, Hx) + _compressed(t.J / J0, gx / (2 * J0), Hx / (2 * J0))
        return cache[key]

    blo, bhi = var.bounds()
    lo_b = np.where(np.isfinite(blo), blo, -np.inf)
    hi_b = np.where(np.isfinite(bhi), bhi, np.inf)
    x_start = np.clip(np.zeros(var.idx.size), lo_b, hi_b)
    res = so.least_squares(lambda x: terms(x)[3], x_start, jac=lambda x: terms(x)[4], bounds=(lo_b, hi_b),
                           method=TRUST_REGION, tr_solver="exact", x_scale=1.0, ftol=1e-10, xtol=xtol, gtol=1e-10,
                           max_nfev=max_iterations)
    t, gx, Hx = terms(res.x)[:3]
    return res.x, gx, Hx, t.J, bool(res.status > 0), str(res.message)


def _by_quasi_newton(problem, var: _Variables, J0: float, counted: _Evaluations, method: str,
                     max_iterations: int, gtol: float, ftol: float):
    """L-BFGS-B (bounded) or BFGS on J and its adjoint gradient: (x, gx, Hx, J, success, message);
    Hx is the Gauss-Newton matrix at the end."""
    def fun(x):
        k = var.k(x)
        c = problem.cost(var.values(x))
        counted(c.J, c.xi_T)
        return c.J / J0, c.gradient[var.idx] * var.dk_dx(k) / J0

    x0 = np.zeros(var.idx.size)
    if method == "L-BFGS-B":
        blo, bhi = var.bounds()
        res = so.minimize(fun, x0, jac=True, method="L-BFGS-B", bounds=list(zip(blo, bhi)),
                          options={"maxiter": max_iterations, "gtol": gtol, "ftol": ftol,
                                   # a memory as long as the parameter list: half the evaluations
                                   # of the default 10 on 20-odd SYLDA parameters, same optimum
                                   "maxcor": int(min(max(10, var.idx.size), 50))})
    else:
        res = so.minimize(fun, x0, jac=True, method="BFGS", options={"maxiter": max_iterations, "gtol": gtol})
    _, gx, Hx = _terms_in_x(problem, var, res.x)
    return res.x, gx, Hx, float(res.fun * J0), bool(res.success), str(res.message)


def correct(problem: CREProblem, names, values=None, *, method: str = METHOD, max_iterations: int = 200,
            gtol: float = GTOL, ftol: float = FTOL, xtol: float = 1e-6, progress=None) -> Correction:
    """Minimise J(k) over the parameters ``names`` with the analytic gradient.

    Positive parameters are optimised as x = log(k / k_start) (order one, positivity kept);
    others as x = (k - k_start) / scale. Bounds come from the model (:meth:`Model.bounds`).
    The defaults (method, ``ftol``, ``gtol``) are :class:`~recalage.updating.UpdateSettings`'.

    Parameters
    ----------
    problem : CREProblem
    names : sequence of str
    values : array_like, optional
        Starting parameter values (default the model's).
    method : {"gauss-newton", "L-BFGS-B", "BFGS"}
        Bounded trust-region Gauss-Newton on the residual form (default), bounded L-BFGS-B, or
        plain BFGS (bounds then ignored).
    max_iterations : int
        Largest number of iterations (L-BFGS-B, BFGS) or of residual evaluations (Gauss-Newton).
    gtol : float
        Tolerance on the gradient of J / J_start in the scaled variables (L-BFGS-B, BFGS).
    ftol : float
        Relative tolerance on J (L-BFGS-B).
    xtol : float
        Gauss-Newton: stop when a step changes x by less than ``xtol`` (1 + |x|) (the variables are
        log-parameters: 1e-8 is a relative change of 1e-8 of every parameter), or when the
        predicted and actual decrease of J are both below 1e-12 of J.
    progress : ProgressHooks or callable, optional
        The hooks' ``evaluation(n_evaluations, J, best_xi_T)`` after each cost evaluation; a
        callable ``progress(text)`` receives them as lines (:mod:`recalage.progress`).
    """
    progress = ProgressHooks.of(progress, legacy="evaluation").evaluation
    if method not in METHODS:   # before any evaluation
        raise InputError(f"method must be one of {', '.join(METHODS)}, not {method!r}")
    var = _Variables.of(problem.model, names, values)
    c0 = problem.cost(var.v0)
    J0 = c0.J if c0.J > 0 else 1.0
    counted = _Evaluations(progress, c0.xi_T)
    if method == "gauss-newton":
        xf, gx, Hx, J_final, success, message = _by_gauss_newton(problem, var, J0, counted, max_iterations, xtol)
    else:
        xf, gx, Hx, J_final, success, message = _by_quasi_newton(problem, var, J0, counted, method,
                                                                 max_iterations, gtol, ftol)
    log.info("correction of %s (%s): J %.4g -> %.4g in %d evaluations", list(names), method, c0.J, J_final,
             counted.n)
    k = var.k(xf)
    return Correction(tuple(problem.model.parameters[i].name for i in var.idx), var.k0, k, var.values(xf),
                      float(c0.J), float(J_final), counted.n, success, message, method, Hx, gx)
