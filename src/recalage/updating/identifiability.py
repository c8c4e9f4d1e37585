"""Parameter combinations that modal data cannot determine, whatever the noise.

Scaling the stiffness and the mass of a model by the same factor leaves every natural frequency
and every mode shape unchanged, so modal data cannot fix that common scale. When the free
parameters can move K and M together (e.g. the Young's modulus and the density of every part of
the beam: K(s k) = s K(k), M(s k) = s M(k)), J changes along that direction only through the
norms frozen at the initial model, and a correction walks along it (README's second block with
``widen_level=None`` before this check: every E and rho x 9.9, three at their upper bounds,
xi_T 0.079 -> 0.008 %, "converged").

:func:`scale_invariance` finds such a direction from the piece coefficients alone (no solve):
d in the optimiser's variables (x = log k for positive parameters) with
sum_p dtheta_q/dx_p d_p = theta_q for every stiffness and every mass piece q, i.e. dK = K and
dM = M along d. A piece whose coefficient no free parameter moves (a part without parameters,
a mass given whole) makes the system inconsistent: no invariance. Forced-vibration (FRF) data
are not concerned: with a known force the FRF's amplitude fixes the scale.
"""

from __future__ import annotations

import numpy as np

#: relative residual of dK = K, dM = M below which the direction is an exact common scale
SCALE_TOL = 1e-8


def scale_invariance(model, names, values=None, *, tol: float = SCALE_TOL) -> np.ndarray | None:
    """The direction of ``names`` along which stiffness and mass scale together, or None.

    Parameters
    ----------
    model : Model
    names : sequence of str
        Free parameters.
    values : array_like, shape (n_par,), optional
        Where (default the model's values).
    tol : float
        Largest relative residual of dK = K, dM = M along the direction.

    Returns
    -------
    ndarray, shape (len(names),) or None
        Unit direction in the optimiser's variables (log k for positive parameters, k / |k|
        otherwise), in ``names``' order; None when no such direction exists.

    Examples
    --------
    >>> from recalage.examples.beam import beam_initial
    >>> m = beam_initial()
    >>> scale_invariance(m, ["E_7", "rho_7"]) is None        # the other groups do not scale
    True
    >>> d = scale_invariance(m, m.parameter_names)             # every E and rho together
    >>> bool(np.allclose(np.abs(d), 1 / np.sqrt(18)))
    True
    """
    names = list(names)
    if not names:
        return None
    v = np.asarray(model.parse(values), float)
    idx = model.parameter_index(names)
    th = model.theta(v)
    k = v[idx]
    dxk = np.where(k > 0, k, np.where(k != 0, np.abs(k), 1.0))        # dk/dx
    A = np.vstack([th.dk[:, idx] * dxk[None, :], th.dm[:, idx] * dxk[None, :]])
    b = np.concatenate([th.k, th.m])
    nb = float(np.linalg.norm(b))
    if nb == 0 or not np.all(np.isfinite(A)):
        return None
    d, *_ = np.linalg.lstsq(A, b, rcond=None)
    if np.linalg.norm(A @ d - b) > tol * nb or not np.any(d):
        return None
    return d / np.linalg.norm(d)


def describe_combination(d, names, logscale=None) -> str:
    """A direction in words, largest components first (e.g. "+0.24 log E_1 +0.24 log rho_1 ...")."""
    logscale = np.ones(len(names), bool) if logscale is None else np.asarray(logscale, bool)
    return " ".join(f"{c:+.2f} {'log ' if logscale[t] else ''}{names[t]}"
                    for t, c in sorted(enumerate(d), key=lambda tc: -abs(tc[1])) if abs(c) > 0.05)


def scale_warning(d, names, logscale=None) -> str:
    """The warning, in words, for a common stiffness-and-mass scale among the corrected parameters."""
    return (f"the data do not determine the combination {describe_combination(d, names, logscale)}: along it "
            "the stiffness and the mass of the model scale together, which leaves every frequency and mode "
            "shape unchanged (modal data cannot fix that scale); the values and intervals of these parameters "
            "are not meaningful: fix one of them (e.g. a density known from the material) or correct fewer")


def hold_for_scale(model, free: list, values, order: list, keep=()) -> tuple[list, list]:
    """``free`` less the parameters that must be held so that no common scale is left: (free, held).

    Each time a direction exists, the parameter it moves that comes last in ``order`` (the
    substructures by decreasing share of the error) is held at its value, preferring one not in
    ``keep`` (the parameters corrected before).
    """
    free = list(free)
    held = []
    rank = {s: i for i, s in enumerate(order)}
    sub = {p.name: p.substructure for p in model.parameters}
    while len(free) > 1:
        d = scale_invariance(model, free, values)
        if d is None:
            break
        moved = [n for n, c in zip(free, d) if abs(c) > 1e-6 * np.abs(d).max()]
        pick = max(moved, key=lambda n: (n not in keep, rank.get(sub.get(n), len(rank)), free.index(n)))
        free.remove(pick)
        held.append(pick)
    return free, held
