"""Monte Carlo check of the noise floor and of the 95 % parameter intervals on the beam's FRFs.

For each noise draw: the ``beam-frf`` case (+10 % stiffness in group 7, loss factor of group 3
0.05 against 0.02 in the model, sensor 10 with a gain of 1.5, two shakers), new 1 % noise of each
FRF reading, the lines chosen automatically in the draw's FRFs, and the whole procedure of
``update()`` with its defaults (sensor check on, xi_0 = "auto", the noise level carried by the
data, or estimated from the residuals with ``--estimated``). Then, over the draws: the coverage of
the 95 % intervals of the corrected parameters (true values: 355e9 Pa, 2700 kg/m^3, the loss
factors of the truth) with its 95 % Clopper-Pearson interval, per parameter, and the truth's own
xi_T against the floor band of each draw.

``--fixed``: E_7 and eta_3 corrected alone on data without the sensor fault (the intervals
without the loop's choices).

Usage::

    nice -n 5 python studies/coverage_frf.py --draws 50
    nice -n 5 python studies/coverage_frf.py --draws 50 --estimated
    nice -n 5 python studies/coverage_frf.py --draws 35 --seed0 3035 --json b.json   # chunks, then
    python studies/coverage_frf.py --from-json a.json b.json c.json

Prints one block of results; ``--json FILE`` writes the raw numbers.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time

import numpy as np

from coverage import binomial_interval, coverage_lines


def fixed_draw(seed: int, estimated: bool) -> dict:
    """The correction of E_7 and eta_3 alone (no sensor fault, no localisation), then the floor and
    the intervals at the optimum: the intervals' coverage without the loop's choices."""
    from recalage.cre.forced import ForcedCREProblem
    from recalage.cre.noise import NoiseModel, noise_floor
    from recalage.examples.beam import beam_initial, beam_reference
    from recalage.examples.beam_frf_data import LOSS_FACTORS, beam_frf_measurements
    from recalage.measurement.frf_data import resonance_lines
    from recalage.model.damping import with_loss_factors
    from recalage.updating.correct import correct
    from recalage.updating.uncertainty import parameter_uncertainty

    full = beam_frf_measurements(seed=seed, bad_sensor=None)
    data = full.select_frequencies(resonance_lines(full))
    if estimated:
        data = dataclasses.replace(data, std=None)
    model = with_loss_factors(beam_initial(0.10), 0.02)
    p = ForcedCREProblem(model, data)
    names = ["E_7", "eta_3"]
    cor = correct(p, names, model.values)
    nm = NoiseModel.estimated("reading") if estimated else None
    u = parameter_uncertainty(p, names, cor.values, nm)
    fl = noise_floor(p, cor.values, u.noise, n_parameters=2)
    truth = with_loss_factors(beam_reference(), {str(g + 1): v for g, v in enumerate(LOSS_FACTORS)})
    true = {"E_7": 355e9, "eta_3": LOSS_FACTORS[2]}
    lv = np.asarray(u.noise.level, float)
    out = {"seed": seed, "xi_T_final": p.evaluate(cor.values, element_maps=False).xi_T, "stop": "fixed",
           "xi_T_truth": p.evaluate(truth.values, element_maps=False).xi_T, "floor": fl.value, "floor_low": fl.low,
           "floor_high": fl.high, "noise_level": float(lv) if lv.size == 1 else None, "defective": [],
           "n_lines": int(data.n_freq), "parameters": {}}
    for i, n in enumerate(u.names):
        out["parameters"][n] = {"value": float(u.values[i]), "low": float(u.low[i]), "high": float(u.high[i]),
                                "true": true[n], "at_bound": n in u.bounds,
                                "inside": bool(u.low[i] <= true[n] <= u.high[i])}
    return out


def one_draw(seed: int, estimated: bool) -> dict:
    from recalage.cre.forced import ForcedCREProblem
    from recalage.cre.noise import NoiseModel
    from recalage.examples.beam import E_REF, RHO_REF, beam_initial, beam_reference
    from recalage.examples.beam_frf_data import LOSS_FACTORS, beam_frf_measurements
    from recalage.measurement.frf_data import resonance_lines
    from recalage.model.damping import with_loss_factors
    from recalage.updating import UpdateSettings, update

    full = beam_frf_measurements(seed=seed)
    data = full.select_frequencies(resonance_lines(full))
    if estimated:
        data = dataclasses.replace(data, std=None)
    model = with_loss_factors(beam_initial(0.10), 0.02)
    res = update(ForcedCREProblem(model, data), UpdateSettings(), check=True,
                 noise=NoiseModel.estimated("reading") if estimated else None)
    truth = with_loss_factors(beam_reference(), {str(g + 1): v for g, v in enumerate(LOSS_FACTORS)})
    fin = res.problem
    xi_truth = fin.evaluate(truth.values, element_maps=False).xi_T
    true = {f"E_{g}": E_REF for g in range(1, 10)} | {f"rho_{g}": RHO_REF for g in range(1, 10)} | {
        f"eta_{g + 1}": v for g, v in enumerate(LOSS_FACTORS)}
    u = res.uncertainty
    fl = res.noise_floor
    lv = np.asarray(fl.noise.level, float)
    out = {"seed": seed, "xi_T_final": res.final.xi_T, "stop": res.stop_reason, "xi_T_truth": xi_truth,
           "floor": fl.value, "floor_low": fl.low, "floor_high": fl.high,
           "noise_level": float(lv) if lv.size == 1 else None,
           "defective": list(res.sensors.defective) if res.sensors else [], "n_lines": int(data.n_freq),
           "parameters": {}}
    if u is not None:
        for i, n in enumerate(u.names):
            out["parameters"][n] = {"value": float(u.values[i]), "low": float(u.low[i]), "high": float(u.high[i]),
                                    "true": true[n], "at_bound": n in u.bounds,
                                    "inside": bool(u.low[i] <= true[n] <= u.high[i])}
    return out


def summarise(rows: list[dict], estimated: bool) -> str:
    lines = [f"beam-frf, 1 % noise of each FRF reading, {len(rows)} draws, noise level "
             f"{'estimated from the residuals' if estimated else 'carried by the data'}"]
    lines += coverage_lines(rows, count_at_bound=False)
    xt = np.array([r["xi_T_truth"] for r in rows])
    inb = np.array([r["floor_low"] <= r["xi_T_truth"] <= r["floor_high"] for r in rows])
    lo, hi = binomial_interval(int(inb.sum()), len(rows))
    lines.append(f"truth's xi_T over the draws: rms {np.sqrt(np.mean(xt ** 2)):.4f} %; floor (median) "
                 f"{np.median([r['floor'] for r in rows]):.4f} %, band {np.median([r['floor_low'] for r in rows]):.4f}-"
                 f"{np.median([r['floor_high'] for r in rows]):.4f} %")
    lines.append(f"truth's xi_T inside its draw's 90 % floor band: {int(inb.sum())} of {len(rows)} "
                 f"({100 * lo:.1f}-{100 * hi:.1f} %)")
    lines.append(f"stop reasons {dict(zip(*np.unique([r['stop'] for r in rows], return_counts=True)))}")
    lev = [r["noise_level"] for r in rows if r["noise_level"] is not None]
    if lev:
        lines.append(f"noise level estimated: median {100 * np.median(lev):.3f} %, 5-95 % "
                     f"{100 * np.quantile(lev, 0.05):.3f}-{100 * np.quantile(lev, 0.95):.3f} %")
    dfl = [",".join(r["defective"]) or "-" for r in rows]
    lines.append(f"defective channels found: {dict(zip(*np.unique(dfl, return_counts=True)))}")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--draws", type=int, default=50)
    ap.add_argument("--estimated", action="store_true", help="estimate the noise level (default: the data's std)")
    ap.add_argument("--fixed", action="store_true",
                    help="correct E_7 and eta_3 only (no sensor fault, no loop): the intervals alone")
    ap.add_argument("--seed0", type=int, default=3000)
    ap.add_argument("--json")
    ap.add_argument("--from-json", nargs="+", help="summarise the rows of these files (chunks of draws) together")
    a = ap.parse_args(argv)
    if a.from_json:
        rows = []
        for f in a.from_json:
            with open(f) as fh:
                rows.extend(json.load(fh))
        seeds = [r["seed"] for r in rows]
        if len(set(seeds)) != len(seeds):
            print("the files share draws (same seeds): give chunks of different --seed0", file=sys.stderr)
            return 2
        print(summarise(rows, a.estimated))
        return 0
    t0 = time.perf_counter()
    rows = []
    for d in range(a.draws):
        rows.append((fixed_draw if a.fixed else one_draw)(a.seed0 + d, a.estimated))
        print(f"{d + 1} draws, {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
        if a.json:
            with open(a.json, "w") as fh:
                json.dump(rows, fh, indent=1)
    print(summarise(rows, a.estimated))
    print(f"({time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
