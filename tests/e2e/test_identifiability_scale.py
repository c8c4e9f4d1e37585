"""The E/rho common scale and a stated noise that does not explain the residuals (README's 2nd block).

On the beam, every E_g and rho_g free lets K and M scale together: the modes do not change, J
changes only through the frozen norms. README's second block states 1 % of each reading on data
with 1 % of each mode's peak: with widening wherever (widen_level=None) the loop used to walk that
scale (every parameter x 9.9, three at their upper bounds, "converged").
"""

import numpy as np
import pytest

from recalage.cre import CREProblem
from recalage.cre.noise import NoiseModel, check_stated_noise
from recalage.examples.beam import beam_initial, beam_reference
from recalage.examples.beam_data import beam_measurements
from recalage.updating import UpdateSettings, update
from recalage.updating.identifiability import hold_for_scale, scale_invariance
from recalage.updating.uncertainty import parameter_uncertainty


def test_the_common_scale_is_found_and_named():
    m = beam_initial()
    assert scale_invariance(m, m.parameter_names) is not None
    assert scale_invariance(m, [n for n in m.parameter_names if n != "rho_4"]) is None
    free, held = hold_for_scale(m, m.parameter_names, None, [str(g) for g in (7, 9, 8, 6, 5, 4, 3, 2, 1)],
                                keep=["E_7", "rho_7"])
    assert held == ["rho_1"] and len(free) == 17           # group 1 ranked last; E_7, rho_7 kept
    p = CREProblem(beam_reference(), beam_measurements(bad_sensor=None))
    u = parameter_uncertainty(p, m.parameter_names, beam_reference().values, NoiseModel.of_peak(0.01))
    assert any("scale together" in w and "log E_7" in w for w in u.warnings)
    u2 = parameter_uncertainty(p, ["E_7", "rho_7"], beam_reference().values, NoiseModel.of_peak(0.01))
    assert not any("scale together" in w for w in u2.warnings)


@pytest.mark.parametrize("settings", [UpdateSettings(), UpdateSettings(widen_level=None)])
def test_readme_second_block_is_not_a_clean_convergence(settings):
    problem = CREProblem(beam_initial(), beam_measurements())        # 1 % of each mode's peak
    h = update(problem, settings, noise=NoiseModel.of_reading(0.01))  # stated: 1 % of each reading
    init = dict(zip(beam_initial().parameter_names, beam_initial().values))
    factors = {n: v / init[n] for n, v in h.parameters.items()}
    assert h.stop_reason != "converged"
    assert not h.at_bounds and all(0.8 < f < 1.2 for f in factors.values()), factors
    assert abs(factors["E_7"] * 1.1 - 1) < 0.01                      # E_7 back to 355 GPa
    assert "times the stated noise (1 % of each reading" in h.noise_check
    assert any(line.startswith("noise: the sensor residuals scatter") for line in h.limits())
    if settings.widen_level is None:                                  # it widened: the scale was held
        assert any("held at its value" in it.reason for it in h.iterations)


def test_a_right_stated_noise_raises_no_alarm():
    ref = beam_reference()
    lines = [check_stated_noise(CREProblem(ref, beam_measurements(bad_sensor=None, seed=s)), None,
                                NoiseModel.of_peak(0.01)) for s in range(30)]
    assert sum(bool(x) for x in lines) == 0
    assert check_stated_noise(CREProblem(ref, beam_measurements(bad_sensor=None, seed=0)), None,
                              NoiseModel.of_peak(0.02)).startswith("the sensor residuals scatter only 0.")
