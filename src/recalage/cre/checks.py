"""Checks that a CRE computation is meaningful: a non-degenerate model, finite energies.

A parameter that scales pieces as a power law, factor = (k / k_ref)^a, must keep k / k_ref > 0:
at 0 the substructure loses its stiffness (K singular, xi_T = 100 %) or its mass, below 0 it
turns negative, and the log-parameters of the correction are undefined. The check runs when a
:class:`~recalage.cre.problem.CREProblem` is made; :func:`check_energies` runs after each solve
so that a breakdown is an error naming the mode, never a NaN in a result.
"""

from __future__ import annotations

import numpy as np

from ..errors import ModelError


def check_parameters(model, values=None) -> None:
    """Refuse parameter values (and bounds) that zero or invert a power-law factor.

    Parameters
    ----------
    model : Model
    values : array_like, optional
        Parameter values (default: the model's).

    Raises
    ------
    ModelError
        Naming the parameter, the matrix and the substructure it scales.
    """
    params = model.parameters
    v = model.values if values is None else np.asarray(values, float)
    subs = model.substructures
    for t in model.terms:
        if t.function is not None:
            continue
        pieces = model.piece_families[t.matrix]
        what = {"K": "stiffness", "M": "mass", "C": "viscous damping", "D": "structural damping"}[t.matrix]
        damping = t.matrix in ("C", "D")  # no damping is a valid model; a negative one creates energy
        where = sorted({subs[pieces[q].substructure] for q in t.pieces if 0 <= pieces[q].substructure < len(subs)})
        for i, ref, a in zip(t.parameters, t.reference, t.exponents):
            if a == 0:
                continue
            p = params[int(i)]
            for label, x in (("value", v[int(i)]), ("lower bound", p.lower), ("upper bound", p.upper)):
                if damping and x / ref >= 0 and a > 0:
                    continue
                if not x / ref > 0:
                    raise ModelError(
                        f"parameter '{p.name}': {label} {x:g} (reference {ref:g}) makes the {what} of "
                        f"substructure {', '.join(repr(s) for s in where)} scale by ({x:g}/{ref:g})^{a:g} <= 0; "
                        "a zero or negative property removes it (K singular or the CRE meaningless): "
                        "give a positive value")


def check_energies(xi2, e2, D2, data, values=None, model=None) -> None:
    """Every mode's CRE energies finite and its normaliser D^2 positive; ModelError naming the mode."""
    xi2, e2, D2 = (np.asarray(x, float) for x in (xi2, e2, D2))
    bad = ~(np.isfinite(xi2) & np.isfinite(e2) & np.isfinite(D2) & (D2 > 0))
    if not np.any(bad):
        return
    j = int(np.argmax(bad))
    at = ""
    if model is not None and values is not None:
        at = " at " + ", ".join(f"{p.name} = {x:g}" for p, x in zip(model.parameters, np.asarray(values, float)))[:120]
    raise ModelError(f"mode {data.mode_labels[j]} ({data.frequencies_hz[j]:g} Hz): the CRE is not finite "
                     f"(xi^2 = {xi2[j]:g}, D^2 = {D2[j]:g}){at}; the model is singular or degenerate at this "
                     "frequency")
