"""Forced harmonic response against closed forms: an SDOF oscillator and a damped cantilever."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
import scipy.sparse as sp

from recalage.fe.beam2d import beam2d
from recalage.fe.eigen import modes
from recalage.fe.frf import direct_response, modal_response
from recalage.model import ModelBuilder

E, RHO, B, H, L = 70e9, 2700.0, 0.04, 0.008, 1.2
A, I = B * H, B * H**3 / 12


def cantilever(n_elem: int = 60):
    x = np.linspace(0.0, L, n_elem + 1)
    b = ModelBuilder("cantilever")
    b.add_nodes(np.arange(n_elem + 1), np.column_stack([x, 0 * x, 0 * x]))
    conn = np.column_stack([np.arange(n_elem), np.arange(1, n_elem + 1)])
    b.add_block(beam2d(np.arange(1, n_elem + 1), conn, b.coordinates(conn), E, I, A, RHO, "beam"))
    b.fix(0, (1, 5))
    return b.build(None)


def tip_dof(model, node):
    dm = model.dofmap
    Pi = sp.csr_matrix(([1.0], ([0], [dm.raw_index(node, 1)[0]])), shape=(1, dm.n_raw)) @ dm.T
    return np.asarray(Pi.toarray()).ravel()


def exact_tip_receptance(omega, eta):
    """Euler-Bernoulli cantilever, tip force, tip displacement, complex modulus E (1 + i eta)."""
    EI = E * (1 + 1j * eta) * I
    beta = (RHO * A * omega**2 / EI) ** 0.25
    x = beta * L
    return (np.sin(x) * np.cosh(x) - np.cos(x) * np.sinh(x)) / (EI * beta**3 * (1 + np.cos(x) * np.cosh(x)))


def test_sdof_viscous_and_hysteretic():
    k, m, c, eta = 1e4, 2.0, 3.0, 0.03
    f = np.linspace(0.5, 30, 40)
    w = 2 * np.pi * f
    K, M, C = sp.csr_matrix([[k]]), sp.csr_matrix([[m]]), sp.csr_matrix([[c]])
    r = direct_response(K, M, [1.0], f, C=C, D=eta * K)
    exact = 1 / (k - w**2 * m + 1j * w * c + 1j * eta * k)
    np.testing.assert_allclose(r.response[0, 0], exact, rtol=1e-12)
    np.testing.assert_allclose(r.in_units("acceleration")[0, 0], -(w**2) * exact, rtol=1e-12)


@pytest.mark.parametrize("solver", ["superlu", "dense", "pardiso"])
def test_damped_cantilever_tip_frf(solver):
    from recalage.fe.linalg import pardiso_available

    if solver == "pardiso" and not pardiso_available():
        pytest.skip("pypardiso not installed")
    model = cantilever(60)
    K, M = model.stiffness(), model.mass()
    p = tip_dof(model, 60)
    eta = 0.02
    # frequencies across the first three resonances (about 4.6, 28.8 and 80.7 Hz)
    f = np.concatenate([np.linspace(1, 100, 45), [4.57, 28.6, 80.2]])
    r = direct_response(K, M, p, f, D=eta * K, observe=p[None, :], solver=solver)
    exact = exact_tip_receptance(2 * np.pi * f, eta)
    err = np.abs(r.response[0, 0] - exact) / np.abs(exact)
    assert err.max() < 1e-4, err.max()  # 2e-5 measured at 60 elements


def test_modal_superposition_with_residual_flexibility_matches_direct():
    model = cantilever(40)
    K, M = model.stiffness(), model.mass()
    p = tip_dof(model, 40)
    mid = tip_dof(model, 20)
    obs = np.vstack([p, mid])
    eta = 0.02
    f = np.linspace(1, 60, 30)
    direct = direct_response(K, M, np.column_stack([p, mid]), f, D=eta * K, observe=obs)
    md = modes(K, M, 6)
    with_res = modal_response(md, np.column_stack([p, mid]), f, loss_factor=eta, K=K, observe=obs)
    without = modal_response(md, np.column_stack([p, mid]), f, loss_factor=eta, observe=obs)
    e_res = np.abs(with_res.response - direct.response).max() / np.abs(direct.response).max()
    e_no = np.abs(without.response - direct.response).max() / np.abs(direct.response).max()
    # uniform loss factor: modal superposition is exact with all modes; the residual flexibility
    # carries the truncated ones quasi-statically (error from their dynamic amplification only)
    assert e_res < 2e-3
    assert e_res < e_no / 10


def test_executor_gives_the_same_answer():
    model = cantilever(30)
    K, M = model.stiffness(), model.mass()
    p = tip_dof(model, 30)
    f = np.linspace(1, 50, 12)
    seq = direct_response(K, M, p, f, C=1e-4 * K, observe=p[None, :])
    with ThreadPoolExecutor(2) as ex:
        par = direct_response(K, M, p, f, C=1e-4 * K, observe=p[None, :], executor=ex)
    np.testing.assert_array_equal(seq.response, par.response)


def test_bad_inputs():
    from recalage.errors import InputError

    K = sp.csr_matrix([[1.0]])
    with pytest.raises(InputError, match="frequencies_hz"):
        direct_response(K, K, [1.0], [np.nan])
    with pytest.raises(InputError, match="loads"):
        direct_response(K, K, np.ones((2, 1)), [1.0])
