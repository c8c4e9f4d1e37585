"""recalage against a classical sensitivity-based updater, on the same model and data, in one process.

The peer is what commercial FE/test-correlation tools do (a yardstick, written over recalage's
model pieces, not part of the library):

- each iteration one 20-mode eigensolve (``recalage.fe.eigen.modes``, shift-invert Lanczos);
- MAC pairing of the model modes with the test modes (``recalage.correlation.correlate``);
- residuals: relative eigenvalue errors (lambda_m / lambda_t - 1) / 2 (about the relative
  frequency error) over sigma_f, and the unit-normalised shape differences at the sensors over
  the shape noise (1 % of each mode's largest channel, as the example's);
- eigenvalue sensitivities phi^T (K_p - lambda M_p) phi from the affine pieces; mode-shape
  sensitivities by modal truncation over the 20 modes plus a static correction (residual
  flexibility (K + s M)^-1 - sum_k phi_k phi_k^T / (lambda_k + s), one multi-right-hand-side solve
  with one factorisation per iteration), minus phi (phi^T M_p phi) / 2;
- a bounded Levenberg-Marquardt step in x = log(k / k_start) (Marquardt's diagonal scaling,
  steps projected on the bounds, damping raised and the step retried, with a new eigensolve, when
  the cost does not decrease).

Run, in one process on the SYLDA-like example: the model's 20-mode eigensolve; recalage's whole
reduced update with the demo's settings (sensor check, loop, significance step); the peer with
all stiffness parameters free; the peer on the parameters recalage corrected (its localised
set). The peers get the data after recalage's sensor check (the three defective channels
corrected): they have no sensor diagnosis of their own. One table: wall and CPU time,
evaluations or iterations, x eigensolve, worst planted-parameter error, unplanted parameters moved
by more than 2 %, max |delta f| and min MAC of the final models (one eigensolve each, outside the
timings).

    .venv/bin/python benchmarks/bench_peer.py [--dof 28000]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from recalage.correlation.correlate import correlate
from recalage.fe.eigen import modes
from recalage.fe.linalg import factorize, solver_report


def _clock():
    return time.perf_counter(), time.process_time()


def _modal_state(model, data, Pi, v, n_modes):
    K, M = model.stiffness(v), model.mass(v)
    md = modes(K, M, n_modes)
    corr = correlate(Pi @ md.shapes, md.frequencies_hz, data)
    return K, M, md, corr


def _residual(data, Pi, md, corr, sigma_f, sigma_phi):
    """Residual vector, and what the Jacobian needs: (pairs, unit test shapes, model shapes at sensors)."""
    p = corr.pairing
    ut = np.real(data.shapes)
    lam_t = (2 * np.pi * data.frequencies_hz) ** 2
    rows, info = [], []
    for t, k in zip(p.test_index, p.model_index):
        phs = Pi @ md.shapes[:, k]
        a = ut[:, t]
        na, nb = np.linalg.norm(a), np.linalg.norm(phs)
        sgn = np.sign(a @ phs) or 1.0
        sig = sigma_phi * np.abs(a).max() / na
        rows.append([(md.omega2[k] / lam_t[t] - 1) / 2 / sigma_f])
        rows.append((sgn * phs / nb - a / na) / sig)
        info.append((t, k, sgn, nb, sig, phs))
    return np.concatenate([np.atleast_1d(np.asarray(r, float)) for r in rows]), info


def _jacobian(model, K, M, md, Pi, data, info, v, free, sigma_f):
    """Rows as in :func:`_residual`, columns d/dx_p = k_p d/dk_p, shape (n_res, n_free)."""
    th = model.theta(v)
    lam_t = (2 * np.pi * data.frequencies_hz) ** 2
    Phi, lam = md.shapes, md.omega2
    s = 1e-6 * float(np.abs(K.diagonal()).max()) / float(np.abs(M.diagonal()).max())
    fac = factorize((K + s * M).tocsr(), symmetric=True, positive=True)
    Kp = [model.stiffness_derivative(int(p), theta=th) for p in free]
    Mp = [model.mass_derivative(int(p), theta=th) for p in free]
    ks = [k for _, k, *_ in info]
    R = np.empty((K.shape[0], len(ks) * len(free)))
    dlam = np.empty((len(ks), len(free)))
    mm = np.empty((len(ks), len(free)))
    for a, k in enumerate(ks):
        ph = Phi[:, k]
        for b in range(len(free)):
            Fp = Kp[b] @ ph - lam[k] * (Mp[b] @ ph)
            dlam[a, b] = ph @ Fp
            MpPh = Mp[b] @ ph
            mm[a, b] = ph @ MpPh
            R[:, a * len(free) + b] = -Fp + dlam[a, b] * (M @ ph)   # (K - lam M) dphi = R
    static = np.asarray(fac.solve(R)).reshape(R.shape)
    del fac
    PiPhi = Pi @ Phi
    PR = Pi @ static                                     # (m, n_pairs n_free)
    PhiR = Phi.T @ R                                     # (20, n_pairs n_free)
    jac = []
    for a, (t, k, sgn, nb, sig, phs) in enumerate(info):
        cols = slice(a * len(free), (a + 1) * len(free))
        coef = PhiR[:, cols].copy()                      # modal truncation, k != i
        with np.errstate(divide="ignore"):
            gap = 1.0 / (lam - lam[k])
        gap[k] = 0.0
        # static correction: residual flexibility (K + sM)^-1 - sum_k phi phi^T / (lam_k + s)
        corr_modal = coef * (gap - 1.0 / (lam + s))[:, None]
        dphs = PR[:, cols] + PiPhi @ corr_modal - 0.5 * np.outer(phs, mm[a])
        u = phs / nb
        dunit = sgn * (dphs - np.outer(u, u @ dphs)) / nb / sig
        jac.append((dlam[a] / lam_t[t] / 2 / sigma_f)[None, :])
        jac.append(dunit)
    J = np.vstack(jac)
    return J * v[free][None, :]


def peer_update(model, data, names, *, n_modes: int = 20, max_iterations: int = 30, sigma_f: float = 0.002,
                sigma_phi: float = 0.01, rtol: float = 1e-4) -> dict:
    """The classical sensitivity updater (module docstring) over ``names``; returns its record."""
    Pi = data.sensors.observation(model.dofmap)
    free = model.parameter_index(list(names))
    v0 = model.values.copy()
    lo = np.log(np.array([model.parameters[i].lower for i in free]) / v0[free])
    hi = np.log(np.array([model.parameters[i].upper for i in free]) / v0[free])
    x = np.zeros(free.size)
    n_eig = 0

    def at(x):
        v = v0.copy()
        v[free] = v0[free] * np.exp(x)
        return v

    v = at(x)
    K, M, md, corr = _modal_state(model, data, Pi, v, n_modes)
    n_eig += 1
    r, info = _residual(data, Pi, md, corr, sigma_f, sigma_phi)
    cost = float(r @ r)
    mu = 1e-2
    it = 0
    for it in range(1, max_iterations + 1):
        J = _jacobian(model, K, M, md, Pi, data, info, v, free, sigma_f)
        A, g = J.T @ J, J.T @ r
        D = np.maximum(np.diag(A), 1e-12 * max(np.diag(A).max(), 1e-300))
        accepted = False
        for _ in range(10):
            step = -np.linalg.solve(A + mu * np.diag(D), g)
            xn = np.clip(x + step, lo, hi)
            vn = at(xn)
            Kn, Mn, mdn, corrn = _modal_state(model, data, Pi, vn, n_modes)
            n_eig += 1
            rn, infon = _residual(data, Pi, mdn, corrn, sigma_f, sigma_phi)
            cn = float(rn @ rn)
            if cn < cost and rn.size == r.size:
                accepted = True
                break
            mu *= 4
        if not accepted:
            break
        rel, dx = (cost - cn) / cost, float(np.abs(xn - x).max())
        x, v, K, M, md, corr, r, info, cost = xn, vn, Kn, Mn, mdn, corrn, rn, infon, cn
        mu = max(mu / 3, 1e-8)
        if rel < rtol or dx < 1e-7:
            break
    return {"values": v, "iterations": it, "eigensolves": n_eig, "cost": cost}


def _score(model, data, v, names, planted, Pi):
    """Worst planted error, unplanted moved > 2 %, max |delta f| and min MAC at the values v."""
    _, _, md, corr = _modal_state(model, data, Pi, v, 20)
    p = corr.pairing
    v0 = model.values
    worst = max(abs(v[model.parameter_index([k])[0]] / t - 1) for k, t in planted.items())
    moved = [n for n in names if n not in planted
             and abs(v[model.parameter_index([n])[0]] / v0[model.parameter_index([n])[0]] - 1) > 0.02]
    return {"worst_planted": worst, "unplanted_moved": moved, "max_df": float(np.abs(p.delta_f).max()),
            "min_mac": float(p.mac.min()), "n_paired": int(p.test_index.size)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dof", type=int, default=28_000)
    a = ap.parse_args()
    from recalage.examples.sylda import sylda_example
    from recalage.sylda_demo import _update_settings, reduced_update
    from recalage.reduction import AdaptiveBasis

    ex = sylda_example(a.dof)
    m, d = ex.model, ex.data
    planted = {k: float(v) for k, v in ex.planted["parameters"].items()}
    print(f"SYLDA-like model, {m.n_dof} DOF, {d.n_modes} measured modes, {d.sensors.n} channels; "
          f"planted: {len(planted)} parameters")
    K, M = m.stiffness(), m.mass()
    w, c = _clock()
    modes(K, M, 20)
    t_eig, c_eig = time.perf_counter() - w, time.process_time() - c
    del K, M
    rows = []
    w, c = _clock()
    basis = AdaptiveBasis(m, d.sensors, n_modes=20)
    s = _update_settings(m)
    res, n_eval, _ = reduced_update(basis.problem(d), s, basis)
    rows.append(("recalage (reduced CRE, " + s.method + ")", time.perf_counter() - w, time.process_time() - c,
                 f"{n_eval} evaluations, {len(res.iterations) - 1} iterations", res.values, list(res.parameters)))
    used = res.problem.data
    Pi = used.sensors.observation(m.dofmap)
    stiff = [n for n in m.parameter_names if not n.startswith("M_")]
    for label, names in ((f"peer, all {len(stiff)} stiffness parameters", stiff),
                         (f"peer, recalage's localised set ({len(res.parameters)})", list(res.parameters))):
        w, c = _clock()
        p = peer_update(m, used, names)
        rows.append((label, time.perf_counter() - w, time.process_time() - c,
                     f"{p['iterations']} iterations, {p['eigensolves']} eigensolves", p["values"], names))
    print(f"20-mode eigensolve: {t_eig:.2f} s wall, {c_eig:.2f} s CPU; solver {solver_report()['sparse']}")
    head = (f"| method | wall [s] | CPU [s] | evaluations / iterations | x eigensolve (wall) | x eigensolve (CPU) "
            f"| worst planted error | unplanted moved > 2 % | max abs delta f [%] | min MAC |")
    print(head)
    print("|" + "---|" * 10)
    for label, wt, ct, ev, v, names in rows:
        sc = _score(m, used, v, names, planted, Pi)
        print(f"| {label} | {wt:.1f} | {ct:.1f} | {ev} | {wt / t_eig:.1f} | {ct / max(c_eig, 1e-9):.1f} | "
              f"{100 * sc['worst_planted']:.1f} % | {len(sc['unplanted_moved'])} | {sc['max_df']:.2f} | "
              f"{sc['min_mac']:.4f} |")
    print("(planted: " + ", ".join(f"{k} {v:.3g}" for k, v in planted.items()) + ")")


if __name__ == "__main__":
    main()
