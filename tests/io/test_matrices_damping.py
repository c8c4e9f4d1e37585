"""Damping matrices from files: C and D whole or per substructure, as factors of the model."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.io
import scipy.sparse as sp

from recalage.errors import InputError
from recalage.fe.frf import direct_response
from recalage.io.matrices import load_matrix_model
from recalage.model.builder import ParameterSpec
from recalage.model.damping import damping_matrices
from recalage.model.from_matrices import model_from_matrices

# two masses on springs: k1 to ground, k2 between them
K1 = sp.csr_matrix([[1000.0, 0.0], [0.0, 0.0]])
K2 = sp.csr_matrix([[500.0, -500.0], [-500.0, 500.0]])
M = sp.csr_matrix(np.diag([1.0, 2.0]))
C2 = sp.csr_matrix([[3.0, -3.0], [-3.0, 3.0]])
C1 = sp.csr_matrix([[1.5, 0.0], [0.0, 0.0]])


def test_damping_per_substructure_from_files_are_factors(tmp_path):
    scipy.io.savemat(tmp_path / "m.mat", {"K1": K1, "K2": K2, "M": M, "C1": C1, "C2": C2})
    f = str(tmp_path / "m.mat")
    mm = load_matrix_model({"ground": f + ":K1", "link": f + ":K2"}, f + ":M",
                           c={"ground": f + ":C1", "link": f + ":C2"})
    assert mm.parameter_names == ["K_ground", "K_link", "c_ground", "c_link"]
    p = mm.parameters[mm.parameter_index(["c_link"])[0]]
    assert (p.lower, p.value, p.upper) == (0.1, 1.0, 10.0)
    C, D = damping_matrices(mm, {"c_link": 2.0})
    assert D is None
    np.testing.assert_allclose(C.toarray(), (C1 + 2 * C2).toarray())
    # the FRF of the file model is the closed form (K - w^2 M + i w C)^-1
    w = 2 * np.pi * np.array([2.0, 5.0, 9.0])
    r = direct_response(mm.stiffness(), mm.mass(), np.eye(2), w / (2 * np.pi), C=damping_matrices(mm)[0])
    for k, wk in enumerate(w):
        Z = (K1 + K2 - wk**2 * M + 1j * wk * (C1 + C2)).toarray()
        np.testing.assert_allclose(r.response[:, :, k], np.linalg.inv(Z), rtol=1e-10)


def test_whole_damping_matrices_and_structural_damping(tmp_path):
    sp.save_npz(tmp_path / "K1.npz", K1)
    sp.save_npz(tmp_path / "K2.npz", K2)
    sp.save_npz(tmp_path / "M.npz", M)
    sp.save_npz(tmp_path / "C.npz", C1 + C2)
    sp.save_npz(tmp_path / "D.npz", 0.02 * (K1 + K2))
    mm = load_matrix_model({"a": tmp_path / "K1.npz", "b": tmp_path / "K2.npz"}, tmp_path / "M.npz",
                           c=tmp_path / "C.npz", d=tmp_path / "D.npz")
    assert "damping" in mm.substructures
    assert {"c_damping", "d_damping"} <= set(mm.parameter_names)
    C, D = damping_matrices(mm, {"d_damping": 1.5})
    np.testing.assert_allclose(C.toarray(), (C1 + C2).toarray())
    np.testing.assert_allclose(D.toarray(), 0.03 * (K1 + K2).toarray())


def test_damping_specs_and_fixed_parts():
    mm = model_from_matrices({"a": K1, "b": K2}, M, c_pieces={"b": C2}, c0=C1,
                             parameters=[ParameterSpec("K_b", "b"),
                                         ParameterSpec("damper", "b", matrix="C", lower=0.5, upper=2.0)])
    assert mm.parameter_names == ["K_b", "damper"]
    C, _ = damping_matrices(mm, {"damper": 2.0})
    np.testing.assert_allclose(C.toarray(), (C1 + 2 * C2).toarray())
    with pytest.raises(InputError, match="has no C piece"):
        model_from_matrices({"a": K1}, M, c_pieces={"b": C2}, parameters=[ParameterSpec("x", "a", matrix="C")])


def test_bad_damping_matrices_are_named():
    with pytest.raises(InputError, match=r"matrix 'C b' is not positive semi-definite"):
        model_from_matrices({"a": K1}, M, c_pieces={"b": -C2})
    with pytest.raises(InputError, match=r"matrix 'C b' has shape \(3, 3\), expected \(2, 2\)"):
        model_from_matrices({"a": K1}, M, c_pieces={"b": sp.eye(3)})
    with pytest.raises(InputError, match=r"matrix 'D' is not symmetric"):
        model_from_matrices({"a": K1}, M, d_pieces=np.array([[1.0, 0.5], [0.0, 1.0]]))


def test_rayleigh_damping_adds_to_the_dampers_of_a_file():
    from recalage.model.damping import with_rayleigh

    mm = with_rayleigh(model_from_matrices({"a": K1, "b": K2}, M, c_pieces={"b": C2}), 0.3, 2e-3)
    C, _ = damping_matrices(mm, {"c_b": 2.0, "alpha": 0.6})
    np.testing.assert_allclose(C.toarray(), (2 * C2 + 0.6 * M + 2e-3 * (K1 + K2)).toarray(), rtol=1e-12)
