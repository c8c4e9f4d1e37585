"""Damping in affine form: loss factors per substructure, Rayleigh damping, viscous dampers.

A damped model carries two more affine matrices (:attr:`recalage.model.Model.piece_families`):

- ``"D"``, structural (hysteretic) damping [N/m], the imaginary part of the complex stiffness:
  K_q (1 + i eta_s) for the pieces of substructure s. Its pieces are the stiffness pieces
  themselves (shared, no copy), with the stiffness terms copied onto them and one more factor,
  the loss factor parameter ``eta_<substructure>`` (its value is the coefficient: reference 1,
  exponent 1), so D = sum_q eta_s(q) theta_q(k) K_q and dD/dk is exact (product rule);
- ``"C"``, viscous damping [N s/m]: Rayleigh alpha M + beta K (pieces shared with M and K, their
  terms copied, parameters ``alpha`` [1/s] and ``beta`` [s]) and discrete dampers (a matrix per
  damper, parameter ``c_<name>`` a factor on it).

The damping parameters join the parameter list like stiffness and mass (bounded, localisable
through their substructure, correctable).

>>> from recalage.examples.beam import beam_initial
>>> m = with_loss_factors(beam_initial(), 0.02)
>>> [n for n in m.parameter_names if n.startswith("eta")][:3], len(m.d_pieces) == len(m.k_pieces)
(['eta_1', 'eta_2', 'eta_3'], True)
"""

from __future__ import annotations

import dataclasses
from typing import Mapping

import numpy as np
import scipy.sparse as sp

from ..errors import InputError
from .model import Model, Piece
from .parameters import Parameter, Term


def _copied_terms(model: Model, source: str, target: str, offset: int = 0) -> list[Term]:
    """The terms of matrix ``source`` acting on the same pieces of ``target`` (shifted by offset)."""
    return [dataclasses.replace(t, matrix=target, pieces=t.pieces + offset) for t in model.terms if t.matrix == source]


def with_loss_factors(model: Model, loss_factors, *, lower: float = 0.0, upper: float = 0.5) -> Model:
    """The model with structural damping, one loss factor parameter per substructure.

    Parameters
    ----------
    model : Model
        An undamped model (or one with viscous damping only).
    loss_factors : float or mapping of substructure name to float
        Initial loss factor eta of every substructure (a mapping may name only some; the others
        get 0).
    lower, upper : float
        Bounds of the loss factors.

    Returns
    -------
    Model
        With ``d_pieces`` (the stiffness pieces) and parameters ``eta_<substructure>``.
    """
    if model.d_pieces:
        raise InputError("the model has structural damping already")
    subs = model.substructures
    if isinstance(loss_factors, Mapping):
        for s in loss_factors:
            model.substructure_index(str(s))
        eta = {s: float(loss_factors.get(s, 0.0)) for s in subs}
    else:
        eta = dict.fromkeys(subs, float(loss_factors))
    for s, v in eta.items():
        if not np.isfinite(v) or not lower <= v <= upper:
            raise InputError(f"loss factor of substructure '{s}' = {v} is outside [{lower}, {upper}]")
    names = {p.name for p in model.parameters}
    params, terms = list(model.parameters), list(model.terms) + _copied_terms(model, "K", "D")
    for si, s in enumerate(subs):
        pcs = [q for q, p in enumerate(model.k_pieces) if p.substructure == si]
        if not pcs:
            continue
        name = f"eta_{s}"
        if name in names:
            raise InputError(f"parameter '{name}' exists already")
        params.append(Parameter(name, eta[s], lower, upper, "property", s, ""))
        terms.append(Term("D", np.array(pcs), np.array([len(params) - 1]), np.ones(1), np.ones(1)))
    d_pieces = tuple(Piece(p.name.replace("/", "/damping:", 1) if "/" in p.name else p.name + "/damping",
                           p.substructure, p.matrix, p.stack) for p in model.k_pieces)
    return dataclasses.replace(model, parameters=tuple(params), terms=tuple(terms), d_pieces=d_pieces)


def with_rayleigh(model: Model, alpha: float, beta: float, *, bounds_alpha=None, bounds_beta=None,
                  substructure: str | None = None) -> Model:
    """The model with Rayleigh viscous damping C = alpha M + beta K.

    Parameters
    ----------
    model : Model
    alpha : float
        Mass-proportional coefficient [1/s].
    beta : float
        Stiffness-proportional coefficient [s].
    bounds_alpha, bounds_beta : (float, float), optional
        Default [0, 100 x the value] (or [0, 1] for a zero value).
    substructure : str, optional
        Substructure the two parameters belong to for the localisation (default none: they are
        corrected only when named in the updating's parameter list).

    Returns
    -------
    Model
        With ``c_pieces`` = (its own damper pieces, M pieces, K pieces) and parameters ``alpha``
        and ``beta``.
    """
    names = {p.name for p in model.parameters}
    for n in ("alpha", "beta"):
        if n in names:
            raise InputError(f"parameter '{n}' exists already")
    if substructure is not None:
        model.substructure_index(substructure)
    bounds_alpha = bounds_alpha or (0.0, 100 * alpha if alpha > 0 else 1.0)
    bounds_beta = bounds_beta or (0.0, 100 * beta if beta > 0 else 1.0)
    nm = len(model.m_pieces)
    params = list(model.parameters) + [Parameter("alpha", float(alpha), *bounds_alpha, "property", substructure, "1/s"),
                                       Parameter("beta", float(beta), *bounds_beta, "property", substructure, "s")]
    ia, ib = len(params) - 2, len(params) - 1
    off = len(model.c_pieces)  # after the dampers a deck or a file gave
    terms = list(model.terms) + _copied_terms(model, "M", "C", off) + _copied_terms(model, "K", "C", off + nm)
    terms.append(Term("C", np.arange(off, off + nm), np.array([ia])))
    terms.append(Term("C", np.arange(off + nm, off + nm + len(model.k_pieces)), np.array([ib])))
    c_pieces = tuple(model.c_pieces) + tuple(Piece(p.name + "/rayleigh", p.substructure, p.matrix, p.stack)
                                             for p in model.m_pieces + model.k_pieces)
    return dataclasses.replace(model, parameters=tuple(params), terms=tuple(terms), c_pieces=c_pieces)


def with_dampers(model: Model, dampers: Mapping[str, tuple], *, lower: float = 0.1, upper: float = 10.0) -> Model:
    """The model with discrete viscous dampers, each a matrix times a factor parameter ``c_<name>``.

    Parameters
    ----------
    model : Model
    dampers : mapping of name to (matrix (n, n) [N s/m], substructure)
        Damping matrix of each damper in the model's free DOFs (CDAMP/CBUSH B/CVISC of a deck, or
        a matrix from a file) and the substructure it belongs to.
    lower, upper : float
        Bounds of the factors.

    Returns
    -------
    Model
    """
    n = model.n_dof
    params, terms, pieces = list(model.parameters), list(model.terms), list(model.c_pieces)
    names = {p.name for p in params}
    for name, (mat, sub) in dampers.items():
        si = model.substructure_index(str(sub))
        a = sp.csr_matrix(mat, dtype=float)
        if a.shape != (n, n):
            raise InputError(f"damper '{name}' has shape {a.shape}, expected ({n}, {n})")
        if not np.all(np.isfinite(a.data)) or abs(a - a.T).max() > 1e-12 * max(abs(a).max(), 1e-300):
            raise InputError(f"damper '{name}': the matrix must be finite and symmetric")
        pname = f"c_{name}"
        if pname in names:
            raise InputError(f"parameter '{pname}' exists already")
        params.append(Parameter(pname, 1.0, lower, upper, "stiffness_factor", str(sub), ""))
        pieces.append(Piece(f"{sub}/damper/{name}", si, a))
        terms.append(Term("C", np.array([len(pieces) - 1]), np.array([len(params) - 1])))
    return dataclasses.replace(model, parameters=tuple(params), terms=tuple(terms), c_pieces=tuple(pieces))


def damping_matrices(model: Model, values=None) -> tuple[sp.csr_matrix | None, sp.csr_matrix | None]:
    """(C, D) at the parameter values, each None when the model has none."""
    theta = model.theta(values)
    ops = model.matrices
    C = ops["C"].assemble(theta.coefficients["C"]) if "C" in ops else None
    D = ops["D"].assemble(theta.coefficients["D"]) if "D" in ops else None
    return C, D
