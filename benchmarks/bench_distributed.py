"""A 12-mode full-order CRE evaluation at 28k DOF: 2 local Dask workers against one process.

    .venv/bin/python benchmarks/bench_distributed.py [--dof 28000] [--modes 12] [--workers 2] [--repeat 2]

Run it alone (``/work/coord/heavy --all`` on the shared machine). In one run, on the same model, data
and parameter values (the SYLDA-like example, every parameter moved by -5 % to +5 %), times,
alternating:

(a) one process, sequential per-mode solves, MKL/OpenBLAS with their default threads (all cores);
(b) one process with one MKL/OpenBLAS thread (what each worker does with its share of the modes);
(c) the per-mode solves on a LocalCluster of ``--workers`` one-thread worker processes (the cluster
    started beforehand, its start-up timed apart). The first evaluation on the cluster also ships
    the model; the later ones reuse it (``--repeat``).

Prints the times and the speed-up (a)/(c); the largest relative difference between (a), (b) and
(c) over every result array (must be <= 1e-12: the factorisations run in PARDISO's reproducible
mode, ``recalage.fe.linalg.PARDISO_CNR_THREADS``); the memory each worker holds after the
evaluations (resident set) against this process's; the sizes of what is shipped (pickled); and the
cost of the reproducible mode: one mode's CRE factorisation with and without it, alternated.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

KEYS = ("xi2", "e2", "D2", "substructure", "U", "V", "W", "element", "sensor")


def _eval(problem, v):
    t = time.perf_counter()
    r = problem.evaluate(v, n_model_modes=0)
    return time.perf_counter() - t, r


def _rel(r0, r1) -> float:
    return max(float(np.abs(getattr(r0, k) - getattr(r1, k)).max() / max(np.abs(getattr(r0, k)).max(), 1e-300))
               for k in KEYS)


def _rss() -> int:
    """Resident set of this process [bytes] (run on the workers too)."""
    import psutil

    return int(psutil.Process(os.getpid()).memory_info().rss)


def _cnr_cost(model, data, problem, v, repeat: int = 3) -> dict:
    """Factorisation time of mode 1's scaled saddle system with CNR on (the default) and off."""
    import scipy.sparse as sp

    from recalage.fe import linalg

    th = model.theta(model.parse(v))
    K, M = model.matrices["K"].assemble(th.k), model.matrices["M"].assemble(th.m)
    w2 = float(data.omega[0]) ** 2
    g = problem.settings.gamma
    Z = (K - w2 * M).tocsr()
    B = (K + g / (1 - g) * w2 * M).tocsr()
    P = (problem.Pi.T @ sp.csr_matrix(problem.G[0]) @ problem.Pi).tocsr()
    A = sp.bmat([[-B, Z], [Z, problem.settings.c / g * P]], format="csr")
    s = linalg.symmetric_scaling(A)
    A = (sp.diags(s) @ A @ sp.diags(s)).tocsr()
    on = linalg.PARDISO_CNR_THREADS
    out: dict = {on: [], 0: []}
    try:
        for _ in range(repeat):
            for cnr in (on, 0):
                linalg.PARDISO_CNR_THREADS = cnr
                t = time.perf_counter()
                fac = linalg.factorize(A, symmetric=True, positive=False, solver="pardiso")
                out[cnr].append(time.perf_counter() - t)
                fac.free()
    finally:
        linalg.PARDISO_CNR_THREADS = on
    return {"n": A.shape[0], "on": on, "times": out}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dof", type=int, default=28_000)
    ap.add_argument("--modes", type=int, default=12)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=2)
    a = ap.parse_args()

    from threadpoolctl import threadpool_limits

    from recalage.compute import ComputeSettings, compute_executor, cpu_count, pickled_size
    from recalage.cre import CREProblem
    from recalage.examples.sylda import sylda_example
    from recalage.fe.linalg import PARDISO_CNR_THREADS, pardiso_available

    ex = sylda_example(a.dof)
    m, d = ex.model, ex.data.select_modes(list(range(a.modes)))
    v = m.values * np.linspace(0.95, 1.05, m.values.size)
    seq = CREProblem(m, d)
    K, M = m.stiffness(), m.mass()
    print(f"model: {m.n_dof} DOF, {m.elements.n} elements, {d.n_modes} modes, {d.sensors.n} channels; "
          f"{cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}; sparse solver "
          f"{'PARDISO, reproducible mode iparm(34)=' + str(PARDISO_CNR_THREADS) if pardiso_available() else 'SuperLU'}")
    sizes = {"model": pickled_size(m), "K": pickled_size(K), "M": pickled_size(M), "Pi": pickled_size(seq.Pi),
             "G_j": pickled_size(seq.G[0]), "shape": pickled_size(seq.ut_normalised[:, 0])}
    print("shipped to the workers (pickled): model {model:.1f} MB, K {K:.1f} MB, M {M:.1f} MB, observation "
          "{Pi:.2f} MB (the model once per worker; K, M and the observation in one ModeSystem once per worker and parameter point); per mode: norm G_j {G_j:.2f} MB + measured shape "
          "{shape:.3f} MB; back per mode: fields U, U-V + element map + per-piece sums {back:.1f} MB".format(
              **{k: x / 1e6 for k, x in sizes.items()}, back=(3 * m.n_dof + m.elements.n) * 8 / 1e6))
    rss0 = _rss()

    t0 = time.perf_counter()
    with compute_executor(ComputeSettings(workers=a.workers)) as exe:
        t_start = time.perf_counter() - t0
        dist = CREProblem(m, d, executor=exe)
        t_a, t_b, t_c = [], [], []
        for i in range(a.repeat):
            t, ra = _eval(seq, v)
            t_a.append(t)
            with threadpool_limits(limits=1):
                t, rb = _eval(seq, v)
            t_b.append(t)
            t, rc = _eval(dist, v)
            t_c.append(t)
            print(f"  round {i + 1}: one process {t_a[-1]:.1f} s, one process 1 thread {t_b[-1]:.1f} s, "
                  f"{a.workers} workers {t_c[-1]:.1f} s", flush=True)
        worker_rss = exe.client.run(_rss)
        n_workers = len(exe.client.scheduler_info()["workers"])
    rss1 = _rss()

    print(f"\n{'step':58s} {'time [s]':>9s}")
    print(f"{'LocalCluster start-up (' + str(n_workers) + ' workers, 1 thread each)':58s} {t_start:9.2f}")
    for i in range(a.repeat):
        tag = "first: ships the model" if i == 0 else "model already on the workers"
        print(f"{'(a) one process, default threads, evaluation ' + str(i + 1):58s} {t_a[i]:9.2f}")
        print(f"{'(b) one process, 1 thread, evaluation ' + str(i + 1):58s} {t_b[i]:9.2f}")
        print(f"{'(c) ' + str(a.workers) + ' workers, evaluation ' + str(i + 1) + ' (' + tag + ')':58s} {t_c[i]:9.2f}")
    print(f"speed-up (a)/(c), one process over {a.workers} workers: first {t_a[0] / t_c[0]:.2f}, "
          f"best {min(t_a) / min(t_c):.2f}; (b)/(c) (same threads per solve) best {min(t_b) / min(t_c):.2f}")
    dab, dac = _rel(ra, rb), _rel(ra, rc)
    print(f"xi_T = {ra.xi_T:.9f} % (a), {rb.xi_T:.9f} % (b), {rc.xi_T:.9f} % (c); largest relative difference "
          f"over {', '.join(KEYS)}: (a)-(b) {dab:.1e}, (a)-(c) {dac:.1e} -> "
          f"{'identical to 1e-12' if max(dab, dac) <= 1e-12 else 'NOT within 1e-12'}")
    print("memory (resident set): this process {:.0f} MB before the cluster, {:.0f} MB after; each worker {}".format(
        rss0 / 1e6, rss1 / 1e6, ", ".join(f"{x / 1e6:.0f} MB" for x in worker_rss.values())))

    if pardiso_available():
        c = _cnr_cost(m, d, seq, v)
        on, off = c["times"][c["on"]], c["times"][0]
        print(f"cost of the reproducible mode: factorising mode 1's CRE system (n = {c['n']}, alternated x"
              f"{len(on)}): CNR on {', '.join(f'{x:.2f}' for x in on)} s, off {', '.join(f'{x:.2f}' for x in off)} s; "
              f"best on/off {min(on) / min(off):.2f}")


if __name__ == "__main__":
    main()
