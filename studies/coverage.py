"""Monte Carlo check of the noise floor and of the 95 % parameter intervals on the beam.

For each noise draw: the paper's beam case (+10 % stiffness in group 7, sensor 10 with a gain of
1.5), new noise on the reference structure's shapes, and the whole procedure of ``update()`` with
its defaults (sensor check on, xi_0 = "auto", noise level estimated from the data unless
``--given``). Then, over the draws:

- coverage: the fraction of the 95 % intervals of the corrected parameters that contain the true
  value (355e9 Pa, 2700 kg/m^3 everywhere), with its 95 % Clopper-Pearson interval; per parameter;
- the floor: the truth's own xi_T on each draw's data (what noise alone gives) against the
  floor's expectation and its 90 % band computed at the final model of that draw.

Usage::

    nice -n 5 python studies/coverage.py --draws 200 --noise 0.01 --kind peak
    nice -n 5 python studies/coverage.py --draws 200 --noise 0.01 --kind reading

Prints one block of results; ``--json FILE`` writes the raw numbers. ``--workers N`` (a local Dask
cluster) or ``--scheduler ADDRESS`` runs the draws on Dask workers, one task per draw; the rows are
those of the one-process run, in the same order (docs/distributed.md).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np


def binomial_interval(k: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """Clopper-Pearson interval of a proportion k / n."""
    from scipy.stats import beta

    a = (1 - level) / 2
    lo = 0.0 if k == 0 else float(beta.ppf(a, k, n - k + 1))
    hi = 1.0 if k == n else float(beta.ppf(1 - a, k + 1, n - k))
    return lo, hi


def beam_draw(seed: int, noise: float, kind: str, gain: float = 1.5, bad: str | None = "10"):
    """The beam's measured data with new noise: of each mode's peak or of each reading."""
    from recalage.examples.beam_data import beam_measurements
    from recalage.measurement.modal_data import ModalData

    clean = beam_measurements(noise=0.0, bad_sensor=None)
    rng = np.random.default_rng(seed)
    s = clean.shapes
    if kind == "peak":
        s = s + noise * np.abs(s).max(axis=0)[None, :] * rng.standard_normal(s.shape)
    else:
        s = s * (1 + noise * rng.standard_normal(s.shape))
    if bad is not None:
        s[clean.sensors.index([bad])[0]] *= gain
    return ModalData(clean.frequencies_hz, s, clean.sensors)


_LINEAR: dict = {}


def linear_reference(noise: float, kind: str) -> np.ndarray:
    """Weights w of the exact first-order statistic of log E_7 alone at the truth, -H^-1 M E, over the
    draw's standard normals in ``beam_draw``'s order (modes, then channels), shape (m N,).

    On a draw, ``w @ zeta`` is what an ideal first-order estimator of the right parameter (E_7 alone,
    linearised at the truth) gives, and |w| its exact std: its coverage on the same draws tells the
    sampling luck of the draws themselves from what the procedure adds.
    """
    key = (noise, kind)
    if key not in _LINEAR:
        from recalage.cre import CREProblem
        from recalage.cre.noise import NoiseModel
        from recalage.examples.beam import beam_initial, beam_reference
        from recalage.updating.uncertainty import _hessian, gradient_sensitivity

        clean = beam_draw(0, 0.0, kind, bad=None)
        p0 = CREProblem(beam_initial(), clean)
        tv = beam_reference().values.copy()
        idx = p0.model.parameter_index(["E_7"])
        H = _hessian(p0, idx, tv, np.array([True]), np.abs(tv[idx]))
        # the generator's noise: level x peak (or x |reading|) x zeta; the sign of a reading's noise
        # enters through zeta, so the directions are |s| and the draws sign(s) zeta
        ME = gradient_sensitivity(p0, ["E_7"], tv, NoiseModel(kind, noise)) * tv[idx][:, None]
        _LINEAR[key] = -np.linalg.solve(H, ME)[0]
    return _LINEAR[key]


def linear_z(seed: int, noise: float, kind: str) -> float:
    """The first-order statistic of :func:`linear_reference` on draw ``seed``, in units of its std."""
    w = linear_reference(noise, kind)
    clean = beam_draw(0, 0.0, kind, bad=None).shapes
    zeta = np.random.default_rng(seed).standard_normal(clean.shape)
    if kind != "peak":
        zeta = zeta * np.sign(clean)
    # gradient_sensitivity's columns: mode by mode, the channels whose std is not zero
    keep = np.ones(clean.shape, bool) if kind == "peak" else clean != 0
    z = np.concatenate([zeta[keep[:, j], j] for j in range(clean.shape[1])])
    return float(w @ z / np.sqrt(w @ w))


def one_draw(seed: int, noise: float, kind: str, given: bool, check: bool, assume: str | None = None) -> dict:
    from recalage.cre import CREProblem
    from recalage.cre.noise import NoiseModel
    from recalage.examples.beam import E_REF, RHO_REF, beam_initial, beam_reference
    from recalage.updating import UpdateSettings, update

    data = beam_draw(seed, noise, kind, bad="10" if check else None)
    nm = (NoiseModel(kind, noise) if given else NoiseModel.estimated(assume or kind))
    res = update(CREProblem(beam_initial(), data), UpdateSettings(), check=check, noise=nm)
    # the truth on the same (sensor-handled) data and frozen norms: what noise alone gives
    truth = beam_reference()
    fin = res.problem
    xi_truth = fin.evaluate(truth.values, n_model_modes=0, element_maps=False).xi_T
    u = res.uncertainty
    out = {"seed": seed, "xi_T_final": res.final.xi_T, "stop": res.stop_reason, "xi_T_truth": xi_truth,
           "floor": res.noise_floor.value, "floor_low": res.noise_floor.low, "floor_high": res.noise_floor.high,
           "noise_level": float(np.asarray(res.noise_floor.noise.level)), "defective": list(res.sensors.defective)
           if res.sensors else [], "parameters": {}, "linear_z": linear_z(seed, noise, kind),
           "quantile": None if u is None else float(u.quantile)}
    if u is not None:
        for i, n in enumerate(u.names):
            true = E_REF if n.startswith("E_") else RHO_REF
            out["parameters"][n] = {"value": float(u.values[i]), "low": float(u.low[i]), "high": float(u.high[i]),
                                    "log_std": float(u.log_std[i]),
                                    "true": true, "at_bound": n in u.bounds,
                                    "inside": bool(u.low[i] <= true <= u.high[i])}
    return out


def run_draws(seeds, noise: float, kind: str, given: bool, check: bool, assume: str | None = None, *,
              executor=None, on_done=None) -> list[dict]:
    """:func:`one_draw` for every seed, one task per draw on ``executor`` (None: here, in turn).

    ``on_done(done, total)`` is called as draws finish. The rows come back in the order of ``seeds``.
    """
    from recalage.executors import run_all

    return run_all(executor, one_draw, [(int(s), noise, kind, given, check, assume) for s in seeds], on_done=on_done)


def coverage_lines(rows: list[dict], *, count_at_bound: bool = True) -> list[str]:
    """The 95 % intervals' coverage over the draws' rows, all corrected parameters together and each
    one with its binomial interval and the error in units of the reported std (lines of text; the
    FRF study's too, studies/coverage_frf.py). ``count_at_bound``: a parameter at a bound counts in
    the coverage (it never counts in the error / std)."""
    lines = []
    per: dict = {}
    zs: dict = {}
    for r in rows:
        for n, p in r["parameters"].items():
            if p["at_bound"] and not count_at_bound:
                continue
            per.setdefault(n, []).append(p["inside"])
            if not p["at_bound"] and p["low"] > 0:
                # the error in units of the reported std of log k: mean ~0 and sd ~1 if the
                # intervals are right; a mean away from 0 is a bias, an sd away from 1 a wrong scale
                s = p.get("log_std") or np.log(p["high"] / p["low"]) / (2 * 1.959963984540054)
                zs.setdefault(n, []).append(np.log(p["value"] / p["true"]) / s)
    k = sum(sum(v) for v in per.values())
    n = sum(len(v) for v in per.values())
    if n:
        lo, hi = binomial_interval(k, n)
        lines.append(f"coverage of the 95 % intervals, all corrected parameters: {k} of {n} = {100 * k / n:.1f} % "
                     f"(95 % binomial interval {100 * lo:.1f}-{100 * hi:.1f} %)")
    for name in sorted(per, key=lambda s: (-len(per[s]), s)):
        v = per[name]
        lo, hi = binomial_interval(sum(v), len(v))
        z = np.asarray(zs.get(name, [np.nan]))
        lines.append(f"  {name}: {sum(v)} of {len(v)} ({100 * lo:.1f}-{100 * hi:.1f} %); error / std: mean "
                     f"{np.mean(z):+.2f}, sd {np.std(z):.2f}")
    return lines


def summarise(rows: list[dict], noise: float, kind: str) -> str:
    lines = [f"noise {100 * noise:g} % of each {'mode peak' if kind == 'peak' else 'reading'}, {len(rows)} draws"]
    lines += coverage_lines(rows)
    lz = np.array([r["linear_z"] for r in rows if r.get("linear_z") is not None])
    if lz.size:
        k_in = int(np.sum(np.abs(lz) <= 1.959963984540054))
        lo, hi = binomial_interval(k_in, lz.size)
        lines.append(f"reference on the same draws: the exact first-order statistic of E_7 alone at the truth inside "
                     f"its 95 % interval in {k_in} of {lz.size} = {100 * k_in / lz.size:.1f} % ({100 * lo:.1f}-"
                     f"{100 * hi:.1f} %); its mean {np.mean(lz):+.2f}, sd {np.std(lz):.2f} (exactly 0 and 1 over "
                     "all draws: the draws' own luck)")
    xt = np.array([r["xi_T_truth"] for r in rows])
    fl = np.array([r["floor"] for r in rows])
    inb = np.array([r["floor_low"] <= r["xi_T_truth"] <= r["floor_high"] for r in rows])
    fin_in = np.array([r["xi_T_final"] <= r["floor_high"] for r in rows])
    lo, hi = binomial_interval(int(inb.sum()), len(rows))
    lines.append(f"truth's xi_T over the draws: rms {np.sqrt(np.mean(xt ** 2)):.4f} %, 5-95 % "
                 f"{np.quantile(xt, 0.05):.4f}-{np.quantile(xt, 0.95):.4f} %; floor (median over draws) "
                 f"{np.median(fl):.4f} %, band {np.median([r['floor_low'] for r in rows]):.4f}-"
                 f"{np.median([r['floor_high'] for r in rows]):.4f} %")
    lines.append(f"truth's xi_T inside its draw's 90 % floor band: {int(inb.sum())} of {len(rows)} "
                 f"({100 * lo:.1f}-{100 * hi:.1f} %)")
    lines.append(f"final xi_T at or below the band's top: {int(fin_in.sum())} of {len(rows)}; stop reasons "
                 f"{dict(zip(*np.unique([r['stop'] for r in rows], return_counts=True)))}")
    lev = np.array([r["noise_level"] for r in rows])
    lines.append(f"noise level used: median {100 * np.median(lev):.3f} %, 5-95 % {100 * np.quantile(lev, 0.05):.3f}-"
                 f"{100 * np.quantile(lev, 0.95):.3f} %")
    dfl = [tuple(r["defective"]) for r in rows]
    lines.append(f"defective channels found: {dict(zip(*np.unique([','.join(d) or '-' for d in dfl], return_counts=True)))}")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--draws", type=int, default=200)
    ap.add_argument("--noise", type=float, default=0.01)
    ap.add_argument("--kind", choices=("peak", "reading"), default="peak")
    ap.add_argument("--given", action="store_true", help="give the true noise level (default: estimated)")
    ap.add_argument("--no-sensor-check", action="store_true", help="no defective sensor and no check")
    ap.add_argument("--assume", choices=("peak", "reading"),
                    help="shape of the noise assumed by the estimate (default: the true one, --kind)")
    ap.add_argument("--seed0", type=int, default=1000)
    ap.add_argument("--reference-only", action="store_true",
                    help="only the exact first-order statistic of E_7 at the truth over the draws (no update): "
                         "the coverage an ideal first-order estimator has on these seeds")
    ap.add_argument("--json")
    ap.add_argument("--from-json", help="summarise the draws of an earlier run's --json file")
    from recalage.compute import add_compute_arguments, compute_executor, settings_from_arguments

    add_compute_arguments(ap)
    a = ap.parse_args(argv)
    if a.from_json:
        with open(a.from_json) as fh:
            print(summarise(json.load(fh), a.noise, a.kind))
        return 0
    t0 = time.perf_counter()
    if a.reference_only:
        lz = np.array([linear_z(s, a.noise, a.kind) for s in range(a.seed0, a.seed0 + a.draws)])
        k = int(np.sum(np.abs(lz) <= 1.959963984540054))
        lo, hi = binomial_interval(k, lz.size)
        print(f"exact first-order statistic of E_7 alone at the truth, seeds {a.seed0}-{a.seed0 + a.draws - 1}: "
              f"inside its 95 % interval in {k} of {lz.size} = {100 * k / lz.size:.2f} % ({100 * lo:.1f}-{100 * hi:.1f} %); "
              f"mean {np.mean(lz):+.3f}, sd {np.std(lz):.3f}")
        return 0
    rows = []
    compute = settings_from_arguments(a)
    if compute.distributed:
        def done(k, n):
            if k % 20 == 0 or k == n:
                print(f"{k} draws, {time.perf_counter() - t0:.0f} s ({compute.describe()})", file=sys.stderr, flush=True)

        with compute_executor(compute) as ex:
            rows = run_draws(range(a.seed0, a.seed0 + a.draws), a.noise, a.kind, a.given, not a.no_sensor_check,
                             a.assume, executor=ex, on_done=done)
    for d in range(len(rows), a.draws):
        rows.append(one_draw(a.seed0 + d, a.noise, a.kind, a.given, not a.no_sensor_check, a.assume))
        if (d + 1) % 20 == 0:
            print(f"{d + 1} draws, {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
            if a.json:  # the draws so far, for a look before the end
                with open(a.json, "w") as fh:
                    json.dump(rows, fh, indent=1)
    print(summarise(rows, a.noise, a.kind))
    print(f"({time.perf_counter() - t0:.0f} s; noise {'given' if a.given else 'estimated'}"
          f"{'' if a.given else ' assuming it proportional to each ' + (a.assume or a.kind)}, sensor check "
          f"{'off' if a.no_sensor_check else 'on'})")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(rows, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
