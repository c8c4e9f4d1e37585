"""Properties of the CRE indicators: invariance to the scale, sign and phase of each shape, non-negativity."""

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from recalage.cre import CREProblem
from tests.helpers import beam_initial, beam_measurements

MODEL = beam_initial()
DATA = beam_measurements()
BASE = CREProblem(MODEL, DATA).evaluate(n_model_modes=0)

factor = st.tuples(st.floats(1e-3, 1e3), st.sampled_from([1.0, -1.0]), st.floats(0, 2 * np.pi))


@settings(max_examples=15, deadline=None)
@given(st.lists(factor, min_size=5, max_size=5))
def test_indicators_invariant_to_scale_sign_and_phase_of_each_shape(factors):
    f = np.array([s * a * np.exp(1j * ph) for a, s, ph in factors])
    data = dataclasses.replace(DATA, shapes=DATA.shapes * f[None, :])
    res = CREProblem(MODEL, data).evaluate(n_model_modes=0)
    assert res.xi_T == pytest.approx(BASE.xi_T, rel=1e-6)
    # contributions are xi^2 / D^2 of differences of fields: the solve's round-off, ~1e-12 of D^2 on
    # the beam (condition ~1e12), sets an absolute floor; 1e-10 leaves a margin
    assert np.allclose(res.substructure, BASE.substructure, rtol=1e-5, atol=1e-10)
    assert np.allclose(res.sensor, BASE.sensor, rtol=1e-5, atol=1e-10)


@settings(max_examples=10, deadline=None)
@given(st.integers(0, 10_000), st.floats(0.05, 0.95), st.floats(0.05, 0.95))
def test_contributions_are_non_negative(seed, r, gamma):
    from recalage.cre import CRESettings

    data = beam_measurements(seed=seed)
    res = CREProblem(MODEL, data, CRESettings(r=r, gamma=gamma)).evaluate(n_model_modes=0)
    assert np.all(res.xi2 >= 0) and np.all(res.D2 > 0)
    assert np.all(res.substructure >= -1e-12 * res.xi_r2.max())
    assert np.all(res.element >= -1e-12 * res.xi_r2.max())


def test_velocity_and_acceleration_shapes_give_the_same_indicators():
    for q, conv in (("velocity", lambda w: 1j * w), ("acceleration", lambda w: -(w**2))):
        data = dataclasses.replace(DATA, shapes=DATA.shapes * conv(DATA.omega)[None, :], quantity=q)
        res = CREProblem(MODEL, data).evaluate(n_model_modes=0)
        assert res.xi_T == pytest.approx(BASE.xi_T, rel=1e-8)
