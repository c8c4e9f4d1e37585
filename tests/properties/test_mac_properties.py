"""Properties of the MAC and of the subspace MAC (hypothesis)."""

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from recalage.correlation import auto_mac, mac_matrix, subspace_mac

M_CHANNELS = 6
finite = st.floats(min_value=-1e3, max_value=1e3, allow_nan=False, allow_infinity=False)
real_shapes = arrays(np.float64, (M_CHANNELS, 3), elements=finite)
complex_shapes = st.tuples(real_shapes, real_shapes).map(lambda t: t[0] + 1j * t[1])
shapes = st.one_of(real_shapes, complex_shapes)
# a nonzero complex factor per column: scale, sign and phase
magnitudes = st.floats(min_value=1e-3, max_value=1e3)
phases = st.floats(min_value=-np.pi, max_value=np.pi)
factors = st.lists(st.tuples(magnitudes, phases, st.sampled_from([-1.0, 1.0])), min_size=3, max_size=3).map(
    lambda v: np.array([s * m * np.exp(1j * p) for m, p, s in v]))

SETTINGS = settings(max_examples=60, deadline=None)


def well_posed(a):
    """Columns clearly nonzero (MAC defined)."""
    return bool(np.all(np.linalg.norm(a, axis=0) > 1e-2 * max(1.0, np.abs(a).max())))


@SETTINGS
@given(shapes, shapes, factors, factors)
def test_mac_is_invariant_to_scale_sign_and_complex_phase(a, b, ca, cb):
    assume(well_posed(a) and well_posed(b))
    ref = mac_matrix(a, b)
    np.testing.assert_allclose(mac_matrix(a * ca[None, :], b * cb[None, :]), ref, atol=1e-9)
    np.testing.assert_allclose(mac_matrix(a * ca[None, :].real, b), ref, atol=1e-9)  # real scale, sign


@SETTINGS
@given(shapes, shapes)
def test_mac_lies_in_unit_interval_and_is_symmetric(a, b):
    assume(well_posed(a) and well_posed(b))
    m = mac_matrix(a, b)
    assert m.shape == (3, 3)
    assert np.all(m >= 0) and np.all(m <= 1)
    np.testing.assert_allclose(m, mac_matrix(b, a).T, atol=1e-12)


@SETTINGS
@given(shapes, factors)
def test_mac_of_a_shape_with_itself_or_a_multiple_is_one(a, c):
    assume(well_posed(a))
    np.testing.assert_allclose(np.diag(mac_matrix(a, a)), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.diag(mac_matrix(a, a * c[None, :])), 1.0, atol=1e-9)
    am = auto_mac(a)
    np.testing.assert_allclose(am, am.T, atol=1e-12)


@SETTINGS
@given(real_shapes, st.floats(min_value=-np.pi, max_value=np.pi), phases, magnitudes)
def test_subspace_mac_of_a_combination_of_the_group_is_one(a, angle, phase, scale):
    group = a[:, :2]
    assume(well_posed(group))
    s = np.linalg.svd(group / np.linalg.norm(group, axis=0), compute_uv=False)
    assume(s[-1] > 1e-2)
    shape = scale * np.exp(1j * phase) * (np.cos(angle) * group[:, 0] + np.sin(angle) * group[:, 1])
    assume(np.linalg.norm(shape) > 1e-6 * np.linalg.norm(group))
    r = subspace_mac(shape, group)
    assert abs(r.mac - 1) < 1e-9
    assert np.isclose(mac_matrix(shape, r.rotated[:, 0])[0, 0], 1.0, atol=1e-9)


@SETTINGS
@given(shapes, real_shapes)
def test_subspace_mac_bounds_the_plain_macs_and_depends_only_on_the_span(a, b):
    shape = a[:, 0]
    group = b[:, :2]
    assume(well_posed(a[:, :1]) and well_posed(group))
    s = np.linalg.svd(group / np.linalg.norm(group, axis=0), compute_uv=False)
    assume(s[-1] > 1e-2)
    r = subspace_mac(shape, group)
    assert 0.0 <= r.mac <= 1.0
    assert r.mac >= r.plain_mac.max() - 1e-9
    mix = np.array([[2.0, -0.5], [0.3, 1.5]])  # another basis of the same span
    assert abs(subspace_mac(shape, group @ mix).mac - r.mac) < 1e-8
    # the rotation is unitary
    np.testing.assert_allclose(r.rotation.conj().T @ r.rotation, np.eye(2), atol=1e-12)
