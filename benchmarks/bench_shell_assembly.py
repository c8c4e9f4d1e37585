"""Time to compute and assemble shell elements (issue 5, item 7).

Prints, for a flat plate of n x n quadrilaterals (and the same cut into triangles): the time to
compute the element pieces (``shell_quad4`` / ``shell_tria3``), to sum and scatter them into one
sparse K, and to build the affine model with :class:`ModelBuilder` (all pieces assembled), with the
seconds per 10k elements. It also prints the "allocation floor": the time to allocate and write once
arrays as large as the block's pieces, measured in the same run (on a virtual machine that backs
fresh pages slowly, this floor dominates the element time).
Run: ``.venv/bin/python benchmarks/bench_shell_assembly.py [n]``.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from recalage.fe import shell_meshes
from recalage.fe.materials import isotropic_section, orthotropic_section
from recalage.fe.shell_quad4 import shell_quad4
from recalage.fe.shell_tria3 import shell_tria3
from recalage.fe.stack import ElementStack
from recalage.model import ModelBuilder


def _time(fn, repeat=3, cpu=False):
    """Best wall time (or process CPU time, robust to other processes sharing the cores)."""
    clock = time.process_time if cpu else time.perf_counter
    best = np.inf
    out = None
    for _ in range(repeat):
        t = clock()
        out = fn()
        best = min(best, clock() - t)
    return best, out


def main(n: int = 70) -> None:
    mesh = shell_meshes.plate(10.0, 10.0, n, n)
    n_dof = 6 * len(mesh.node_ids)
    sections = {"isotropic": isotropic_section(200e9, 0.3, 8000, 0.05),
                "orthotropic 30deg": orthotropic_section(140e9, 10e9, 0.3, 5e9, 5e9, 3e9, 1600, 0.05, angle=30)}
    print(f"plate {n} x {n}: {len(mesh.node_ids)} nodes, {n_dof} DOF")
    for label, sec in sections.items():
        for kind in ("quad4", "tria3"):
            conn = mesh.quads if kind == "quad4" else mesh.triangles()
            xyz = mesh.coords[np.searchsorted(mesh.node_ids, conn)]
            ids = np.arange(len(conn)) + 1
            fn = shell_quad4 if kind == "quad4" else shell_tria3
            for split in ("entries", "groups"):
                t_el, blk = _time(lambda: fn(ids, conn, xyz, sec, "plate", split=split))
                t_cpu, _ = _time(lambda: fn(ids, conn, xyz, sec, "plate", split=split), cpu=True)
                dofs = 6 * (np.searchsorted(mesh.node_ids, conn)[:, blk.dof_node]) + blk.dof_comp

                def scatter():
                    return ElementStack(np.arange(len(conn)), dofs, sum(blk.k.values())).assemble(n_dof)

                t_sc, _ = _time(scatter)

                def build():
                    b = ModelBuilder()
                    b.add_nodes(mesh.node_ids, mesh.coords)
                    b.add_block(blk)
                    return b.build("none")

                t_b, model = _time(build, repeat=1)
                sizes = [a.shape for a in list(blk.k.values()) + list(blk.m.values())]

                def floor():
                    return [np.ones(sh) for sh in sizes]

                t_fl, _ = _time(floor)
                per = 1e4 / len(conn)
                print(f"  {label:18s} {kind} split={split:7s} {len(conn):6d} elements, {len(blk.k):2d} K pieces: "
                      f"elements {t_el:.3f} s ({t_el * per:.3f} s/10k; CPU {t_cpu * per:.3f} s/10k), element+scatter {t_el + t_sc:.3f} s "
                      f"({(t_el + t_sc) * per:.3f} s/10k), ModelBuilder.build {t_b:.2f} s ({t_b * per:.2f} s/10k); "
                      f"allocation floor {t_fl:.3f} s, elements / floor = {t_el / t_fl:.1f}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 70)
