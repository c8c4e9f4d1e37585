"""The beam example on FRFs (``example:beam-frf``): stiffness and damping errors, two shakers.

The truth: the paper's reference beam with loss factor 0.02 in every group except group 3
(0.05). The initial model: group 7 stiffer by 10 % (as in the paper's beam case) and loss factor
0.02 everywhere, so group 3's damping is wrong. The test: accelerances of the 23 transverse
sensors for shakers at the tip and at node 44, 1 % noise of each reading, sensor 10 with a gain
of 1.5; the lines used are the resonances and their half-power points, found in the measured FRFs
(:func:`recalage.measurement.frf_data.resonance_lines`). The updating runs with the defaults:
it stops at the noise floor (xi_0 = "auto", from the standard deviations the data carry) and
reports 95 % intervals of the corrected parameters.
"""

from __future__ import annotations

from .beam import E_REF, RHO_REF, beam_initial
from .beam_frf_data import LOSS_FACTORS, beam_frf_measurements
from .registry import Example


def beam_frf_case() -> Example:
    """The ``beam-frf`` example (model with loss factors, FRF data, reference values, what was planted)."""
    from ..measurement.frf_data import resonance_lines
    from ..model.damping import with_loss_factors
    from ..updating.loop import UpdateSettings

    model = with_loss_factors(beam_initial(0.10), 0.02)
    full = beam_frf_measurements()
    data = full.select_frequencies(resonance_lines(full))
    eta = {f"eta_{g + 1}": v for g, v in enumerate(LOSS_FACTORS)}
    ref = {f"E_{g}": E_REF for g in range(1, 10)} | {f"rho_{g}": RHO_REF for g in range(1, 10)} | eta
    planted = {"defective_sensors": ["10"], "sensor_gain": {"10": 1.5},
               "parameters": {"E_7": E_REF, "eta_3": LOSS_FACTORS[2]}}
    desc = ("the paper's beam on FRFs: +10% stiffness in group 7, loss factor of group 3 0.05 (model 0.02), "
            "two shakers, sensor 10 gain 1.5")
    return Example("beam-frf", desc, model, data, ref, planted,
                   UpdateSettings(), measured=full)
