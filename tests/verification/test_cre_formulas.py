"""One implementation of the CRE formulas for every back-end (recalage.cre.formulas).

The full-order sparse solves and the reduced dense solves only produce fields; energies,
indicators and the gradient come from the same functions. On a complete basis (r = n) the reduced
problem is the full one in other coordinates, so both must give the same numbers.
"""

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from recalage.cre import CREProblem, CRESettings
from recalage.errors import InputError
from recalage.examples.beam import beam_initial
from recalage.examples.beam_data import beam_measurements
from recalage.model import Term
from recalage.progress import ProgressHooks
from recalage.reduction import ReducedCREProblem, full_norms, project
from recalage.reduction.basis import orthonormalize, positive_shift


@pytest.fixture(scope="module")
def beam():
    model = beam_initial()
    data = beam_measurements(n_modes=4)
    return model, data, full_norms(model, data)


def _far(model):
    v = model.values * 1.15
    v[model.parameter_index(["E_3", "rho_5"])] *= 0.6
    return v


def test_reduced_problem_on_a_complete_basis_is_the_full_problem(beam):
    model, data, G = beam
    K, M = model.stiffness(), model.mass()
    V = orthonormalize(np.eye(model.n_dof), (K + positive_shift(K, M) * M).tocsr())
    assert V.shape[1] == model.n_dof
    red = project(model, V)
    v = _far(model)
    full = CREProblem(model, data, CRESettings(solver="dense"), norms=G)
    for method in ("modal", "block"):
        rp = ReducedCREProblem(red, data, norms=G)
        a, b = full.cost(v), rp.cost(v, method=method)
        assert b.J == pytest.approx(a.J, rel=1e-8), method
        # xi^2 of the lowest mode (U - V nearly rigid) is a difference of large energies with the
        # assembled reduced K (piece by piece at full order): 2e-5 on its own value, 1e-6 on the gradient
        assert np.allclose(b.gradient, a.gradient, rtol=1e-5, atol=1e-5 * np.abs(a.gradient).max()), method
        ea, eb = full.evaluate(v, n_model_modes=0), rp.evaluate(v, n_model_modes=0, method=method)
        for name in ("xi2", "e2", "D2", "substructure", "sensor"):
            x, y = getattr(ea, name), getattr(eb, name)
            # the lowest mode's U - V (xi 0.03 %) is 5e-6 apart on the two back-ends (as before the
            # formulas were shared): compared to the largest indicator of the array
            assert np.allclose(y, x, rtol=1e-6, atol=1e-6 * np.abs(x).max()), (method, name)
        err = np.abs(red.expand(eb.U) - ea.U).max(axis=0) / np.abs(ea.U).max(axis=0)
        assert np.all(err < 1e-6), err


def test_schur_form_gradient_matches_central_differences(beam):
    """With form="schur" the adjoint is solved with the Schur complement too (no saddle factorisation)."""
    model, data, _ = beam
    p = CREProblem(model, data, CRESettings(form="schur", solver="dense"))
    v0 = _far(model)
    g = p.cost(v0).gradient
    for name in ("E_3", "E_7", "rho_5"):
        i = model.parameter_index(name)[0]
        h = 1e-4 * v0[i]
        vp, vm = v0.copy(), v0.copy()
        vp[i] += h
        vm[i] -= h
        fd = (p.cost(vp).J - p.cost(vm).J) / (2 * h)
        assert g[i] == pytest.approx(fd, rel=1e-4), name


@pytest.mark.parametrize("threads", [0, 2])
def test_progress_reports_each_mode_as_it_finishes(beam, threads):
    model, data, _ = beam
    calls = []
    ex = ThreadPoolExecutor(threads) if threads else None
    try:
        p = CREProblem(model, data, executor=ex,
                       progress=ProgressHooks(modes=lambda done, total: calls.append((done, total))))
        p.cost()
    finally:
        if ex is not None:
            ex.shutdown()
    assert calls == [(j + 1, data.n_modes) for j in range(data.n_modes)]


def test_stiffness_and_mass_are_the_same_affine_code(beam):
    model, _, _ = beam
    v = _far(model)
    th = model.theta(v)
    assert set(model.matrices) == {"K", "M"}
    for name, assembled in (("K", model.stiffness(v)), ("M", model.mass(v))):
        A = model.matrices[name]
        assert (A.assemble(th.coefficients[name]) != assembled).nnz == 0
        # the per-substructure sums of the per-piece forms are the substructures' energies
        x = np.random.default_rng(0).standard_normal((model.n_dof, 2))
        per_sub = A.substructure_sum(th.coefficients[name][:, None] * A.forms(x, x))
        assert np.allclose(per_sub.sum(axis=0), np.einsum("ij,ij->j", x, assembled @ x), rtol=1e-12)
    with pytest.raises(InputError, match="term matrix"):
        Term("X", [0], [0])   # "C" and "D" are the damping matrices (recalage.model.damping)


def test_per_mode_and_fused_gradients_are_the_same_formula(beam):
    """The full order forms the derivatives mode by mode (formulas.mode_derivatives); the reduced
    problem contracts all modes at once (formulas.gradient): on the same fields they agree."""
    from recalage.cre import formulas
    from recalage.cre.system import MeasuredMode, ModeSystem, mode_fields

    model, data, G = beam
    p = CREProblem(model, data, norms=G)
    v = _far(model)
    th = model.theta(v)
    K, M = model.stiffness(v), model.mass(v)
    s = p.settings
    system = ModeSystem(K, M, p.Pi, s.c, s.gamma)
    f = formulas.stack_fields([mode_fields(system, MeasuredMode(G[j], p.ut[:, j], float(data.omega[j])), adjoint=True)
                               for j in range(data.n_modes)])
    pieces, de2, dD2 = formulas.mode_derivatives(f, model.matrices, th)
    e = formulas.energies(f, {"K": K, "M": M}, formulas.data_terms(f.residual, G)[0], s.c, pieces=pieces)
    alpha, beta = formulas.cost_weights(data.weights, e)
    per_mode = formulas.chain(th, de2) @ alpha - formulas.chain(th, dD2) @ beta
    fused = formulas.gradient(f, model.matrices, th, alpha, beta)
    assert np.allclose(fused, per_mode, rtol=1e-10, atol=1e-12 * np.abs(per_mode).max())
    assert np.allclose(fused, p.cost(v).gradient, rtol=1e-10, atol=1e-12 * np.abs(per_mode).max())
