"""Gauss-Newton against L-BFGS-B on FRF corrections (docs/frf.md, "Gauss-Newton on FRFs").

beam-frf without the sensor fault, the lines ``resonance_lines`` chooses, from the initial model:
each set of free parameters corrected by Gauss-Newton (the default), by L-BFGS-B with the loop's
tolerances and by a tightly converged L-BFGS-B; prints J, the evaluations, the time and the
largest relative difference of the corrected values from the tight L-BFGS-B's.

    .venv/bin/python studies/frf_gauss_newton.py
"""

from __future__ import annotations

import sys
import time

import numpy as np


def main() -> int:
    from recalage.cre.forced import ForcedCREProblem
    from recalage.examples.beam_frf import beam_frf_case
    from recalage.examples.beam_frf_data import beam_frf_measurements
    from recalage.measurement.frf_data import resonance_lines
    from recalage.updating.correct import correct

    ex = beam_frf_case()
    full = beam_frf_measurements(bad_sensor=None)
    p = ForcedCREProblem(ex.model, full.select_frequencies(resonance_lines(full)))
    for names in (["E_7", "eta_3"], ["E_7", "eta_3", "rho_7", "E_3", "eta_7", "E_2"]):
        out = {}
        for label, meth, kw in (("gauss-newton", "gauss-newton", {}), ("L-BFGS-B", "L-BFGS-B", {}),
                                ("L-BFGS-B tight", "L-BFGS-B", dict(ftol=1e-15, gtol=1e-12))):
            t = time.perf_counter()
            c = correct(p, names, method=meth, **kw)
            out[label] = (c, time.perf_counter() - t)
        ref = out["L-BFGS-B tight"][0].final
        print(", ".join(names))
        for label, (c, dt) in out.items():
            print(f"  {label:15s} J {c.J_final:.10e}  {c.n_evaluations:3d} evaluations  {dt:5.1f} s  "
                  f"max |k / k_tight - 1| {np.max(np.abs(c.final / ref - 1)):.1e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
