"""The statistical part of the significance step (UpdateSettings.prune_level): corrections within
the noise are put back, those the data support are kept, and on a noise draw where the loop
widened onto noise only the planted correction is left."""

import numpy as np
import pytest

from recalage.cre import CREProblem
from recalage.cre.noise import NoiseModel
from recalage.examples.beam import E_REF, beam_initial
from recalage.examples.beam_data import beam_measurements
from recalage.measurement.modal_data import ModalData
from recalage.updating import UpdateSettings, update
from recalage.updating.support import correction_support, wald_elimination, z_critical


def test_z_critical_is_bonferroni():
    from scipy.stats import norm

    assert z_critical(0.05, 1) == pytest.approx(norm.isf(0.025))
    assert z_critical(0.05, 18) == pytest.approx(norm.isf(0.05 / 36))
    assert z_critical(0.05, 40) > z_critical(0.05, 18)


def test_wald_elimination_puts_back_what_is_within_the_noise():
    # independent parameters: z = x / std; the small ones go back, the large stay
    Hinv = np.diag([1.0, 1.0, 1.0])
    C = np.diag([0.01, 0.01, 0.04])           # std 0.1, 0.1, 0.2
    x = np.array([0.5, 0.1, -0.3])            # z = 5, 1, -1.5
    S, z = wald_elimination(Hinv, C, x, [], 3.0)
    assert sorted(S) == [1, 2]
    assert z[0] == pytest.approx(5.0)
    assert z[1] == pytest.approx(1.0) and z[2] == pytest.approx(-1.5)
    # a parameter never put back (at a bound)
    S2, _ = wald_elimination(Hinv, C, x, [], 3.0, keep=[1])
    assert S2 == [2]
    # coupled parameters: putting one back moves the other to first order (x_R - B x_S)
    Hinv = np.array([[1.0, 0.9], [0.9, 1.0]])
    C = 0.01 * Hinv
    x = np.array([0.12, 0.12])               # each z = 1.2 alone; the pair is a common shift
    S3, z3 = wald_elimination(Hinv, C, x, [], 3.0)
    # after one goes back the other's estimate is 0.12 - 0.9 * 0.12 with std 0.1 sqrt(1 - 0.81)
    assert len(S3) == 2
    assert abs(z3[S3[1]]) == pytest.approx(0.012 / (0.1 * np.sqrt(0.19)), rel=1e-9)


def test_support_keeps_the_planted_correction_and_puts_back_noise():
    from recalage.examples.beam import beam_reference

    data = beam_measurements(bad_sensor=None)
    model = beam_initial()
    p = CREProblem(model, data)
    truth = beam_reference().values
    v = model.values.copy()
    names = ["E_7", "E_5", "rho_3"]
    i7, i5, i3 = model.parameter_index(names)
    v[i7] = truth[i7]                        # the planted correction, exact
    v[i5] *= 1.004                           # 0.4 %: about 0.25 std at 1 % noise
    v[i3] *= 0.998
    sup = correction_support(p, names, v, model.values, threshold=1e-12, noise=NoiseModel.of_peak(0.01),
                             level=0.05, n_family=18)
    assert sorted(sup.dropped) == ["E_5", "rho_3"]
    assert abs(sup.z[0]) > 10 and sup.z_critical == pytest.approx(z_critical(0.05, 18))
    d = sup.to_dict()
    assert d["E_7"]["supported"] and abs(d["E_7"]["z"]) > 10 and not d["E_5"]["supported"]


def _peak_noise(seed, level=0.01):
    """studies/coverage.py's draw: the reference shapes, new noise of each mode's peak, sensor 10 x 1.5."""
    clean = beam_measurements(noise=0.0, bad_sensor=None)
    rng = np.random.default_rng(seed)
    s = clean.shapes + level * np.abs(clean.shapes).max(axis=0)[None, :] * rng.standard_normal(clean.shapes.shape)
    s[clean.sensors.index(["10"])[0]] *= 1.5
    return ModalData(clean.frequencies_hz, s, clean.sensors)


def test_a_loop_that_widened_onto_noise_keeps_only_the_planted_correction():
    # draw 1002: after group 7, xi_T is 0.112 %, just above the floor's band (0.108 %); with the
    # earlier defaults the loop widened to groups 3, 4, 5, 8, 9 and fitted the noise (xi_T 0.084 %),
    # and the fraction-of-J test alone kept E_4 -2.5 %, E_5 +4.5 %, rho_3 +1.7 % (outside their
    # 95 % intervals). Now the loop does not widen so near the floor (widen_level), and where it
    # does (widen_level None) the statistical test (prune_level) puts the noise's corrections back
    for s in (UpdateSettings(), UpdateSettings(widen_level=None)):
        res = update(CREProblem(beam_initial(), _peak_noise(1002)), s)
        assert res.sensors.defective == ["10"]
        assert list(res.parameters) == ["E_7"]
        assert res.uncertainty.contains("E_7", E_REF)
    old = update(CREProblem(beam_initial(), _peak_noise(1002)), UpdateSettings(prune_level=None, widen_level=None))
    assert len(old.parameters) > 1 and any(not old.uncertainty.contains(n, old.initial.parameters[n])
                                           for n in old.parameters if n != "E_7")


def test_no_widening_within_the_noise_reach():
    # the same draw: the plateau after group 7 is within what noise alone gives; the reason says so
    said = []
    res = update(CREProblem(beam_initial(), _peak_noise(1002)), UpdateSettings(prune=False), progress=said.append)
    assert any("not widened" in m for m in said)
    assert res.stop_reason == "no progress" and list(res.parameters) == ["E_7", "rho_7"]


def test_prune_level_is_checked():
    from recalage.errors import InputError

    with pytest.raises(InputError, match="prune_level"):
        UpdateSettings(prune_level=0.0)
    with pytest.raises(InputError, match="widen_level"):
        UpdateSettings(widen_level=1.0)
    assert UpdateSettings(prune_level=None).prune_level is None
