"""Structural (hysteretic) damping of a Nastran deck: PARAM,G and the element damping coefficients GE.

Nastran's frequency response (SOL 108/111; MSC Nastran Quick Reference Guide, PARAM G and MAT1 GE;
Dynamic Analysis User's Guide, "structural damping") uses the complex stiffness

    K (1 + i G) + i sum_e GE_e K_e,

with G the uniform coefficient of PARAM,G on the whole stiffness and GE_e the structural damping
coefficient of element e: the GE of its material (MAT1 or MAT8 through the MID of PBAR, PBARL,
PBEAM, PBEAML, PROD, CONROD, or MID1/MID2/MID3 of a PSHELL, which must then agree), the GE of its
PCOMP (the laminate's own field; the plies' GE are not used), of its PELAS or CELAS2 (springs), or
of its PBUSH (one value for the six directions). PARAM,W3 and PARAM,W4 turn G and GE into
equivalent viscous damping G/W3 K and GE/W4 K_e in *transient* response only; frequency response
does not use them, so recalage reads and checks them and reports them as not applied.

recalage takes this as the model's structural damping D [N/m] (family ``"D"``,
:mod:`recalage.model.damping`): one loss factor per substructure, eta_s = G + GE_s, so that
``K_s (1 + i eta_s)`` is exactly Nastran's complex stiffness when every element of the substructure
has the same GE (the default substructures are the properties; a substructure mixing GE values is
an error naming two of its elements). With ``dampers="factors"`` the loss factors are parameters
``eta_<substructure>`` (bounds [0, max(0.5, 2 eta)]), as :func:`~recalage.model.damping.with_loss_factors`
makes them; with ``"fixed"`` the deck's D is kept without parameters; with ``"none"`` it is left out.
"""

from __future__ import annotations

import dataclasses
import logging
import math

from ..errors import InputError
from ..fe.stack import ElementStack
from ..model.damping import with_loss_factors
from ..model.model import Model, Piece
from ..model.parameters import Term

log = logging.getLogger(__name__)

#: PARAMs read here (G applied; W3 and W4 checked, transient response only)
DAMPING_PARAMS = ("G", "W3", "W4")
_MID_PROPERTIES = ("PBAR", "PBARL", "PBEAM", "PBEAML", "PROD")
_NO_STIFFNESS = ("CDAMP1", "CDAMP2", "CVISC", "CONM2")
#: G and GE at or above this are refused (a hysteretic loss factor of 10 already dissipates 10 x the peak
#: strain energy per radian; 1e300 would make every FRF non-finite)
MAX_LOSS_FACTOR = 10.0


def _number(value, what: str, source: str, *, positive: bool = False) -> float:
    """``value`` as a finite number >= 0 (> 0 with ``positive``), else an InputError naming ``what``."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{what} = {str(value)[:16]!r} is not a number", source=source) from None
    if not math.isfinite(v) or v < 0 or (positive and v == 0):
        raise InputError(f"{what} = {v:g} must be a finite number {'> 0' if positive else '>= 0'} "
                         "(structural damping coefficient)", source=source)
    if what.endswith(("GE", " G")) and v >= MAX_LOSS_FACTOR:
        raise InputError(f"{what} = {v:g} is not a structural damping coefficient (expected 0 <= GE < "
                         f"{MAX_LOSS_FACTOR:g}; typical values 0.001-0.1)", source=source)
    return v


def _param(bdf, name):
    p = bdf.params.get(name)
    return None if p is None or not p.values else p.values[0]


def _param_number(bdf, name: str, source: str, positive: bool = False) -> float | None:
    """PARAM ``name`` as a number (None when absent); an error names the PARAM's file and line."""
    v = _param(bdf, name)
    if v is None:
        return None
    try:
        return _number(v, f"PARAM {name}", source, positive=positive)
    except InputError as exc:
        deck = getattr(bdf, "recalage_deck", None)
        hit = deck.line_matching(rf"^\s*PARAM\*?[\s,]+{name}\b") if deck is not None else None
        if hit is None:
            raise
        raise InputError(str(exc)[len(source) + 2:] if str(exc).startswith(f"{source}: ") else str(exc),
                         source=hit[0], line=hit[1]) from None


def global_damping(bdf, source: str) -> float:
    """PARAM,G (0 when absent); PARAM,W3 / W4 checked (positive numbers) and logged as not applied."""
    g = _param_number(bdf, "G", source)
    for w in ("W3", "W4"):
        v = _param_number(bdf, w, source)
        if v is not None:
            log.info("%s: PARAM %s = %g converts structural damping to viscous in transient response only; "
                     "frequency response (and recalage) uses G and GE directly", source, w, v)
    return 0.0 if g is None else g


def _material_ge(mat, what: str, source: str) -> tuple[float, str]:
    if mat is None:
        return 0.0, what
    label = f"{mat.type} {mat.mid}"
    ge = getattr(mat, "ge", None)
    return (0.0 if ge is None else _number(ge, f"{label}: GE", source)), label


def element_ge(e, source: str) -> tuple[float, str] | None:
    """(GE, the card it comes from) of a pyNastran element with stiffness; None for dampers and masses."""
    if e.type in _NO_STIFFNESS:
        return None
    if e.type == "CONROD":
        return _material_ge(getattr(e, "mid_ref", None), f"CONROD {e.eid}", source)
    if e.type == "CELAS2":
        return (0.0 if e.ge is None else _number(e.ge, f"CELAS2 {e.eid}: GE", source)), f"CELAS2 {e.eid}"
    p = getattr(e, "pid_ref", None)
    if p is None:
        return 0.0, f"{e.type} {e.eid}"
    where = f"{p.type} {p.pid}"
    if p.type in _MID_PROPERTIES:
        return _material_ge(getattr(p, "mid_ref", None), where, source)
    if p.type == "PSHELL":
        found = {}
        for k in ("mid1_ref", "mid2_ref", "mid3_ref"):
            m = getattr(p, k, None)
            if m is not None:
                found.setdefault(_material_ge(m, where, source)[0], f"{m.type} {m.mid}")
        if len(found) > 1:
            (a, ma), (b, mb) = list(found.items())[:2]
            raise InputError(f"{where}: its materials have different GE ({ma}: {a:g}, {mb}: {b:g}); recalage takes "
                             "one structural damping coefficient per element: give them the same GE", source=source)
        return (next(iter(found.items())) if found else (0.0, where))
    if p.type in ("PCOMP", "PELAS"):
        return (0.0 if p.ge is None else _number(p.ge, f"{where}: GE", source)), where
    if p.type == "PBUSH":
        ges = {_number(g, f"{where}: GE", source) for g in (p.GEi or []) if g is not None}
        if len(ges) > 1:
            raise InputError(f"{where}: GE differs between directions ({sorted(ges)}); recalage takes one "
                             "structural damping coefficient per element", source=source)
        return (ges.pop() if ges else 0.0), where
    return 0.0, where


def substructure_loss_factors(bdf, model: Model, source: str) -> dict[str, float]:
    """eta_s = G + GE_s of every substructure with stiffness (empty when the deck has no structural damping)."""
    g = global_damping(bdf, source)
    et = model.elements
    per_sub: dict[int, dict[float, tuple[int, str]]] = {}
    if et is not None:
        for eid, si in zip(et.ids, et.substructure):
            e = bdf.elements.get(int(eid))
            if e is None:
                continue
            got = element_ge(e, source)
            if got is not None:
                per_sub.setdefault(int(si), {}).setdefault(got[0], (int(eid), got[1]))
    eta = {}
    with_k = {p.substructure for p in model.k_pieces}
    for si in sorted(with_k):
        s = model.substructures[si]
        ges = per_sub.get(si, {0.0: (0, "")})
        if len(ges) > 1:
            (a, (ea, wa)), (b, (eb, wb)) = sorted(ges.items())[:2]
            raise InputError(f"substructure '{s}' mixes structural damping GE = {a:g} (element {ea}, {wa}) and "
                             f"GE = {b:g} (element {eb}, {wb}); recalage takes one loss factor per substructure: "
                             "give its elements one GE or split it", source=source)
        eta[s] = g + next(iter(ges))
    return eta if any(v > 0 for v in eta.values()) else {}


def _fixed_loss_factors(model: Model, eta: dict[str, float]) -> Model:
    """D = sum_q eta_s(q) theta_q K_q at fixed eta: scaled copies of the K pieces, the K terms copied."""
    pieces = []
    for p in model.k_pieces:
        e = eta.get(model.substructures[p.substructure], 0.0)
        st = None if p.stack is None else ElementStack(p.stack.element_index, p.stack.dofs, e * p.stack.matrices)
        pieces.append(Piece(p.name.replace("/", "/damping:", 1) if "/" in p.name else p.name + "/damping",
                            p.substructure, (e * p.matrix).tocsr(), st))
    terms = list(model.terms) + [dataclasses.replace(t, matrix="D") for t in model.terms if t.matrix == "K"]
    return dataclasses.replace(model, terms=tuple(terms), d_pieces=tuple(pieces))


def attach_structural_damping(bdf, model: Model, source: str, mode: str = "factors") -> tuple[Model, dict]:
    """The model with the deck's PARAM,G and GE as structural damping D (see the module docstring).

    Parameters
    ----------
    bdf : pyNastran BDF (cross-referenced)
    model : Model
        The deck's model (its element table's ids are the Nastran EIDs).
    source : str
        The deck, for the messages.
    mode : {"factors", "fixed", "none"}
        Loss factors as parameters ``eta_<substructure>``, fixed at the deck's values, or left out.

    Returns
    -------
    (Model, dict)
        The model, and the loss factor of each substructure (empty when the deck has none).
    """
    eta = substructure_loss_factors(bdf, model, source)
    if not eta:
        return model, {}
    if model.d_pieces:  # pragma: no cover - a deck's model has no other structural damping
        raise InputError("the model has structural damping already", source=source)
    if mode == "none":
        log.info("%s: structural damping (PARAM G / GE) left out (dampers='none')", source)
        return model, {}
    if mode == "fixed":
        return _fixed_loss_factors(model, eta), eta
    top = max(eta.values())
    return with_loss_factors(model, eta, lower=0.0, upper=max(0.5, 2 * top)), eta
