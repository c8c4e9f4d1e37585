"""Full-order CRE on a ~30k-DOF shell model: one 12-mode evaluation and one cost with its gradient.

Issue 3 asks for seconds, not minutes. The model is the SYLDA-like example (shells, beams,
springs, a rigid link); its test has 12 modes and 260 channels.

    .venv/bin/python benchmarks/bench_cre_full_order.py [--dof 28000] [--modes 12]

Prints the time of the 20-mode eigensolve of the same model (the floor), of one evaluation
(fields, indicators, element maps) and of one cost + gradient, and their ratios.
"""

from __future__ import annotations

import argparse
import time

from recalage.cre import CREProblem
from recalage.examples.sylda import sylda_example
from recalage.fe.eigen import modes


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dof", type=int, default=28_000)
    ap.add_argument("--modes", type=int, default=12)
    a = ap.parse_args()
    ex = sylda_example(a.dof)
    m, d = ex.model, ex.data.select_modes(list(range(a.modes)))
    K, M = m.stiffness(), m.mass()
    t = time.perf_counter()
    modes(K, M, 20)
    t_eig = time.perf_counter() - t
    p = CREProblem(m, d)
    t = time.perf_counter()
    r = p.evaluate(n_model_modes=0)
    t_eval = time.perf_counter() - t
    t = time.perf_counter()
    c = p.cost()
    t_cost = time.perf_counter() - t
    print(f"model: {m.n_dof} DOF, {m.elements.n} elements, {d.n_modes} modes, {d.sensors.n} channels")
    print(f"{'step':38s} {'time [s]':>9s} {'/ eigensolve':>13s}")
    print(f"{'20-mode eigensolve':38s} {t_eig:9.2f} {1.0:13.2f}")
    print(f"{'full-order CRE evaluation':38s} {t_eval:9.2f} {t_eval / t_eig:13.2f}")
    print(f"{'full-order cost + exact gradient':38s} {t_cost:9.2f} {t_cost / t_eig:13.2f}")
    print(f"xi_T = {r.xi_T:.4f} % (evaluate), {c.xi_T:.4f} % (cost)")


if __name__ == "__main__":
    main()
