"""Study of the measurement norm c G on the paper's beam (issue: settle the norm with data).

For each candidate norm, noise level and seed: the beam example's paper case (+10 % stiffness in
group 7, sensor 10 gain 1.5) is run through the procedure: sensor check, localisation, correction
of the selected groups. It prints a Markdown table of

- detection: how often exactly sensor 10 is flagged, and the median ratio of its indicator to the
  next largest (all channels);
- localisation: how often group 7 is the largest contribution after sensor handling;
- identification: median |error| of E_7 and rho_7 [%] after the update.

Usage: python studies/measurement_norm.py [--seeds 4] [--noise 0.005 0.01 0.03]
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from recalage.cre import CREProblem, CRESettings
from recalage.examples.beam import E_REF, RHO_REF, beam_initial
from recalage.examples.beam_data import beam_measurements
from recalage.updating import UpdateSettings, update

CANDIDATES = {
    "kinetic uniform (default)": CRESettings(),
    "kinetic uniform x0.1": CRESettings(norm_scale=0.1),
    "kinetic uniform x10": CRESettings(norm_scale=10),
    "kinetic uniform x100": CRESettings(norm_scale=100),
    "kinetic tributary": CRESettings(norm_mass="tributary"),
    "kinetic condensed": CRESettings(norm_mass="condensed"),
    "kinetic, r = 0.1": CRESettings(r=0.1),
    "kinetic, r = 0.9": CRESettings(r=0.9),
    "stiffness (Pi K^-1 Pi^T)^-1": CRESettings(norm="stiffness"),
    "kinetic, noise-aware": "noise-aware",
}
SCALES = {f"kinetic uniform x{k:g}": CRESettings(norm_scale=k) for k in (0.003, 0.01, 0.03, 0.1, 0.3, 1.0)}


def one(settings, noise, seed):
    data = beam_measurements(noise=noise, seed=seed)
    model = beam_initial()
    if settings == "noise-aware":
        settings = CRESettings(noise_level=noise)
    p = CREProblem(model, data, settings)
    r0 = p.evaluate(n_model_modes=0)
    s = np.sort(r0.sensor_T)
    ratio = r0.sensor_T[9] / np.max(np.delete(r0.sensor_T, 9))
    res = update(p, UpdateSettings(xi_0=0.0, max_iterations=1))
    flagged = res.sensors.defective
    loc = res.iterations[0].result
    top = loc.substructure_names[int(np.argmax(loc.substructure_T))]
    v = res.final.parameters
    eE = abs(v["E_7"] / E_REF - 1) * 100 if "E_7" in res.parameters else np.nan
    er = abs(v["rho_7"] / RHO_REF - 1) * 100 if "rho_7" in res.parameters else np.nan
    return flagged == ["10"], ratio, top == "7", eE, er


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--noise", type=float, nargs="+", default=[0.005, 0.01, 0.03])
    ap.add_argument("--set", choices=["candidates", "scales"], default="candidates",
                    help="the norm candidates, or a scan of the kinetic norm's scale")
    args = ap.parse_args(argv)
    t0 = time.time()
    print(f"seeds 0..{args.seeds - 1}; paper case (+10 % E in group 7, sensor 10 gain 1.5)\n")
    print("| norm | noise | sensor 10 alone flagged | ratio s10 / next | group 7 first | |dE_7| % | |drho_7| % |")
    print("|---|---|---|---|---|---|---|")
    for name, s in (CANDIDATES if args.set == "candidates" else SCALES).items():
        for noise in args.noise:
            rows = [one(s, noise, seed) for seed in range(args.seeds)]
            det = sum(r[0] for r in rows)
            ratio = np.median([r[1] for r in rows])
            loc = sum(r[2] for r in rows)
            eE = np.nanmedian([r[3] for r in rows])
            er = np.nanmedian([r[4] for r in rows])
            print(f"| {name} | {noise:.1%} | {det}/{args.seeds} | {ratio:.1f} | {loc}/{args.seeds} | {eE:.2f} | {er:.2f} |",
                  flush=True)
    print(f"\n({time.time() - t0:.0f} s)")


if __name__ == "__main__":
    main()
