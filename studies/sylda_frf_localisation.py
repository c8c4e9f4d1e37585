"""Why the SYLDA-like FRF update localises CUH_plates (docs/frf.md): the measurements in one run.

On ``sylda_frf_example(dof, n_lines=lines)`` (reduced problem, the full model's norms) prints:

1. xi_T full and reduced at the initial values, and the truth's own xi_T;
2. each line's xi and its leading substructures;
3. the substructure shares split by matrix (K, M, D): where the kinetic part of the error sits;
4. with ground_Ry at its planted value, the element rows of the CUH shells, ACU plates and beam
   (the ACU joint's error spilling into the CUH row next to it), on the full model;
5. every candidate substructure of ``--trials`` corrected alone (stiffness and damping free,
   Gauss-Newton) from the initial values: the xi_T each reaches.

    nice -n 5 .venv/bin/python studies/sylda_frf_localisation.py --dof 3000 --lines 24 \\
        --trials CUH_plates ground CUH_beam ACU_plates
"""

from __future__ import annotations

import argparse
import sys

import numpy as np


def _shares(names, values, top=6, total=None) -> str:
    tot = float(np.sum(values)) if total is None else float(total)
    o = np.argsort(-values)[:top]
    return ", ".join(f"{names[i]} {100 * values[i] / tot:.1f} %" for i in o)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dof", type=int, default=3000)
    ap.add_argument("--lines", type=int, default=24)
    ap.add_argument("--trials", nargs="*", default=["CUH_plates", "ground", "CUH_beam", "ACU_plates"])
    ap.add_argument("--no-elements", action="store_true", help="skip 4 (a full-order evaluation)")
    a = ap.parse_args(argv)

    from recalage.cre import formulas
    from recalage.cre.forced import ForcedCREProblem, ForcedLine, forced_system, solve_line
    from recalage.examples.sylda import sylda_mesh
    from recalage.examples.sylda_frf import sylda_frf_example
    from recalage.reduction.forced import reduced_forced_problem
    from recalage.updating.correct import correct

    ex = sylda_frf_example(a.dof, n_lines=a.lines)
    m = ex.model
    p = ForcedCREProblem(m, ex.data)
    red, basis = reduced_forced_problem(p)
    names = m.substructures
    r = red.evaluate(None, element_maps=False)
    rt = basis.for_evaluation(red, ex.truth.values).evaluate(ex.truth.values, element_maps=False)
    basis.rebuild(m.values)
    red = red.with_model(basis.reduced)
    full = p.evaluate(None, element_maps=False).xi_T
    print(f"1. {m.n_dof} DOF, {ex.data.n_freq} lines: xi_T at the initial values reduced {r.xi_T:.4f} %, full "
          f"{full:.4f} %; the truth's (reduced) {rt.xi_T:.4f} %")
    print("2. per line:")
    xl = r.line_xi()
    w = r.weights
    share = [float((w * r.xi_r2)[r.case_line == k].sum() / (w @ r.xi_r2)) for k in range(ex.data.n_freq)]
    for k, f in enumerate(ex.data.frequencies_hz):
        sub = r.substructure[:, r.case_line == k] @ w[r.case_line == k]
        print(f"   {f:6.1f} Hz: xi {xl[k]:.3f} %, {100 * share[k]:.0f} % of xi_T^2; {_shares(names, sub, 3)}")
    print("3. substructure shares by matrix (of the total):")
    theta = red.model.theta(red.model.values)
    system = forced_system(red, theta)
    ut = red.data.displacement_frf()
    ne = red.data.n_excitations
    tot: dict = {}
    for k in range(red.data.n_freq):
        line = ForcedLine(float(red.data.omega[k]), red.G_lines[k], ut[:, :, k], np.eye(ne, dtype=complex))
        lr = solve_line(system, line, red.model.matrices, theta, gradient=False)
        for name, A in red.model.matrices.items():
            s = formulas.substructure_energies({name: A}, {name: lr.pieces[name]}) / lr.D2
            tot[name] = tot.get(name, 0) + s @ w[k * ne:(k + 1) * ne]
    allt = sum(float(t.sum()) for t in tot.values())
    for name, t in tot.items():
        print(f"   {name}: {100 * t.sum() / allt:.1f} % of the error; " + _shares(names, t, 6, allt))
    if not a.no_elements:
        v = m.values.copy()
        v[m.parameter_index(["ground_Ry"])[0]] = ex.planted["parameters"]["ground_Ry"]
        rf = p.evaluate(v)
        mesh = sylda_mesh(a.dof)
        E, el = rf.element_T, m.elements
        sub = np.array(m.substructures)[el.substructure]
        ring = np.array([(int(nd[0]) - 1) // mesh.n_circ for nd in el.nodes])
        print(f"4. ground_Ry at its planted value (full order): xi_T {rf.xi_T:.4f} %; element rows, share of the total:")
        for S in ("CUH_plates", "ACU_plates", "ACU_beam", "CUH_ring", "CUH_beam"):
            sel = sub == S
            z = mesh.ring_z[np.clip(ring[sel], 0, mesh.ring_z.size - 1)]
            rows = ", ".join(f"z {zz:.2f} m {100 * E[sel][z == zz].sum() / E.sum():.1f} %" for zz in np.unique(z))
            print(f"   {S}: {100 * E[sel].sum() / E.sum():.1f} % ({rows})")
    print("5. each candidate corrected alone (stiffness and damping free, Gauss-Newton):")
    for S in a.trials:
        free = tuple(n for n in m.parameters_of([S]) if not n.startswith("M_"))
        pr = basis.for_correction(red, free, m.values)
        c = correct(pr, free, m.values)
        xi = basis.for_evaluation(pr, c.values).evaluate(c.values, element_maps=False).xi_T
        print(f"   {S}: xi_T {r.xi_T:.3f} -> {xi:.3f} % in {c.n_evaluations} evaluations; "
              + ", ".join(f"{n} x {f:.3f}" for n, f in zip(c.names, c.factors)), flush=True)
        basis.rebuild(m.values)
        red = red.with_model(basis.reduced)
    return 0


if __name__ == "__main__":
    sys.exit(main())
