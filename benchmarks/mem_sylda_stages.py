"""Peak resident memory and time, stage by stage, of the SYLDA-like example and its reduction.

Runs, at one size, the model build, the truth eigensolve (synthetic test), ``reduce`` (modes,
K^-1 Pi^T, orthonormalisation, projection), ``ReducedCREProblem``, one ``evaluate`` and one
``cost``, and prints a nested table: wall and CPU time, resident memory on entry and exit, and the
peak resident memory seen while the stage ran (a sampling thread reads /proc/self/status every
20 ms; it also aborts the run above ``--limit-gib`` so that a too-large size never swaps).
Then the sizes of the big arrays the model holds (element stacks, piece matrices, affine sums).

    .venv/bin/python benchmarks/mem_sylda_stages.py --dof 120000
    .venv/bin/python benchmarks/mem_sylda_stages.py --dof 500000 --limit-gib 21
    .venv/bin/python benchmarks/mem_sylda_stages.py --dof 28000 --update   # also one rebuilt basis
"""

from __future__ import annotations

import argparse
import functools
import gc
import os
import sys
import threading
import time

GIB = 2.0**30


def rss_bytes(field: str = "VmRSS") -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(field + ":"):
                return float(line.split()[1]) * 1024
    return 0.0


class Profiler:
    """Nested stages with the peak RSS seen by a sampling thread while each is active."""

    def __init__(self, limit_gib: float, interval: float = 0.02):
        self.limit = limit_gib * GIB
        self.interval = interval
        self.active: list[dict] = []
        self.rows: list[dict] = []
        self.lock = threading.Lock()
        self.global_peak = 0.0
        threading.Thread(target=self._sample, daemon=True).start()

    def _sample(self):
        while True:
            r = rss_bytes()
            with self.lock:
                self.global_peak = max(self.global_peak, r)
                for fr in self.active:
                    fr["peak"] = max(fr["peak"], r)
            if r > self.limit:
                sys.stdout.write(f"\nABORT: resident memory {r / GIB:.2f} GiB above the limit "
                                 f"{self.limit / GIB:.1f} GiB; open stages: {[f['name'] for f in self.active]}\n")
                sys.stdout.flush()
                os._exit(3)
            time.sleep(self.interval)

    def enter(self, name: str) -> dict:
        r = rss_bytes()
        fr = {"name": name, "depth": len(self.active), "t0": time.perf_counter(), "c0": time.process_time(),
              "rss0": r, "peak": r}
        with self.lock:
            self.active.append(fr)
            self.rows.append(fr)
        return fr

    def leave(self, fr: dict):
        r = rss_bytes()
        with self.lock:
            fr["peak"] = max(fr["peak"], r)
            self.active.remove(fr)
        fr.update(wall=time.perf_counter() - fr["t0"], cpu=time.process_time() - fr["c0"], rss1=r)
        if fr["wall"] > 1.0:
            print(f"  [{'  ' * fr['depth']}{fr['name']}: {fr['wall']:.1f} s, peak {fr['peak'] / GIB:.2f} GiB, "
              f"after {r / GIB:.2f} GiB]", flush=True)

    def stage(self, name: str):
        prof = self

        class _Ctx:
            def __enter__(self):
                self.fr = prof.enter(name)
                return self

            def __exit__(self, *exc):
                prof.leave(self.fr)
                return False

        return _Ctx()

    def wrap(self, owner, attr: str, label: str | None = None):
        """Replace ``owner.attr`` (a function or method) by a traced one."""
        fn = getattr(owner, attr)
        label = label or attr

        @functools.wraps(fn)
        def traced(*a, **k):
            fr = self.enter(label)
            try:
                return fn(*a, **k)
            finally:
                self.leave(fr)

        setattr(owner, attr, traced)

    def table(self) -> str:
        lines = [f"{'stage':48s} {'wall[s]':>8s} {'cpu[s]':>8s} {'rss in':>7s} {'rss out':>7s} {'peak':>7s} "
                 f"{'peak-in':>7s}  (GiB)"]
        merged: list[dict] = []
        for fr in self.rows:  # consecutive calls of one stage at one depth: one row "name xN"
            if "wall" not in fr:
                continue
            last = merged[-1] if merged else None
            if last is not None and last["name"] == fr["name"] and last["depth"] == fr["depth"]:
                last.update(n=last["n"] + 1, wall=last["wall"] + fr["wall"], cpu=last["cpu"] + fr["cpu"],
                            rss1=fr["rss1"], peak=max(last["peak"], fr["peak"]))
            else:
                merged.append(dict(fr, n=1))
        for fr in merged:
            name = fr["name"] + (f" x{fr['n']}" if fr["n"] > 1 else "")
            lines.append(f"{'  ' * fr['depth'] + name:48s} {fr['wall']:8.1f} {fr['cpu']:8.1f} "
                         f"{fr['rss0'] / GIB:7.2f} {fr['rss1'] / GIB:7.2f} {fr['peak'] / GIB:7.2f} "
                         f"{(fr['peak'] - fr['rss0']) / GIB:7.2f}")
        return "\n".join(lines)


def _base(a):
    while getattr(a, "base", None) is not None:
        a = a.base
    return a


def model_memory(model) -> dict:
    """Bytes held by a model's big arrays (views of one buffer counted once)."""
    import numpy as np

    seen: set[int] = set()

    def nb(a) -> int:
        if a is None:
            return 0
        if hasattr(a, "indptr"):  # sparse
            return sum(nb(x) for x in (a.data, a.indices, a.indptr))
        b = _base(a)
        if id(b) in seen:
            return 0
        seen.add(id(b))
        return int(b.nbytes) if isinstance(b, np.ndarray) else int(a.nbytes)

    out = {"stack matrices": 0, "stack dofs/index": 0, "piece matrices (sparse)": 0}
    n_stacks = 0
    for p in model.k_pieces + model.m_pieces:
        out["piece matrices (sparse)"] += nb(p.matrix)
        if p.stack is not None:
            n_stacks += 1
            st = p.stack
            out["stack matrices"] += nb(st.packed if getattr(st, "packed", None) is not None
                                        else getattr(st, "_full", None) if hasattr(st, "_full") else st.matrices)
            out["stack dofs/index"] += nb(p.stack.dofs) + nb(p.stack.element_index)
    for key, s in model.__dict__.get("_affine_sums", {}).items():  # PatternSum
        out[f"affine sum {key} (maps)"] = sum(nb(x) for x in s.positions) + nb(s.indices) + nb(s.indptr)
    for name in ("_k_sum", "_m_sum"):
        s = model.__dict__.get(name)
        if s is not None and hasattr(s, "D"):
            out[f"{name} (AffineSum)"] = nb(s.D) + nb(s.indices) + nb(s.indptr)
    out["dofmap T"] = nb(model.dofmap.T)
    out["n_pieces"] = len(model.k_pieces) + len(model.m_pieces)
    out["n_stacks"] = n_stacks
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dof", type=int, default=60_000)
    ap.add_argument("--limit-gib", type=float, default=20.0)
    ap.add_argument("--update", action="store_true", help="also a basis rebuilt with parameter enrichment")
    ap.add_argument("--no-evaluate", action="store_true")
    a = ap.parse_args()

    prof = Profiler(a.limit_gib)
    import numpy as np
    import scipy.sparse as sp

    import recalage.cre.problem as cre_problem
    import recalage.examples.sylda as sy
    import recalage.fe.linalg as linalg
    import recalage.model.builder as builder
    import recalage.model.model as model_mod
    import recalage.reduction.basis as basis
    import recalage.reduction.problem as rproblem
    import recalage.reduction.reduced as reduced
    from recalage.reduction import ReducedCREProblem

    prof.wrap(builder.ModelBuilder, "build", "ModelBuilder.build")
    prof.wrap(sy, "_build", "sylda._build (elements)")
    prof.wrap(sy, "modes", "modes (truth eigensolve)")
    prof.wrap(basis, "modes", "modes (basis eigensolve)")
    prof.wrap(basis, "shifted_stiffness", "shifted_stiffness (K+sM factor)")
    prof.wrap(reduced, "shifted_stiffness", "shifted_stiffness (K+sM factor)")
    prof.wrap(reduced, "candidate_vectors", "candidate_vectors")
    prof.wrap(reduced, "orthonormalize", "orthonormalize")
    prof.wrap(reduced, "project", "project (pieces)")
    prof.wrap(linalg._Pardiso, "__init__", "PARDISO factorise")
    prof.wrap(linalg._Pardiso, "solve", "PARDISO solve")
    prof.wrap(model_mod.Model, "stiffness", "K(k)")
    prof.wrap(model_mod.Model, "mass", "M(k)")
    prof.wrap(model_mod.Model, "element_energies", "element_energies")
    prof.wrap(rproblem, "full_norms", "full_norms")
    prof.wrap(cre_problem, "measurement_norms", "measurement_norms")

    print(f"SYLDA-like model, target {a.dof} DOF; limit {a.limit_gib} GiB")
    with prof.stage("sylda_model"):
        model, mesh = sy.sylda_model(a.dof)
    gc.collect()
    mem = model_memory(model)
    print(f"n_dof {model.n_dof}, elements {model.elements.n}, pieces {mem['n_pieces']}")
    with prof.stage("truth + sylda_measurements"):
        truth = model.with_values(sy.planted_values(model))
        sensors = sy.sylda_sensors(mesh)
        data, _ = sy.sylda_measurements(truth, sensors)
        del truth
    gc.collect()
    with prof.stage("reduce"):
        red = reduced.reduce(model, data.sensors, n_modes=20)
    gc.collect()
    print(f"basis {red.n_basis}")
    with prof.stage("ReducedCREProblem"):
        p = ReducedCREProblem(red, data)
    if not a.no_evaluate:
        with prof.stage("evaluate"):
            res = p.evaluate()
        print(f"xi_T {res.xi_T:.4f} %")
        del res
    with prof.stage("cost"):
        c = p.cost()
    print(f"J {c.J:.6g}")
    if a.update:
        names = model.parameter_names[:6]
        with prof.stage("reduce (sensors + parameters, 6 parameters)"):
            red2 = reduced.reduce(model, data.sensors, n_modes=20, enrich=("sensors", "parameters"),
                                  parameters=names, n_parameter_modes=12)
        print(f"basis {red2.n_basis}")
        del red2
    gc.collect()
    mem.update(model_memory(model))
    print("\nmodel arrays held after the run [GiB]:")
    for k, v in mem.items():
        print(f"  {k:28s} {v / GIB:8.3f}" if not k.startswith("n_") else f"  {k:28s} {v:8d}")
    T = red.dofmap.T
    rm = {"basis V": red.basis.nbytes, "reduced dofmap T (own storage)": sum(
        x.nbytes for x in (T.data, T.indices, T.indptr)) if sp.issparse(T) else 0,
          "ReducedCREProblem piece stacks": sum(a.packed.nbytes for a in p.model.matrices.values())}
    for k, v in rm.items():
        print(f"  {k:28s} {v / GIB:8.3f}")
    print(f"\n=== stages, {model.n_dof} DOF ===")
    print(prof.table())
    print(f"process peak (VmHWM) {rss_bytes('VmHWM') / GIB:.2f} GiB, sampled {prof.global_peak / GIB:.2f} GiB")
    _ = np


if __name__ == "__main__":
    main()
