"""Write updated parameters back as Nastran cards.

A stiffness factor ``f_K`` on a substructure multiplies the moduli of its materials (E and G of a
MAT1; E1, E2, G12, G1Z, G2Z of a MAT8) or its spring rates (PELAS, CELAS2, PBUSH); a mass factor
``f_M`` multiplies the densities and non-structural masses (and CONM2 masses and inertias); a
damping factor ``c_<substructure>`` the dampers' B (PDAMP, CDAMP2, PBUSH B1..B6) or CE and CR
(PVISC); a loss factor ``eta_<substructure>`` read from the deck's PARAM G and GE sets
GE = eta - G on the substructure's materials (MAT1, MAT8), PCOMP, PELAS, CELAS2 or PBUSH. Every
parameter kind works, as long as it scales all the stiffness (or mass) pieces of a substructure by
the same factor; a parameter acting on some pieces only (bending alone, say) has no card equivalent
and raises InputError.

When a material is shared with elements outside the updated substructure, or a property is split
between substructures, new MAT / property ids are created (above the deck's largest) and the
element cards that change are written too.

:func:`write_bdf_patch` writes only the changed cards (replace the cards with the same ids in the
deck, then add the new ones); :func:`write_bdf_updated` writes a complete deck that runs as is.
"""

from __future__ import annotations

import copy
import os
from pathlib import Path

import numpy as np

from ..errors import InputError
from .atomic import atomic_open, atomic_path
from .bdf import BdfResult, load_deck

MAT_STIFF = {"MAT1": ("e", "g"), "MAT8": ("e11", "e22", "g12", "g1z", "g2z")}


def substructure_factors(result: BdfResult, values=None, rtol: float = 1e-9) -> dict[str, tuple[float, float]]:
    """Stiffness and mass factor of every substructure at parameter values.

    Parameters
    ----------
    result : BdfResult
    values : array_like or mapping, optional
        Parameter values (default: the model's current values).

    Returns
    -------
    dict of str to (f_K, f_M)
        Relative to the deck's values; substructures at (1, 1) are included.
    """
    model = result.model
    th = model.theta(values)
    out = {}
    for i, s in enumerate(model.substructures):
        fs = []
        for pieces, theta, what in ((model.k_pieces, th.k, "stiffness"), (model.m_pieces, th.m, "mass")):
            t = np.array([theta[q] for q, p in enumerate(pieces) if p.substructure == i])
            if t.size == 0:
                fs.append(1.0)
                continue
            if np.ptp(t) > rtol * np.abs(t).max():
                names = [p.name for p in pieces if p.substructure == i]
                raise InputError(f"substructure '{s}': the parameters scale its {what} pieces differently "
                                 f"({dict(zip(names, np.round(t, 6)))}); no Nastran card expresses that")
            if not np.isfinite(t[0]) or t[0] <= 0:
                raise InputError(f"substructure '{s}': {what} factor {t[0]} is not positive")
            fs.append(float(t[0]))
        out[s] = (fs[0], fs[1])
    return out


def damping_factors(result: BdfResult, values=None, rtol: float = 1e-9) -> dict[str, float]:
    """Viscous damping factor of every substructure with dampers (CDAMP1/2, CBUSH B, CVISC).

    Returns
    -------
    dict of str to float
        Relative to the deck's values (:mod:`recalage.io.bdf_dampers`).
    """
    model = result.model
    if not model.c_pieces:
        return {}
    theta = model.theta(values).coefficients["C"]
    out = {}
    for i, s in enumerate(model.substructures):
        t = np.array([theta[q] for q, p in enumerate(model.c_pieces) if p.substructure == i])
        if t.size == 0:
            continue
        if np.ptp(t) > rtol * np.abs(t).max() or not np.isfinite(t[0]) or t[0] <= 0:
            raise InputError(f"substructure '{s}': its dampers are scaled by {np.round(t, 6).tolist()}; no Nastran "
                             "card expresses that")
        out[s] = float(t[0])
    return out


def loss_factors(result: BdfResult, values=None) -> dict[str, tuple[float, float]]:
    """(deck value, value at ``values``) of the loss factor of each substructure whose deck gave
    structural damping (PARAM G and GE, :mod:`recalage.io.bdf_structural`): its parameter
    ``eta_<substructure>``, or the deck's value when it has none (``dampers="fixed"``)."""
    eta0 = dict(result.conventions.get("loss_factors") or {})
    if not eta0:
        return {}
    model = result.model
    v = model.parse(values)
    names = model.parameter_names
    return {s: (e, float(v[names.index(f"eta_{s}")]) if f"eta_{s}" in names else e) for s, e in eta0.items()}


def _set_ge(card, ge: float) -> None:
    if card.type == "PBUSH":
        card.GEi = [ge if g is not None else None for g in (card.GEi or [])] if any(
            g is not None for g in (card.GEi or [])) else [ge]
    else:
        card.ge = ge


def _write_loss_factors(up: "_DeckUpdate", result: BdfResult, values) -> dict[str, float]:
    """GE = eta_s - G on the cards of each substructure whose loss factor changed (a material or property
    shared with other substructures is copied first); returns the new GE by substructure."""
    changed = {s: e for s, (e0, e) in loss_factors(result, values).items() if e != e0}
    if not changed:
        return {}
    bdf = up.bdf
    p = bdf.params.get("G")
    g = float(p.values[0]) if p is not None and p.values else 0.0
    prop_elems, mat_props, conrod_mats = _uses(bdf)  # as the deck is now (after the stiffness and mass pass)
    out = {}
    for s, eta in changed.items():
        ge = eta - g
        if ge < -1e-12 * max(g, 1e-300):
            raise InputError(f"substructure '{s}': loss factor {eta:.6g} is below PARAM G = {g:g}; no GE expresses it "
                             "(lower PARAM G in the deck and read it again)", source=up.source)
        ge = out[s] = max(ge, 0.0)
        mine = [eid for eid, lab in up.sub_of.items() if lab == s and eid in bdf.elements]
        pids = set()
        for eid in mine:
            e = bdf.elements[eid]
            if e.type == "CELAS2":
                e.ge = ge
                up.change("E", eid, e)
            elif e.type == "CONROD":
                mat = bdf.materials[e.mid]
                if conrod_mats.get(e.mid, set()) != {eid} or e.mid in mat_props:
                    mat = up.new_material(mat)
                    e.mid = mat.mid
                    up.change("E", eid, e)
                _set_ge(mat, ge)
                up.change("M", mat.mid, mat)
            elif isinstance(getattr(e, "pid", None), (int, np.integer)) and e.pid in bdf.properties \
                    and e.type not in ("CDAMP1", "CDAMP2", "CVISC"):
                pids.add(int(e.pid))
        for pid in sorted(pids):
            prop = up.own_property(pid, s, prop_elems.get(pid, []))
            write = prop.pid != pid  # a clone for this substructure
            if prop.type in ("PELAS", "PCOMP", "PBUSH"):
                _set_ge(prop, ge)
                write = True
            else:
                mapping = {}
                for mid in _mids(prop):
                    mat = bdf.materials[mid]
                    if not (mat_props.get(mid, set()) <= {prop.pid} and mid not in conrod_mats):
                        mat = up.new_material(mat)
                        mapping[mid] = mat.mid
                    _set_ge(mat, ge)
                    up.change("M", mat.mid, mat)
                _set_mids(prop, mapping)
                write = write or bool(mapping)
            if write:
                up.change("P", prop.pid, prop)
    return out


DAMPER_PROPERTIES = {"CDAMP1": "PDAMP", "CVISC": "PVISC", "CBUSH": "PBUSH"}


class _DeckUpdate:
    """A deck read again to be written with new values: its cards, new ids, the cards that change.

    Attributes
    ----------
    bdf : pyNastran BDF
        Not cross-referenced; its cards are changed in place.
    sub_of : dict of int to str
        Element id -> substructure label of the model.
    changed : dict of (str, int) to card
        ``("M" | "P" | "E", id)`` -> the material, property or element card that changed.
    """

    def __init__(self, result: BdfResult):
        self.bdf = load_deck(result.source, xref=False)
        self.source = str(result.source)
        self.sub_of = {int(e): s for s, ids in result.elements.items() for e in ids}
        self.changed: dict[tuple, object] = {}
        self._next_pid = max(list(self.bdf.properties) + [0]) + 1
        self._next_mid = max(list(self.bdf.materials) + [0]) + 1

    def change(self, kind: str, card_id: int, card) -> None:
        self.changed[(kind, card_id)] = card

    def own_property(self, pid: int, s: str, users):
        """Property ``pid`` for substructure ``s`` alone: itself, or a clone with a new id (the
        elements of ``s`` among ``users`` moved onto it) when elements of other substructures use it."""
        prop = self.bdf.properties[pid]
        if all(self.sub_of.get(e) == s for e in users):
            return prop
        prop = copy.deepcopy(prop)
        prop.pid = self._next_pid
        self.bdf.properties[prop.pid] = prop
        self._next_pid += 1
        for e in users:
            if self.sub_of.get(e) == s:
                self.bdf.elements[e].pid = prop.pid
                self.change("E", e, self.bdf.elements[e])
        return prop

    def new_material(self, mat):
        """A copy of material card ``mat`` under a new id (above the deck's largest)."""
        mat = copy.deepcopy(mat)
        mat.mid = self._next_mid
        self.bdf.materials[mat.mid] = mat
        self._next_mid += 1
        return mat


def _scale_damper_property(prop, fc: float) -> None:
    if prop.type == "PDAMP":
        prop.b *= fc
    elif prop.type == "PVISC":
        prop.ce *= fc
        prop.cr = None if prop.cr is None else prop.cr * fc
    elif prop.type == "PBUSH":
        prop.Bi = [None if b is None else b * fc for b in prop.Bi]


def _scale_dampers(up: _DeckUpdate, result: BdfResult, values) -> None:
    """Multiply the damping of each damper substructure by its factor (cloning a shared property)."""
    bdf = up.bdf
    for s, fc in damping_factors(result, values).items():
        if fc == 1.0:
            continue
        mine = [e for e, lab in up.sub_of.items() if lab == s and e in bdf.elements
                and bdf.elements[e].type in ("CDAMP1", "CDAMP2", "CVISC", "CBUSH")]
        done = set()
        for eid in mine:
            e = bdf.elements[eid]
            if e.type == "CDAMP2":
                e.b *= fc
                up.change("E", eid, e)
                continue
            pid = int(e.pid)
            if pid in done:
                continue
            users = [k for k, x in bdf.elements.items() if getattr(x, "pid", None) == pid]  # as the deck is now
            prop = up.own_property(pid, s, users)
            _scale_damper_property(prop, fc)
            up.change("P", prop.pid, prop)
            done.add(prop.pid)


def _mids(prop) -> list[int]:
    if prop.type == "PSHELL":
        return sorted({m for m in (prop.mid1, prop.mid2, prop.mid3, prop.mid4) if m})
    if prop.type == "PCOMP":
        return sorted(set(prop.mids))
    return [prop.mid] if getattr(prop, "mid", None) else []


def _set_mids(prop, mapping: dict) -> None:
    if prop.type == "PSHELL":
        for a in ("mid1", "mid2", "mid3", "mid4"):
            v = getattr(prop, a)
            if v in mapping:
                setattr(prop, a, mapping[v])
    elif prop.type == "PCOMP":
        prop.mids = [mapping.get(m, m) for m in prop.mids]
    elif getattr(prop, "mid", None) in mapping:
        prop.mid = mapping[prop.mid]


def _scale_material(mat, fk: float, fm: float) -> None:
    if mat.type not in MAT_STIFF:
        raise InputError(f"material {mat.mid} is a {mat.type}; only MAT1 and MAT8 can be updated")
    for a in MAT_STIFF[mat.type]:
        v = getattr(mat, a)
        if v is not None:
            setattr(mat, a, v * fk)
    if mat.rho:
        mat.rho = mat.rho * fm


def _scale_nsm(card, fm: float) -> None:
    nsm = getattr(card, "nsm", None)
    if nsm is None:
        return
    card.nsm = [x * fm for x in nsm] if isinstance(nsm, list) else nsm * fm


def _uses(bdf):
    """(property -> its elements, material -> its properties, CONROD material -> its elements)."""
    prop_elems: dict[int, list[int]] = {}
    for eid, e in bdf.elements.items():
        pid = getattr(e, "pid", None)
        if isinstance(pid, (int, np.integer)) and pid in bdf.properties:
            prop_elems.setdefault(int(pid), []).append(int(eid))
    mat_props: dict[int, set] = {}
    for pid, p in bdf.properties.items():
        for m in _mids(p):
            mat_props.setdefault(m, set()).add(pid)
    conrod_mats: dict[int, set] = {}
    for eid, e in bdf.elements.items():
        if e.type == "CONROD":
            conrod_mats.setdefault(e.mid, set()).add(eid)
    return prop_elems, mat_props, conrod_mats


def _scale_property(up: _DeckUpdate, prop, fk: float, fm: float, mat_props: dict, conrod_mats: dict) -> None:
    """Scale a property of one substructure: spring rates, or its materials (a copy of a material
    other properties or CONRODs use too) and non-structural mass."""
    if prop.type == "PELAS":
        prop.k = prop.k * fk
    elif prop.type == "PBUSH":
        prop.Ki = [None if k is None else k * fk for k in prop.Ki]
    else:
        mapping = {}
        for mid in _mids(prop):
            mat = up.bdf.materials.get(mid)
            if mat is None:
                raise InputError(f"{prop.type} {prop.pid}: material {mid} is not defined", source=up.source)
            if not (mat_props.get(mid, set()) <= {prop.pid} and mid not in conrod_mats):  # shared: a copy
                mat = up.new_material(mat)
                mapping[mid] = mat.mid
            _scale_material(mat, fk, fm)
            up.change("M", mat.mid, mat)
        _set_mids(prop, mapping)
        _scale_nsm(prop, fm)
    up.change("P", prop.pid, prop)


def _scale_element(up: _DeckUpdate, eid: int, e, fk: float, fm: float) -> None:
    """Scale the values an element card holds itself (CONM2 mass, CELAS2 rate, CONROD material)."""
    if e.type == "CONM2":
        e.mass *= fm
        e.I = [x * fm for x in e.I]
    elif e.type == "CELAS2":
        e.k *= fk
    elif e.type == "CONROD":
        mat = up.new_material(up.bdf.materials[e.mid])
        _scale_material(mat, fk, fm)
        e.mid = mat.mid
        _scale_nsm(e, fm)
        up.change("M", mat.mid, mat)
    else:
        return
    up.change("E", eid, e)


def _updated_deck(result: BdfResult, values):
    """(deck with the updated cards, substructure factors, the changed cards by (kind, id))."""
    factors = substructure_factors(result, values)
    up = _DeckUpdate(result)
    bdf = up.bdf
    prop_elems, mat_props, conrod_mats = _uses(bdf)
    elems = {**bdf.elements, **bdf.masses}
    for s, (fk, fm) in factors.items():
        if fk == 1.0 and fm == 1.0:
            continue
        mine = [eid for eid, lab in up.sub_of.items() if lab == s]
        pids = {int(elems[e].pid) for e in mine
                if isinstance(getattr(elems[e], "pid", None), (int, np.integer)) and elems[e].pid in bdf.properties}
        for pid in sorted(pids):  # a property split between substructures: a clone for this one
            _scale_property(up, up.own_property(pid, s, prop_elems.get(pid, [])), fk, fm, mat_props, conrod_mats)
        for eid in mine:
            _scale_element(up, eid, elems[eid], fk, fm)
    _scale_dampers(up, result, values)
    _write_loss_factors(up, result, values)
    return bdf, factors, up.changed


def write_bdf_patch(path: str | os.PathLike, result: BdfResult, values=None) -> Path:
    """Write the updated material, property and element cards of a model (atomically).

    Parameters
    ----------
    path : path-like
        Output file (e.g. ``updated_properties.bdf``).
    result : BdfResult
        As returned by :func:`recalage.io.bdf.read_bdf`.
    values : array_like or mapping, optional
        Parameter values (default: the model's current ones).

    Returns
    -------
    Path
        The file written. Its header lists the factors applied per substructure.
    """
    bdf, factors, changed = _updated_deck(result, values)
    order = {"M": 0, "P": 1, "E": 2}
    with atomic_open(path, "w") as f:
        f.write(f"$ recalage: updated cards for {result.source.name}\n")
        f.write("$ Replace the cards with the same ids in the deck (new ids are above the deck's largest)\n")
        for s, (fk, fm) in factors.items():
            if (fk, fm) != (1.0, 1.0):
                f.write(f"$   substructure {s}: stiffness x {fk:.10g}, mass x {fm:.10g}\n")
        for s, fc in damping_factors(result, values).items():
            if fc != 1.0:
                f.write(f"$   substructure {s}: viscous damping x {fc:.10g}\n")
        for s, (e0, e) in loss_factors(result, values).items():
            if e != e0:
                f.write(f"$   substructure {s}: loss factor {e0:.10g} -> {e:.10g} (GE = loss factor - PARAM G)\n")
        for (kind, _), card in sorted(changed.items(), key=lambda kv: (order[kv[0][0]], kv[0][1])):
            card.comment = ""
            f.write(card.write_card(size=16))
    return Path(path)


def write_bdf_updated(path: str | os.PathLike, result: BdfResult, values=None) -> Path:
    """Write the whole deck (INCLUDEs merged) with the updated cards; runs in Nastran as is."""
    bdf, _, _ = _updated_deck(result, values)
    with atomic_path(path) as tmp:
        bdf.write_bdf(str(tmp), size=16, close=True)
    return Path(path)
