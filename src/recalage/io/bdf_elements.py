"""Element blocks from pyNastran cards: CBAR, CBEAM, CROD/CONROD, CELAS1/2 (CDAMP1/2), CBUSH, CONM2.

Every function takes the cards of one type and a :class:`Context` (node table, displacement
frames, substructure labels, mass conventions) and returns :class:`~recalage.fe.ElementBlock`
objects in the grids' displacement axes. Values are read card by card (parsing); matrices are
built vectorised over the elements by :mod:`recalage.fe`.

Nastran conventions followed (docs/inputs.md):

- Lumped mass (the default, PARAM COUPMASS <= 0): CBAR and CROD carry (rho A + NSM) L / 2 on the
  three translations of each end and no rotary inertia; CBEAM adds the torsional inertia
  rho (I1 + I2) L / 2 about its axis. With COUPMASS > 0 the consistent matrices of
  :func:`recalage.fe.frame3d` are used (CROD: consistent translations).
- Shear flexibility: PBAR K1/K2 blank or 0 -> none (Euler-Bernoulli), otherwise Timoshenko with
  shear area K A; PBEAM K1/K2 default 1.0; PBARL/PBEAML: shear area 1.0 A (what MSC.Nastran's
  printed frequencies of the shared deck imply).
- WTMASS multiplies every mass (density, NSM and CONM2 alike).
"""

from __future__ import annotations

import dataclasses
import logging
import re
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..errors import InputError
from ..fe.block import ElementBlock
from ..fe.frame3d import frame3d, local_axes
from ..fe.masses import point_masses, skew
from .bdf_frames import coord_basis, rotate_block
from .bdf_sections import section

log = logging.getLogger(__name__)

BIG_SHEAR = 1e8  # pyNastran's value for a blank PBAR K1/K2
#: Shear factor of PBARL/PBEAML sections (PBEAM's default). The shared MSC.Nastran deck
#: (tests/data/nastran) matches within 0.6 % with it; without shear flexibility it is off by 1-27 %.
LIBRARY_SHEAR_FACTOR = 1.0


@dataclass
class Context:
    """What element conversion needs from the deck.

    Attributes
    ----------
    node_ids : ndarray, shape (n,)
        Sorted grid ids.
    xyz : ndarray, shape (n, 3)
        Basic coordinates.
    frames : ndarray, shape (n, 3, 3)
        Displacement axes (columns) of each grid.
    label : callable
        ``label(card_name, eid, property_label)`` -> substructure label.
    lumped : bool
    wtmass : float
    source : str
    """

    node_ids: np.ndarray
    xyz: np.ndarray
    frames: np.ndarray
    label: Callable[[int, str], str]
    lumped: bool
    wtmass: float
    source: str

    def index(self, nids, what: str) -> np.ndarray:
        q = np.asarray(nids, dtype=np.int64)
        pos = np.clip(np.searchsorted(self.node_ids, q), 0, max(len(self.node_ids) - 1, 0))
        bad = (len(self.node_ids) == 0) | (self.node_ids[pos] != q)
        if np.any(bad):
            raise InputError(f"{what} uses grid {int(q[bad].ravel()[0])}, which is not defined", source=self.source)
        return pos


def _finite(where: str, source: str, **values) -> None:
    for k, v in values.items():
        if v is None or not np.all(np.isfinite(np.asarray(v, dtype=float))):
            raise InputError(f"{where}: {k} is missing or not finite ({v})", source=source)


def _mat1(prop, where: str, source: str) -> tuple[float, float, float]:
    mat = getattr(prop, "mid_ref", None)
    if mat is None or mat.type != "MAT1":
        t = None if mat is None else mat.type
        raise InputError(f"{where}: material {getattr(prop, 'mid', None)} is {t or 'missing'}; beams need a MAT1",
                         source=source)
    E, G, rho = mat.e, mat.g, mat.rho or 0.0
    _finite(f"{where} (MAT1 {mat.mid})", source, E=E, G=G, rho=rho)
    if E <= 0 or G <= 0 or rho < 0:
        raise InputError(f"{where} (MAT1 {mat.mid}): E and G must be positive and RHO non-negative "
                         f"(E={E}, G={G}, RHO={rho})", source=source)
    return float(E), float(G), float(rho)


def _shear(k, default_blank: float) -> float:
    if k is None:
        k = default_blank
    k = float(k)
    return np.inf if (k == 0 or k >= BIG_SHEAR) else k


def _uniform(where: str, source: str, **arrays) -> dict:
    out = {}
    for k, a in arrays.items():
        a = np.atleast_1d(np.asarray([0.0 if x is None else x for x in np.atleast_1d(a)], dtype=float))
        if a.size and np.ptp(a) > 1e-12 * max(np.abs(a).max(), 1e-300):
            raise InputError(f"{where}: tapered beams are not supported ({k} varies along the beam: {a.tolist()})",
                             source=source)
        out[k] = float(a[0]) if a.size else 0.0
    return out


def line_section(prop, source: str) -> dict:
    """Section and material constants of a PBAR, PBARL, PBEAM or PBEAML property.

    Returns a dict with E, G, rho [SI], A, I1, I2, J, nsm, k1, k2 (np.inf: no shear flexibility).
    """
    where = f"{prop.type} {prop.pid}"
    E, G, rho = _mat1(prop, where, source)
    if prop.type == "PBAR":
        d = dict(A=prop.A, I1=prop.i1, I2=prop.i2, I12=prop.i12, J=prop.j, nsm=prop.nsm)
        d = {k: 0.0 if v is None else float(v) for k, v in d.items()}
        k1, k2 = _shear(prop.k1, 0.0), _shear(prop.k2, 0.0)
    elif prop.type == "PBEAM":
        d = _uniform(where, source, A=prop.A, I1=prop.i1, I2=prop.i2, I12=prop.i12, J=prop.j, nsm=prop.nsm)
        k1, k2 = _shear(prop.k1, 1.0), _shear(prop.k2, 1.0)
    elif prop.type in ("PBARL", "PBEAML"):
        dims = prop.dim
        if prop.type == "PBEAML":
            rows = [list(r) for r in dims]
            if any(r != rows[0] for r in rows):
                raise InputError(f"{where}: tapered beams are not supported (dimensions vary along the beam)",
                                 source=source)
            dims = rows[0]
            nsm = _uniform(where, source, nsm=prop.nsm)["nsm"]
        else:
            nsm = float(prop.nsm or 0.0)
        s = section(prop.beam_type, dims, where=f"{source}: {where}")
        d = dict(A=s.A, I1=s.I1, I2=s.I2, I12=0.0, J=s.J, nsm=nsm)
        k1 = k2 = LIBRARY_SHEAR_FACTOR
    else:  # pragma: no cover - guarded by the caller
        raise InputError(f"{where}: not a bar or beam property", source=source)
    _finite(where, source, **d)
    if d["A"] <= 0 or d["I1"] < 0 or d["I2"] < 0 or d["J"] < 0 or d["nsm"] < 0:
        raise InputError(f"{where}: A must be positive and I1, I2, J, NSM non-negative ({d})", source=source)
    if d["I12"] != 0:
        raise InputError(f"{where}: a product of inertia I12 = {d['I12']} is not supported "
                         "(give principal axes through the orientation vector)", source=source)
    return dict(d, E=E, G=G, rho=rho, k1=k1, k2=k2)


def _offset_transform(w: np.ndarray) -> np.ndarray:
    """(n, 12, 12) map from node DOFs to the offset end points' DOFs (rigid offsets w (n, 2, 3))."""
    n = w.shape[0]
    T = np.tile(np.eye(12), (n, 1, 1))
    T[:, 0:3, 3:6] = -skew(w[:, 0])
    T[:, 6:9, 9:12] = -skew(w[:, 1])
    return T


def line_blocks(ctx: Context, cards: list, card_type: str) -> list[ElementBlock]:
    """Blocks of CBAR or CBEAM cards (one block per call)."""
    if not cards:
        return []
    n = len(cards)
    eids = np.empty(n, np.int64)
    nodes = np.empty((n, 2), np.int64)
    v = np.empty((n, 3))
    w = np.zeros((n, 2, 3))
    props = []
    groups = []
    for i, e in enumerate(cards):
        where = f"{card_type} {e.eid}"
        eids[i] = e.eid
        nodes[i] = e.nodes[:2] if hasattr(e, "nodes") else (e.ga, e.gb)
        pa, pb = getattr(e, "pa", 0) or 0, getattr(e, "pb", 0) or 0
        if pa or pb:
            raise InputError(f"{where}: pin flags PA/PB are not supported", source=ctx.source)
        if card_type == "CBEAM" and (getattr(e, "sa", 0) or getattr(e, "sb", 0) or getattr(e, "bit", None)):
            raise InputError(f"{where}: warping scalar points SA/SB and BIT are not supported", source=ctx.source)
        offt = (getattr(e, "offt", None) or "GGG").upper()
        ia, ib = ctx.index(nodes[i], where)
        if e.g0 not in (None, 0):
            v[i] = ctx.xyz[ctx.index(e.g0, where)] - ctx.xyz[ia]
        else:
            x = np.asarray(e.x, dtype=float)
            _finite(where, ctx.source, X=x)
            v[i] = x if offt[0] == "B" else ctx.frames[ia] @ x
        for end, (idx, vec, flag) in enumerate(((ia, e.wa, offt[1]), (ib, e.wb, offt[2]))):
            vec = np.zeros(3) if vec is None else np.asarray(vec, dtype=float)
            _finite(where, ctx.source, offset=vec)
            if np.any(vec != 0):
                if flag == "G":
                    vec = ctx.frames[idx] @ vec
                elif flag != "B":
                    raise InputError(f"{where}: offsets in element axes (OFFT {offt}) are not supported",
                                     source=ctx.source)
            w[i, end] = vec
        prop = e.pid_ref
        if prop is None or prop.type not in ("PBAR", "PBARL", "PBEAM", "PBEAML"):
            raise InputError(f"{where}: property {e.pid} is {getattr(prop, 'type', 'missing')}, expected a "
                             "PBAR, PBARL, PBEAM or PBEAML", source=ctx.source)
        props.append(line_section(prop, ctx.source))
        groups.append(ctx.label(int(e.eid), f"{prop.type} {prop.pid}"))
    P = {k: np.array([p[k] for p in props]) for k in props[0]}
    ii = ctx.index(nodes, card_type)
    coords = ctx.xyz[ii] + w
    rho_m = P["rho"] * ctx.wtmass
    nsm_m = P["nsm"] * ctx.wtmass
    cbar_lumped = ctx.lumped and card_type == "CBAR"
    try:
        blk = frame3d(eids, nodes, coords, v, E=P["E"], G=P["G"], A=P["A"], Iy=P["I2"], Iz=P["I1"], J=P["J"],
                      rho=0.0 if cbar_lumped else rho_m, nsm=rho_m * P["A"] + nsm_m if cbar_lumped else nsm_m,
                      group=np.array(groups, dtype=object), timoshenko=True, shear_factor_y=P["k1"],
                      shear_factor_z=P["k2"], lumped=ctx.lumped)
    except InputError as exc:
        msg = str(exc)
        m = re.match(r"frame element (\d+) \(row\)[: ]*(.*)", msg)  # the row of the stack -> the card's EID
        if m and int(m.group(1)) < len(eids):
            msg = f"{card_type} {int(eids[int(m.group(1))])}: {m.group(2)}"
            raise InputError(msg, source=ctx.source) from None
        raise InputError(f"{card_type}: {msg}", source=ctx.source) from None
    blk = dataclasses.replace(blk, kind=card_type, properties={"E": P["E"], "rho": rho_m})
    if np.any(w != 0):
        T = _offset_transform(w)

        def tr(a):
            return np.einsum("eji,ejk,ekl->eil", T, a, T)

        blk = dataclasses.replace(blk, k={k: tr(a) for k, a in blk.k.items()}, m={k: tr(a) for k, a in blk.m.items()})
    return [rotate_block(blk, ctx.frames[ii])]


def rod_blocks(ctx: Context, cards: list, card_type: str) -> list[ElementBlock]:
    """Blocks of CROD (with PROD) or CONROD cards: axial and torsion only."""
    if not cards:
        return []
    n = len(cards)
    eids = np.empty(n, np.int64)
    nodes = np.empty((n, 2), np.int64)
    vals = np.empty((n, 6))  # E G rho A J nsm
    groups = []
    for i, e in enumerate(cards):
        where = f"{card_type} {e.eid}"
        eids[i] = e.eid
        nodes[i] = e.nodes[:2]
        src = e if card_type == "CONROD" else e.pid_ref
        if src is None or (card_type == "CROD" and src.type != "PROD"):
            raise InputError(f"{where}: property {getattr(e, 'pid', None)} is not a PROD", source=ctx.source)
        E, G, rho = _mat1(src, where, ctx.source)
        A, J, nsm = src.A, src.j or 0.0, src.nsm or 0.0
        _finite(where, ctx.source, A=A, J=J, NSM=nsm)
        if A <= 0 or J < 0 or nsm < 0:
            raise InputError(f"{where}: A must be positive, J and NSM non-negative", source=ctx.source)
        vals[i] = (E, G, rho, A, J, nsm)
        groups.append(ctx.label(int(e.eid), "CONROD" if card_type == "CONROD" else f"PROD {src.pid}"))
    ii = ctx.index(nodes, card_type)
    coords = ctx.xyz[ii]
    d = coords[:, 1] - coords[:, 0]
    v = np.where(np.abs(d[:, [0]]) <= np.abs(d[:, [1]]), [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    E, G, rho, A, J, nsm = vals.T
    try:
        blk = frame3d(eids, nodes, coords, v, E=E, G=G, A=A, Iy=0.0, Iz=0.0, J=J, rho=0.0, group=np.array(groups, object))
    except InputError as exc:
        raise InputError(f"{card_type}: {exc}", source=ctx.source) from None
    L = np.linalg.norm(d, axis=1)
    mu = (rho * A + nsm) * ctx.wtmass
    m = np.zeros((n, 12, 12))
    t = np.r_[0:3]
    if ctx.lumped:
        m[:, t, t] = m[:, t + 6, t + 6] = (mu * L / 2)[:, None]
    else:
        m[:, t, t] = m[:, t + 6, t + 6] = (mu * L / 3)[:, None]
        m[:, t, t + 6] = m[:, t + 6, t] = (mu * L / 6)[:, None]
    blk = dataclasses.replace(blk, kind=card_type, k={"axial": blk.k["axial"], "torsion": blk.k["torsion"]},
                              m={"translation": m}, properties={"E": E, "rho": rho * ctx.wtmass})
    return [rotate_block(blk, ctx.frames[ii])]


@dataclass(frozen=True)
class ScalarCard:
    """How a scalar element card (spring or damper between two grid components) gives its value.

    Attributes
    ----------
    prop : str or None
        The property card that holds the value (``"PELAS"``, ``"PDAMP"``), None when the element
        card holds it (CELAS2, CDAMP2).
    value : str
        The value's name, also the block's piece name (``"K"`` [N/m], ``"B"`` [N s/m]); the card
        field is its lower case.
    noun : str
        What the element is, in messages.
    damping : bool
        A damper: a negative value is refused.
    """

    prop: str | None
    value: str
    noun: str
    damping: bool = False


#: scalar springs (stiffness K) and dampers (viscous damping B, read by :mod:`recalage.io.bdf_dampers`)
SCALAR_CARDS = {"CELAS1": ScalarCard("PELAS", "K", "spring"), "CELAS2": ScalarCard(None, "K", "spring"),
                "CDAMP1": ScalarCard("PDAMP", "B", "damper", True), "CDAMP2": ScalarCard(None, "B", "damper", True)}


def _scalar_row(ctx: Context, e, card_type: str, spec: ScalarCard):
    """(components, (eid, grids, value, substructure label)) of one scalar element card."""
    where = f"{card_type} {e.eid}"
    if spec.prop is not None:
        if e.pid_ref is None or e.pid_ref.type != spec.prop:
            raise InputError(f"{where}: property {e.pid} is not a {spec.prop}", source=ctx.source)
        x, label = getattr(e.pid_ref, spec.value.lower()), ctx.label(int(e.eid), f"{spec.prop} {e.pid}")
    else:
        x, label = getattr(e, spec.value.lower()), ctx.label(int(e.eid), card_type)
    _finite(where, ctx.source, **{spec.value: x})
    if spec.damping and x < 0:
        raise InputError(f"{where}: negative damping {spec.value} = {x}", source=ctx.source)
    ends = [(g, c) for g, c in zip(e.nodes, (e.c1, e.c2)) if g not in (None, 0)]
    if not ends:
        raise InputError(f"{where}: the {spec.noun} connects no grid", source=ctx.source)
    for g, c in ends:
        if c is None or not 1 <= int(c) <= 6:
            raise InputError(f"{where}: component {c} of grid {g} is not 1..6 (scalar points are not supported)",
                             source=ctx.source)
    if spec.damping and len(ends) == 2 and ends[0] == ends[1]:
        raise InputError(f"{where}: both ends are grid {ends[0][0]} component {ends[0][1]}", source=ctx.source)
    return tuple(int(c) - 1 for _, c in ends), (int(e.eid), [int(g) for g, _ in ends], float(x), label)


def scalar_blocks(ctx: Context, cards: list, card_type: str) -> list[ElementBlock]:
    """Scalar springs CELAS1 (PELAS), CELAS2 or dampers CDAMP1 (PDAMP), CDAMP2 (:data:`SCALAR_CARDS`).

    On components of the grids' displacement axes; one block per set of components, its matrices
    value * [[1, -1], [-1, 1]] (or [[1]] to ground) in the block's ``k`` dict, piece ``"K"`` or ``"B"``.
    """
    spec = SCALAR_CARDS[card_type]
    rows: dict[tuple, list] = {}
    for e in cards:
        comps, row = _scalar_row(ctx, e, card_type, spec)
        rows.setdefault(comps, []).append(row)
    blocks = []
    for comps, items in rows.items():
        eids = np.array([r[0] for r in items])
        nodes = np.array([r[1] for r in items])
        ctx.index(nodes, card_type)
        x = np.array([r[2] for r in items])
        pat = np.array([[1.0, -1.0], [-1.0, 1.0]]) if len(comps) == 2 else np.ones((1, 1))
        blocks.append(ElementBlock(card_type, eids, nodes, np.arange(len(comps)), np.array(comps),
                                   {spec.value: x[:, None, None] * pat}, {}, np.array([r[3] for r in items], object),
                                   {spec.value: x}))
    return blocks


def cbush_blocks(ctx: Context, cards: list, model, values: str = "K") -> list[ElementBlock]:
    """CBUSH springs (PBUSH stiffness K1..K6 in the element axes, spring at S between GA and GB).

    With ``values="B"``, the same elements' viscous damping B1..B6 [N s/m, N m s] instead (pieces
    ``B1``..``B6``, in the block's ``k`` dict: :mod:`recalage.io.bdf_dampers` makes them damping
    pieces).
    """
    if not cards:
        return []
    one, two = [], []
    for e in cards:
        where = f"CBUSH {e.eid}"
        p = e.pid_ref
        if p is None or p.type != "PBUSH":
            raise InputError(f"{where}: property {e.pid} is not a PBUSH", source=ctx.source)
        K = np.array([0.0 if x is None else float(x) for x in (list(getattr(p, f"{values}i")) + [None] * 6)[:6]])
        _finite(where, ctx.source, **{values: K})
        if values == "B" and np.any(K < 0):
            raise InputError(f"{where}: PBUSH {p.pid} has a negative damping B = {K.tolist()}", source=ctx.source)
        if getattr(e, "ocid", -1) not in (None, -1) or any(x not in (None, 0, 0.0) for x in (getattr(e, "si", None) or [])):
            raise InputError(f"{where}: spring offsets OCID/S1-S3 are not supported", source=ctx.source)
        ga, gb = e.nodes[0], e.nodes[1] if len(e.nodes) > 1 else None
        ia = ctx.index(ga, where)
        xa = ctx.xyz[ia]
        xb = ctx.xyz[ctx.index(gb, where)] if gb not in (None, 0) else xa
        cid = e.cid
        if cid is not None:
            if cid == 0:
                R = np.eye(3)
            else:
                c = model.coords.get(cid)
                if c is None:
                    raise InputError(f"{where}: coordinate system {cid} is not defined", source=ctx.source)
                R = coord_basis(c, xa[None])[0].T
        elif e.g0 not in (None, 0) or (e.x is not None and any(x is not None for x in e.x)):
            vv = (ctx.xyz[ctx.index(e.g0, where)] - xa) if e.g0 not in (None, 0) else ctx.frames[ia] @ np.asarray(
                [0.0 if x is None else x for x in e.x], float)
            if np.linalg.norm(xb - xa) == 0:
                raise InputError(f"{where}: coincident grids need a CID for the element axes", source=ctx.source)
            R, _ = local_axes(np.stack([xa, xb])[None], vv[None])
            R = R[0]
        else:
            if np.linalg.norm(xb - xa) > 0:
                log.info("%s: no CID or orientation vector, element axes taken as basic", where)
            R = np.eye(3)
        s = 0.5 if e.s is None else float(e.s)
        p_ = xa + s * (xb - xa)
        Rb = np.zeros((6, 6))
        Rb[:3, :3] = Rb[3:, 3:] = R
        Ta = np.eye(6)
        Ta[:3, 3:] = -skew(p_ - xa)
        if gb in (None, 0):
            D = Rb @ Ta
            one.append((int(e.eid), [int(ga)], K, D, ctx.label(int(e.eid), f"PBUSH {p.pid}")))
        else:
            Tb = np.eye(6)
            Tb[:3, 3:] = -skew(p_ - xb)
            D = np.hstack([-Rb @ Ta, Rb @ Tb])
            two.append((int(e.eid), [int(ga), int(gb)], K, D, ctx.label(int(e.eid), f"PBUSH {p.pid}")))
    blocks = []
    for items, nn in ((one, 1), (two, 2)):
        if not items:
            continue
        Ks = np.array([r[2] for r in items])
        D = np.array([r[3] for r in items])
        pieces = {}
        for c in range(6):
            if np.any(Ks[:, c] != 0):
                pieces[f"{values}{c + 1}"] = Ks[:, c, None, None] * np.einsum("ei,ej->eij", D[:, c], D[:, c])
        if not pieces:
            continue
        nodes = np.array([r[1] for r in items])
        ii = ctx.index(nodes, "CBUSH")
        blk = ElementBlock("CBUSH", np.array([r[0] for r in items]), nodes, np.repeat(np.arange(nn), 6),
                           np.tile(np.arange(6), nn), pieces, {}, np.array([r[4] for r in items], object))
        blocks.append(rotate_block(blk, ctx.frames[ii]))
    return blocks


def conm2_blocks(ctx: Context, cards: list, model) -> list[ElementBlock]:
    """CONM2 concentrated masses with offset and inertia (CID -1, 0 or a rectangular system)."""
    if not cards:
        return []
    n = len(cards)
    eids, nodes, mass = np.empty(n, np.int64), np.empty(n, np.int64), np.empty(n)
    inertia, offset, groups = np.zeros((n, 3, 3)), np.zeros((n, 3)), []
    for i, c in enumerate(cards):
        where = f"CONM2 {c.eid}"
        eids[i], nodes[i] = c.eid, c.nid
        X = np.asarray([0.0 if x is None else x for x in c.X], float)
        Iv = np.asarray([0.0 if x is None else x for x in c.I], float)
        _finite(where, ctx.source, M=c.mass, X=X, I=Iv)
        if c.mass < 0:
            raise InputError(f"{where}: negative mass {c.mass}", source=ctx.source)
        I = np.array([[Iv[0], -Iv[1], -Iv[3]], [-Iv[1], Iv[2], -Iv[4]], [-Iv[3], -Iv[4], Iv[5]]])
        xn = ctx.xyz[ctx.index(c.nid, where)]
        cid = c.cid
        if cid == -1:
            offset[i], inertia[i] = X - xn, I
        else:
            if cid in (0, None):
                R = np.eye(3)
            else:
                co = model.coords.get(cid)
                if co is None:
                    raise InputError(f"{where}: coordinate system {cid} is not defined", source=ctx.source)
                if str(co.type)[-1] != "R":
                    raise InputError(f"{where}: CID {cid} is not rectangular; not supported", source=ctx.source)
                R = np.vstack([co.i, co.j, co.k]).T
            offset[i], inertia[i] = R @ X, R @ I @ R.T
        if np.any(np.linalg.eigvalsh(inertia[i]) < -1e-12 * max(np.abs(inertia[i]).max(), 1e-300)):
            raise InputError(f"{where}: the inertia tensor is not positive semi-definite", source=ctx.source)
        mass[i] = c.mass
        groups.append(ctx.label(int(c.eid), "CONM2"))
    blk = point_masses(eids, nodes, mass * ctx.wtmass, np.array(groups, object), inertia=inertia * ctx.wtmass,
                       offset=offset)
    blk = dataclasses.replace(blk, kind="CONM2", properties={"mass": mass * ctx.wtmass})
    return [rotate_block(blk, ctx.frames[ctx.index(nodes, "CONM2")][:, None])]
