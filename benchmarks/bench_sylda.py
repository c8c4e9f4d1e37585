"""SYLDA-like example: reduced-basis updating against the full-order method, at several sizes.

For each size, in one run and on the same case, prints:

(a) the model's own 20-mode eigensolve (the floor);
(b) the whole reduced update (initial basis, sensor check, localisation and corrections with the
    exact gradient, each on the basis extended for its parameters, rebuilt at the corrected values),
    and its number of cost evaluations;
(c) the paper's method at full order with finite-difference gradients: ONE full-order cost
    evaluation is timed and multiplied by (n_free + 1) evaluations per gradient times the number
    of gradient evaluations the reduced update needed (an estimate, said so in the output);
(d) reduced against full-order xi_T at the start and at the end of the update;
(e) time and peak memory (resident set, each size in its own process).

    .venv/bin/python benchmarks/bench_sylda.py                 # 28k, 120k and 500k DOF
    .venv/bin/python benchmarks/bench_sylda.py --sizes 28000   # the small size only
    .venv/bin/python benchmarks/bench_sylda.py --full-order-max 150000  # skip (c)/(d) above this

The last line of the output is ``update/eigensolve: X.X``: the whole update's wall time over the
20-mode eigensolve's, both measured in that run (for the last size; the table gives every size's,
and the CPU-time ratio, less sensitive to the load of a shared machine).
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time


def _hwm_gib() -> float:
    """Peak resident memory since the last :func:`_hwm_reset` (VmHWM; ru_maxrss off Linux) [GiB]."""
    try:
        with open("/proc/self/status") as f:
            return next(float(x.split()[1]) for x in f if x.startswith("VmHWM:")) / 2**20
    except (OSError, StopIteration):
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20


def _hwm_reset() -> None:
    """Start a new peak-memory window (Linux: VmHWM back to the current resident set)."""
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
    except OSError:
        pass


def _mark(out: dict, stage: str, cpu0: float) -> float:
    """Record the stage's peak memory and CPU time, start the next window; returns the CPU clock."""
    out[f"peak_{stage}_gib"] = _hwm_gib()
    out[f"cpu_{stage}"] = time.process_time() - cpu0
    _hwm_reset()
    return time.process_time()


def _method(res) -> str:
    cors = [it.correction.method for it in res.iterations[1:] if it.correction is not None]
    return ", ".join(dict.fromkeys(cors))


def _overrides(pairs) -> dict:
    """``["key=value", ...]`` -> {key: value} (values read as JSON when they parse, else strings)."""
    out = {}
    for p in pairs or ():
        k, _, v = p.partition("=")
        try:
            out[k] = json.loads(v)
        except json.JSONDecodeError:
            out[k] = v
    return out


def one_size(dof: int, full_order: bool, settings: dict | None = None, basis_options: dict | None = None) -> dict:

    from recalage.cre import CREProblem
    from recalage.examples.sylda import sylda_example
    from recalage.sylda_demo import _update_settings, reduced_update
    from recalage.fe.eigen import modes
    from recalage.reduction import AdaptiveBasis, check_reduction

    out: dict = {"dof_target": dof}
    t = time.perf_counter()
    cpu = time.process_time()
    ex = sylda_example(dof)
    out["t_build"] = time.perf_counter() - t
    cpu = _mark(out, "build", cpu)
    m, d = ex.model, ex.data
    out.update(n_dof=m.n_dof, n_elements=m.elements.n)
    K, M = m.stiffness(), m.mass()
    t = time.perf_counter()
    modes(K, M, 20)
    out["t_eig20"] = time.perf_counter() - t
    del K, M
    cpu = _mark(out, "eig20", cpu)
    t = time.perf_counter()
    basis = AdaptiveBasis(m, d.sensors, n_modes=20, **(basis_options or {}))
    red = basis.reduced
    p = basis.problem(d)
    s = _update_settings(m)
    if settings:
        import dataclasses

        s = dataclasses.replace(s, **settings)
    res, n_eval, bases = reduced_update(p, s, basis)
    out["t_update"] = time.perf_counter() - t
    cpu = _mark(out, "update", cpu)
    t = time.perf_counter()
    out["estimate_end"] = basis.estimate(res.problem, res.values).J_relative
    out["t_estimate"] = time.perf_counter() - t
    out["n_rebuilds"] = basis.rebuilds
    out["n_restores"] = getattr(basis, "restores", 0)
    out["estimates"] = [[what, float(e.J_relative)] for what, e in basis.estimates]
    out["n_evaluations_per_correction"] = [it.correction.n_evaluations for it in res.iterations[1:]
                                           if it.correction is not None]
    out.update(n_basis=red.n_basis, n_cost_evaluations=n_eval, bases=bases, xi_T_initial=res.iterations[0].xi_T,
               xi_T_final=res.final.xi_T, n_iterations=len(res.iterations) - 1,
               corrected={k: float(v) for k, v in res.parameters.items()},
               planted={k: float(v) for k, v in ex.planted["parameters"].items()},
               defective=res.sensors.defective if res.sensors else [], method=res.problem and _method(res),
               planted_error=max(abs(res.final.parameters[k] / v - 1) for k, v in ex.planted["parameters"].items()))
    from recalage.fe.linalg import solver_report

    out["solver"] = solver_report()
    n_free = [len(it.corrected) for it in res.iterations[1:]]
    n_grad = [it.correction.n_evaluations for it in res.iterations[1:]]
    if full_order:
        used, G = res.problem.data, res.problem.G
        full = CREProblem(m, used, norms=G)
        t = time.perf_counter()
        full.evaluate(n_model_modes=0)
        t_cost = time.perf_counter() - t
        out["t_full_cost"] = t_cost
        out["fd_evaluations"] = int(sum((nf + 1) * ng for nf, ng in zip(n_free, n_grad)))
        out["t_full_fd_estimate"] = t_cost * out["fd_evaluations"]
        c0 = check_reduction(red, used, m.values, norms=G, full_problem=full)
        c1 = check_reduction(res.problem.model, used, res.values, norms=G, full_problem=full)
        out["J_err_end"] = abs(c1.J_reduced - c1.J_full) / c1.J_full
        out.update(xi_start_reduced=c0.xi_T_reduced, xi_start_full=c0.xi_T_full, err_start=c0.relative_error,
                   xi_end_reduced=c1.xi_T_reduced, xi_end_full=c1.xi_T_full, err_end=c1.relative_error)
        cpu = _mark(out, "full", cpu)
    # whole process: the largest stage window (ru_maxrss alone misses windows after a VmHWM reset)
    out["peak_rss_gib"] = max([resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20, _hwm_gib()]
                              + [v for k, v in out.items() if k.startswith("peak_") and k.endswith("_gib")])
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description="SYLDA reduced vs full-order benchmark")
    ap.add_argument("--sizes", type=int, nargs="+", default=[28_000, 120_000, 500_000])
    ap.add_argument("--full-order-max", type=int, default=150_000,
                    help="largest size for the full-order (c)/(d) columns (they need a 2n-factorisation per mode)")
    ap.add_argument("--profile", metavar="FILE",
                    help="write a cProfile of each size's run to FILE.<size> (pstats format; inflates times a little)")
    ap.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                    help="UpdateSettings overrides of the demo settings, e.g. method=gauss-newton")
    ap.add_argument("--basis", nargs="*", default=[], metavar="KEY=VALUE",
                    help="AdaptiveBasis options, e.g. carry_parameters=true compress_tol=1e-3")
    ap.add_argument("--one", type=int, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.one is not None:
        if a.profile:
            import cProfile

            prof = cProfile.Profile()
            r = prof.runcall(one_size, a.one, a.one <= a.full_order_max, _overrides(a.set), _overrides(a.basis))
            prof.dump_stats(f"{a.profile}.{a.one}")
        else:
            r = one_size(a.one, a.one <= a.full_order_max, _overrides(a.set), _overrides(a.basis))
        print("RESULT " + json.dumps(r))
        return
    rows = []
    for dof in a.sizes:
        t = time.perf_counter()
        cmd = [sys.executable, __file__, "--one", str(dof), "--full-order-max", str(a.full_order_max)]
        cmd += (["--profile", a.profile] if a.profile else []) + ["--set", *a.set, "--basis", *a.basis]
        cp = subprocess.run(cmd, capture_output=True, text=True)
        line = [x for x in cp.stdout.splitlines() if x.startswith("RESULT ")]
        if cp.returncode != 0 or not line:
            print(f"size {dof}: failed (exit {cp.returncode})\n{cp.stderr[-2000:]}")
            continue
        r = json.loads(line[0][7:])
        r["t_wall"] = time.perf_counter() - t
        rows.append(r)
        print(f"\n=== SYLDA-like model, {r['n_dof']} DOF, {r['n_elements']} elements ===")
        print(f"(a) 20-mode eigensolve                 {r['t_eig20']:9.2f} s")
        print(f"(b) whole reduced update               {r['t_update']:9.2f} s  = {r['t_update'] / r['t_eig20']:.1f} x (a); "
              f"basis {r['n_basis']} (per correction {r['bases']}, {r['n_rebuilds']} rebuilds, {r.get('n_restores', 0)} restores), "
              f"{r['n_cost_evaluations']} cost+gradient evaluations {r.get('n_evaluations_per_correction', '')}, "
              f"{r['n_iterations']} iterations, xi_T {r['xi_T_initial']:.3f} -> {r['xi_T_final']:.3f} %")
        if "t_full_cost" in r:
            print(f"(c) full order, FD gradients (ESTIMATE: one full cost {r['t_full_cost']:.2f} s x "
                  f"{r['fd_evaluations']} evaluations) {r['t_full_fd_estimate']:9.1f} s = "
                  f"{r['t_full_fd_estimate'] / r['t_update']:.0f} x (b)")
            print(f"(d) xi_T reduced / full: start {r['xi_start_reduced']:.4f} / {r['xi_start_full']:.4f} % "
                  f"({100 * r['err_start']:.3f} %), end {r['xi_end_reduced']:.4f} / {r['xi_end_full']:.4f} % "
                  f"({100 * r['err_end']:.3f} %); J relative error at the end: true "
                  f"{r['J_err_end']:.1e}, a-posteriori estimate {r['estimate_end']:.1e} ({r['t_estimate']:.2f} s)")
        else:
            print("(c), (d) skipped at this size (--full-order-max)")
        if r.get("estimates"):
            print("    a-posteriori estimates that decided rebuilds (J relative): " + ", ".join(
                f"{w} {e:.1e}" for w, e in r["estimates"]))
        print(f"(e) build {r['t_build']:.1f} s, process wall time {r['t_wall']:.1f} s, peak memory {r['peak_rss_gib']:.2f} GiB")
        print("    per stage, peak resident memory [GiB] / CPU time [s]: " + ", ".join(
            f"{st} {r[f'peak_{st}_gib']:.2f} / {r[f'cpu_{st}']:.0f}" for st in ("build", "eig20", "update", "full")
            if f"peak_{st}_gib" in r))
        print(f"    defective channels found: {r['defective']}; corrections by {r['method']}; worst planted "
              f"parameter error {100 * r['planted_error']:.2f} %; solver {r['solver']}")
        print("    corrected / planted: " + ", ".join(
            f"{k} {v:.4g}" + (f" / {r['planted'][k]:.4g}" if k in r["planted"] else " / (not planted)")
            for k, v in r["corrected"].items()))
    if rows:
        print("\nsize    DOF      eig20 [s]  update [s]  update/eig  CPU update/eig  peak [GiB]")
        for r in rows:
            print(f"{r['dof_target']:>7d} {r['n_dof']:>8d} {r['t_eig20']:10.2f} {r['t_update']:11.2f} "
                  f"{r['t_update'] / r['t_eig20']:11.2f} {r['cpu_update'] / max(r['cpu_eig20'], 1e-9):15.2f} "
                  f"{r['peak_rss_gib']:11.2f}")
        r = rows[-1]
        print(f"update/eigensolve: {r['t_update'] / r['t_eig20']:.1f}")


if __name__ == "__main__":
    main()
