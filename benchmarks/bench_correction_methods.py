"""The SYLDA demo's update with L-BFGS-B and with Gauss-Newton corrections, side by side in one process.

Prints, per method: CPU and wall time of the whole reduced update (sensor check, loop, significance
step), the stop reason, the evaluations (in all and per correction), the final xi_T, the worst
planted-parameter error and the corrected set; then the largest relative difference between the
two methods' final parameter values.

    .venv/bin/python benchmarks/bench_correction_methods.py 3000 [L-BFGS-B gauss-newton]
"""

import dataclasses
import sys
import time

import numpy as np

from recalage.examples.sylda import sylda_example
from recalage.sylda_demo import _update_settings, reduced_update
from recalage.reduction import AdaptiveBasis


def main() -> None:
    dof = int(sys.argv[1]) if len(sys.argv) > 1 else 3000
    meths = sys.argv[2:] or ["L-BFGS-B", "gauss-newton"]
    ex = sylda_example(dof)
    m, d = ex.model, ex.data
    out = {}
    for meth in meths:
        t, w = time.process_time(), time.perf_counter()
        basis = AdaptiveBasis(m, d.sensors, n_modes=20)
        s = dataclasses.replace(_update_settings(m), method=meth)
        res, n_eval, _ = reduced_update(basis.problem(d), s, basis)
        out[meth] = res
        print(meth, "CPU %.1f s, wall %.1f s" % (time.process_time() - t, time.perf_counter() - w), res.stop_reason,
              n_eval, [it.correction.n_evaluations for it in res.iterations[1:]], "xi_T %.4f %%" % res.final.xi_T,
              flush=True)
        pl = ex.planted["parameters"]
        print("  worst planted error %.2f %%" % max(100 * abs(res.final.parameters[k] / v - 1) for k, v in pl.items()),
              "corrected", sorted(res.parameters))
    if len(out) == 2:
        a, b = [out[k].values for k in meths]
        print("max relative difference of the final values", np.max(np.abs(a - b) / np.abs(a)))


if __name__ == "__main__":
    main()
