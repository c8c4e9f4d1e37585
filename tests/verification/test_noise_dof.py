"""Degrees of freedom of an estimated noise level, and the Student-t intervals they give.

An estimated level has its own sampling error: sigma_hat^2 ~ sigma^2 chi2(nu) / nu. The
Satterthwaite nu of :func:`recalage.cre.noise.estimate_noise` is checked against the scatter of the
estimate over independent noise draws at the true model, and the intervals of
:func:`recalage.updating.uncertainty.parameter_uncertainty` against Student's t with it.
"""

import numpy as np
from scipy.stats import t

from recalage.cre import CREProblem
from recalage.cre.noise import NoiseModel, estimate_noise
from recalage.examples.beam import beam_reference
from recalage.examples.beam_data import beam_measurements
from recalage.updating.uncertainty import Z95, parameter_uncertainty


def test_estimated_level_carries_the_dof_of_its_scatter():
    ref = beam_reference()
    est = [estimate_noise(CREProblem(ref, beam_measurements(bad_sensor=None, seed=s))) for s in range(60)]
    dof = np.array([e.dof for e in est])
    s2 = np.array([float(e.level) ** 2 for e in est])
    assert np.all(np.isfinite(dof)) and 80 < np.median(dof) < 130   # 23 channels x 5 modes less the fit
    # chi2(nu) / nu has variance 2 / nu: the estimate's relative variance against the one nu predicts
    ratio = np.var(s2) / np.mean(s2) ** 2 / (2 / np.median(dof))
    assert 0.6 < ratio < 1.6, ratio
    # fewer degrees of freedom with more fitted parameters; none for a level given by the user
    ref_p = CREProblem(ref, beam_measurements(bad_sensor=None, seed=0))
    assert estimate_noise(ref_p, n_parameters=4).dof < est[0].dof
    assert NoiseModel.of_peak(0.01).dof is None and "dof" not in NoiseModel.of_peak(0.01).to_dict()


def test_intervals_take_students_t_for_an_estimated_level():
    ref = beam_reference()
    p = CREProblem(ref, beam_measurements(bad_sensor=None, seed=3))
    est = estimate_noise(p, n_parameters=1)
    known = NoiseModel("peak", est.level, "given")
    a = parameter_uncertainty(p, ["E_7"], ref.values, est)
    b = parameter_uncertainty(p, ["E_7"], ref.values, known)
    assert b.quantile == Z95 and a.quantile == t.ppf(0.975, est.dof) and a.quantile > Z95 + 0.01
    assert np.isclose(a.log_std[0], b.log_std[0], rtol=1e-12)   # the same std, a wider interval
    for u in (a, b):
        assert np.isclose(np.log(u.high[0] / u.values[0]), u.quantile * u.log_std[0], rtol=1e-10)
        assert np.isclose(np.log(u.values[0] / u.low[0]), u.quantile * u.log_std[0], rtol=1e-10)
