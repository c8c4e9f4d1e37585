"""The sensor check on FRFs of a model with large errors (the SYLDA-like FRF case at 3.9k DOF).

The initial model's ground spring is 2.4 x the truth's and its ACU joint 1.3 x: before the noise-
scaled scores and the neighbourhood test, the check removed six clean channels and "corrected" a
gain on a seventh (docs/frf.md). Now: the planted faults exactly, and on clean data nothing.
"""

from __future__ import annotations

import numpy as np
import pytest

from recalage.cre.forced import ForcedCREProblem
from recalage.examples.sylda_frf import FAULTS, sylda_frf_example
from recalage.reduction.forced import reduced_forced_problem
from recalage.updating.sensors import check_sensors, score_sensors

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def case():
    ex = sylda_frf_example(3000, n_lines=24, faults=True)
    red, basis = reduced_forced_problem(ForcedCREProblem(ex.model, ex.data))
    return ex, red, basis


def test_planted_faults_exactly_found_at_the_initial_model(case):
    ex, red, _ = case
    rep = check_sensors(red)
    assert sorted(rep.defective) == sorted(FAULTS)
    by = {a.sensors[0]: a for a in rep.actions}
    assert by["ACU:045R"].diagnosis == "sign" and by["ACU:180Z"].diagnosis == "sign"
    assert by["CUHt:090R"].diagnosis == "gain"
    assert 1 / by["CUHt:090R"].factor == pytest.approx(1.4, rel=0.1)
    assert all(a.action == "corrected" for a in rep.actions)


def test_clean_data_no_channel_flagged(case):
    ex, red, basis = case
    clean = ex.data.scale_sensors(list(FAULTS), [1 / g for g in FAULTS.values()])
    rep = check_sensors(red.with_data(clean))
    assert rep.defective == []
    # and at the truth the scores in noise units flag nothing (they flagged 34 clean channels
    # per case before: readings span decades within a case)
    v = ex.truth.values
    r = basis.for_evaluation(red, v).with_data(clean).evaluate(v, element_maps=False)
    assert score_sensors(r).outliers == ()
    assert np.isfinite(r.sensor_noise).all() and (r.sensor_noise > 0).all()
