"""Noise floor, noise estimate and parameter intervals of the CRE on FRFs (recalage.cre.forced_noise).

- dJ/dUt (ForcedCREProblem.data_gradient) against central differences of J in the receptances;
- the sensitivity M E of the gradient to the noise against central differences of the exact
  gradient along noise directions;
- the analytic floor against the truth's xi_T over independent noise draws and against the
  parametric bootstrap; the residual-based noise estimate over draws; a floor per channel/line;
- a reduced forced problem (frozen full-order norms) gives the full problem's floor;
- (slow) the update loop with the defaults on beam-frf: stops at the floor, intervals of E_7 and
  eta_3 hold the truth.
"""

import numpy as np
import pytest

from recalage.cre.forced import ForcedCREProblem
from recalage.cre.noise import NoiseModel, bootstrap_floor, estimate_noise, noise_directions, noise_floor
from recalage.errors import InputError
from recalage.examples.beam import beam_initial, beam_reference
from recalage.examples.beam_frf_data import LOSS_FACTORS, beam_frf_measurements
from recalage.measurement.frf_data import resonance_lines
from recalage.model.damping import with_loss_factors
from recalage.updating.uncertainty import gradient_sensitivity, parameter_uncertainty

LINES = np.array([12.0, 29.3, 50.0])


def truth():
    return with_loss_factors(beam_reference(), {str(i + 1): v for i, v in enumerate(LOSS_FACTORS)})


@pytest.fixture(scope="module")
def lines():
    return resonance_lines(beam_frf_measurements(bad_sensor=None))


@pytest.fixture(scope="module")
def off_model_problem():
    data = beam_frf_measurements(bad_sensor=None, frequencies_hz=LINES)
    return ForcedCREProblem(with_loss_factors(beam_initial(), 0.03), data)


def test_data_gradient_is_the_derivative_of_J(off_model_problem):
    p = off_model_problem
    v = p.model.values
    g = p.data_gradient(v)
    assert g.shape == p.ut.shape
    rng = np.random.default_rng(1)
    for j in (0, 3, 5):
        d = np.zeros_like(p.ut)
        d[:, j] = (rng.standard_normal(23) + 1j * rng.standard_normal(23)) * np.abs(p.ut[:, j]) * 1e-3
        fd = (p.with_receptances(p.ut + d).cost(v).J - p.with_receptances(p.ut - d).cost(v).J) / 2
        assert abs(np.real(np.vdot(g, d)) / fd - 1) < 1e-2   # 2e-6 .. 3e-3 measured


def test_gradient_sensitivity_against_differences_of_the_gradient(off_model_problem):
    p = off_model_problem
    v = p.model.values
    nm = NoiseModel.of_reading(0.01)
    names = ["E_7", "eta_3"]
    ME = gradient_sensitivity(p, names, v, nm)
    dirs = noise_directions(nm, p.cases())
    assert ME.shape == (2, sum(E.shape[1] for E in dirs))
    idx = p.model.parameter_index(names)
    off = sum(E.shape[1] for E in dirs[:3])
    for q in (2, 30):
        d = np.zeros_like(p.ut)
        d[:, 3] = dirs[3][:, q]
        fd = (p.with_receptances(p.ut + d).cost(v).gradient[idx] - p.with_receptances(p.ut - d).cost(v).gradient[idx]) / 2
        np.testing.assert_allclose(ME[:, off + q], fd, rtol=1e-3, atol=1e-6 * np.abs(fd).max())


def test_floor_matches_the_truth_over_draws_and_the_bootstrap(lines):
    p = ForcedCREProblem(truth(), beam_frf_measurements(bad_sensor=None).select_frequencies(lines))
    fl = noise_floor(p, noise=NoiseModel.of_reading(0.01))
    xs = np.array([p.with_data(beam_frf_measurements(bad_sensor=None, seed=s).select_frequencies(lines))
                   .evaluate(element_maps=False).xi_T for s in range(12)])
    # the truth's xi_T on independent draws: rms 0.0574 % against the floor 0.0574 % (12 draws: 2 % sd)
    assert abs(np.sqrt(np.mean(xs**2)) / fl.value - 1) < 0.06
    assert np.mean((xs >= fl.low) & (xs <= fl.high)) >= 0.7
    bs = bootstrap_floor(p, None, NoiseModel.of_reading(0.01), n_draws=30)
    assert abs(bs.value / fl.value - 1) < 0.06           # 2 % measured
    assert fl.per_mode.shape == (p.n_cases,) and fl.mode_labels[0].endswith("F90")
    # the data's own standard deviations (1 % of each reading) give the same floor
    assert abs(noise_floor(p).value / fl.value - 1) < 0.03
    assert "carried by the data" in noise_floor(p).source


def test_noise_estimate_from_the_residuals(lines):
    p = ForcedCREProblem(truth(), beam_frf_measurements(bad_sensor=None).select_frequencies(lines))
    est = [estimate_noise(p.with_data(beam_frf_measurements(bad_sensor=None, seed=s).select_frequencies(lines)),
                          shape="reading").level for s in range(4)]
    assert np.all(np.abs(np.array(est) / 0.01 - 1) < 0.06)    # 0.972-0.999 % measured


def test_floor_per_channel_and_per_line_scale_as_the_noise(lines):
    p = ForcedCREProblem(truth(), beam_frf_measurements(bad_sensor=None).select_frequencies(lines))
    cases = p.cases()
    ref = noise_floor(p, noise=NoiseModel("absolute", 0.01 * np.abs(cases.shapes))).value
    # per line: the same relative level expressed line by line as an absolute std of the channels' rms
    per_line = NoiseModel("line", 0.01 * np.ones(p.data.n_freq))
    f1 = noise_floor(p, noise=per_line).value
    f2 = noise_floor(p, noise=NoiseModel("line", 0.02 * np.ones(p.data.n_freq))).value
    assert abs(f2 / f1 - 2) < 1e-9 and f1 > 0 and ref > 0
    ch = noise_floor(p, noise=NoiseModel("channel", np.full(23, 0.01))).value
    assert abs(ch / f1 - 1) < 1e-9       # a common absolute level, per channel or per line
    with pytest.raises(InputError, match="line"):
        noise_floor(p, noise=NoiseModel("line", np.ones(3)))


def test_parameter_uncertainty_on_frfs(lines):
    data = beam_frf_measurements(bad_sensor=None).select_frequencies(lines)
    model = with_loss_factors(beam_initial(0.10), 0.02)
    p = ForcedCREProblem(model, data)
    from recalage.updating.correct import correct

    cor = correct(p, ["E_7", "eta_3"], model.values)
    u = parameter_uncertainty(p, ["E_7", "eta_3"], cor.values)
    assert u.contains("E_7", 355e9) and u.contains("eta_3", 0.05)
    assert 0 < u.std[0] / 355e9 < 0.01 and 0 < u.std[1] / 0.05 < 0.1
    assert u.noise.source.startswith("carried by the data")
