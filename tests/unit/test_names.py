"""Names that say what they hold: Iteration.parameters (dict) / Iteration.values (array, as
UpdateResult.values), CREResult.substructure_names (the rows of CREResult.substructure)."""

from __future__ import annotations

import json

import numpy as np

from recalage.checkpoint import Checkpoint, fingerprint
from recalage.cre import CREProblem
from recalage.examples.registry import beam_case
from recalage.updating import UpdateSettings, update


def test_iteration_parameters_is_a_dict_and_values_an_array_like_update_result_values(tmp_path):
    ex = beam_case("paper")
    model = ex.model
    ck = Checkpoint(tmp_path, fingerprint(model, ex.data, {}))
    res = update(CREProblem(model, ex.data), UpdateSettings(max_iterations=1, prune=False, final_sensor_check=False),
                 on_iteration=ck.save)
    for it in res.iterations:
        assert isinstance(it.parameters, dict) and list(it.parameters) == model.parameter_names
        assert isinstance(it.values, np.ndarray) and it.values.shape == (len(model.parameters),)
        np.testing.assert_array_equal(it.values, [it.parameters[n] for n in model.parameter_names])
    np.testing.assert_array_equal(res.final.values, res.values)
    assert res.iterations[0].parameters == res.iterations[0].result.parameters
    assert res.iterations[-1].to_dict()["parameters"] == res.iterations[-1].parameters

    # a checkpoint written before the rename (field "values") still resumes
    with np.load(ck.path) as z:
        arrays = {k: z[k] for k in z.files}
    text = str(arrays.pop("meta"))
    assert '"parameters"' in text
    old = text.replace('"parameters": {"__dict__"', '"values": {"__dict__"')
    assert old != text
    with open(ck.path, "wb") as f:
        np.savez(f, meta=np.array(old), **arrays)
    state = ck.load()
    assert [it.parameters for it in state.iterations] == [it.parameters for it in res.iterations[:len(state.iterations)]]
    json.loads(old)


def test_substructure_names_are_the_rows_of_substructure():
    ex = beam_case("paper")
    r = CREProblem(ex.model, ex.data).evaluate()
    assert r.substructure_names == ex.model.substructures == r.substructures
    assert r.substructure.shape[0] == len(r.substructure_names)
    assert r.to_dict()["substructures"] == dict(zip(r.substructure_names, map(float, r.substructure_T)))
