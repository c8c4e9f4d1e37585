"""The paper's remark case on the beam: is sensor 10's 2.5 % gain error detectable?

+30 % stiffness in group 7, sensor 10 gain 1.025, noise = given fraction of each mode's largest
sensor amplitude (docs/beam-example.md). For each noise level and seed, prints the rank of sensor
10 in the sensor indicator over modes (0 = largest), its robust z-score, and what the detection
rule flags.

Usage: python studies/remark_case.py [--seeds 10] [--noise 0 0.0025 0.005 0.01] [--scale 1]
"""

from __future__ import annotations

import argparse

import numpy as np

from recalage.cre import CREProblem, CRESettings
from recalage.examples.beam import beam_initial
from recalage.examples.beam_data import beam_measurements
from recalage.updating.sensors import score_sensors


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--noise", type=float, nargs="+", default=[0.0, 0.0025, 0.005, 0.01])
    ap.add_argument("--scale", type=float, default=CRESettings().norm_scale)
    args = ap.parse_args(argv)
    model = beam_initial(0.30)
    print("| noise | seeds where sensor 10 ranks first | median z of sensor 10 | seeds flagging exactly [10] | false flags |")
    print("|---|---|---|---|---|")
    for noise in args.noise:
        seeds = range(args.seeds) if noise > 0 else range(1)
        first, zs, exact, false = 0, [], 0, 0
        for seed in seeds:
            d = beam_measurements(bad_gain=1.025, seed=seed, noise=noise)
            res = CREProblem(model, d, CRESettings(norm_scale=args.scale)).evaluate(n_model_modes=0)
            sc = score_sensors(res)
            first += int(np.argmax(res.sensor_T) == 9)
            zs.append(sc.z[9])
            exact += int(sc.outliers == ("10",))
            false += int(any(o != "10" for o in sc.outliers))
        n = len(list(seeds))
        print(f"| {noise:.2%} | {first}/{n} | {np.median(zs):.1f} | {exact}/{n} | {false}/{n} |", flush=True)


if __name__ == "__main__":
    main()
