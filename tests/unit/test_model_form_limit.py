"""UpdateResult.model_form / limits(): a loop that ends on a plateau above the noise floor says, in
words, that the rest is a model-form error (issue 12 item 6); at the floor or converged it says nothing."""

from types import SimpleNamespace

import numpy as np

from recalage.cre.noise import NoiseFloor, NoiseModel
from recalage.updating.loop import Iteration, UpdateResult


def _result(xi_final: float, stop: str) -> UpdateResult:
    its = tuple(Iteration(k, (), (), {}, SimpleNamespace(xi_T=xi)) for k, xi in enumerate((1.68, xi_final)))
    floor = NoiseFloor(0.084, 0.070, 0.099, np.array([0.084]), "given by the user", NoiseModel.of_peak(0.005))
    return UpdateResult(its, None, stop, np.zeros(0), noise_floor=floor)


def test_plateau_above_the_floor_is_attributed_to_the_model_form():
    res = _result(0.149, "no progress")
    line = res.model_form()
    assert line.startswith("model form: xi_T stays at 0.149 %") and "0.065 percentage points" in line
    assert line in res.limits()


def test_no_model_form_line_at_the_floor_or_when_converged():
    assert _result(0.095, "no progress").model_form() == ""   # within the floor's band
    assert _result(0.105, "no progress").model_form() == ""   # above the band, within the noise's reach
    assert _result(0.149, "converged").model_form() == ""     # a target the user set was met
    assert not any(line.startswith("model form") for line in _result(0.095, "no progress").limits())
