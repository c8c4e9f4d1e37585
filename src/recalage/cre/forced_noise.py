"""Noise floor, noise estimate and data sensitivity of the CRE on FRFs (docs/method.md, "Forced
vibration and damping"; the free-vibration versions: :mod:`recalage.cre.noise`).

At fixed parameters the fields of case j = (line k, excitation e) solve the Hermitian system of
:mod:`recalage.cre.forced`, whose right-hand side is linear in the measured receptances Ut_j
(the force f~ is not noisy). With Ut_j = Ut0_j + E_j zeta (E_j E_j^H the covariance of the noise
on the receptances of case j, circular complex Gaussian) and a model exact on noise-free data,
the CRE field lambda is lambda_E zeta and

    xi_j^2 = 1/2 lambda^H H lambda = zeta^T Q_j zeta,   Q_j = 1/2 Re(lambda_E^H H lambda_E),

so xi_T^2 = sum_j z_j xi_j^2 / D_j^2 is a weighted sum of chi-squares as for modes (same moments,
same Satterthwaite band). One factorisation per line serves every excitation and direction.

The noise level is given (a :class:`~recalage.cre.noise.NoiseModel` on the cases: "reading",
"channel" (m,), "line" (n_freq,), "absolute" (m, N), ...), carried by the data (``FRFData.std``),
or estimated from the scatter of the sensor residuals at a fitted model with the hat-matrix
correction (the same solves).

For the parameter intervals, the sandwich needs M = d(grad_k J)/dUt. J's sensitivity to the
data, dJ/dUt (:meth:`ForcedCREProblem.data_gradient`: envelope theorem plus the adjoint of D^2),
is exact; its derivative in each corrected parameter is taken by central differences (2 p
evaluations of it, each one factorisation per line), and M E_j = Re(dg_j^H E_j).
"""

from __future__ import annotations

import logging

import numpy as np

from ..errors import InputError
from .forced import ForcedLine, forced_system, line_operator

log = logging.getLogger(__name__)


def is_forced(problem) -> bool:
    """True for a forced-vibration (FRF) problem (it has (line, excitation) cases)."""
    return hasattr(problem, "n_cases") and hasattr(problem, "cases")


def _system(problem, values):
    m = problem.model
    return forced_system(problem, m.theta(m.parse(values)))


def case_responses(problem, values, directions):
    """For every case j: (j, lam, H lam, residual, D2) for its data (column 0) and its directions.

    Parameters
    ----------
    problem : ForcedCREProblem
        Full or reduced (frozen norms).
    values : array_like
    directions : list of ndarray, shape (m, q_j)
        Perturbations of the receptances of each case [m/N].

    Yields
    ------
    j : int
    lam : ndarray, shape (n, 1 + q_j)
    Hlam : ndarray, shape (n, 1 + q_j)
    residual : ndarray, shape (m, 1 + q_j)
        Pi U - Ut for the data, Pi U_E - E for the directions.
    D2 : float
        D_j^2 on the data.
    """
    system = _system(problem, values)
    data = problem.data
    ne = data.n_excitations
    ut = problem.ut
    n = problem.Pi.shape[1]
    Pi = system.Pi
    for k in range(data.n_freq):
        G = problem.G_lines[k]
        op = line_operator(system, ForcedLine(float(data.omega[k]), G, ut[:, k * ne:(k + 1) * ne],
                                              np.eye(ne, dtype=complex)))
        for e in range(ne):
            j = k * ne + e
            E = np.asarray(directions[j], dtype=complex)
            cols = np.column_stack([ut[:, j], E])
            rhs = np.zeros((2 * n + ne, cols.shape[1]), dtype=complex)
            rhs[n:2 * n] = system.c * (Pi.T @ (G @ cols))
            rhs[2 * n:, 0] = system.cF * system.GF[:, e]
            x = op.solve(rhs)
            lam, U = x[:n], x[n:2 * n]
            D2 = 0.5 * float(np.real(np.vdot(U[:, 0], op.N2 @ U[:, 0])))
            yield j, lam, op.H @ lam, Pi @ U - cols, D2


def forced_noise_floor(problem, values, noise, *, band: float = 0.90):
    """The analytic noise floor of xi_T on FRFs (see the module's docstring)."""
    from .noise import NoiseFloor, _band, noise_directions

    cases = problem.cases()
    dirs = noise_directions(noise, cases)
    N = cases.n_modes
    E2 = np.zeros(N)
    var = 0.0
    z = problem.weights
    for j, lam, Hlam, _, D2 in case_responses(problem, values, dirs):
        Q = 0.5 * np.real(lam[:, 1:].conj().T @ Hlam[:, 1:])
        Q = 0.5 * (Q + Q.T)
        w = z[j] / D2
        E2[j] = w * np.trace(Q)
        var += 2 * w ** 2 * float(np.sum(Q * Q))
    tot = float(E2.sum())
    lo, hi = _band(tot, var, band)
    per = 100 * np.sqrt(np.where(z > 0, E2 / np.where(z > 0, z, 1), 0.0))
    return NoiseFloor(100 * np.sqrt(tot), 100 * np.sqrt(lo), 100 * np.sqrt(hi), per, noise.source, noise,
                      "analytic", cases.mode_labels)


def estimate_forced_noise(problem, values=None, *, shape: str = "reading", n_parameters: int = 0):
    """Noise level of FRF data estimated from the scatter of the sensor residuals at ``values``.

    Parameters
    ----------
    problem : ForcedCREProblem
    values : array_like, optional
    shape : {"reading", "peak"}
        The noise as a common fraction of each FRF reading (default: an FRF estimator's random
        error is relative) or of each case's largest reading.
    n_parameters : int
        Parameters fitted to these data.

    Returns
    -------
    NoiseModel
        An upper bound where the model has errors (a model-form error reads as noise).
    """
    from .noise import NoiseModel, fit_correction, noise_directions, scatter_terms

    if shape not in ("peak", "reading"):
        raise InputError(f"noise shape must be 'peak' or 'reading', got {shape!r}")
    cases = problem.cases()
    dirs = noise_directions(NoiseModel(shape, 1.0, "unit"), cases)
    z = problem.weights
    obs = expc = n_eff = 0.0
    for j, lam, _, res, D2 in case_responses(problem, problem.model.parse(values), dirs):
        o, e, _, n = scatter_terms(z[j] / D2, problem.G[j], res[:, 0], res[:, 1:], dirs[j])
        obs, expc, n_eff = obs + o, expc + e, n_eff + n
    corr = fit_correction(obs, expc, n_eff, n_parameters, "these FRFs")
    level = float(np.sqrt(obs / (expc * corr)))
    log.info("FRF noise estimated from the residuals: %.4g (%s), %.1f residual degrees of freedom, %d parameters",
             level, shape, n_eff, n_parameters)
    return NoiseModel(shape, level, f"estimated from the scatter of the FRF sensor residuals ({n_eff:.0f} degrees "
                      "of freedom; an upper bound if the model has errors)")


def resolve_forced_noise(problem, values=None, noise=None, *, n_parameters: int = 0):
    """The noise level to use on FRFs: the given one, else the data's ``std``, else estimated
    (as a fraction of each reading)."""
    from .noise import NoiseModel

    if noise is not None and noise.level is None:
        return estimate_forced_noise(problem, values, shape=noise.kind, n_parameters=n_parameters)
    if noise is not None:
        return noise
    cases = problem.cases()
    if cases.std is not None:
        return NoiseModel.from_data(cases)
    return estimate_forced_noise(problem, values, n_parameters=n_parameters)


def forced_bootstrap_floor(problem, values, noise, *, band: float = 0.90, n_draws: int = 200, seed: int = 0):
    """Parametric bootstrap of the FRF floor: noise drawn on the model's predicted receptances
    Pi U*, xi_T evaluated by the problem on each draw (frozen norms)."""
    from .noise import NoiseFloor, noise_directions

    v = problem.model.parse(values)
    base = problem.evaluate(v, element_maps=False)
    pred = problem.Pi @ base.U
    cases = problem.cases()
    dirs = noise_directions(noise, cases)
    rng = np.random.default_rng(seed)
    xt = np.zeros(n_draws)
    xj = np.zeros((n_draws, cases.n_modes))
    for d in range(n_draws):
        ut = pred + np.column_stack([E @ rng.standard_normal(E.shape[1]) for E in dirs])
        res = problem.with_receptances(ut).evaluate(v, element_maps=False)
        xt[d], xj[d] = res.xi_T, res.xi
    a = (1 - band) / 2
    return NoiseFloor(float(np.sqrt(np.mean(xt**2))), float(np.quantile(xt, a)), float(np.quantile(xt, 1 - a)),
                      np.sqrt(np.mean(xj**2, axis=0)), noise.source, noise, "bootstrap", cases.mode_labels)


def forced_gradient_sensitivity(problem, names, values, noise, *, step: float = 1e-3) -> np.ndarray:
    """M E for FRFs: d(grad_k J) along each noise direction, stacked over cases, shape (p, sum q_j).

    Central differences in the parameters (log k for positive ones, relative step ``step``) of
    the exact data sensitivity dJ/dUt; ``grad_k`` in the parameters' own units.
    """
    from .noise import noise_directions

    model = problem.model
    v = np.asarray(model.parse(values), float)
    idx = model.parameter_index(list(names))
    dirs = noise_directions(noise, problem.cases())
    rows = []
    for i in idx:
        k = v[i]
        gs = []
        for sgn in (1.0, -1.0):
            w = v.copy()
            w[i] = k * np.exp(sgn * step) if k > 0 else k + sgn * step * max(abs(k), 1.0)
            gs.append(problem.data_gradient(w))
        dk = (k * (np.exp(step) - np.exp(-step))) if k > 0 else 2 * step * max(abs(k), 1.0)
        rows.append((gs[0] - gs[1]) / dk)                         # d(dJ/dUt)/dk, (m, N)
    out = []
    for j, E in enumerate(dirs):
        out.append(np.stack([np.real(r[:, j].conj() @ E) for r in rows]))   # (p, q_j)
    return np.concatenate(out, axis=1)
