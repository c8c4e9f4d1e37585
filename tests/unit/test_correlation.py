"""Correlation: MAC values, pairing (swapped modes, tie-break, min MAC), Delta f, subspace MAC."""

import json

import numpy as np
import pytest

from recalage.correlation import (Pairing, auto_mac, close_groups, correlate, delta_f_percent, mac_matrix,
                                  pair_modes, shapes_at_sensors, subspace_mac)
from recalage.errors import InputError
from recalage.examples.beam import SENSOR_NODES, beam_initial, beam_reference
from recalage.fe import frame3d, modes
from recalage.measurement import ModalData, Sensors
from recalage.model import ModelBuilder


def beam_sensors() -> Sensors:
    n = len(SENSOR_NODES)
    return Sensors([str(i + 1) for i in range(n)], np.array(SENSOR_NODES), np.tile([0.0, 1.0, 0.0], (n, 1)))


@pytest.fixture(scope="module")
def beam_modes():
    """Reference and initial beam modes at the 23 sensors."""
    s = beam_sensors()
    ref, ini = beam_reference(), beam_initial()
    mr = modes(ref.stiffness(), ref.mass(), 6)
    mi = modes(ini.stiffness(), ini.mass(), 8)
    return s, mr.frequencies_hz, shapes_at_sensors(s, ref.dofmap, mr.shapes), mi.frequencies_hz, \
        shapes_at_sensors(s, ini.dofmap, mi.shapes)


# ---------------------------------------------------------------- MAC values
def test_mac_known_values():
    a = np.array([[1.0, 0.0], [0.0, 1.0]])
    b = np.array([[1.0], [1.0]])
    np.testing.assert_allclose(mac_matrix(a, b), [[0.5], [0.5]])
    np.testing.assert_allclose(mac_matrix(a, a), np.eye(2))
    # Hermitian product: a complex shape against its conjugate is not collinear in general
    c = np.array([1.0, 1j])
    assert mac_matrix(c, c.conj())[0, 0] == pytest.approx(0.0, abs=1e-15)
    assert mac_matrix(c, 1j * c)[0, 0] == pytest.approx(1.0)


def test_weighted_mac_equals_mac_of_scaled_channels():
    rng = np.random.default_rng(3)
    a, b, w = rng.standard_normal((5, 2)), rng.standard_normal((5, 3)), rng.uniform(0.5, 2.0, 5)
    np.testing.assert_allclose(mac_matrix(a, b, weight=w), mac_matrix(np.sqrt(w)[:, None] * a,
                                                                     np.sqrt(w)[:, None] * b))
    np.testing.assert_allclose(mac_matrix(a, b, weight=np.diag(w)), mac_matrix(a, b, weight=w))


def test_auto_mac_of_beam_modes_at_sensors_is_near_diagonal(beam_modes):
    _, _, phi, _, _ = beam_modes
    am = auto_mac(phi)
    np.testing.assert_allclose(np.diag(am), 1.0)
    assert np.max(am - np.eye(am.shape[0])) < 0.2  # 23 sensors tell the first 6 modes apart


@pytest.mark.parametrize("a,b,msg", [
    (np.ones((4, 2)), np.ones((5, 2)), "channels"),
    (np.array([[1.0, 0.0], [2.0, 0.0]]), np.ones((2, 1)), "zero"),
    (np.array([[1.0], [np.nan]]), np.ones((2, 1)), "non-finite"),
])
def test_mac_rejects_bad_shapes(a, b, msg):
    with pytest.raises(InputError, match=msg):
        mac_matrix(a, b)


def test_delta_f_is_model_minus_test_over_test_in_percent():
    np.testing.assert_allclose(delta_f_percent([11.0, 9.0], [10.0, 10.0]), [10.0, -10.0])
    with pytest.raises(InputError):
        delta_f_percent([1.0], [0.0])


# ---------------------------------------------------------------- pairing
def test_swapped_test_modes_pair_with_the_right_model_modes(beam_modes):
    """Test mode 1 carries the model's second shape: it pairs with model mode 2, and back."""
    _, f_ref, phi_ref, f_ini, phi_ini = beam_modes
    order = [1, 0, 2, 3, 4]
    test_shapes = phi_ref[:, order] * np.array([1.0, -2.0, 0.5, 3.0, -1.0])
    p = pair_modes(mac_matrix(test_shapes, phi_ini), f_ref[order], f_ini)
    assert p.model_of(0) == 1 and p.model_of(1) == 0
    np.testing.assert_array_equal(p.model_index, [1, 0, 2, 3, 4])
    assert np.all(p.mac > 0.99)
    np.testing.assert_allclose(p.delta_f, 100 * (f_ini[[1, 0, 2, 3, 4]] - f_ref[order]) / f_ref[order])


def test_each_model_mode_is_used_once():
    # both test modes resemble model mode 0 best; the second best goes to the one that loses least
    mac = np.array([[0.95, 0.90, 0.1], [0.97, 0.20, 0.1]])
    p = pair_modes(mac, [10.0, 20.0], [10.0, 20.0, 30.0])
    np.testing.assert_array_equal(p.model_index, [1, 0])  # 0.90 + 0.97 > 0.95 + 0.20


def test_frequency_breaks_a_mac_tie():
    mac = np.array([[0.9, 0.9, 0.2]])
    p = pair_modes(mac, [20.0], [10.0, 21.0, 30.0])
    assert p.model_of(0) == 1
    p = pair_modes(mac, [11.0], [10.0, 21.0, 30.0])
    assert p.model_of(0) == 0
    # a real MAC difference beats the frequency
    p = pair_modes(np.array([[0.9, 0.8, 0.2]]), [20.0], [10.0, 21.0, 30.0])
    assert p.model_of(0) == 0


def test_min_mac_leaves_a_test_mode_unpaired_and_the_table_says_so():
    mac = np.array([[0.95, 0.1], [0.3, 0.2]])
    p = pair_modes(mac, [10.0, 20.0], [10.5, 25.0], min_mac=0.6, test_labels=["bend", "tors"])
    assert len(p) == 1 and p.model_of(1) is None
    np.testing.assert_array_equal(p.unpaired_test, [1])
    np.testing.assert_array_equal(p.unpaired_model, [1])
    table = p.table()
    lines = table.splitlines()
    assert "MAC" in lines[0] and "df [%]" in lines[0]
    assert "bend" in lines[2] and "+5.00" in lines[2] and "0.950" in lines[2]
    assert "tors" in lines[3] and "unpaired" in lines[3]
    d = json.loads(json.dumps(p.to_dict()))
    assert d["pairs"][0]["delta_f_percent"] == pytest.approx(5.0)
    assert d["unpaired_test"] == [1]


def test_more_test_than_model_modes():
    p = pair_modes(np.array([[0.9], [0.95]]), [10.0, 11.0], [10.5])
    assert p.model_of(1) == 0 and p.model_of(0) is None


def test_pairing_validates_its_arrays():
    with pytest.raises(InputError, match="two pairs"):
        Pairing([0, 1], [0, 0], [1.0, 2.0], [1.0, 2.0], [0.0, 0.0], [1.0, 1.0], 2, 2)
    with pytest.raises(InputError, match="shape"):
        pair_modes(np.ones((2, 2)), [1.0, 2.0, 3.0], [1.0, 2.0])


# ---------------------------------------------------------------- correlate() on the beam example
def test_correlate_initial_beam_against_reference_data(beam_modes):
    s, f_ref, phi_ref, f_ini, phi_ini = beam_modes
    test = ModalData(f_ref[:5], phi_ref[:, :5] * np.exp(0.4j), s)  # a complex phase changes nothing
    c = correlate(phi_ini, f_ini, test)
    np.testing.assert_array_equal(c.pairing.model_index, np.arange(5))
    assert np.all(c.pairing.mac > 0.999)
    # group 7 is 10% stiffer: every frequency goes up, by less than 5%
    assert np.all(c.pairing.delta_f > 0) and np.all(c.pairing.delta_f < 5)
    assert c.mac.shape == (5, 8) and c.test_automac.shape == (5, 5) and c.model_automac.shape == (8, 8)
    assert c.close == ()
    assert "close model modes" not in c.table()
    json.dumps(c.to_dict())


# ---------------------------------------------------------------- double modes: subspace MAC
def square_cantilever():
    """Cantilever with a square section along an oblique axis: double bending modes."""
    n = 12
    axis = np.array([1.0, 1.0, 0.5]) / 1.5
    s = np.linspace(0.0, 1.5, n + 1)
    b = ModelBuilder("square")
    b.add_nodes(np.arange(n + 1), s[:, None] * axis)
    conn = np.column_stack([np.arange(n), np.arange(1, n + 1)])
    b.add_block(frame3d(np.arange(n), conn, b.coordinates(conn), [0.0, 0.0, 1.0], E=210e9, G=80e9, A=1e-4,
                        Iy=1e-9, Iz=1e-9, J=1.6e-9, rho=7850.0, group="bar"))
    b.fix(0)
    model = b.build(())
    r = modes(model.stiffness(), model.mass(), 4)
    nodes = np.repeat([4, 8, 12], 3)
    dirs = np.tile(np.eye(3), (3, 1))
    sensors = Sensors([f"{n_}:{c}" for n_, c in zip(nodes, "XYZ" * 3)], nodes, dirs)
    return model, r, sensors


def test_subspace_mac_of_a_rotated_double_mode_is_one_while_plain_mac_is_not():
    model, r, sensors = square_cantilever()
    f = r.frequencies_hz
    assert f[1] / f[0] - 1 < 1e-9  # a double mode
    phi = shapes_at_sensors(sensors, model.dofmap, r.shapes)
    angle = np.radians(35.0)
    measured = np.cos(angle) * phi[:, 0] + np.sin(angle) * phi[:, 1]
    plain = mac_matrix(measured, phi[:, :2])[0]
    assert np.all(plain < 0.9)
    sub = subspace_mac(measured, phi[:, :2], group=[0, 1])
    assert sub.mac == pytest.approx(1.0, abs=1e-10)
    np.testing.assert_allclose(sub.plain_mac, plain)
    assert abs(sub.angle_deg) == pytest.approx(35.0, abs=1e-6)
    # the rotated pair on the full model is still a mass-orthonormal pair of eigenvectors
    full = r.shapes[:, :2] @ sub.rotation
    M, K = model.mass(), model.stiffness()
    np.testing.assert_allclose(full.T @ (M @ full), np.eye(2), atol=1e-9)
    np.testing.assert_allclose(full.T @ (K @ full), np.diag(r.omega2[:2]), rtol=1e-8, atol=1e-6 * r.omega2[0])
    assert mac_matrix(measured, sensors.observation(model.dofmap) @ full[:, 0])[0, 0] == pytest.approx(1.0)
    assert "span" in sub.table()


def test_correlate_reports_close_modes_with_their_subspace_mac():
    model, r, sensors = square_cantilever()
    phi = shapes_at_sensors(sensors, model.dofmap, r.shapes)
    angle = np.radians(60.0)
    t1 = np.cos(angle) * phi[:, 0] + np.sin(angle) * phi[:, 1]
    t2 = -np.sin(angle) * phi[:, 0] + np.cos(angle) * phi[:, 1]
    test = ModalData(r.frequencies_hz[:2] * 1.01, np.column_stack([t1, t2]), sensors)
    c = correlate(phi, r.frequencies_hz, test)
    assert sorted(c.pairing.model_index.tolist()) == [0, 1]
    assert len(c.close) == 2
    for j in (0, 1):
        assert c.subspace(j).mac == pytest.approx(1.0, abs=1e-10)
        np.testing.assert_array_equal(c.subspace(j).group, [0, 1])
    assert "subspace MAC" in c.table()
    assert correlate(phi, r.frequencies_hz, test, close_tol=None).close == ()


def test_subspace_mac_refuses_a_group_the_sensors_cannot_separate():
    v = np.array([1.0, 2.0, 3.0])
    with pytest.raises(InputError, match="linearly dependent"):
        subspace_mac(v, np.column_stack([v, -2 * v]))


def test_close_groups():
    groups = close_groups([10.0, 10.1, 15.0, 20.0, 20.2, 20.3, 30.0], rel_tol=0.02)
    assert [g.tolist() for g in groups] == [[0, 1], [3, 4, 5]]
    with pytest.raises(InputError, match="ascending"):
        close_groups([2.0, 1.0])


def test_shape_orthogonal_to_the_span_has_zero_subspace_mac():
    group = np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])
    r = subspace_mac([0.0, 2.0, 0.0], group)
    assert r.mac == 0.0
    np.testing.assert_allclose(r.rotation.T @ r.rotation, np.eye(2))
