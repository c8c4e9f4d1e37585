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


def test_estimated_gain_scatter_matches_monte_carlo_and_enters_the_intervals():
    from recalage.examples.beam import beam_model
    from recalage.updating.sensors import fit_factor, gain_weights
    from recalage.updating.uncertainty import gain_covariance

    ref = beam_reference()
    draws = [beam_measurements(seed=s, truth=beam_model(), bad_sensor=None, faults={"12": 1.4}) for s in range(40)]
    la = [np.log(fit_factor(CREProblem(ref, d), d, "12", ref.values) * 1.4) for d in draws]
    d = draws[0].scale_sensors(["12"], [1 / 1.4])
    p = CREProblem(ref, d)
    i = d.sensors.index(["12"])[0]
    w, m = gain_weights(p, d, "12", ref.values), np.abs(p.ut[i])
    sd = NoiseModel.of_peak(0.01).displacement_std(d)[i]
    predicted = np.sqrt(np.sum(w**2 * m**2 * sd**2)) / np.sum(w * m**2)
    assert 0.7 < np.std(la) / predicted < 1.35, (np.std(la), predicted)        # 40 draws: +-16 %
    # the factor's scatter adds a positive semi-definite term to the covariance, and widens the interval
    nm = NoiseModel.of_peak(0.01)
    a = parameter_uncertainty(p, ["E_7", "rho_7"], ref.values, nm)
    b = parameter_uncertainty(p, ["E_7", "rho_7"], ref.values, nm, gains=["12"])
    extra = b.log_std ** 2 - a.log_std ** 2
    assert np.all(extra > 0) and np.all(b.high - b.low > a.high - a.low)
    Hinv = np.linalg.inv(np.eye(2))
    assert np.all(np.linalg.eigvalsh(gain_covariance(p, ["E_7", "rho_7"], ref.values, nm, ["12"], Hinv)) >= -1e-18)
