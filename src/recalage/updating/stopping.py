"""The loop's statistics: its stopping target at the noise floor, and the final floor and intervals.

``xi_0 = "auto"`` stops the loop when xi_T is within the 90 % band of the noise floor, the
floor being recomputed at each fitted model (with the noise level given, carried by the data or
estimated from the residuals of that fit): going below it would fit the noise.
"""

from __future__ import annotations

import dataclasses
import logging

import numpy as np

from ..cre.noise import NoiseFloor, noise_floor
from .uncertainty import ParameterUncertainty, parameter_uncertainty

log = logging.getLogger(__name__)

#: failures of the analytic floor that fall back to the parametric bootstrap
_FALLBACK = (np.linalg.LinAlgError, MemoryError, RuntimeError, ValueError)


def floor_at(problem, values, noise=None, n_parameters: int = 0) -> NoiseFloor:
    """The analytic noise floor, the parametric bootstrap (60 draws) where it fails."""
    try:
        return noise_floor(problem, values, noise, n_parameters=n_parameters)
    except _FALLBACK as exc:
        log.warning("analytic noise floor failed (%s): parametric bootstrap", exc)
        return noise_floor(problem, values, noise, n_parameters=n_parameters, method="bootstrap", n_draws=60)


def stop_target(problem, values, settings, noise, n_parameters: int, say=None) -> float:
    """The xi_T [%] at which the loop stops: ``settings.xi_0``, or the floor's upper band for "auto"."""
    return stop_targets(problem, values, settings, noise, n_parameters, say)[0]


def stop_targets(problem, values, settings, noise, n_parameters: int, say=None) -> tuple[float, float]:
    """(stop, widen): the xi_T [%] at which the loop stops (:func:`stop_target`) and the xi_T above
    which it may widen its selection on a plateau or a bound: with "auto", the floor's
    (1 - ``settings.widen_level``) quantile (a plateau nearer the floor is the noise's, and
    widening there fits it); with a number, or ``widen_level`` None, 0 (always)."""
    if settings.xi_0 != "auto":
        return float(settings.xi_0), 0.0
    fl = floor_at(problem, values, noise, n_parameters)
    if say is not None:
        say(f"noise floor: {fl.value:.3f} % (90 % band {fl.low:.3f}-{fl.high:.3f} %; noise "
            f"{fl.noise.describe()})")
    level = getattr(settings, "widen_level", None)
    return float(fl.high), (0.0 if level is None else fl.quantile(1 - level))


def final_statistics(problem, values, names, noise, say=None, xi_T: float | None = None, gains=()
                     ) -> tuple[NoiseFloor | None, ParameterUncertainty | None]:
    """The floor at the final values and the uncertainty of the corrected parameters ``names``
    (modes or FRFs: :mod:`recalage.cre.forced_noise`).

    When the final ``xi_T`` [%] lies above the floor's band, the noise does not explain the misfit:
    the intervals are widened by xi_T / floor (:func:`misfit_factor`), as if the part the noise
    does not explain (a model error no free parameter represents) were noise of the same form.
    ``gains``: channels whose factor the sensor check estimated from these data (their scatter is
    in the intervals, :func:`recalage.updating.uncertainty.gain_covariance`).
    """
    floor = floor_at(problem, values, noise, len(names))
    unc = None
    if names:
        f = misfit_factor(floor, xi_T)
        nm = floor.noise
        if f > 1:
            nm = nm.scaled(f, source=f"{nm.source}, times {f:.3g} for the misfit it does not explain")
        unc = parameter_uncertainty(problem, names, values, nm, gains=gains)
        if f > 1:
            unc = dataclasses.replace(unc, warnings=unc.warnings + (
                f"xi_T {xi_T:.3f} % is above the noise floor's band ({floor.low:.3f}-{floor.high:.3f} %, floor "
                f"{floor.value:.3f} %): the noise does not explain the misfit; the intervals are widened "
                f"{f:.3g} times (xi_T / floor), as if the part of xi_T the noise does not explain (a model error "
                "no free parameter represents) were noise of the same form; a corrected value may still carry "
                "part of that error",))
        if say is not None:
            for w in unc.warnings:
                say(f"uncertainty: {w}")
    return floor, unc


def misfit_factor(floor: NoiseFloor | None, xi_T: float | None) -> float:
    """xi_T / floor when ``xi_T`` lies above the floor's 90 % band, else 1: the factor on the noise
    level that makes the floor's expectation equal the misfit (the reduced-chi-square scaling of
    least squares, applied only where the noise alone is unlikely to give the misfit).

    >>> fl = NoiseFloor(0.085, 0.060, 0.109, np.zeros(1), "", None)
    >>> misfit_factor(fl, 0.100), round(misfit_factor(fl, 0.152), 3)
    (1.0, 1.788)
    """
    if floor is None or xi_T is None or not np.isfinite(xi_T) or not floor.value > 0 or xi_T <= floor.high:
        return 1.0
    return float(xi_T / floor.value)
