"""The CRE on FRFs at 28k DOF: full order against the reduced basis, and a reduced-order update.

On the SYLDA-like FRF case (:mod:`recalage.examples.sylda_frf`: 260 channels, two shakers, up to
50 lines chosen in the test's FRFs; stiffness errors K_ACU_beam x 0.76 and ground_Ry x 0.41, the
lashing's loss factor 0.06 against 0.02), in one run, prints:

(a) the yardstick: one complex sparse factorisation of the dynamic stiffness Z(w) = K - w^2 M + i D
    at the model's size (median of 3, the solver recalage uses);
(b) one full-order cost evaluation J and its exact gradient (every line: one factorisation of the
    Hermitian 2n + 2 CRE system, the fields and the adjoint for both excitations);
(c) the reduced basis (:class:`recalage.reduction.forced.ForcedBasis`: modes below 1.5 x the
    highest line, static responses to the 260 sensors and 2 excitations), its build time, and one
    reduced cost evaluation; J and the gradient of the planted parameters against (b);
(d) the whole reduced update with the defaults, the stiffness and damping parameters free (the masses
    known, as in the paper's Table 4; ``--masses`` frees them too) (localisation, corrections on the basis extended
    and rebuilt, xi_0 = "auto", noise floor and 95 % intervals; the sensor check only with
    ``--check``: no channel fault is planted): the planted parameters recovered or not, each with
    its interval.

Every time is also given in units of (a), measured in the same run.

    .venv/bin/python benchmarks/bench_frf.py                    # 28k DOF, 50 lines
    .venv/bin/python benchmarks/bench_frf.py --dof 8000 --lines 24 --no-full
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np


def _t(fn):
    t, c = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - t, time.process_time() - c


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dof", type=int, default=28000)
    ap.add_argument("--lines", type=int, default=50)
    ap.add_argument("--no-full", action="store_true", help="skip (b), the full-order cost")
    ap.add_argument("--no-update", action="store_true", help="skip (d), the reduced update")
    ap.add_argument("--check", action="store_true",
                    help="run the sensor check in (d) (no channel fault is planted; off by default: on this case it "
                         "flags clean channels, docs/frf.md)")
    ap.add_argument("--masses", action="store_true",
                    help="free the mass factors too in (d) (default: stiffness and damping, the masses known, as in "
                         "the paper's Table 4 and the modal SYLDA demo)")
    ap.add_argument("--json")
    a = ap.parse_args(argv)

    from recalage.cre.forced import ForcedCREProblem
    from recalage.examples.sylda_frf import sylda_frf_example
    from recalage.fe.linalg import factorize_complex, solver_report
    from recalage.model.damping import damping_matrices
    from recalage.reduction.forced import reduced_forced_problem
    from recalage.updating import UpdateSettings, update

    out: dict = {"dof_target": a.dof}
    ex, tw, tc = _t(lambda: sylda_frf_example(a.dof, n_lines=a.lines))
    model, data = ex.model, ex.data
    out.update(n_dof=model.n_dof, n_lines=int(data.n_freq), n_exc=int(data.n_excitations), n_sensors=int(data.sensors.n),
               t_case=tw, lines_hz=[float(f) for f in data.frequencies_hz])
    print(f"SYLDA-like FRF case: {model.n_dof} DOF, {data.n_freq} lines ({data.frequencies_hz.min():.1f}-"
          f"{data.frequencies_hz.max():.1f} Hz), {data.n_excitations} excitations, {data.sensors.n} channels "
          f"(built in {tw:.0f} s)", flush=True)

    # (a) the yardstick
    K, M = model.stiffness(), model.mass()
    _, D = damping_matrices(model)
    w = float(data.omega[len(data.omega) // 2])
    Z = (K - w * w * M + 1j * D).tocsr()
    times = []
    for _ in range(3):
        _, tw, _ = _t(lambda: factorize_complex(Z))
        times.append(tw)
    unit = float(np.median(times))
    out["t_factor"] = unit
    print(f"(a) one complex factorisation of Z(w) ({Z.shape[0]} DOF): {unit:.3f} s (median of {', '.join(f'{x:.3f}' for x in times)})",
          flush=True)
    del Z

    p = ForcedCREProblem(model, data)
    names = list(ex.planted["parameters"])
    idx = model.parameter_index(names)
    # (c) reduced basis and one reduced cost
    (red, basis), tw, tc = _t(lambda: reduced_forced_problem(p))
    out.update(t_basis=tw, cpu_basis=tc, n_basis=int(basis.reduced.n_basis), families=dict(basis.families))
    cr, twr, tcr = _t(lambda: red.cost())
    out.update(t_cost_reduced=twr, cpu_cost_reduced=tcr, J_reduced=cr.J, xi_T_reduced=cr.xi_T)
    print(f"(c) reduced basis: {basis.reduced.n_basis} vectors {basis.families}, built in {out['t_basis']:.1f} s "
          f"= {out['t_basis'] / unit:.1f} factorisations", flush=True)
    print(f"    one reduced cost (J + exact gradient, {data.n_freq} lines x {data.n_excitations} excitations): {twr:.2f} s "
          f"= {twr / unit:.1f} factorisations (CPU {tcr:.2f} s)", flush=True)
    # (b) one full-order cost
    if not a.no_full:
        cf, twf, tcf = _t(lambda: p.cost())
        out.update(t_cost_full=twf, cpu_cost_full=tcf, J_full=cf.J, xi_T_full=cf.xi_T)
        print(f"(b) one full-order cost (J + exact gradient): {twf:.1f} s = {twf / unit:.0f} factorisations "
              f"({twf / data.n_freq:.2f} s per line; CPU {tcf:.1f} s)", flush=True)
        print(f"    full / reduced cost: {twf / twr:.0f} x (wall), {tcf / tcr:.0f} x (CPU); "
              f"J reduced / full - 1 = {cr.J / cf.J - 1:+.2e}; xi_T {cf.xi_T:.4f} % full, {cr.xi_T:.4f} % reduced", flush=True)
        g_full, g_red = cf.gradient[idx], cr.gradient[idx]
        out["gradient"] = {n: [float(x), float(y)] for n, x, y in zip(names, g_full, g_red)}
        for n, x, y in zip(names, g_full, g_red):
            print(f"    dJ/d{n}: full {x:+.4e}, reduced {y:+.4e} ({100 * (y / x - 1):+.2f} %)")
    # (d) the reduced update with the defaults
    if not a.no_update:
        def say(msg):
            print("      " + msg, flush=True)

        basis._say = say
        free = None if a.masses else tuple(n for n in model.parameter_names if not n.startswith("M_"))
        res, tw, tc = _t(lambda: update(red, UpdateSettings(parameters=free), check=a.check, adapter=basis, progress=say))
        v = dict(zip(model.parameter_names, res.values))
        u = res.uncertainty
        out.update(t_update=tw, cpu_update=tc, stop=res.stop_reason, xi_T_initial=res.iterations[0].xi_T,
                   xi_T_final=res.final.xi_T, corrected=list(res.parameters), rebuilds=int(basis.rebuilds),
                   n_basis_final=int(basis.reduced.n_basis), defective=list(res.sensors.defective) if res.sensors else [])
        print(f"(d) reduced update with the defaults (sensor check {'on' if a.check else 'off'}): {tw:.0f} s = {tw / unit:.0f} factorisations (CPU {tc:.0f} s), "
              f"{res.stop_reason}; xi_T {res.iterations[0].xi_T:.3f} -> {res.final.xi_T:.3f} %; basis "
              f"{basis.reduced.n_basis} vectors, {basis.rebuilds} rebuild(s); channels flagged: "
              f"{', '.join(out['defective']) or 'none'}", flush=True)
        if res.noise_floor is not None:
            fl = res.noise_floor
            print(f"    noise floor {fl.value:.3f} % (90 % band {fl.low:.3f}-{fl.high:.3f} %), {fl.source}")
        print("    iterations: " + " | ".join(f"{it.number}: {', '.join(it.corrected) or '-'}" for it in res.iterations))
        rec = {}
        for n in names:
            true = ex.planted["parameters"][n]
            init = float(model.values[model.parameter_index([n])[0]])
            got = v[n]
            row = {"true": true, "initial": init, "final": got, "corrected": n in res.parameters}
            txt = f"    {n}: initial {init:.4g}, planted {true:.4g}, final {got:.4g} ({100 * (got / true - 1):+.2f} %)"
            if u is not None and n in u.names:
                lo, hi = u.interval(n)
                row.update(low=lo, high=hi, inside=bool(lo <= true <= hi))
                txt += f", 95 % interval [{lo:.4g}, {hi:.4g}] {'holds' if lo <= true <= hi else 'misses'} the planted value"
            elif n not in res.parameters:
                txt += ", not corrected"
            rec[n] = row
            print(txt)
        others = {n: v[n] / float(model.values[i]) for i, n in enumerate(model.parameter_names)
                  if n in res.parameters and n not in names}
        if others:
            print("    other corrected parameters (final / initial): " +
                  ", ".join(f"{n} {x:.3f}" for n, x in sorted(others.items(), key=lambda kv: -abs(np.log(kv[1])))))
        out["recovered"] = rec
        out["others"] = others
    out["solver"] = solver_report()
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(out, fh, indent=1, default=float)
    return 0


if __name__ == "__main__":
    sys.exit(main())
