"""recheck_actions: a channel the first sensor check corrected only because of the initial model's
error is restored against the updated model; a real fault is kept (issue 12 item 5, SYLDA 120k)."""

import dataclasses

import numpy as np

from recalage.cre import CREProblem
from recalage.examples.beam import beam_initial, beam_reference
from recalage.examples.beam_data import beam_measurements
from recalage.updating.sensors import SensorAction, SensorReport, check_sensors, recheck_actions, replay


def _report_with_a_false_action(false: SensorAction):
    data = beam_measurements(seed=3)  # sensor 10: gain 1.5
    problem = CREProblem(beam_initial(0.10), data)
    rep = check_sensors(problem)
    assert rep.defective == ["10"]
    actions = rep.actions + (false,)
    return problem, data, dataclasses.replace(rep, actions=actions, data=replay(data, actions))


def test_a_healthy_channel_corrected_by_mistake_is_restored_and_the_real_fault_kept():
    problem, original, rep = _report_with_a_false_action(SensorAction(("5",), "gain", "corrected", 0.85, 7.0))
    truth = beam_reference().values  # the updated model: the error of group 7 corrected
    work = problem.with_data(rep.data)
    back = recheck_actions(work, original, rep, truth)
    assert back is not None
    assert [a.sensors for a in back.actions if a.action == "restored"] == [("5",)]
    assert back.defective == ["10"]
    i5, i10 = original.sensors.index(["5", "10"])
    np.testing.assert_array_equal(back.data.shapes[i5], original.shapes[i5])  # the original readings back
    assert np.allclose(back.data.shapes[i10], rep.data.shapes[i10])           # sensor 10 still corrected


def test_a_wrongly_removed_channel_comes_back_and_nothing_is_restored_when_all_are_real():
    problem, original, rep = _report_with_a_false_action(SensorAction(("7",), "unexplained", "removed", np.nan, 8.0))
    assert rep.data.sensors.n == original.sensors.n - 1
    truth = beam_reference().values
    back = recheck_actions(problem.with_data(rep.data), original, rep, truth)
    assert back is not None and back.data.sensors.n == original.sensors.n and back.defective == ["10"]
    # only the real fault: nothing to restore, at the truth or at the initial model
    rep0 = check_sensors(problem)
    for v in (truth, problem.model.values):
        assert recheck_actions(problem.with_data(rep0.data), original, rep0, v) is None
