"""Time to compute and assemble shell elements (issue 5, item 7).

Prints, for a flat plate of n x n quadrilaterals (and the same cut into triangles), per 10k elements,
wall and CPU time (``time.process_time``: steadier than wall time when other processes share the
cores) of three stages:

- ``elements``: ``shell_quad4`` / ``shell_tria3`` (all stiffness and mass pieces);
- ``scatter``: summing the stiffness pieces and scattering the sum into one sparse K the way
  :class:`ModelBuilder` does (shared CSR pattern, one sparse product), pattern included;
- ``build``: :meth:`ModelBuilder.build` of the block (every piece assembled in the free DOF space).

It also prints the "allocation floor": the time to allocate and write once arrays as large as the
block's pieces, measured in the same run (on a virtual machine that backs fresh pages slowly, this
floor is a large part of the element time), and the element time over that floor.
Run: ``.venv/bin/python benchmarks/bench_shell_assembly.py [n] [repeat]`` (default 70, 3: 30,246 DOF).
"""

from __future__ import annotations

import sys
import time

import numpy as np
import scipy.sparse as sp

from recalage.fe import shell_meshes
from recalage.fe.materials import isotropic_section, orthotropic_section
from recalage.fe.shell_quad4 import shell_quad4
from recalage.fe.shell_tria3 import shell_tria3
from recalage.fe.stack import ElementStack
from recalage.model import ModelBuilder
from recalage.model.builder import _Projector


def _time(fn, repeat: int):
    """Best wall time and best process CPU time over ``repeat`` calls, and the last result."""
    wall = cpu = np.inf
    out = None
    for _ in range(repeat):
        w, c = time.perf_counter(), time.process_time()
        out = fn()
        wall, cpu = min(wall, time.perf_counter() - w), min(cpu, time.process_time() - c)
    return wall, cpu, out


def main(n: int = 70, repeat: int = 3) -> None:
    mesh = shell_meshes.plate(10.0, 10.0, n, n)
    n_dof = 6 * len(mesh.node_ids)
    sections = {"isotropic": isotropic_section(200e9, 0.3, 8000, 0.05),
                "orthotropic 30deg": orthotropic_section(140e9, 10e9, 0.3, 5e9, 5e9, 3e9, 1600, 0.05, angle=30)}
    print(f"plate {n} x {n}: {len(mesh.node_ids)} nodes, {n_dof} DOF; best of {repeat}; "
          "seconds per 10k elements, wall / CPU")
    for label, sec in sections.items():
        for kind, split in (("quad4", "entries"), ("quad4", "groups"), ("tria3", "entries"), ("tria3", "groups")):
            conn = mesh.quads if kind == "quad4" else mesh.triangles()
            xyz = mesh.coords[np.searchsorted(mesh.node_ids, conn)]
            ids = np.arange(len(conn)) + 1
            fn = shell_quad4 if kind == "quad4" else shell_tria3
            t_el, c_el, blk = _time(lambda: fn(ids, conn, xyz, sec, "plate", split=split), repeat)
            dofs = 6 * (np.searchsorted(mesh.node_ids, conn)[:, blk.dof_node]) + blk.dof_comp

            def scatter():
                pieces = iter(blk.k.values())
                k = next(pieces).copy()
                for a in pieces:
                    k += a
                return _Projector(sp.identity(n_dof, format="csr"))(0, ElementStack(np.arange(len(conn)), dofs, k))

            t_sc, c_sc, _ = _time(scatter, repeat)

            def build():
                b = ModelBuilder()
                b.add_nodes(mesh.node_ids, mesh.coords)
                b.add_block(blk)
                return b.build(())

            t_b, c_b, _ = _time(build, repeat)
            sizes = [a.shape for a in list(blk.k.values()) + list(blk.m.values())]
            t_fl, c_fl, _ = _time(lambda: [np.ones(sh) for sh in sizes], repeat)
            per = 1e4 / len(conn)
            print(f"  {label:18s} {kind} {split:7s} {len(conn):6d} el, {len(blk.k):2d} K pieces: "
                  f"elements {t_el * per:.3f} / {c_el * per:.3f}, scatter {t_sc * per:.3f} / {c_sc * per:.3f}, "
                  f"elements+scatter {(t_el + t_sc) * per:.3f} / {(c_el + c_sc) * per:.3f}, "
                  f"build {t_b * per:.3f} / {c_b * per:.3f}; floor {t_fl * per:.3f} / {c_fl * per:.3f}, "
                  f"elements / floor = {c_el / c_fl:.1f} (CPU)", flush=True)


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:3]))
