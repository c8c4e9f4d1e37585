"""A reduced basis that follows the updating: extension without re-projection, rebuild, and the
update loop on it giving the full-order answer (recalage.reduction.AdaptiveBasis)."""

import numpy as np
import pytest

from recalage.cre import CREProblem, CRESettings
from recalage.examples.beam import E_REF, RHO_REF, beam_model
from recalage.reduction import AdaptiveBasis, check_reduction, project
from recalage.updating import UpdateSettings, update
from tests.helpers import beam_reference, beam_sensors, exact_data


def _model_with_errors(factors: dict) -> object:
    E = np.full(9, E_REF)
    for g, f in factors.items():
        E[g - 1] *= f
    return beam_model(E=E)


def test_extending_the_basis_equals_projecting_on_the_extended_basis():
    model = beam_model()
    b = AdaptiveBasis(model, beam_sensors(), n_modes=3, n_parameter_modes=3)
    r0 = b.reduced.n_basis
    assert b.add_parameters(["E_7", "rho_7"])
    assert b.reduced.n_basis > r0
    assert not b.add_parameters(["E_7"])  # already in
    V = b.reduced.basis
    _same_reduced_matrices(b.reduced, project(model, V))
    # the old directions are kept and the basis stays (K + s M)-orthonormal
    K, M = model.stiffness(), model.mass()
    A = b._A
    assert np.allclose(V.T @ (A @ V), np.eye(V.shape[1]), atol=1e-9)
    assert np.allclose(K.shape, (model.n_dof, model.n_dof)) and M.nnz > 0


def _same_reduced_matrices(red, ref, seed=0):
    """K_r(k), M_r(k) and their parameter derivatives agree at random parameter values."""
    rng = np.random.default_rng(seed)
    v = ref.values * np.exp(0.3 * rng.standard_normal(ref.values.size))
    for a, c in ((red.stiffness(v), ref.stiffness(v)), (red.mass(v), ref.mass(v))):
        a, c = a.toarray(), c.toarray()
        assert np.abs(a - c).max() <= 1e-11 * np.abs(c).max()
    th = ref.theta(v)
    for p in range(0, len(ref.parameters), 3):
        for d_red, d_ref in ((red.stiffness_derivative(p, theta=th), ref.stiffness_derivative(p, theta=th)),
                             (red.mass_derivative(p, theta=th), ref.mass_derivative(p, theta=th))):
            scale = max(np.abs(d_ref.toarray()).max(), 1e-300)
            assert np.abs(d_red.toarray() - d_ref.toarray()).max() <= 1e-11 * scale


@pytest.mark.slow
def test_pieces_sharing_a_coefficient_are_projected_as_one_sum():
    from recalage.examples.sylda import sylda_model, sylda_sensors
    from recalage.reduction.adaptive import shared_coefficient_groups

    model, mesh = sylda_model(1000)
    groups = shared_coefficient_groups(model, "K")
    assert sorted(int(q) for g in groups for q in g) == list(range(len(model.k_pieces)))
    assert len(groups) < len(model.k_pieces) / 2  # shells: membrane, bending, shear, drill share K_<group>
    for g in groups:  # one substructure per group
        assert len({model.k_pieces[q].substructure for q in g}) == 1
    b = AdaptiveBasis(model, sylda_sensors(mesh), n_modes=6, n_parameter_modes=3)
    b.add_parameters(["E1_ACU_plates", "K_ACU_lashing", "ground_Rx"])
    _same_reduced_matrices(b.reduced, project(model, b.reduced.basis))


def test_unknown_parameter_name_is_refused():
    b = AdaptiveBasis(beam_model(), beam_sensors(), n_modes=3)
    with pytest.raises(Exception, match="E_99"):
        b.add_parameters(["E_99"])


def test_reduced_update_with_the_adapter_recovers_a_stiffness_error_like_full_order():
    truth = beam_reference()
    data = exact_data(truth, beam_sensors(), 5)
    model = _model_with_errors({4: 1.15})
    cre = CRESettings(noise_level=1e-3)
    s = UpdateSettings(xi_0=0.05, max_iterations=3)
    full = update(CREProblem(model, data, cre), s, check=False)
    b = AdaptiveBasis(model, data.sensors, n_modes=4, n_parameter_modes=4)
    assert b.reduced.n_basis < model.n_dof / 3
    red = update(b.problem(data, cre), s, check=False, adapter=b)
    assert red.iterations[1].selected == full.iterations[1].selected
    assert red.final.parameters["E_4"] == pytest.approx(E_REF, rel=2e-3)
    assert red.final.parameters["rho_4"] == pytest.approx(RHO_REF, rel=5e-3)
    assert b.rebuilds >= 1  # E_4 moved by 13 %: the basis was rebuilt at the corrected values
    assert red.problem.model is b.reduced
    chk = check_reduction(red.problem.model, data, red.values, settings=cre, norms=red.problem.G)
    # exact data: the final xi_T is near zero, so compare against the initial error
    assert abs(chk.xi_T_reduced - chk.xi_T_full) < 0.01 * red.initial.xi_T


def test_cumulative_updating_corrects_earlier_parameters_again():
    truth = beam_reference()
    data = exact_data(truth, beam_sensors(), 5)
    model = _model_with_errors({3: 1.25, 7: 1.10})
    cre = CRESettings(noise_level=1e-3)
    s = UpdateSettings(xi_0=0.02, max_iterations=4, delta=0.9, cumulative=True)
    res = update(CREProblem(model, data, cre), s, check=False)
    assert len(res.iterations) >= 3
    first = set(res.iterations[1].corrected)
    assert first and first <= set(res.iterations[2].corrected)
    assert res.final.parameters["E_3"] == pytest.approx(E_REF, rel=1e-2)
    assert res.final.parameters["E_7"] == pytest.approx(E_REF, rel=1e-2)


def test_pruning_puts_back_a_correction_the_data_do_not_support():
    """Paper beam: the stiffness error of group 7 is supported; rho_7's -0.02 % change is not."""
    import dataclasses

    from recalage.examples.registry import beam_case
    from recalage.updating.support import correction_support

    ex = beam_case("paper")
    s = dataclasses.replace(ex.update, prune=True)
    res = update(CREProblem(ex.model, ex.data), s)
    it = res.iterations[-1]  # the significance step after the loop
    assert it.selected == () and it.corrected == ("E_7",)
    assert it.support is not None and it.support.dropped == ["rho_7"]
    assert "rho_7" not in res.parameters and "E_7" in res.parameters
    assert res.final.parameters["rho_7"] == ex.model.values[ex.model.parameter_names.index("rho_7")]
    assert res.final.parameters["E_7"] == pytest.approx(E_REF, rel=5e-3)
    # the test itself: a large, well-determined change is worth far more than the threshold
    sup = correction_support(res.problem, ["E_7"], res.values, ex.model.values)
    assert sup.supported.all() and sup.delta_J[0] > 10 * sup.threshold * sup.J


def test_going_back_to_the_values_of_the_replaced_basis_restores_it_instead_of_a_rebuild():
    # the updating's widening: a correction rejected after its rebuild, the next one starts again
    # from the same values; the basis built there (with its parameter responses) comes back
    model = beam_model()
    data = exact_data(_model_with_errors({7: 0.8}), beam_sensors(), 4)
    b = AdaptiveBasis(model, beam_sensors(), n_modes=4, n_parameter_modes=3)
    v0 = model.values.copy()
    p0 = b.for_correction(b.problem(data), ("E_7",), v0)
    red0, J0 = b.reduced, p0.cost(v0).J
    v1 = v0.copy()
    v1[model.parameter_index(["E_7"])] *= 0.8
    p1 = b.for_evaluation(p0, v1)
    assert b.rebuilds == 1 and b.restores == 0 and b.reduced is not red0
    p2 = b.for_correction(p1, ("E_7", "E_3"), v0)
    assert b.restores == 1 and b.rebuilds == 1
    assert b._saved is None                              # the replaced basis is not held any longer
    assert b.added == ["E_7", "E_3"]                     # E_7's responses kept, E_3's added
    assert b.reduced.n_basis > red0.n_basis
    np.testing.assert_array_equal(b.reduced.basis[:, :red0.n_basis], red0.basis)
    assert p2.cost(v0).J == pytest.approx(J0, rel=1e-9)   # the old basis plus new directions: J barely moves
    # the factorisation is the one at v0 again: the basis is (K + s M)-orthonormal there
    V = b.reduced.basis
    assert np.allclose(V.T @ (b._A @ V), np.eye(V.shape[1]), atol=1e-9)
    # and at other values a rebuild is made as before
    b.for_evaluation(p2, v1 * 1.1)
    assert b.rebuilds == 2 and b.restores == 1
