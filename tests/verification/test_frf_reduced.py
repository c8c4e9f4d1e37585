"""The reduced basis of the CRE on FRFs (recalage.reduction.forced) against the full order.

- beam-frf: modes + static responses to the sensors and the excitations reproduce the full
  forced CRE (xi_T, J, gradient) at the initial values, and after the extension by the
  parameters' responses at moved values; the floor and intervals run on the reduced problem;
- the loop with the basis as its adapter corrects as the full order does (slow);
- a SYLDA-like shell model (3,900 DOF, 260 channels, two shakers): reduced vs full (slow).
"""

import numpy as np
import pytest

from recalage.cre.forced import ForcedCREProblem
from recalage.cre.noise import noise_floor
from recalage.examples.registry import load_example
from recalage.reduction.forced import ForcedBasis, forced_adapter, reduced_forced_problem
from recalage.updating import UpdateSettings, update

NAMES = ["E_7", "eta_3", "rho_2", "eta_1"]


@pytest.fixture(scope="module")
def beam():
    ex = load_example("beam-frf")
    return ex, ForcedCREProblem(ex.model, ex.data)


def test_reduced_equals_full_at_the_basis_values(beam):
    ex, p = beam
    red, basis = reduced_forced_problem(p)
    assert isinstance(basis, ForcedBasis) and red.model.n_dof == basis.reduced.n_basis < p.model.n_dof
    assert basis.families["sensors"] == 23 + 2          # the sensors and the two excitation points
    a, b = p.evaluate(element_maps=False), red.evaluate(element_maps=False)
    assert abs(b.xi_T / a.xi_T - 1) < 1e-6              # 4e-9 measured
    ca, cb = p.cost(), red.cost()
    idx = ex.model.parameter_index(NAMES)
    np.testing.assert_allclose(cb.gradient[idx], ca.gradient[idx], rtol=1e-5, atol=1e-9 * np.abs(ca.gradient[idx]).max())
    np.testing.assert_allclose(b.sensor_T, a.sensor_T, rtol=1e-5, atol=1e-12)
    np.testing.assert_allclose(b.force_T, a.force_T, rtol=1e-4, atol=1e-12)


def test_parameter_responses_follow_a_correction(beam):
    ex, p = beam
    red, basis = reduced_forced_problem(p)
    n0 = basis.reduced.n_basis
    assert basis.add_parameters(["E_7", "eta_3"]) and basis.reduced.n_basis > n0
    red = red.with_model(basis.reduced)
    v = ex.model.values.copy()
    v[ex.model.parameter_index(["E_7", "eta_3"])] = [355e9, 0.05]
    a, b = p.evaluate(v, element_maps=False), red.evaluate(v, element_maps=False)
    assert abs(b.xi_T / a.xi_T - 1) < 2e-3              # 4.7e-4 measured (-9 % in E_7, x2.5 eta_3)
    # damping responses are in the basis: without them eta_3's move is not followed as well
    assert np.all(np.isfinite(b.xi))


def test_floor_and_intervals_on_the_reduced_problem(beam):
    ex, p = beam
    red, _ = reduced_forced_problem(p)
    fa, fb = noise_floor(p), noise_floor(red)
    assert abs(fb.value / fa.value - 1) < 1e-3
    assert abs(fb.high / fa.high - 1) < 1e-3


def test_adapter_only_for_large_models(beam):
    _, p = beam
    assert forced_adapter(p)[1] is None                 # 180 DOF: full order
    red, ad = forced_adapter(p, above=100)
    assert isinstance(ad, ForcedBasis) and red.model is ad.reduced


@pytest.mark.slow
def test_loop_on_the_reduced_basis_corrects_as_the_full_order(beam):
    ex, p = beam
    red, basis = forced_adapter(p, above=0)
    res = update(red, UpdateSettings(), check=True, adapter=basis)
    assert res.sensors.defective == ("10",) or list(res.sensors.defective) == ["10"]
    v = dict(zip(ex.model.parameter_names, res.values))
    assert abs(v["E_7"] / 355e9 - 1) < 0.005 and abs(v["eta_3"] / 0.05 - 1) < 0.06
    assert res.uncertainty.contains("E_7", 355e9) and res.uncertainty.contains("eta_3", 0.05)
    assert res.noise_floor is not None and res.final.xi_T <= res.noise_floor.high


@pytest.mark.slow
def test_reduced_equals_full_on_a_shell_model():
    from recalage.examples.sylda_frf import sylda_frf_example

    ex = sylda_frf_example(3000, n_lines=12)
    p = ForcedCREProblem(ex.model, ex.data)
    red, basis = reduced_forced_problem(p)
    assert basis.reduced.n_basis < p.model.n_dof / 10
    names = ["K_ACU_beam", "eta_ACU_lashing"]
    idx = ex.model.parameter_index(names)
    ca, cb = p.cost(), red.cost()
    assert abs(cb.J / ca.J - 1) < 3e-3                  # 5.5e-4 measured (3,888 DOF, 300 vectors)
    np.testing.assert_allclose(cb.gradient[idx], ca.gradient[idx], rtol=0.03)   # 0.15 %, 1.2 % measured
    # at the truth, on a basis rebuilt there and extended for the planted parameters
    vt = ex.truth.values
    basis.rebuild(vt)
    basis.add_parameters(["K_ACU_beam", "ground_Ry", "eta_ACU_lashing"])
    a, b = p.evaluate(vt, element_maps=False), red.with_model(basis.reduced).evaluate(vt, element_maps=False)
    assert abs(b.xi_T / a.xi_T - 1) < 0.02              # 0.76 % measured


@pytest.mark.slow
def test_workflow_reduces_a_large_frf_model(tmp_path, monkeypatch):
    """run_procedure on FRFs of a model above REDUCE_ABOVE runs on the reduced basis end to end."""
    import json

    import recalage.reduction.forced as rf
    from recalage.workflow import run_procedure

    monkeypatch.setattr(rf, "REDUCE_ABOVE", 100)     # the beam (180 DOF) counts as large
    ex = load_example("beam-frf")
    said = []
    run_procedure(ex.model, ex.data, settings=ex.update, reference=ex.reference, planted=ex.planted,
                  out=tmp_path / "out", figures_on=False, vtk=False, progress=said.append, name="beam-frf")
    assert any("reduced basis for the FRF CRE" in s for s in said)
    r = json.loads((tmp_path / "out" / "result.json").read_text())
    assert r["defective_sensors"] == ["10"]
    assert abs(r["parameters"]["E_7"] / 355e9 - 1) < 0.005
    assert r["uncertainty"]["eta_3"]["low"] <= 0.05 <= r["uncertainty"]["eta_3"]["high"]
