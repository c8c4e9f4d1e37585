"""Cross-check of recalage's shell frequencies against CalculiX (ccx, S8R elements).

For a plate, a cylinder and a cone, the same geometry (one mapping from the parameter square) is
meshed twice: 4-node flat shells for recalage, 8-node curved S8R shells for CalculiX (mid-side
nodes on the true surface). The script writes the CalculiX deck, runs ``ccx``, reads the
eigenfrequencies from ``job.dat`` and prints both sets and their differences.

Run: ``.venv/bin/python benchmarks/calculix_compare.py [plate|cylinder|cone ...] [--keep DIR]``
(needs ``ccx`` on PATH: ``apt-get install -y calculix-ccx``).

``--study`` instead prints the coarse-mesh errors of the element variants (MITC4, DKQ, MITC3, DKT)
against the reference values of fe-verification.md, the numbers behind the element choice in
docs/shells.md (no ccx needed).
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from recalage.fe import modes
from recalage.fe import shell_meshes as sm
from recalage.fe.materials import isotropic_section
from recalage.model import ModelBuilder

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from ccx_run import parse_frequencies, run_ccx  # noqa: E402,F401  (shared with bdf_vs_calculix.py)


@dataclass(frozen=True)
class Case:
    """A shell geometry, its supports and its meshes.

    ``surface(s, t)`` maps the parameter square [0, 1]^2 (arrays) to points (..., 3); ``periodic``
    closes the t direction (cylinders, cones). ``supports`` is a list of (selector(s, t) -> bool
    array, components 0..5) applied to every node of both meshes; ``ours`` and ``ccx`` give the
    element counts (n_s, n_t) of the two meshes.
    """

    name: str
    surface: Callable
    periodic: bool
    E: float
    nu: float
    rho: float
    t: float
    supports: list
    n_modes: int
    ours: tuple
    ccx: tuple
    element: dict = field(default_factory=dict)


def _on(value, axis, tol=1e-9):
    return lambda s, t: np.abs((s if axis == 0 else t) - value) < tol


def _plate(s, t):
    return np.stack([10.0 * s, 10.0 * t, 0.0 * s], axis=-1)


def _cone(r0, r1, length):
    def surface(s, t):
        r = r0 + (r1 - r0) * s
        th = 2 * np.pi * t
        return np.stack([r * np.cos(th), r * np.sin(th), length * s], axis=-1)
    return surface


def _first_node(s, t):
    return (np.abs(s) < 1e-9) & (np.abs(t) < 1e-9)


CASES = {
    # NAFEMS FV16: cantilever thin square plate
    "plate": Case("plate (FV16 cantilever, 10 x 10 x 0.05 m)", _plate, False, 200e9, 0.3, 8000.0, 0.05,
                  [(_on(0.0, 0), (0, 1, 2, 3, 4, 5))], 6, (16, 16), (16, 16)),
    # shear-diaphragm cylinder of fe-verification.md (Flügge reference), axial rigid mode removed at one node
    "cylinder": Case("cylinder (R 0.25, L 1, h 2 mm, shear diaphragms)", _cone(0.25, 0.25, 1.0), True, 210e9, 0.3,
                     7850.0, 0.002, [(_on(0.0, 0), (0, 1)), (_on(1.0, 0), (0, 1)), (_first_node, (2,))], 8,
                     (20, 128), (24, 72), dict(bending="dkq")),
    # clamped-free cone: r 0.5 -> 0.25 over 1 m, h 3 mm, clamped at the large end
    "cone": Case("cone (r 0.5 -> 0.25, L 1, h 3 mm, clamped-free)", _cone(0.5, 0.25, 1.0), True, 70e9, 0.33,
                 2700.0, 0.003, [(_on(0.0, 0), (0, 1, 2, 3, 4, 5))], 8, (16, 96), (16, 48), dict(bending="dkq")),
}


# ---------------------------------------------------------------------------- lattices
def _lattice(ns: int, nt: int, periodic: bool, step: int):
    """Parameter lattice with ``step`` points per element edge (1: corners, 2: quadratic)."""
    mt = step * nt if periodic else step * nt + 1
    i, j = np.meshgrid(np.arange(step * ns + 1), np.arange(mt), indexing="ij")
    keep = ~((i % 2 == 1) & (j % 2 == 1)) if step == 2 else np.ones_like(i, bool)
    ids = np.full(i.shape, -1)
    ids[keep] = np.arange(1, keep.sum() + 1)
    return i / (step * ns), j / (step * nt), ids


def recalage_frequencies(case: Case) -> np.ndarray:
    ns, nt = case.ours
    s, t, ids = _lattice(ns, nt, case.periodic, 1)
    xyz = case.surface(s, t)
    ei, ej = np.meshgrid(np.arange(ns), np.arange(nt), indexing="ij")
    ei, ej = ei.ravel(), ej.ravel()
    jn = (ej + 1) % ids.shape[1]
    quads = np.stack([ids[ei, ej], ids[ei + 1, ej], ids[ei + 1, jn], ids[ei, jn]], axis=1)
    order = np.argsort(ids.ravel())
    mesh = sm.ShellMesh(ids.ravel()[order], xyz.reshape(-1, 3)[order], quads,
                        np.stack([i.ravel() for i in np.meshgrid(np.arange(ns + 1), np.arange(ids.shape[1]),
                                                                 indexing="ij")], axis=1)[order], (ns, nt))
    sec = isotropic_section(case.E, case.nu, case.rho, case.t)
    b = ModelBuilder()
    b.add_nodes(mesh.node_ids, mesh.coords)
    b.add_block(sm.mesh_block(mesh, sec, "shell", split="groups", **case.element))
    for sel, comps in case.supports:
        b.fix(ids[sel(s, t)], comps)
    m = b.build(())
    return modes(m.stiffness(), m.mass(), case.n_modes).frequencies_hz


def calculix_deck(case: Case) -> str:
    """The CalculiX input deck (S8R) of a case."""
    ns, nt = case.ccx
    s, t, ids = _lattice(ns, nt, case.periodic, 2)
    xyz = case.surface(s, t)
    nj = ids.shape[1]
    lines = ["*HEADING", f"recalage cross-check: {case.name}", "*NODE, NSET=NALL"]
    for (a, b_), nid in np.ndenumerate(ids):
        if nid > 0:
            x, y, z = xyz[a, b_]
            lines.append(f"{nid}, {x:.12g}, {y:.12g}, {z:.12g}")
    lines.append("*ELEMENT, TYPE=S8R, ELSET=EALL")
    eid = 0
    for a in range(ns):
        for c in range(nt):
            i0, j0 = 2 * a, 2 * c
            J = lambda k: (j0 + k) % nj
            corner = [ids[i0, J(0)], ids[i0 + 2, J(0)], ids[i0 + 2, J(2)], ids[i0, J(2)]]
            mid = [ids[i0 + 1, J(0)], ids[i0 + 2, J(1)], ids[i0 + 1, J(2)], ids[i0, J(1)]]
            if case.periodic:  # counter-clockwise about the outward normal (as the recalage mesh)
                corner = [corner[0], corner[3], corner[2], corner[1]]
                mid = [mid[3], mid[2], mid[1], mid[0]]
            eid += 1
            lines.append(", ".join(str(int(v)) for v in [eid] + corner + mid))
    lines += ["*MATERIAL, NAME=M", "*ELASTIC", f"{case.E:.12g}, {case.nu}", "*DENSITY", f"{case.rho}",
              "*SHELL SECTION, ELSET=EALL, MATERIAL=M", f"{case.t}", "*BOUNDARY"]
    for sel, comps in case.supports:
        for nid in ids[sel(s, t) & (ids > 0)]:
            for c in comps:
                lines.append(f"{int(nid)}, {c + 1}, {c + 1}")
    lines += ["*STEP", "*FREQUENCY", f"{case.n_modes}", "*NODE FILE", "U", "*END STEP"]
    return "\n".join(lines) + "\n"


def calculix_frequencies(case: Case, workdir: str | None = None, ccx: str = "ccx") -> np.ndarray:
    return run_ccx(calculix_deck(case), workdir, ccx)


def compare(name: str, workdir: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Frequencies of recalage and of CalculiX for a case; prints the table."""
    case = CASES[name]
    t0 = time.perf_counter()
    ours = recalage_frequencies(case)
    t1 = time.perf_counter()
    theirs = calculix_frequencies(case, None if workdir is None else os.path.join(workdir, name))
    t2 = time.perf_counter()
    el = case.element.get("bending", "mitc4")
    print(f"{case.name}: recalage {el} {case.ours[0]}x{case.ours[1]} ({t1 - t0:.1f} s), "
          f"ccx S8R {case.ccx[0]}x{case.ccx[1]} ({t2 - t1:.1f} s)")
    print("  mode   recalage [Hz]   ccx [Hz]   diff [%]")
    for k, (a, b) in enumerate(zip(ours, theirs)):
        print(f"  {k + 1:4d}   {a:12.4f}   {b:10.4f}   {100 * (a / b - 1):+7.2f}")
    return ours, theirs[: len(ours)]


# ---------------------------------------------------------------------------- element study
STUDY_REFS = {
    "FV16": np.array([0.421, 1.029, 2.582, 3.306, 3.753, 6.555]),
    "FV12": np.array([1.622, 2.360, 2.922, 4.190, 4.190, 7.356, 7.356, 7.668]),
    "FV15": np.array([7.938, 12.835, 17.941, 19.133, 24.009, 27.922]),
    "FV22": np.array([133.95, 201.41, 265.81, 283.68, 334.45]),
    "SS": np.array([2.377, 5.942, 5.942, 9.507, 11.884, 11.884]),
    "FV32": np.array([44.623, 130.03, 162.70, 246.05, 379.90, 391.44]),
}


def _study_case(name: str, n: int, **kw) -> np.ndarray:
    from recalage.fe.materials import isotropic_section as iso

    t = 1.0 if name == "FV22" else 0.05
    sec = iso(200e9, 0.3, 8000, t)
    if name == "FV32":
        mesh = sm.tapered_plate(10.0, 5.0, 1.0, n, n // 2)
    else:
        mesh = sm.plate(10.0, 10.0, n, n, skew_deg=45.0 if name in ("FV15", "FV22") else 0.0)
    edge = np.unique(np.concatenate([mesh.nodes_where(i=0), mesh.nodes_where(i=-1), mesh.nodes_where(j=0),
                                     mesh.nodes_where(j=-1)]))
    b = ModelBuilder()
    b.add_nodes(mesh.node_ids, mesh.coords)
    b.add_block(sm.mesh_block(mesh, sec, "p", split="groups", **kw))
    ref = STUDY_REFS[name]
    skip = 0
    if name == "FV16":
        b.fix(mesh.nodes_where(i=0))
    elif name == "FV12":
        skip = 3
    elif name in ("FV15", "FV22"):
        b.fix(edge)
    elif name == "SS":
        b.fix(edge, (2,))
    if name == "FV32":
        b.fix(mesh.nodes_where(i=0))
        b.fix(mesh.node_ids, (2, 3, 4))
    else:
        b.fix(mesh.node_ids, (0, 1, 5))
    m = b.build(())
    f = modes(m.stiffness(), m.mass(), len(ref) + skip, dense=False).frequencies_hz[skip:]
    return 100 * (f / ref - 1)


def study() -> None:
    """Print the errors [%] of the element variants on the verification cases."""
    variants = {"quad MITC4": {}, "quad DKQ": dict(bending="dkq"), "tria MITC3": dict(triangles="alternate"),
                "tria DKT": dict(triangles="alternate", bending="dkt")}
    rows = [("FV16", 8), ("FV16", 16), ("FV12", 16), ("SS", 8), ("SS", 16), ("FV15", 24), ("FV15", 48),
            ("FV22", 24), ("FV32", 16), ("FV32", 32)]
    print("errors [%] against the references of fe-verification.md (per mode), max |error|")
    for name, n in rows:
        for label, kw in variants.items():
            if name == "FV22" and "DK" in label:
                continue  # Kirchhoff elements have no transverse shear
            if name == "FV32" and label != "quad MITC4" and "tria" not in label:
                continue  # membrane only: the bending variant does not matter
            e = _study_case(name, n, **kw)
            print(f"  {name:5s} {n:2d}x{n if name != 'FV32' else n // 2:<2d} {label:11s} "
                  + " ".join(f"{x:+6.2f}" for x in e) + f"   max {np.abs(e).max():5.2f}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("cases", nargs="*", help=f"cases among {list(CASES)} (default all)")
    ap.add_argument("--keep", help="directory where the decks and ccx outputs are kept")
    ap.add_argument("--study", action="store_true", help="element accuracy study (no ccx)")
    args = ap.parse_args(argv)
    if args.study:
        study()
        return 0
    bad = [c for c in args.cases if c not in CASES]
    if bad:
        ap.error(f"unknown case(s) {bad}; choose among {list(CASES)}")
    args.cases = args.cases or list(CASES)
    if shutil.which("ccx") is None:
        print("ccx is not on PATH (apt-get install -y calculix-ccx)")
        return 2
    for name in args.cases:
        compare(name, args.keep)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
