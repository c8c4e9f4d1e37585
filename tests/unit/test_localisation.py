"""Localisation (eq. 17): threshold, element level, user include / exclude."""

import numpy as np
import pytest

from recalage.cre import CREProblem
from recalage.errors import InputError
from recalage.updating import localise
from tests.helpers import beam_initial, beam_measurements

RES = CREProblem(beam_initial(), beam_measurements().remove_sensors(["10"])).evaluate(n_model_modes=0)


def test_selection_is_every_group_above_delta_times_the_maximum():
    for delta in (0.3, 0.5, 0.8, 1.0):
        loc = localise(RES, delta=delta)
        c = RES.substructure_T
        expect = {s for s, v in zip(RES.substructure_names, c) if v >= delta * c.max()}
        assert set(loc.selected) == expect
        assert loc.selected[0] == "7"


def test_element_level_map_peaks_in_group_7():
    """Group 7 is elements 61..70; the free tip (elements 88-90) also carries noise-driven error."""
    loc = localise(RES, level="element", delta=0.5)
    ids = np.array([int(e) for e in loc.selected])
    assert np.sum((ids >= 60) & (ids <= 71)) >= len(ids) / 2
    per_group = RES.element_T.reshape(9, 10).mean(axis=1)
    assert np.argmax(per_group) == 6


def test_user_restricts_and_extends_the_selection():
    loc = localise(RES, exclude=["7"])
    assert "7" not in loc.selected and loc.selected
    loc = localise(RES, include=["1"])
    assert loc.selected[0] == "7" and "1" in loc.selected
    with pytest.raises(InputError, match="unknown substructure 'x'"):
        localise(RES, include=["x"])
