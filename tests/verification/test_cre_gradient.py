"""The analytic gradient of J(k) (envelope theorem + adjoint, method.md section 3) against finite differences."""

import numpy as np
import pytest

from recalage.cre import CREProblem, CRESettings
from tests.helpers import beam_initial, beam_measurements


def _fd(problem, v0, i, rel=2e-3):
    """Fourth-order central difference of J along parameter i."""
    h = rel * v0[i]

    def J(t):
        v = v0.copy()
        v[i] += t
        return problem.cost(v).J

    return (-J(2 * h) + 8 * J(h) - 8 * J(-h) + J(-2 * h)) / (12 * h)


@pytest.mark.parametrize("settings", [CRESettings(solver="dense"), CRESettings(r=0.2, gamma=0.3, solver="dense"),
                                      CRESettings(norm="stiffness", norm_scale=1.0, solver="dense"),
                                      CRESettings(solver="superlu")], ids=["default", "r0.2-g0.3", "stiffness", "superlu"])
def test_gradient_matches_finite_differences(settings):
    model = beam_initial(0.3)
    data = beam_measurements(bad_sensor=None)
    p = CREProblem(model, data, settings)
    v0 = model.values.copy()
    v0[model.parameter_index("rho_4")] *= 0.9  # a mass error too
    g = p.cost(v0).gradient
    for name in ("E_7", "rho_7", "E_2", "rho_4", "E_9"):
        i = model.parameter_index(name)[0]
        fd = _fd(p, v0, i)
        assert g[i] == pytest.approx(fd, rel=1e-5), name


def test_gradient_of_complex_shapes_matches_finite_differences():
    model = beam_initial(0.2)
    d = beam_measurements(bad_sensor=None)
    rng = np.random.default_rng(3)
    phases = np.exp(1j * rng.uniform(0, 2 * np.pi, d.n_modes))
    import dataclasses

    data = dataclasses.replace(d, shapes=d.shapes * phases[None, :])
    p = CREProblem(model, data, CRESettings(solver="dense"))
    v0 = model.values
    g = p.cost(v0).gradient
    for name in ("E_7", "rho_3"):
        i = model.parameter_index(name)[0]
        assert g[i] == pytest.approx(_fd(p, v0, i), rel=1e-5)


def test_cost_is_J_of_the_evaluation():
    p = CREProblem(beam_initial(), beam_measurements())
    assert p.cost().J == pytest.approx(p.evaluate(n_model_modes=0).J, rel=1e-12)
