"""A SYLDA5-like dual launch structure (the paper's industrial example), at any size.

Bottom to top (z up, axis of revolution z, about 10 m high and 5 m in diameter):

- ``ground``: six springs (Tx, Ty, Tz, Rx, Ry, Rz) on a master node at the origin, tied to the
  bottom edge of the ground ring by a rigid link;
- ``VEB``: the ground binding ring, an aluminium shell cylinder (r = 2.5 m, 0.25 m high);
- the SYLDA carrier body, orthotropic carbon/honeycomb sandwich shells: a lower cone
  (r 2.5 -> 2.3 m), two cylinders (r = 2.3 m), an upper cone (r 2.3 -> 1.35 m) and a short top
  cylinder, each cut into substructures ``SYL_*``;
- aluminium joint rings ``J0``..``J5`` (circular 3D frames) at every junction;
- the adapter ring ACU: ``ACU_lashing`` (the composite lashing, one row of shells),
  ``ACU_plates`` (orthotropic plates: parameters E1, E2, G12) and the circular beam ``ACU_beam``;
- the upper payload dummy CUH: a 3.5 t ribbed steel cylinder as orthotropic shells
  (``CUH_plates``: E1, E2, G12), its top ring ``CUH_ring`` and a 1.5 t steel beam across its top
  along x (``CUH_beam``).

The mesh density follows one number, the target DOF count (default 28,000; 500,000 works).
Parameters: K_ and M_ factors per substructure, E1_/E2_/G12_ factors on the orthotropic plates
(acting on the 11, 22 and 12, 66 entries of A and D), and the six spring rates ``ground_Tx`` ..
``ground_Rz`` in N/m and N m/rad. The "test" (:func:`sylda_example`) is the truth model with the
paper's Table 4 corrections planted, 12 modes in 5-100 Hz, double pairs rotated at random within
the pair, 1% noise and three defective channels. The sections are chosen so that every planted
parameter holds several percent of the strain energy of the measured modes (a flexible ACU joint,
a top beam far from rigid: docs/sylda.md, "Why these sections").
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..fe.eigen import modes
from ..fe.frame3d import frame3d
from ..fe.materials import OrthotropicMaterial, Ply, isotropic_section, laminate_section, orthotropic_section
from ..fe.shell_quad4 import shell_quad4
from ..fe.springs import ground_springs
from ..measurement.modal_data import ModalData, Sensors
from ..model import Model, ModelBuilder, ParameterSpec

log = logging.getLogger(__name__)

DEFAULT_DOF = 28_000
SEED = 5005

#: nominal ground spring rates: Tx, Ty, Tz [N/m], Rx, Ry, Rz [N m/rad]
GROUND_RATES = {"Tx": 1.0e9, "Ty": 4.0e8, "Tz": 1.5e9, "Rx": 6.0e9, "Ry": 6.0e9, "Rz": 3.0e9}
_COMP = {"Tx": "T1", "Ty": "T2", "Tz": "T3", "Rx": "R1", "Ry": "R2", "Rz": "R3"}

#: the paper's Table 4 (final corrections, fractions of the initial values)
TABLE4 = {
    "K_ACU_beam": 0.76, "E1_ACU_plates": 0.57, "E2_ACU_plates": 0.56, "G12_ACU_plates": 1.79,
    "K_ACU_lashing": 0.09, "ground_Tx": 0.25, "ground_Ry": 0.41, "ground_Rz": 0.47, "ground_Rx": 1.88,
    "E1_CUH_plates": 0.84, "K_CUH_beam": 6.5,
}

#: (name, kind, z0, z1, r0, r1, substructures along the segment)
SEGMENTS = (
    ("VEB", "veb", 0.00, 0.25, 2.50, 2.50, ("VEB",)),
    ("C1", "sandwich", 0.25, 1.25, 2.50, 2.30, ("SYL_C1a", "SYL_C1b")),
    ("Y1", "sandwich", 1.25, 3.25, 2.30, 2.30, ("SYL_Y1a", "SYL_Y1b", "SYL_Y1c")),
    ("Y2", "sandwich", 3.25, 5.25, 2.30, 2.30, ("SYL_Y2a", "SYL_Y2b", "SYL_Y2c")),
    ("C2", "sandwich", 5.25, 6.45, 2.30, 1.35, ("SYL_C2a", "SYL_C2b", "SYL_C2c")),
    ("Y3", "sandwich", 6.45, 6.85, 1.35, 1.35, ("SYL_Y3",)),
    ("LASH", "lashing", 6.85, 6.95, 1.35, 1.35, ("ACU_lashing",)),
    ("ACU", "acu", 6.95, 7.25, 1.35, 1.35, ("ACU_plates",)),
    ("CUH", "cuh", 7.25, 10.00, 1.35, 1.35, ("CUH_plates",)),
)
#: joint rings: (substructure, z, section kind)
RINGS = (("J0", 0.25, "joint"), ("J1", 1.25, "joint"), ("J2", 3.25, "joint"), ("J3", 5.25, "joint"),
         ("J4", 6.45, "joint"), ("J5", 6.85, "joint"), ("ACU_beam", 7.25, "acu_beam"),
         ("CUH_ring", 10.00, "cuh_ring"))
CUH_BEAM_SEGMENTS = 8
#: height of the adapter ring's own channels (ACU:...): its lower flange, on the lashing, so that the
#: shapes split the lashing's deformation from the ACU plates' (ACUt is on the upper flange) [m]
ACU_SENSOR_Z = 6.95
CUH_MASS = 3500.0
CUH_BEAM_MASS = 1500.0
ORTHO_GROUPS = ("ACU_plates", "CUH_plates")


@dataclass(frozen=True)
class SyldaMesh:
    """Geometry of a generated SYLDA-like mesh.

    Attributes
    ----------
    n_circ : int
        Nodes around each ring (a multiple of 16).
    ring_z, ring_r : ndarray, shape (n_rings,)
        Height and radius of every node ring [m].
    ring_segment : ndarray of str, shape (n_rings,)
        Segment a ring belongs to (the lower segment at a junction).
    beam_nodes : ndarray, shape (CUH_BEAM_SEGMENTS + 1,)
        Node ids along the CUH top beam (x from -r to +r).
    master : int
        Node id of the ground master node.
    """

    n_circ: int
    ring_z: np.ndarray
    ring_r: np.ndarray
    ring_segment: np.ndarray
    beam_nodes: np.ndarray
    master: int

    def node(self, ring: int, j) -> np.ndarray:
        """Node id of ring ``ring`` at azimuth index ``j`` (0 .. n_circ-1)."""
        return ring * self.n_circ + np.mod(j, self.n_circ) + 1

    def ring_at(self, z: float) -> int:
        """Index of the ring nearest to height z."""
        return int(np.argmin(np.abs(self.ring_z - z)))


@dataclass(frozen=True)
class SyldaExample:
    """The SYLDA-like example: initial model, truth, test data and what was planted.

    Attributes
    ----------
    model : Model
        Initial (nominal) model.
    truth : Model
        The same model with the Table 4 corrections planted.
    data : ModalData
        12 measured modes (noise, rotated double pairs, defective channels).
    planted : dict
        ``{"defective_sensors": [labels], "parameters": {name: planted value},
        "sensor_faults": {label: gain}, "rotated_pairs": [[j, k, angle_deg], ...]}``.
    mesh : SyldaMesh
    truth_frequencies : ndarray
        First 20 eigenfrequencies of the truth [Hz].
    """

    model: Model
    truth: Model
    data: ModalData
    planted: dict
    mesh: SyldaMesh
    truth_frequencies: np.ndarray = field(repr=False, default=None)


# ---------------------------------------------------------------------------- sections
def _sandwich():
    skin = OrthotropicMaterial(60e9, 50e9, 0.30, 18e9, 4e9, 4e9, 1550.0, "carbon-epoxy fabric")
    core = OrthotropicMaterial(1e6, 1e6, 0.01, 1e6, 3.0e8, 1.5e8, 50.0, "aluminium honeycomb")
    return laminate_section([Ply(skin, 1.2e-3), Ply(core, SANDWICH_CORE), Ply(skin, 1.2e-3)], nsm=0.8, name="sandwich")


def _sections(cuh_area: float):
    t_cuh = CUH_SECTION["t"]
    rho_s = CUH_SECTION["rho"]
    nsm_cuh = max(CUH_MASS / cuh_area - rho_s * t_cuh, 0.0)
    return {
        "veb": isotropic_section(70e9, 0.33, 2700.0, 0.012, name="VEB aluminium"),
        "sandwich": _sandwich(),
        "lashing": orthotropic_section(**LASHING_SECTION, name="lashing"),
        "acu": orthotropic_section(**ACU_SECTION, name="ACU plates"),
        "cuh": orthotropic_section(**dict(CUH_SECTION, t=t_cuh, rho=rho_s), nsm=nsm_cuh, name="CUH ribbed steel"),
    }


#: honeycomb core of the SYLDA sandwich [m]
SANDWICH_CORE = 0.030
#: orthotropic shell sections (MAT8 + PSHELL arguments of orthotropic_section; axis 1 meridian)
#: (docs/sylda.md, "why these sections": each planted parameter must move the 12 modes well above
#: the 1 % noise, so the ACU joint is a genuinely flexible joint and the top beam far from rigid)
LASHING_SECTION = dict(E1=45e9, E2=30e9, nu12=0.25, G12=8e9, G1z=4e9, G2z=4e9, rho=1600.0, t=0.006)
#: the adapter ring as the equivalent plate of a ring with cut-outs and hoop flanges: soft axially
#: (E1) and in shear (G12), stiff in hoop (E2) and in bending (flanges: 12 I / t^3 = 100)
ACU_SECTION = dict(E1=3e9, E2=70e9, nu12=0.10, G12=0.8e9, G1z=26e9, G2z=26e9, rho=2700.0, t=0.010,
                   bending_ratio=100.0)
#: ribbed steel: 6 mm skin, hoop ribs smeared (E2 = 1.5 E1, bending x 48), mass completed by nsm
CUH_SECTION = dict(E1=210e9, E2=320e9, nu12=0.30, G12=80e9, G1z=80e9, G2z=80e9, rho=7850.0, t=0.006,
                   bending_ratio=48.0)
#: CUH top beam: a steel beam carrying ballast (E, G, A, Iy lateral bending, Iz vertical, J); its
#: density gives 1.5 t. Slender on purpose: x 6.5 of it still moves the CUH top-ring mode (about
#: 50 Hz) by 15 %; softer than this, the sensor check takes the beam error for faulty BEAM channels
CUH_BEAM_SECTION = dict(E=210e9, G=80e9, A=0.05, Iy=6.0e-5, Iz=2.0e-4, J=6.0e-5)

_BEAMS = {  # E, G, A, Iy, Iz, J, rho
    "joint": (70e9, 26e9, 3.0e-3, 1.0e-6, 2.5e-6, 1.5e-6, 2700.0),
    "acu_beam": (70e9, 26e9, 5.0e-3, 3.0e-6, 3.0e-6, 4.0e-6, 2700.0),  # Iz: in-plane (ovalisation)
    "cuh_ring": (210e9, 80e9, 6.0e-3, 4.0e-6, 1.2e-5, 5.0e-6, 7850.0),
}


# ---------------------------------------------------------------------------- mesh
def _rings(target_dof: int):
    """Ring heights/radii and n_circ for a target DOF count."""
    lengths = np.array([np.hypot(s[3] - s[2], s[5] - s[4]) for s in SEGMENTS])
    total = lengths.sum()
    # nodes ~ n_circ * (total / h + 1), h = 2 pi 2.3 / n_circ  => n_circ^2 * total / (2 pi 2.3) ~ dof / 6
    n_circ = int(np.sqrt(target_dof / 6 * 2 * np.pi * 2.3 / total))
    n_circ = max(16, 16 * int(round(n_circ / 16)))
    rows = max(target_dof / 6 / n_circ - 1, 1.0)  # axial density adjusts to the target
    h = total / rows
    z, r, seg, groups = [SEGMENTS[0][2]], [SEGMENTS[0][4]], [SEGMENTS[0][0]], []
    for (name, kind, z0, z1, r0, r1, subs), L in zip(SEGMENTS, lengths):
        n_ax = max(len(subs), int(round(L / h)), 1)
        if kind == "acu":
            n_ax = max(n_ax, 2)
        t = np.arange(1, n_ax + 1) / n_ax
        z.extend(z0 + (z1 - z0) * t)
        r.extend(r0 + (r1 - r0) * t)
        seg.extend([name] * n_ax)
        cut = np.floor(np.arange(n_ax) * len(subs) / n_ax).astype(int)
        groups.extend(subs[c] for c in cut)
    return n_circ, np.array(z), np.array(r), np.array(seg, dtype=object), groups


def _specs(model_groups: dict) -> list[ParameterSpec]:
    specs = []
    for g, kind in model_groups.items():
        if g == "ground":
            for key, rate in GROUND_RATES.items():
                specs.append(ParameterSpec(f"ground_{key}", "ground", "property", matrix="K", pieces=(_COMP[key],),
                                           reference=rate, value=rate, lower=rate / 100, upper=rate * 100,
                                           unit="N m/rad" if key[0] == "R" else "N/m"))
            continue
        if g in ORTHO_GROUPS:
            specs += [
                ParameterSpec(f"E1_{g}", g, "stiffness_factor", pieces=("membrane:A11", "bending:D11")),
                ParameterSpec(f"E2_{g}", g, "stiffness_factor",
                              pieces=("membrane:A22", "bending:D22", "membrane:A12", "bending:D12")),
                ParameterSpec(f"G12_{g}", g, "stiffness_factor", pieces=("membrane:A66", "bending:D66")),
            ]
        else:
            specs.append(ParameterSpec(f"K_{g}", g, "stiffness_factor"))
        specs.append(ParameterSpec(f"M_{g}", g, "mass_factor"))
    return specs


def sylda_mesh(dof: int = DEFAULT_DOF) -> SyldaMesh:
    """The mesh description (rings, beam nodes) for a target DOF count, without elements."""
    if not isinstance(dof, (int, np.integer)) or dof < 1000:
        raise InputError(f"SYLDA size 'dof' must be an integer >= 1000, got {dof!r}")
    n_circ, ring_z, ring_r, ring_seg, _ = _rings(int(dof))
    n_rings = ring_z.size
    master = n_rings * n_circ + 1
    top = n_rings - 1
    interior = master + 1 + np.arange(CUH_BEAM_SEGMENTS - 1)
    return SyldaMesh(n_circ, ring_z, ring_r, ring_seg,
                     np.concatenate([[top * n_circ + n_circ // 2 + 1], interior, [top * n_circ + 1]]), master)


def _build(target_dof: int, lumped: bool = False):
    """ModelBuilder, the mesh description and the substructure list."""
    mesh = sylda_mesh(target_dof)
    _, ring_z, ring_r, ring_seg, row_group = _rings(int(target_dof))
    n_circ, n_rings = mesh.n_circ, ring_z.size
    th = 2 * np.pi * np.arange(n_circ) / n_circ
    b = ModelBuilder(f"sylda-{target_dof}")
    ids = np.arange(n_rings * n_circ) + 1
    xyz = np.column_stack([np.repeat(ring_r, n_circ) * np.tile(np.cos(th), n_rings),
                           np.repeat(ring_r, n_circ) * np.tile(np.sin(th), n_rings), np.repeat(ring_z, n_circ)])
    b.add_nodes(ids, xyz)
    master = mesh.master
    b.add_nodes([master], [[0.0, 0.0, 0.0]])
    # CUH top beam along x: ring nodes at theta = pi and 0, interior nodes new
    top = n_rings - 1
    n_b = CUH_BEAM_SEGMENTS
    interior = mesh.beam_nodes[1:-1]
    xs = np.linspace(-ring_r[top], ring_r[top], n_b + 1)
    b.add_nodes(interior, np.column_stack([xs[1:-1], np.zeros(n_b - 1), np.full(n_b - 1, ring_z[top])]))
    cuh_rows = [k for k in range(n_rings - 1) if row_group[k] == "CUH_plates"]
    cuh_area = sum(np.pi * (ring_r[k] + ring_r[k + 1]) * np.hypot(ring_z[k + 1] - ring_z[k], ring_r[k + 1] - ring_r[k])
                   for k in cuh_rows)
    sections = _sections(cuh_area)
    kinds = {s[6][i]: s[1] for s in SEGMENTS for i in range(len(s[6]))}
    groups: dict[str, str] = {"ground": "springs"}
    eid = 1
    j = np.arange(n_circ)
    # shells, one call per substructure
    for g in dict.fromkeys(row_group):
        rows = np.array([k for k in range(n_rings - 1) if row_group[k] == g])
        kk = np.repeat(rows, n_circ)
        jj = np.tile(j, rows.size)
        quads = np.stack([mesh.node(kk, jj + 1), mesh.node(kk + 1, jj + 1), mesh.node(kk + 1, jj), mesh.node(kk, jj)],
                         axis=1)
        kind = kinds[g]
        split = "entries" if g in ORTHO_GROUPS else "groups"
        b.add_block(shell_quad4(np.arange(eid, eid + len(quads)), quads, b.coordinates(quads), sections[kind], g,
                                lumped=lumped, split=split))
        eid += len(quads)
        groups[g] = kind
    # circular beams
    for g, z, kind in RINGS:
        k = mesh.ring_at(z)
        conn = np.stack([mesh.node(k, j), mesh.node(k, j + 1)], axis=1)
        xyz_e = b.coordinates(conn)
        mid = xyz_e.mean(axis=1)
        radial = mid * np.array([1.0, 1.0, 0.0])
        E, G, A, Iy, Iz, J, rho = _BEAMS[kind]
        b.add_block(frame3d(np.arange(eid, eid + n_circ), conn, xyz_e, radial, E=E, G=G, A=A, Iy=Iy, Iz=Iz, J=J,
                            rho=rho, group=g, lumped=lumped))
        eid += n_circ
        groups[g] = kind
    # CUH top beam: a steel box of 1.5 t across the top
    conn = np.stack([mesh.beam_nodes[:-1], mesh.beam_nodes[1:]], axis=1)
    L = 2 * ring_r[top]
    rho = CUH_BEAM_MASS / (CUH_BEAM_SECTION["A"] * L)
    b.add_block(frame3d(np.arange(eid, eid + n_b), conn, b.coordinates(conn), [0.0, 0.0, 1.0], **CUH_BEAM_SECTION,
                        rho=rho, group="CUH_beam", lumped=lumped))
    eid += n_b
    groups["CUH_beam"] = "beam"
    # ground: springs on the master node, rigid link to the bottom edge of the VEB
    rates = np.array([[GROUND_RATES[k] for k in ("Tx", "Ty", "Tz", "Rx", "Ry", "Rz")]])
    b.add_block(ground_springs([eid], [master], rates, "ground"))
    b.add_rigid_link(master, mesh.node(0, j))
    ordered = {g: groups[g] for g in ["ground"] + [g for g in groups if g != "ground"]}
    return b, mesh, ordered


# ---------------------------------------------------------------------------- sensors
def sylda_sensors(mesh: SyldaMesh) -> Sensors:
    """260 accelerometer channels: radial (R), tangential (T) and axial (Z) at several levels,
    more on the adapter ring, and vertical / lateral ones along the CUH top beam.

    Labels are ``"<level>:<azimuth in degrees>[R|T|Z]"`` (e.g. ``"ACU:045R"``) and
    ``"BEAM:<k>[Z|Y]"`` along the beam.
    """
    n = mesh.n_circ
    levels = [("VEB", 0.25), ("J1", 1.25), ("Y1", 2.25), ("J2", 3.25), ("Y2", 4.25), ("J3", 5.25), ("J4", 6.45),
              ("ACUt", 7.25), ("CUHm", 8.6), ("CUHt", 10.0)]
    labels, nodes, dirs = [], [], []

    def add(level: str, ring: int, az_idx, kinds: str):
        for q in az_idx:
            th = 2 * np.pi * q / n
            for kd in kinds:
                d = {"R": (np.cos(th), np.sin(th), 0.0), "T": (-np.sin(th), np.cos(th), 0.0), "Z": (0.0, 0.0, 1.0)}[kd]
                labels.append(f"{level}:{int(round(360 * q / n)):03d}{kd}")
                nodes.append(int(mesh.node(ring, q)))
                dirs.append(d)

    eighth, quarter, sixteenth = n // 8, n // 4, n // 16
    for name, z in levels:
        k = mesh.ring_at(z)
        add(name, k, [eighth * i for i in range(8)], "RT")
        add(name, k, [quarter * i for i in range(4)], "Z")
    k_acu = mesh.ring_at(ACU_SENSOR_Z)
    add("ACU", k_acu, [sixteenth * i for i in range(16)], "R")
    add("ACU", k_acu, [eighth * i for i in range(8)], "Z")
    add("C2", mesh.ring_at(5.85), [sixteenth * i for i in range(16)], "R")
    for q in (eighth, 5 * eighth):
        labels.append(f"CUHt:{int(round(360 * q / n)):03d}Z")
        nodes.append(int(mesh.node(mesh.ring_at(10.0), q)))
        dirs.append((0.0, 0.0, 1.0))
    for i, nd in enumerate(mesh.beam_nodes):
        for kd, d in (("Z", (0.0, 0.0, 1.0)), ("Y", (0.0, 1.0, 0.0))):
            labels.append(f"BEAM:{i}{kd}")
            nodes.append(int(nd))
            dirs.append(d)
    return Sensors(np.array(labels), np.array(nodes), np.array(dirs, dtype=float))


# ---------------------------------------------------------------------------- public API
def sylda_model(dof: int = DEFAULT_DOF, *, lumped: bool = False) -> tuple[Model, SyldaMesh]:
    """The nominal (initial) SYLDA-like model and its mesh description.

    Parameters
    ----------
    dof : int
        Target number of DOF (the mesh is scaled to get close to it; >= 1000).
    lumped : bool
        Lumped masses (lighter element storage) instead of consistent.
    """
    b, mesh, groups = _build(dof, lumped)
    model = b.build(_specs(groups))
    log.info("SYLDA model: %d DOF, %d elements, %d substructures, %d parameters", model.n_dof,
             model.elements.n, len(model.substructures), len(model.parameters))
    return model, mesh


def planted_values(model: Model, table: dict | None = None) -> dict:
    """Parameter name -> planted value (Table 4 factors times the nominal values)."""
    t = TABLE4 if table is None else table
    v = dict(zip(model.parameter_names, model.values))
    missing = [k for k in t if k not in v]
    if missing:
        raise InputError(f"planted parameters {missing} are not parameters of the model")
    return {k: float(v[k] * f) for k, f in t.items()}


def _canonical_pairs(shapes: np.ndarray, freqs: np.ndarray, tol: float) -> np.ndarray:
    """A reproducible basis of each (near-)double pair: ARPACK returns any rotation of it.

    For consecutive modes closer than ``tol`` (relative), the second is rotated to carry the whole
    reading of the channel where the pair is largest (a rotation-invariant choice) and the first to
    read zero there; signs make the largest reading positive.
    """
    out = shapes.copy()
    j = 0
    while j < out.shape[1] - 1:
        if (freqs[j + 1] - freqs[j]) / freqs[j] < tol:
            Y = out[:, j:j + 2]
            r = int(np.argmax(np.einsum("ij,ij->i", Y, Y)))
            y1, y2 = Y[r]
            nr = np.hypot(y1, y2)
            a = (y2 * Y[:, 0] - y1 * Y[:, 1]) / nr
            b = (y1 * Y[:, 0] + y2 * Y[:, 1]) / nr
            a *= np.sign(a[np.argmax(np.abs(a))])
            out[:, j], out[:, j + 1] = a, b
            j += 2
        else:
            j += 1
    return out


def sylda_measurements(truth: Model, sensors: Sensors, *, n_modes: int = 12, noise: float = 0.01,
                       seed: int = SEED, faults: dict | None = None, pair_tol: float = 0.01,
                       f_range=(5.0, 100.0), prefer_pairs: bool = False) -> tuple[ModalData, dict]:
    """Synthetic test of the truth model.

    Parameters
    ----------
    truth : Model
    sensors : Sensors
    n_modes : int
        Modes of the truth in ``f_range`` [Hz], lowest first; a double pair is kept or skipped
        whole (never split between measured and unmeasured).
    noise : float
        Gaussian noise, standard deviation as a fraction of each mode's largest channel amplitude.
    seed : int
    faults : dict, optional
        Channel label -> gain (-1 for a sign error); default two sign errors on the adapter ring
        and a gain of 1.4 on a CUH channel.
    pair_tol : float
        Consecutive modes closer than this relative frequency gap form a double pair; each pair's
        shapes are rotated by a random angle within the pair.
    prefer_pairs : bool
        When the next unit is a double pair that does not fit after ``n_modes - 1`` modes, drop
        the last single mode so the pair is measured (default False: at 28k DOF the 12th and 13th
        truth modes are an exact pair at 58.97 Hz; measuring it instead of the single 49.4 Hz
        mode raises the noise floor from 0.43 to 0.90 % and the update no longer identifies the
        ACU joint, docs/sylda.md).

    Returns
    -------
    data : ModalData
    info : dict
        ``{"faults": {...}, "rotated_pairs": [[j, k, angle_deg]], "frequencies_20": [...]}``.
    """
    if faults is None:
        faults = {"ACU:045R": -1.0, "ACU:180Z": -1.0, "CUHt:090R": 1.4}
    md = modes(truth.stiffness(), truth.mass(), n_modes + 8)
    f = md.frequencies_hz
    inside = np.nonzero((f >= f_range[0]) & (f <= f_range[1]))[0]
    # units: single modes and double pairs (never split a pair between kept and dropped)
    units, i = [], 0
    while i < inside.size:
        if i + 1 < inside.size and (f[inside[i + 1]] - f[inside[i]]) / f[inside[i]] < pair_tol:
            units.append([inside[i], inside[i + 1]])
            i += 2
        else:
            units.append([inside[i]])
            i += 1
    keep: list = []
    pair_pos = []
    for u in units:
        if len(keep) + len(u) > n_modes and prefer_pairs and len(u) == 2 and len(keep) == n_modes - 1 \
                and (not pair_pos or pair_pos[-1] + 2 < len(keep)):
            keep.pop()  # the last single mode makes room for the pair: a test measures double modes whole
        if len(keep) + len(u) <= n_modes:
            if len(u) == 2:
                pair_pos.append(len(keep))
            keep.extend(u)
        if len(keep) == n_modes:
            break
    if len(keep) < n_modes:
        raise InputError(f"the truth has only {len(keep)} usable modes in {f_range} Hz among its first {f.size}")
    keep = np.asarray(keep)
    Pi = sensors.observation(truth.dofmap)
    shapes = _canonical_pairs(np.asarray(Pi @ md.shapes[:, keep]), f[keep], max(pair_tol, 1e-6))
    freqs = f[keep]
    rng = np.random.default_rng(seed)
    pairs = []
    for j in pair_pos:
        a = rng.uniform(0, np.pi)
        c, s = np.cos(a), np.sin(a)
        u, v = shapes[:, j].copy(), shapes[:, j + 1].copy()
        shapes[:, j], shapes[:, j + 1] = c * u + s * v, -s * u + c * v
        pairs.append([int(j), int(j + 1), float(np.degrees(a))])
    amp = np.abs(shapes).max(axis=0)
    shapes = shapes + noise * amp[None, :] * rng.standard_normal(shapes.shape)
    for lab, gain in faults.items():
        shapes[sensors.index([lab])[0]] *= gain
    data = ModalData(freqs, shapes, sensors, quantity="displacement")
    return data, {"faults": dict(faults), "rotated_pairs": pairs, "frequencies_20": [float(x) for x in f[:20]],
                  "truth_modes": [int(k) for k in keep]}


def sylda_example(dof: int = DEFAULT_DOF, *, noise: float = 0.01, seed: int = SEED, lumped: bool = False,
                  n_modes: int = 12) -> SyldaExample:
    """Initial model, truth (Table 4 planted), test data and the planted dict.

    Parameters
    ----------
    dof : int
        Target model size (28,000 by default; a few thousand for tests; up to 500,000).
    noise, seed, n_modes
        See :func:`sylda_measurements`.
    """
    model, mesh = sylda_model(dof, lumped=lumped)
    planted = planted_values(model)
    truth = model.with_values(planted)
    sensors = sylda_sensors(mesh)
    data, info = sylda_measurements(truth, sensors, n_modes=n_modes, noise=noise, seed=seed)
    return SyldaExample(model, truth, data,
                        {"defective_sensors": list(info["faults"]), "parameters": planted,
                         "sensor_faults": info["faults"], "rotated_pairs": info["rotated_pairs"]},
                        mesh, np.array(info["frequencies_20"]))


def _registered_example():
    """``example:sylda``: the default-size example (about 28,000 DOF) with its planted truth.

    Its updating settings are the library's defaults with only the stiffness parameters free, as
    in the paper's Table 4 (the masses are known): a property of the problem. ``recalage demo
    sylda`` runs the same example on a reduced basis with its own settings (docs/sylda.md).
    """
    from ..updating.loop import UpdateSettings
    from .registry import Example

    ex = sylda_example()
    stiff = tuple(n for n in ex.model.parameter_names if not n.startswith("M_"))
    return Example("sylda", f"SYLDA5-like dual launch structure ({ex.model.n_dof} DOF, "
                   f"{len(ex.model.parameters)} parameters, {ex.data.sensors.n} channels, {ex.data.n_modes} modes)",
                   ex.model, ex.data, dict(zip(ex.truth.parameter_names, ex.truth.values.tolist())),
                   {k: v for k, v in ex.planted.items() if k in ("defective_sensors", "parameters", "sensor_faults")},
                   UpdateSettings(parameters=stiff))


def _register() -> None:
    from .registry import register

    register("sylda", _registered_example)


_register()
