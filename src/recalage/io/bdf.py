"""Nastran bulk data (BDF) into a :class:`recalage.model.Model`, through pyNastran.

``read_bdf(path)`` reads a deck (INCLUDEs followed), checks that every card that would change
the mechanics is supported, and builds the model with :class:`recalage.model.ModelBuilder` and
the element routines of :mod:`recalage.fe`. Substructures are the property ids by default
(labels ``"PBAR 1"``, ``"PSHELL 3"``, ``"CONM2"``, ``"CELAS2"``) or element sets given by the
caller. Conventions are Nastran's (docs/inputs.md): lumped mass unless PARAM COUPMASS > 0, WTMASS,
K6ROT for shells, AUTOSPC of singular grid directions, grid DOFs in their CD systems.
"""

from __future__ import annotations

import contextlib
import io as _io
import logging
import os
import warnings
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Mapping

import numpy as np

from ..errors import InputError, ModelError
from ..model import Model, ModelBuilder
from . import bdf_elements as el
from .bdf_autospc import nodal_autospc
from .bdf_errors import CardFault, pynastran_error, relocate, unsupported_cards
from .bdf_frames import coord_basis, to_basic
from .bdf_structural import attach_structural_damping

log = logging.getLogger(__name__)

SUPPORTED = {
    "GRID", "CORD1R", "CORD1C", "CORD1S", "CORD2R", "CORD2C", "CORD2S",
    "CBAR", "CBEAM", "CROD", "CONROD", "PBAR", "PBARL", "PBEAM", "PBEAML", "PROD",
    "CQUAD4", "CTRIA3", "PSHELL", "PCOMP", "MAT1", "MAT8",
    "CELAS1", "CELAS2", "PELAS", "CBUSH", "PBUSH", "CONM2", "RBE2", "SPC", "SPC1", "SPCADD",
    "PARAM", "ENDDATA",
    "CDAMP1", "CDAMP2", "PDAMP", "CVISC", "PVISC",  # viscous dampers: the model's C (io/bdf_dampers.py)
}
#: Cards with no effect on the stiffness, mass or constraints of a real eigenvalue analysis.
NON_MECHANICAL = {
    "EIGRL", "EIGR", "EIGB", "EIGC", "USET", "USET1", "SUPORT", "SUPORT1",
    "FORCE", "FORCE1", "FORCE2", "MOMENT", "MOMENT1", "MOMENT2", "LOAD", "GRAV", "PLOAD", "PLOAD1",
    "PLOAD2", "PLOAD4", "RFORCE", "TEMP", "TEMPD", "DLOAD", "RLOAD1", "RLOAD2", "TLOAD1", "TLOAD2",
    "DAREA", "DELAY", "DPHASE", "TABLED1", "TABLED2", "TABLED3", "TABLED4", "TABLEM1", "TABLEM2",
    "TABLEM3", "TABLEM4", "TABDMP1", "FREQ", "FREQ1", "FREQ2", "FREQ3", "FREQ4", "FREQ5", "TSTEP",
    "NLPARM", "SET1", "SET3", "PLOTEL", "MAT4", "MAT5", "DESVAR", "DVPREL1", "DVPREL2", "DRESP1",
    "DRESP2", "DCONSTR", "DCONADD", "DOPTPRM", "DEQATN", "DTI", "MATT1", "MATT8",
}
#: PARAMs that recalage applies; other PARAMs are output or solution controls (logged).
APPLIED_PARAMS = ("WTMASS", "COUPMASS", "K6ROT", "AUTOSPC", "G", "W3", "W4")  # G, W3, W4: io/bdf_structural.py


@dataclass(frozen=True)
class BdfResult:
    """A Nastran deck read into a model.

    Attributes
    ----------
    model : Model
        Affine model; parameters ``K_<substructure>`` and ``M_<substructure>`` (factors) unless
        other specs were given.
    substructure_of_property : dict of int to str
        Property id -> substructure label (for the default, property-based substructures; with
        caller element sets, the label of the property's elements when they all share one).
    elements : dict of str to ndarray
        Substructure label -> element ids (Nastran EIDs, including CONM2 and springs).
    node_ids : ndarray, shape (n,)
        Grid ids (sorted).
    node_xyz : ndarray, shape (n, 3)
        Basic coordinates.
    node_frames : ndarray, shape (n, 3, 3)
        Displacement axes (CD) of each grid as columns in basic axes: u_basic = F @ u_cd.
    source : Path
        The deck (absolute); read again by :func:`recalage.io.bdf_write.write_bdf_patch`.
    conventions : dict
        What was applied: ``lumped``, ``wtmass``, ``k6rot``, ``autospc``, ``spc_id``, ``ignored_cards``.
    autospc_fixed : ndarray, shape (k, 2)
        (grid, component 1..6) removed by AUTOSPC.
    """

    model: Model
    substructure_of_property: dict
    elements: dict
    node_ids: np.ndarray
    node_xyz: np.ndarray
    node_frames: np.ndarray
    source: Path
    conventions: dict = field(default_factory=dict)
    autospc_fixed: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), np.int64))

    def to_basic(self, nodal: np.ndarray) -> np.ndarray:
        """Nodal 6-vectors (n_nodes, 6[, k]) of :meth:`DofMap.nodal` from CD axes to basic axes."""
        return to_basic(nodal, self.node_frames)


# --------------------------------------------------------------------------- pyNastran reading
def model_and_frames(model, frames=None):
    """(Model, node DOF frames) from a Model or a BdfResult (whose CD frames are the default)."""
    if isinstance(model, BdfResult):
        return model.model, (model.node_frames if frames is None else frames)
    return model, frames


#: Cards pyNastran compiles into Python functions (``exec``) when it cross-references them; recalage
#: never needs them for modes, so pyNastran keeps them as unparsed text (listed as ignored).
COMPILED_CARDS = ("DEQATN", "DRESP2", "DRESP3", "DVPREL2", "DVMREL2", "DVCREL2")
def _safe_bdf():
    """A pyNastran BDF that never reads comment directives and reports the card it fails on."""
    from pyNastran.bdf.bdf import BDF

    class SafeBDF(BDF):
        def _check_pynastran_header(self, lines, check_header=True):  # directives are never read
            return None

        def _parse_cards_list(self, cards_list, strict=True):
            self._recalage_iline = {id(c[2]): int(c[3][1]) for c in cards_list if c[3] is not None}
            self._recalage_last = None
            return super()._parse_cards_list(cards_list, strict=strict)

        def add_card(self, card_lines, card_name, comment="", ifile=None, is_list=True, has_none=True):
            iline = getattr(self, "_recalage_iline", {}).get(id(card_lines))
            if iline is not None:
                self._recalage_last = iline
            try:
                return super().add_card(card_lines, card_name, comment=comment, ifile=ifile, is_list=is_list,
                                        has_none=has_none)
            except Exception as exc:
                raise CardFault(card_name, getattr(self, "_recalage_last", None), exc) from exc

    bdf = SafeBDF(debug=None, log=None)
    bdf.disable_cards(COMPILED_CARDS)
    return bdf


def load_deck(path: str | os.PathLike, *, xref: bool = True, deck=None):
    """Read a deck with pyNastran, safely; any failure becomes an InputError naming the file and line.

    The deck and its INCLUDEs are read by :func:`recalage.io.bdf_text.read_deck_text` (pyNastran
    comment directives neutralised, INCLUDEs resolved by recalage); pyNastran parses the merged text
    and never opens a file or runs code from the deck (:data:`COMPILED_CARDS` stay unparsed).

    Parameters
    ----------
    path : path-like
    xref : bool
        Cross-reference the cards (as pyNastran's ``read_bdf``).
    deck : DeckText, optional
        The deck's text when already read.

    Returns
    -------
    pyNastran BDF
        With ``bdf.recalage_deck`` the :class:`~recalage.io.bdf_text.DeckText` it was read from.
    """
    from .bdf_text import read_deck_text

    p = Path(path)
    if deck is None:
        deck = read_deck_text(p)
    try:
        bdf = _safe_bdf()
    except ImportError as exc:  # pragma: no cover - pyNastran is a dependency
        from ..errors import MissingDependencyError

        raise MissingDependencyError("pyNastran", "reading Nastran decks") from exc
    punch = True if p.suffix.lower() == ".pch" else None  # None: guess the deck sections
    stage = "parse"
    try:
        with contextlib.redirect_stdout(_io.StringIO()), contextlib.redirect_stderr(_io.StringIO()), \
                warnings.catch_warnings():
            warnings.simplefilter("ignore")  # pyNastran's own warnings; recalage checks what it uses
            bdf.read_bdf(_io.StringIO(deck.text), xref=False, punch=punch, validate=False)
            stage = "validate"
            bdf.validate()
            if xref:
                stage = "xref"
                bdf.cross_reference(xref=True)
            bdf._xref = xref
    except InputError:
        raise
    except Exception as exc:  # pyNastran raises many types for a malformed deck
        raise pynastran_error(deck, exc, stage) from None
    bdf.recalage_deck = deck
    return bdf


def _param(bdf, name, default):
    p = bdf.params.get(name)
    if p is None or not p.values:
        return default
    return p.values[0]


def _check_cards(bdf, source: str) -> list[str]:
    counts = Counter({k: v for k, v in bdf.card_count.items() if v})
    bad = {k: v for k, v in counts.items() if k not in SUPPORTED and k not in NON_MECHANICAL}
    if bad:
        raise unsupported_cards(bdf.recalage_deck, bad, known=bdf.cards_to_read)
    ignored = sorted(k for k in counts if k in NON_MECHANICAL)
    if ignored:
        log.info("%s: cards without effect on the modes ignored: %s", source, ", ".join(ignored))
    return ignored


def _spc_id(bdf, spc_id, source):
    if spc_id is not None:
        return int(spc_id)
    ids = set(bdf.spcs) | set(bdf.spcadds)
    chosen = None
    ccd = getattr(bdf, "case_control_deck", None)
    if ccd is not None:
        for _, sub in sorted(ccd.subcases.items()):
            with contextlib.suppress(Exception):
                if sub.has_parameter("SPC"):
                    v = int(sub.get_parameter("SPC")[0])
                    if chosen is not None and v != chosen:
                        raise InputError(f"subcases use different SPC sets ({chosen}, {v}); pass spc_id",
                                         source=source)
                    chosen = v
    if chosen is not None:
        if chosen not in ids:
            raise InputError(f"the case control selects SPC = {chosen}, which is not defined", source=source)
        return chosen
    if len(ids) == 1:
        return next(iter(ids))
    if len(ids) > 1:
        raise InputError(f"the deck defines SPC sets {sorted(ids)} and no case control selects one; pass spc_id",
                         source=source)
    return None


def _element_labels(bdf, substructures, source):
    if substructures is None:
        return {}
    known = set(bdf.elements) | set(bdf.masses)
    out = {}
    for label, eids in substructures.items():
        for e in np.atleast_1d(np.asarray(list(eids) if not isinstance(eids, (int, np.integer)) else [eids])):
            e = int(e)
            if e not in known:
                raise InputError(f"substructure '{label}': element {e} does not exist", source=source)
            if e in out:
                raise InputError(f"element {e} is in two substructures ('{out[e]}' and '{label}')", source=source)
            out[e] = str(label)
    return out


def read_bdf(path: str | os.PathLike, *, substructures: Mapping[str, Iterable[int]] | None = None,
             spc_id: int | None = None, mass: str | None = None, parameters=None,
             name: str | None = None, dampers: str = "factors") -> BdfResult:
    """Read a Nastran deck into a model.

    Parameters
    ----------
    path : path-like
        The deck (``.bdf``/``.dat``, with or without executive and case control; INCLUDE followed).
    substructures : mapping of str to iterable of int, optional
        Substructure label -> element ids. Elements not listed keep their property label.
    spc_id : int, optional
        SPC set to apply (default: the case control's ``SPC =``, or the only set).
    mass : {"lumped", "coupled"}, optional
        Override PARAM COUPMASS.
    parameters : sequence of ParameterSpec, optional
        Passed to :meth:`ModelBuilder.build` (default None: a K and an M factor per substructure).
    name : str, optional
        Model name (default: the file stem).
    dampers : {"factors", "fixed", "none"}
        Viscous dampers (CDAMP1/PDAMP, CDAMP2, CBUSH with PBUSH B, CVISC/PVISC) as the model's
        viscous damping C: with a factor parameter ``c_<substructure>`` each (``"factors"``, the
        default unless ``parameters=()``), at their deck values (``"fixed"``), or left out
        (``"none"``, logged). See :mod:`recalage.io.bdf_dampers`.

    Returns
    -------
    BdfResult

    Raises
    ------
    InputError
        An unreadable deck, an unsupported card (named with its count), a bad value.
    """
    if dampers not in ("factors", "fixed", "none"):
        raise InputError(f"dampers must be 'factors', 'fixed' or 'none', not {dampers!r}")
    bdf = load_deck(path)
    try:
        return _build(bdf, path, substructures, spc_id, mass, parameters, name, dampers)
    except InputError as exc:
        raise relocate(exc, bdf.recalage_deck) from None


@dataclass(frozen=True)
class _Conventions:
    """The PARAMs and options that shape the model: mass convention, WTMASS, K6ROT, AUTOSPC."""

    lumped: bool
    wtmass: float
    k6rot: float
    autospc: bool


def _conventions(bdf, mass, source) -> _Conventions:
    """PARAM WTMASS, COUPMASS (or ``mass``), K6ROT and AUTOSPC, checked; other PARAMs logged."""
    for p in sorted(bdf.params):
        if p not in APPLIED_PARAMS:
            log.info("%s: PARAM %s does not affect the model; ignored", source, p)
    try:
        wtmass = float(_param(bdf, "WTMASS", 1.0))
        coupmass = float(_param(bdf, "COUPMASS", -1))
        k6rot = float(_param(bdf, "K6ROT", 100.0))
    except (TypeError, ValueError) as exc:
        raise InputError(f"PARAM value is not a number: {exc}", source=source) from None
    autospc = str(_param(bdf, "AUTOSPC", "YES")).upper() != "NO"
    if not np.isfinite(wtmass) or wtmass <= 0:
        raise InputError(f"PARAM WTMASS must be positive, got {wtmass}", source=source)
    if mass is not None and mass not in ("lumped", "coupled"):
        raise InputError(f"mass must be 'lumped' or 'coupled', not {mass!r}")
    lumped = (coupmass <= 0) if mass is None else mass == "lumped"
    return _Conventions(lumped, wtmass, k6rot, autospc)


def _grids(bdf, source):
    """(node ids (n,), basic coordinates (n, 3), CD displacement axes (n, 3, 3)) of the GRIDs."""
    if not bdf.nodes:
        raise InputError("the deck has no GRID", source=source)
    node_ids = np.array(sorted(bdf.nodes), dtype=np.int64)
    try:
        xyz = np.array([bdf.nodes[n].get_position() for n in node_ids], dtype=float)
    except Exception as exc:
        raise InputError(f"cannot place the grids in the basic system: {exc}", source=source) from None
    if not np.all(np.isfinite(xyz)):
        bad = int(node_ids[np.argmax(~np.isfinite(xyz).all(axis=1))])
        raise InputError(f"GRID {bad} has a non-finite coordinate", source=source)
    frames = np.tile(np.eye(3), (len(node_ids), 1, 1))
    cds = np.array([bdf.nodes[n].cd or 0 for n in node_ids])
    for cd in np.unique(cds[cds != 0]):
        rows = np.nonzero(cds == cd)[0]
        coord = bdf.coords.get(int(cd))
        if coord is None:
            raise InputError(f"GRID {int(node_ids[rows[0]])}: CD {int(cd)} is not defined", source=source)
        frames[rows] = coord_basis(coord, xyz[rows])
    return node_ids, xyz, frames


#: element cards and the routine of :mod:`recalage.io.bdf_elements` that converts them, in order
_LINE_CARDS = (("CBAR", el.line_blocks), ("CBEAM", el.line_blocks), ("CROD", el.rod_blocks),
               ("CONROD", el.rod_blocks), ("CELAS1", el.scalar_blocks), ("CELAS2", el.scalar_blocks))


def _element_blocks(ctx, bdf, k6rot, source):
    """(element blocks, damper blocks) of every element and mass card of the deck."""
    from .bdf_dampers import damper_blocks

    by_type: dict[str, list] = {}
    for e in list(bdf.elements.values()) + list(bdf.masses.values()):
        by_type.setdefault(e.type, []).append(e)
    dblocks = damper_blocks(ctx, by_type, bdf)  # before the CBUSH stiffness (B of the same cards)
    blocks = []
    for card, convert in _LINE_CARDS:
        blocks += convert(ctx, by_type.pop(card, []), card)
    blocks += el.cbush_blocks(ctx, by_type.pop("CBUSH", []), bdf)
    blocks += el.conm2_blocks(ctx, by_type.pop("CONM2", []), bdf)
    shells = {t: by_type.pop(t) for t in ("CQUAD4", "CTRIA3") if t in by_type}
    if shells:
        from .bdf_shells import shell_blocks

        blocks += shell_blocks(ctx, shells, bdf, k6rot=k6rot)
    if by_type:  # pragma: no cover - _check_cards lets only supported types through
        raise InputError(f"element types not converted: {sorted(by_type)}", source=source)
    return blocks, dblocks


def _fixed_components(bdf, sid, node_ids, source) -> dict[int, list[int]]:
    """Grid -> fixed components (0..5) from the SPC set ``sid`` and the GRIDs' PS fields."""
    fixed_nodes: dict[int, set] = {}
    if sid is not None:
        try:
            spc = bdf.get_SPCx_node_ids_c1(sid)
        except Exception as exc:
            raise InputError(f"SPC set {sid}: {exc}", source=source) from None
        for nid, comps in spc.items():
            fixed_nodes.setdefault(int(nid), set()).update(str(comps))
    for nid in node_ids:
        ps = bdf.nodes[int(nid)].ps
        if ps:
            fixed_nodes.setdefault(int(nid), set()).update(str(ps))
    out = {}
    for nid, comps in fixed_nodes.items():
        cc = sorted({int(c) - 1 for c in comps if c.isdigit() and c != "0"})
        if nid not in bdf.nodes:
            raise InputError(f"SPC on grid {nid}, which is not defined", source=source)
        if cc:
            out[nid] = cc
    return out


def _rigid_links(bdf, ctx, source) -> list[tuple[int, list[int], list[int]]]:
    """(independent grid, dependent grids, components 0..5) of every RBE2."""
    links = []
    for r in bdf.rigid_elements.values():
        if r.type != "RBE2":  # pragma: no cover - guarded by _check_cards
            raise InputError(f"rigid element {r.type} {r.eid} is not supported", source=source)
        gm = [int(g) for g in r.Gmi]
        ix = ctx.index([int(r.gn)] + gm, f"RBE2 {r.eid}")
        if not np.allclose(ctx.frames[ix], np.eye(3)):
            raise InputError(f"RBE2 {r.eid}: grids with a displacement system CD other than basic are not "
                             "supported on rigid elements", source=source)
        comps = sorted({int(c) - 1 for c in str(r.cm) if c in "123456"})
        if not comps or not gm:
            raise InputError(f"RBE2 {r.eid}: no dependent grid or component", source=source)
        links.append((int(r.gn), gm, comps))
    return links


def _with_dampers(model, dblocks, dampers, parameters, source):
    """The model with the deck's dampers as its viscous damping C (or without, ``dampers='none'``)."""
    if dblocks and dampers == "none":
        log.info("%s: %d damper(s) left out (dampers='none')", source, sum(x.n_elem for x in dblocks))
    elif dblocks:
        from .bdf_dampers import attach_dampers

        none = parameters == "none" or (isinstance(parameters, (list, tuple)) and not parameters)
        model = attach_dampers(model, dblocks, parameters=dampers == "factors" and not none, source=source)
    return model


def _property_substructures(bdf, label) -> dict:
    """Property id -> substructure label (a sorted list when the property's elements are split)."""
    prop_sub: dict[int, set] = {}
    for e in bdf.elements.values():
        pid = getattr(e, "pid", None)
        if isinstance(pid, (int, np.integer)) and pid > 0:
            prop_sub.setdefault(int(pid), set()).add(label(int(e.eid), f"{e.pid_ref.type} {pid}")
                                                     if e.pid_ref is not None else str(pid))
    return {p: next(iter(s)) if len(s) == 1 else sorted(s) for p, s in prop_sub.items()}


def _build(bdf, path, substructures, spc_id, mass, parameters, name, dampers="factors") -> BdfResult:
    """The model of a deck pyNastran has read (errors name the main deck; relocated by read_bdf)."""
    source = str(path)
    ignored = _check_cards(bdf, source)
    conv = _conventions(bdf, mass, source)
    node_ids, xyz, frames = _grids(bdf, source)
    user = _element_labels(bdf, substructures, source)

    def label(eid: int, default: str) -> str:
        return user.get(eid, default)

    ctx = el.Context(node_ids, xyz, frames, label, conv.lumped, conv.wtmass, source)
    blocks, dblocks = _element_blocks(ctx, bdf, conv.k6rot, source)
    b = ModelBuilder(name or Path(path).stem)
    b.add_nodes(node_ids, xyz)
    for blk in blocks:
        b.add_block(blk)
    sid = _spc_id(bdf, spc_id, source)
    for nid, comps in _fixed_components(bdf, sid, node_ids, source).items():
        b.fix(nid, comps)
    for link in _rigid_links(bdf, ctx, source):
        b.add_rigid_link(*link)
    try:
        model = b.build(parameters, autospc=conv.autospc)
    except ModelError as exc:
        raise InputError(f"the deck does not make a model: {exc}", source=source) from None
    fixed = np.zeros((0, 2), np.int64)
    if conv.autospc:
        model, fixed = nodal_autospc(model)
    model = _with_dampers(model, dblocks, dampers, parameters, source)
    none = parameters == "none" or (isinstance(parameters, (list, tuple)) and not parameters)
    model, eta = attach_structural_damping(bdf, model, source, "fixed" if dampers == "factors" and none else dampers)
    subs = model.substructures
    sub_elems = {s: model.elements.ids[model.elements.substructure == i] for i, s in enumerate(subs)}
    conventions = dict(lumped=conv.lumped, wtmass=conv.wtmass, k6rot=conv.k6rot, autospc=conv.autospc, spc_id=sid,
                       ignored_cards=ignored, dampers=0 if dampers == "none" else sum(x.n_elem for x in dblocks),
                       loss_factors=eta)
    return BdfResult(model, _property_substructures(bdf, label), sub_elems, node_ids, xyz, frames,
                     Path(path).resolve(), conventions, fixed)
