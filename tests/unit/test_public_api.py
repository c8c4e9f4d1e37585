"""The public API: top-level names, settings in one place, names that say what they hold."""

import inspect

import numpy as np
import pytest

import recalage
from recalage.cli.main import build_parser
from recalage.cre import CRESettings
from recalage.errors import InputError
from recalage.examples.beam import beam_initial
from recalage.examples.beam_data import beam_measurements
from recalage.examples.registry import EXAMPLES, _load_optional
from recalage.updating import UpdateSettings, correct, update


def test_the_main_entry_points_import_from_the_top_level():
    for name in ("CREProblem", "CRESettings", "update", "UpdateSettings", "ModelBuilder", "Model", "ModalData",
                 "reduce", "ReducedCREProblem", "load_study", "load_example", "InputError"):
        assert name in recalage.__all__
        assert getattr(recalage, name) is not None
    from recalage.cre import CREProblem

    assert recalage.CREProblem is CREProblem
    with pytest.raises(AttributeError):
        recalage.no_such_name


def test_model_parse_and_bounds_are_public():
    model = beam_initial()
    v = model.parse({"E_7": 1.0e11})
    assert v[model.parameter_index("E_7")[0]] == 1.0e11 and v is not model.values
    lo, hi = model.bounds()
    assert lo.shape == hi.shape == (len(model.parameters),) and np.all(lo <= model.values) and np.all(model.values <= hi)
    with pytest.raises(InputError, match="unknown parameter 'E_77'; did you mean"):
        model.parse({"E_77": 1.0})


def test_builder_parameters_are_a_sequence_or_none():
    from tests.unit.test_fe_bad_input import three_element_beam

    builder = three_element_beam()
    assert builder.build(()).parameters == ()
    assert [p.name for p in builder.build().parameters] == ["K_beam", "M_beam"]
    with pytest.warns(DeprecationWarning, match="give None"):
        assert builder.build("none").parameters == ()   # the former spelling still works, deprecated
    with pytest.raises(InputError, match="sequence of ParameterSpec or None"):
        builder.build("all")
