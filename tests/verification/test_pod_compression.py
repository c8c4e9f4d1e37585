"""POD compression of the basis snapshots (recalage.reduction.basis.pod_extend and
AdaptiveBasis(compress_tol=...)): every snapshot within the tolerance, fewer vectors, the same answer."""

import numpy as np
import pytest

from recalage.cre import CREProblem
from recalage.examples.beam import beam_initial
from recalage.examples.beam_data import beam_measurements
from recalage.reduction import AdaptiveBasis, check_reduction, full_norms
from recalage.reduction.basis import orthonormalize, pod_extend, positive_shift


def _beam_A():
    model = beam_initial()
    K, M = model.stiffness(), model.mass()
    return model, (K + positive_shift(K, M) * M).tocsr()


def _residuals(X, V, A):
    """Relative A-norm error of each column of X represented in span(V) (V A-orthonormal)."""
    nx = np.sqrt(np.einsum("ij,ij->j", X, A @ X))
    R = X - V @ (V.T @ (A @ X))
    return np.sqrt(np.clip(np.einsum("ij,ij->j", R, A @ R), 0, None)) / nx


@pytest.mark.parametrize("eps", [1e-1, 1e-2, 1e-3])
def test_every_snapshot_is_represented_within_eps_and_the_old_basis_is_kept(eps):
    model, A = _beam_A()
    rng = np.random.default_rng(3)
    n = model.n_dof
    V0 = orthonormalize(rng.standard_normal((n, 6)), A)
    # snapshots with a decaying spectrum: 5 strong directions, 10 weak ones, 10 near-copies
    B = rng.standard_normal((n, 15))
    X = np.column_stack([B[:, :5] @ rng.standard_normal((5, 5)), 10.0 ** -rng.uniform(1, 5, 10) * B[:, 5:]
                         + B[:, :5] @ rng.standard_normal((5, 10))])
    X = np.column_stack([X, X[:, :10] + 1e-6 * rng.standard_normal((n, 10))])
    V, sigma = pod_extend(X, A, V0, eps=eps)
    assert np.array_equal(V[:, :6], V0)
    assert np.allclose(V.T @ (A @ V), np.eye(V.shape[1]), atol=1e-9)
    assert _residuals(X, V, A).max() <= eps * (1 + 1e-6)
    kept = V.shape[1] - 6
    assert np.all(np.diff(sigma) <= 1e-12) and kept == int(np.sum(sigma > eps))
    assert kept < 15  # the near-copies and the weakest directions are dropped
    full = orthonormalize(X, A, previous=V0)
    assert full.shape[1] - 6 >= kept


def test_bad_tolerance_is_refused():
    model, A = _beam_A()
    X = np.ones((model.n_dof, 1))
    with pytest.raises(Exception, match="eps"):
        pod_extend(X, A, orthonormalize(np.eye(model.n_dof)[:, :2], A), eps=0.0)
    with pytest.raises(Exception, match="compress_tol"):
        AdaptiveBasis(model, beam_measurements(n_modes=4).sensors, n_modes=4, compress_tol=2.0)


def test_compressed_basis_is_smaller_and_gives_the_same_functional_far_from_the_start():
    data = beam_measurements(n_modes=4)
    model = beam_initial()
    names = [f"E_{g}" for g in range(1, 10)]
    far = model.values * 1.15
    far[model.parameter_index(["E_3"])] *= 0.6 / 1.15
    G = full_norms(model, data)
    full = CREProblem(model, data, norms=G)
    errs, sizes = {}, {}
    for eps in (None, 1e-3):
        b = AdaptiveBasis(model, data.sensors, n_modes=6, n_parameter_modes=6, compress_tol=eps)
        r0 = b.reduced.n_basis
        assert b.add_parameters(names)
        sizes[eps] = b.reduced.n_basis - r0
        chk = check_reduction(b.reduced, data, far, norms=G, full_problem=full)
        errs[eps] = abs(chk.J_reduced - chk.J_full) / chk.J_full
        if eps is not None:
            (c,) = b.compression
            assert c["what"] == "parameters" and c["kept"] == sizes[eps] and c["largest_dropped"] <= eps
    assert sizes[1e-3] < sizes[None]
    assert errs[1e-3] < 1e-3 and errs[None] < 1e-3


def test_carried_responses_are_compressed_through_a_rebuild_and_not_computed_again():
    data = beam_measurements(n_modes=4)
    model = beam_initial()
    b = AdaptiveBasis(model, data.sensors, n_modes=6, n_parameter_modes=6, carry_parameters=True,
                      compress_tol=1e-2)
    b.add_parameters(["E_3", "E_7"])
    v = model.values.copy()
    v[model.parameter_index(["E_3"])] *= 0.7
    b.rebuild(v)
    assert [c["what"] for c in b.compression] == ["parameters", "carried"]
    assert b.families["parameters"] == b.reduced.n_basis - b._n_core == b.compression[-1]["kept"]
    n = b.reduced.n_basis
    assert not b.add_parameters(["E_3", "E_7"]) and b.reduced.n_basis == n
    V = b.reduced.basis
    assert np.allclose(V.T @ (b._A @ V), np.eye(n), atol=1e-9)
