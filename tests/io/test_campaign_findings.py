"""Findings of the 10,000-case fuzz campaign on FRF inputs and the API, each from its failing input.

Each test is the smallest form of a case that gave a traceback (or a misleading error) on main
017967f (studies/fuzz_campaign.py and the issue-11 walk-through); each now ends in one
InputError line naming the item, or works.
"""

import numpy as np
import pytest

from recalage.errors import InputError
from recalage.examples.registry import load_example
from recalage.io.sensor_map import modal_data_from_uff, parse_direction
from recalage.io.study import export_example, load_study
from recalage.io.uff import write_uff


@pytest.fixture(scope="module")
def beam():
    return load_example("beam")


@pytest.mark.parametrize("direction", [[1, "a", 0], [[1], [2, 3]], {"a": 1}, [1, None, 0]])
def test_a_channel_direction_that_is_not_numbers_is_an_input_error_naming_the_channel(tmp_path, beam, direction):
    # was: ValueError "could not convert string to float: 'a'" out of modal_data_from_uff(channels=)
    p = write_uff(tmp_path / "modes.uff", beam.data, model=beam.model)
    node = int(beam.data.sensors.nodes[1])
    with pytest.raises(InputError, match=r"channel 2: direction .* (vector of 3 numbers|3-vector)"):
        modal_data_from_uff(p, beam.model, channels=[(node, "+Y"), (node + 0, direction)])


def test_a_large_direction_vector_is_normalised_without_overflow():
    np.testing.assert_allclose(parse_direction([1e308, 1e308, 0]), [2 ** -0.5, 2 ** -0.5, 0])
    np.testing.assert_allclose(parse_direction([0, 0, 1e-320]), [0, 0, 1])


def test_exporting_the_frf_example_is_a_clean_error(tmp_path):
    # was: AttributeError 'FRFData' object has no attribute 'shapes' (recalage example export beam-frf DIR)
    with pytest.raises(InputError, match="beam-frf.*holds FRFs"):
        export_example("beam-frf", tmp_path / "x")
    assert not (tmp_path / "x").exists()


def test_a_study_on_the_frf_example_data_is_a_clean_error(tmp_path):
    # was: ModelError "eta_1: lower bound 0 ... makes the mass ... scale" (loss factors may be zero),
    # then AttributeError 'FRFData' object has no attribute 'n_modes'
    p = tmp_path / "study.toml"
    p.write_text('[study]\nname = "f"\n[model]\nsource = "example"\nexample = "beam-frf"\n[test]\nsource = "example"\n')
    with pytest.raises(InputError, match=r"study.toml: test.source = 'example': example 'beam-frf' holds FRFs"):
        load_study(p)


def test_zero_loss_factor_bounds_are_a_valid_model():
    from recalage.cre.checks import check_parameters
    from recalage.errors import ModelError

    m = load_example("beam-frf").model
    check_parameters(m)  # eta_* bounds [0, 0.5]: no damping is valid
    i = m.parameter_names.index("E_1")
    v = m.values.copy()
    v[i] = 0.0
    with pytest.raises(ModelError, match="parameter 'E_1': value 0"):  # a zero stiffness still is not
        check_parameters(m, v)
