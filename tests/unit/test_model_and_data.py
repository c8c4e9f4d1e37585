"""Model parameters, affine pieces, modal data edits, executors."""

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
import scipy.sparse as sp

from recalage.cre import CREProblem
from recalage.errors import InputError
from recalage.measurement import ModalData, Sensors
from tests.helpers import beam_initial, beam_measurements


def test_beam_has_180_free_dof_and_named_parameters():
    m = beam_initial()
    assert m.n_dof == 180
    assert m.parameter_names[:4] == ["E_1", "rho_1", "E_2", "rho_2"]
    assert m.values[m.parameter_index("E_7")[0]] == pytest.approx(390.5e9)


def test_affine_stiffness_is_linear_in_E_and_derivative_exact():
    m = beam_initial()
    i = m.parameter_index("E_7")[0]
    v = m.values
    K1 = m.stiffness(v)
    v2 = v.copy()
    v2[i] *= 1.3
    K2 = m.stiffness(v2)
    dK = m.stiffness_derivative(i, v)
    assert abs(K2 - K1 - 0.3 * v[i] * dK).max() <= 1e-9 * abs(K1).max()
    assert abs(m.mass_derivative(i, v)).max() == 0


def test_unknown_parameter_name_suggests_the_nearest():
    with pytest.raises(InputError, match="did you mean 'E_7'"):
        beam_initial().parameter_index("E7")


def test_with_values_returns_a_new_model_and_keeps_the_old():
    m = beam_initial()
    m2 = m.with_values({"E_7": 355e9})
    assert m2.values[m.parameter_index("E_7")[0]] == 355e9
    assert m.values[m.parameter_index("E_7")[0]] == pytest.approx(390.5e9, rel=1e-12)


def test_parameter_outside_bounds_is_rejected():
    from recalage.model import Parameter

    with pytest.raises(InputError, match="outside its bounds"):
        Parameter("x", 5.0, 0.0, 1.0)


def test_sensor_on_missing_node_or_dof_names_the_sensor():
    m = beam_initial()
    s = Sensors(["a"], [999], [[0, 1, 0]])
    with pytest.raises(InputError, match="sensor 'a'.*node 999"):
        s.observation(m.dofmap)
    s = Sensors(["ax"], [10], [[1, 0, 0]])  # the planar beam has no T1
    with pytest.raises(InputError, match="sensor 'ax'.*T1"):
        s.observation(m.dofmap)


def test_modal_data_rejects_nan_empty_modes_and_duplicate_channels():
    s = Sensors(["1", "2"], [4, 8], [[0, 1, 0], [0, 1, 0]])
    with pytest.raises(InputError, match="non-finite"):
        ModalData([1.0], [[np.nan], [1.0]], s)
    with pytest.raises(InputError, match="empty"):
        ModalData([1.0, 2.0], [[0.0, 1.0], [0.0, 1.0]], s)
    with pytest.raises(InputError, match="used by 2 channels"):
        Sensors(["1", "1"], [4, 8], [[0, 1, 0], [0, 1, 0]])


def test_data_edits_return_new_objects():
    d = beam_measurements()
    d2 = d.remove_sensors(["10"])
    assert d.sensors.n == 23 and d2.sensors.n == 22
    d3 = d.scale_sensors(["10"], [2.0])
    assert np.allclose(d3.shapes[9], 2 * d.shapes[9]) and not np.allclose(d.shapes[9], d3.shapes[9])
    d4 = d.swap_sensors("1", "2")
    assert np.allclose(d4.shapes[0], d.shapes[1])


def test_oblique_sensor_observes_the_direction_cosine_combination():
    from recalage.fe import frame3d
    from recalage.model import ModelBuilder

    b = ModelBuilder()
    b.add_nodes([1, 2], [[0, 0, 0], [1, 0, 0]])
    b.add_block(frame3d([1], [[1, 2]], b.coordinates([[1, 2]]), [0, 0, 1], E=1e9, G=4e8, A=1e-3, Iy=1e-7,
                        Iz=1e-7, J=2e-7, rho=1000, group="g"))
    b.fix(1)
    m = b.build()
    d = np.array([[0.0, 1.0, 1.0]])
    Pi = Sensors(["o"], [2], d).observation(m.dofmap).toarray()
    lab = m.dofmap.free_labels()
    expect = np.zeros(m.n_dof)
    expect[(lab[:, 0] == 2) & (lab[:, 1] == 1)] = 1 / np.sqrt(2)
    expect[(lab[:, 0] == 2) & (lab[:, 1] == 2)] = 1 / np.sqrt(2)
    assert np.allclose(Pi[0], expect)


def test_thread_pool_executor_gives_the_sequential_result():
    m, d = beam_initial(), beam_measurements()
    a = CREProblem(m, d).evaluate(n_model_modes=0)
    with ThreadPoolExecutor(2) as ex:
        b = CREProblem(m, d, executor=ex).evaluate(n_model_modes=0)
    assert np.allclose(a.xi2, b.xi2, rtol=1e-12) and np.allclose(a.sensor, b.sensor, rtol=1e-12)


def test_process_pool_executor_gives_the_sequential_result():
    """Tasks pickle, so the same code runs on a process pool or a Dask cluster's executor."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    m, d = beam_initial(), beam_measurements()
    a = CREProblem(m, d).cost()
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as ex:
        b = CREProblem(m, d, executor=ex).cost()
    assert b.J == pytest.approx(a.J, rel=1e-12)
    assert np.allclose(b.gradient, a.gradient, rtol=1e-10)


def test_affine_sum_matches_a_plain_sum():
    from recalage.model.affine import AffineSum

    rng = np.random.default_rng(0)
    mats = [sp.random(30, 30, density=0.1, random_state=i, format="csr") for i in range(4)]
    th = rng.standard_normal(4)
    s = AffineSum(mats, 30)(th)
    ref = sum(t * a for t, a in zip(th, mats))
    assert abs(s - ref).max() < 1e-14
