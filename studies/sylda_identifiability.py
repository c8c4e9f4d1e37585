"""Identifiability of the SYLDA-like example (issue 6): can the planted Table 4 corrections be recovered?

(a) Sensitivity of the 12 measured modes of the truth to each corrected parameter: the change of
    the frequencies and of the shapes (1 - MAC, subspace MAC for double pairs) when each planted
    factor is applied alone to the nominal model, and a Fisher-like matrix at the truth from
    finite differences in log k (frequency rows with sigma 0.5 %, shape rows with the 1 % noise of
    the test), over the 15 stiffness parameters of the planted substructures: its condition number,
    the relative standard deviations (Cramer-Rao) and the most correlated pairs.
(b) Direct correction: reduced basis built at the TRUTH (modes, sensor statics, responses to the
    parameters' pieces), data with the three planted channels removed, norms of the nominal model,
    L-BFGS-B from the nominal values over the 15 parameters; recovered / planted for each.
(c) Optionally the whole demo (``--demo``): corrected against planted.

Usage: python studies/sylda_identifiability.py [--dof 3000] [--no-sens] [--no-fisher] [--no-correct]
       [--noise 0.01] [--sigma-f 0.002] [--demo [--out DIR]] [--set NAME.key=value ...]

``--set`` overrides a design constant of :mod:`recalage.examples.sylda` for exploration, e.g.
``--set ACU_SECTION.E1=8e9``, ``--set _BEAMS.acu_beam.4=3e-6`` (index 4 of the tuple: Iz) or
``--set ACU_SENSOR_Z=7.1``. Results of the runs are in docs/sylda.md ("Identifiability").
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from recalage.examples.sylda import TABLE4, sylda_example
from recalage.fe.eigen import modes
from recalage.reduction import ReducedCREProblem, full_norms, reduce
from recalage.updating.correct import correct

CORRECTED = ("K_ACU_beam", "E1_ACU_plates", "E2_ACU_plates", "G12_ACU_plates", "K_ACU_lashing",
             "ground_Tx", "ground_Ty", "ground_Tz", "ground_Rx", "ground_Ry", "ground_Rz",
             "E1_CUH_plates", "E2_CUH_plates", "G12_CUH_plates", "K_CUH_beam")


def _clock():
    return time.perf_counter(), time.process_time()


def _since(t):
    return f"{time.perf_counter() - t[0]:.1f} s wall, {time.process_time() - t[1]:.1f} s CPU"


def _solve(model, values, Pi, n: int):
    md = modes(model.stiffness(values), model.mass(values), n)
    return md.frequencies_hz, np.asarray(Pi @ md.shapes)


def _units(f_meas: np.ndarray, tol: float = 0.01) -> list[list[int]]:
    units, i = [], 0
    while i < f_meas.size:
        if i + 1 < f_meas.size and (f_meas[i + 1] - f_meas[i]) / f_meas[i] < tol:
            units.append([i, i + 1])
            i += 2
        else:
            units.append([i])
            i += 1
    return units


def _match(f_ref, Y_ref, f, Y, units):
    """Model modes matched to the reference modes (unit by unit, by subspace MAC).

    Returns the matched frequencies (n_ref,), aligned normalised shapes (m, n_ref) and the
    (subspace) MAC of each reference mode."""
    n_ref = f_ref.size
    Yn = Y / np.linalg.norm(Y, axis=0)
    used = np.zeros(Y.shape[1], bool)
    fm, Ym, mac = np.zeros(n_ref), np.zeros_like(Y_ref), np.zeros(n_ref)
    for u in units:
        R = Y_ref[:, u] / np.linalg.norm(Y_ref[:, u], axis=0)
        Qr = np.linalg.qr(R)[0]
        # candidates: len(u) model modes with the largest projection on span(R)
        proj = np.sum((Qr.T @ Yn) ** 2, axis=0)
        proj[used] = -1
        pick = np.sort(np.argsort(-proj)[:len(u)])
        used[pick] = True
        Qm = np.linalg.qr(Yn[:, pick])[0]
        s = np.linalg.svd(Qr.T @ Qm, compute_uv=False)
        mac[u] = np.mean(s ** 2)
        fm[u] = f[pick]
        # align: Procrustes rotation of the picked shapes onto the reference ones
        A = Yn[:, pick]
        U_, _, Vt = np.linalg.svd(A.T @ R)
        Ym[:, u] = A @ (U_ @ Vt)
    return fm, Ym, mac


def energy_shares(ex, names):
    """Strain-energy share of each parameter in each measured truth mode: d ln(w^2) / d ln k [%]."""
    truth, data = ex.truth, ex.data
    md = modes(truth.stiffness(), truth.mass(), 24)
    f = md.frequencies_hz
    keep = [int(np.argmin(np.abs(f - fm))) for fm in data.frequencies_hz]
    X = md.shapes[:, keep]
    w2 = md.omega2[keep]
    v = truth.values
    idx = truth.parameter_index(list(names))
    short = [n.replace("_plates", "").replace("ground_", "g").replace("_ACU", "A").replace("_CUH", "C")
             .replace("K_ACU_", "").replace("K_CUH_", "C") for n in names]
    print("\nstrain-energy share of each parameter in the measured truth modes, d ln w^2 / d ln k [%]")
    print("mode  f [Hz] " + " ".join(f"{s_[:7]:>7s}" for s_ in short))
    for j in range(len(keep)):
        row = []
        for i in idx:
            dK = truth.stiffness_derivative(int(i), v)
            row.append(100 * v[i] * float(X[:, j] @ (dK @ X[:, j])) / w2[j])
        print(f"{j + 1:4d} {f[keep[j]]:7.2f} " + " ".join(f"{r:7.1f}" for r in row))


def sensitivities(ex, names, *, fisher: bool = True, step: float = 0.02, sigma_f: float = 0.005,
                  sigma_shape: float = 0.01):
    model, truth, data = ex.model, ex.truth, ex.data
    Pi = data.sensors.observation(model.dofmap)
    n = 24
    vt = truth.values.copy()
    f_t, Y_t = _solve(truth, vt, Pi, n)
    # the 12 measured modes of the truth (by frequency match)
    modes_idx = np.array([int(np.argmin(np.abs(f_t - fm))) for fm in data.frequencies_hz])
    f_ref, Y_ref = f_t[modes_idx], Y_t[:, modes_idx]
    units = _units(f_ref)
    v0 = model.values.copy()
    f0, Y0 = _solve(model, v0, Pi, n)
    fm0, Ym0, mac0 = _match(f_ref, Y_ref, f0, Y0, units)
    print("\nmode   f_truth   f_nominal   df[%]   MAC(nominal, truth)")
    for j in range(f_ref.size):
        print(f"{j + 1:4d} {f_ref[j]:9.2f} {fm0[j]:10.2f} {100 * (fm0[j] / f_ref[j] - 1):+7.2f}   {mac0[j]:.3f}")
    # each planted factor alone on the nominal model
    idx = {nm: i for i, nm in enumerate(model.parameter_names)}
    fn_ref, Yn_ref = fm0, Ym0  # the nominal model's modes matched to the truth's
    print("\neach planted factor alone on the nominal model: max / rms |df| over the 12 modes [%], "
          "max 1-MAC [%]")
    print(f"{'parameter':16s} {'factor':>7s} {'max|df|':>8s} {'rms df':>7s} {'max 1-MAC':>9s}  most moved modes")
    for nm, fac in TABLE4.items():
        v = v0.copy()
        v[idx[nm]] *= fac
        f1, Y1 = _solve(model, v, Pi, n)
        fm1, _, mac1 = _match(fn_ref, Yn_ref, f1, Y1, units)  # MAC against the nominal modes
        df = 100 * (fm1 / fn_ref - 1)
        top = np.argsort(-np.abs(df))[:3]
        print(f"{nm:16s} {fac:7.2f} {np.abs(df).max():8.2f} {np.sqrt(np.mean(df ** 2)):7.2f} "
              f"{100 * (1 - mac1.min()):9.2f}  " + ", ".join(f"{k + 1}:{df[k]:+.1f}" for k in top))
    if not fisher:
        return
    # Fisher-like matrix at the truth, finite differences in log k
    rows = []
    amp = np.abs(Y_ref).max(axis=0)
    for nm in names:
        cols = []
        for sgn in (+1, -1):
            v = vt.copy()
            v[idx[nm]] *= np.exp(sgn * step)
            f1, Y1 = _solve(truth, v, Pi, n)
            fm1, Ym1, _ = _match(f_ref, Y_ref, f1, Y1, units)
            cols.append((fm1 / f_ref, Ym1))
        dfr = (cols[0][0] - cols[1][0]) / (2 * step) / sigma_f
        # shape rows: normalised shape change, noise sigma_shape * amplitude / norm
        scale = sigma_shape * amp / np.linalg.norm(Y_ref, axis=0)
        dY = (cols[0][1] - cols[1][1]) / (2 * step) / scale[None, :]
        rows.append(np.concatenate([dfr, dY.ravel(order="F")]))
    S = np.array(rows).T  # (n_obs, n_par)
    F = S.T @ S
    w, V = np.linalg.eigh(F)
    cov = np.linalg.inv(F)
    sd = np.sqrt(np.diag(cov))
    corr = cov / np.outer(sd, sd)
    Sf = S[:f_ref.size]
    print(f"\nFisher-like matrix over {len(names)} parameters (log k; sigma_f {100 * sigma_f:g} %, "
          f"shapes {100 * sigma_shape:g} % noise): condition {w.max() / w.min():.3g}")
    print(f"{'parameter':16s} {'|dlnf/dlnk|':>11s} {'CR sd [%]':>9s}  most correlated with")
    for i, nm in enumerate(names):
        c = corr[i].copy()
        c[i] = 0
        k = int(np.argmax(np.abs(c)))
        print(f"{nm:16s} {sigma_f * np.linalg.norm(Sf[:, i]):11.4f} {100 * sd[i]:9.3f}  {names[k]} ({c[k]:+.2f})")
    print("weakest direction: " + ", ".join(f"{names[i]} {V[i, 0]:+.2f}" for i in np.argsort(-np.abs(V[:, 0]))[:4]))


def direct_correction(ex, names, *, n_parameter_modes: int | None = 12):
    t = _clock()
    model, truth, data = ex.model, ex.truth, ex.data
    clean = data.remove_sensors(list(ex.planted["defective_sensors"]))
    red = reduce(truth, clean.sensors, n_modes=20, enrich=("sensors", "parameters"), parameters=list(names),
                 n_parameter_modes=n_parameter_modes)
    G = full_norms(model, clean)
    p = ReducedCREProblem(red, clean, norms=G)
    print(f"\ndirect correction: basis {red.n_basis} at the truth ({_since(t)})")
    x_truth = p.evaluate(truth.values).xi_T
    x_start = p.evaluate(model.values).xi_T
    t = _clock()
    cor = correct(p, list(names), model.values)
    x_end = p.evaluate(cor.values).xi_T
    print(f"xi_T: nominal {x_start:.3f} %, truth {x_truth:.3f} %, corrected {x_end:.3f} % "
          f"({cor.n_evaluations} evaluations, {_since(t)}; {cor.message})")
    ix = model.parameter_index(list(names))
    planted = truth.values[ix]
    print(f"{'parameter':16s} {'planted':>8s} {'found':>8s} {'error [%]':>9s}")
    worst = 0.0
    for nm, i, pv in zip(names, ix, planted):
        rel = cor.values[i] / model.values[i]
        err = 100 * (cor.values[i] / pv - 1)
        worst = max(worst, abs(err))
        print(f"{nm:16s} {pv / model.values[i]:8.3f} {rel:8.3f} {err:+9.2f}")
    print(f"worst error {worst:.2f} %")
    return cor


def _override(items):
    """Change the generator's design constants (exploration only)."""
    import recalage.examples.sylda as sy
    for it in items:
        lhs, val = it.split("=")
        parts = lhs.split(".")
        if len(parts) == 1:
            setattr(sy, lhs, float(val))
            print(f"override {lhs} = {val}")
            continue
        obj = getattr(sy, parts[0])
        if len(parts) == 3:
            t = list(obj[parts[1]])
            t[int(parts[2])] = float(val)
            obj[parts[1]] = tuple(t)
        else:
            obj[parts[1]] = float(val)
        print(f"override {lhs} = {val}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dof", type=int, default=3000)
    ap.add_argument("--no-fisher", action="store_true")
    ap.add_argument("--no-sens", action="store_true")
    ap.add_argument("--no-correct", action="store_true")
    ap.add_argument("--demo", action="store_true")
    ap.add_argument("--out", default=None)
    ap.add_argument("--noise", type=float, default=0.01)
    ap.add_argument("--sigma-f", type=float, default=0.002)
    ap.add_argument("--set", action="append", default=[],
                    help="design override for exploration: NAME.key[.index]=value, e.g. ACU_SECTION.E1=25e9")
    a = ap.parse_args(argv)
    _override(a.set)
    t = _clock()
    ex = sylda_example(a.dof, noise=a.noise)
    m = ex.model
    print(f"SYLDA dof={a.dof}: {m.n_dof} DOF, {m.elements.n} elements, {len(m.substructures)} substructures, "
          f"{len(m.parameters)} parameters ({_since(t)})")
    print("measured frequencies [Hz]: " + " ".join(f"{x:.2f}" for x in ex.data.frequencies_hz))
    print("truth first 20 [Hz]: " + " ".join(f"{x:.2f}" for x in ex.truth_frequencies))
    names = [n for n in CORRECTED if n in m.parameter_names]
    if not a.no_sens:
        energy_shares(ex, names)
        sensitivities(ex, names, fisher=not a.no_fisher, sigma_f=a.sigma_f)
    if not a.no_correct:
        direct_correction(ex, names)
    if a.demo:
        from recalage.sylda_demo import run_sylda_demo
        t = _clock()
        s = run_sylda_demo(a.dof, a.out, quiet=True, full_check=False, figures_on=False)
        print(f"\ndemo ({_since(t)}): defective {s.get('defective_sensors')}, xi_T final {s.get('xi_T_final')}")
        v0 = dict(zip(m.parameter_names, m.values))
        final = s.get("parameters", {})
        for nm, pv in ex.planted["parameters"].items():
            if nm in final:
                print(f"{nm:16s} planted {pv / v0[nm]:.3f} corrected {final[nm] / v0[nm]:.3f} "
                      f"({100 * (final[nm] / pv - 1):+.1f} %)")
            else:
                print(f"{nm:16s} planted {pv / v0[nm]:.3f} not corrected")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
