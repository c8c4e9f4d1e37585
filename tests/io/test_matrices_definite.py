"""A matrix model whose K or M is not positive (semi-)definite, or singular, is refused when it is read,
with one line naming the file (and the DOF) -- not later by the eigensolver, which knows no file.

The campaign found it (studies/fuzz_campaign.py, study-matrices:9995 at 28422ec: one K piece
scaled by 1e200 gave "K - sigma M is not positive definite ... The leading minor of order 179 of B
is not positive definite", naming no file).
"""

from __future__ import annotations

import functools
import io
import json
from contextlib import redirect_stderr, redirect_stdout

import numpy as np
import pytest
import scipy.io
import scipy.sparse as sp

from recalage.cli.main import main
from recalage.errors import InputError
from recalage.examples.beam import beam_initial
from recalage.fe import modes
from recalage.model.from_matrices import model_from_matrices
from recalage.study import load_study


@functools.lru_cache(maxsize=1)
def _beam():
    m = beam_initial()
    ka = sp.csr_matrix(sum(p.matrix for p in m.k_pieces if p.substructure < 4))
    kb = sp.csr_matrix(sum(p.matrix for p in m.k_pieces if p.substructure >= 4))
    return m, ka, kb, sp.csr_matrix(m.mass())


def _study(tmp_path, ka=None, kb=None, M=None):
    """A matrices study (ka.mtx + kb.npz + m.mtx, modes at every 8th DOF) with the given pieces."""
    m, ka0, kb0, M0 = _beam()
    ka, kb, M = (ka0 if ka is None else ka), (kb0 if kb is None else kb), (M0 if M is None else M)
    scipy.io.mmwrite(str(tmp_path / "ka.mtx"), sp.csr_matrix(ka), precision=17)
    sp.save_npz(tmp_path / "kb.npz", sp.csr_matrix(kb))
    scipy.io.mmwrite(str(tmp_path / "m.mtx"), sp.csr_matrix(M), precision=17)
    (tmp_path / "labels.csv").write_text("node, component\n" + "".join(f"{n}, {c + 1}\n"
                                                                         for n, c in m.dofmap.free_labels()))
    md = modes(ka0 + kb0, M0, 4)
    dofs = np.arange(0, M0.shape[0], 8)[:23]
    np.savez(tmp_path / "test.npz", frequencies_hz=md.frequencies_hz, shapes=md.shapes[dofs], dofs=dofs + 1)
    (tmp_path / "study.toml").write_text(
        '[model]\nsource = "matrices"\nm = "m.mtx"\ndof_labels = "labels.csv"\n\n[model.k]\na = "ka.mtx"\n'
        'b = "kb.npz"\n\n[test]\nsource = "npz"\npath = "test.npz"\n\n[settings]\nxi_0 = 1.0\n')
    return tmp_path / "study.toml"


def _error(path) -> str:
    with pytest.raises(InputError) as exc:
        load_study(path)
    msg = str(exc.value)
    assert "\n" not in msg and len(msg) < 300 + len(str(path)), msg
    return msg


def test_the_valid_matrix_study_loads(tmp_path):
    st = load_study(_study(tmp_path))
    assert st.model.n_dof == _beam()[0].n_dof


def test_a_negative_diagonal_stiffness_entry_names_the_file_and_the_dof(tmp_path):
    m, ka, kb, M = _beam()
    bad = ka.tolil()
    i = int(np.flatnonzero(ka.diagonal() > 0)[3])
    bad[i, i] = -bad[i, i]
    msg = _error(_study(tmp_path, ka=bad.tocsr()))
    node, comp = m.dofmap.free_labels()[i]
    assert "ka.mtx" in msg and "not positive semi-definite" in msg and f"DOF {i + 1} (node {node}," in msg, msg


def test_a_mass_entry_larger_than_its_diagonal_names_the_mass_file(tmp_path):
    m, ka, kb, M = _beam()
    bad = M.tolil()
    bad[0, 1] = bad[1, 0] = 10 * np.sqrt(M[0, 0] * M[1, 1]) + 1.0
    msg = _error(_study(tmp_path, M=bad.tocsr()))
    assert "m.mtx" in msg and "mass matrix" in msg and "exceeds sqrt(a_ii a_jj)" in msg, msg


def test_a_piece_scaled_by_1e200_is_a_one_line_error_naming_the_files(tmp_path):
    """Campaign case study-matrices:9995 (kb scaled by 1e200): through the CLI, exit 2, the files named."""
    m, ka, kb, M = _beam()
    path = _study(tmp_path, kb=kb * 1e200)
    err, out = io.StringIO(), io.StringIO()
    with redirect_stderr(err), redirect_stdout(out):
        code = main(["evaluate", str(path), "--json"])
    lines = [l for l in err.getvalue().splitlines() if ": error: " in l]
    assert code == 2 and len(lines) == 1, err.getvalue()
    assert "kb.npz" in lines[0] and "ka.mtx" in lines[0] and "singular" in lines[0], lines[0]


def test_a_dof_without_stiffness_or_mass_is_a_mechanism_named(tmp_path):
    m, ka, kb, M = _beam()
    i = 5
    keep = sp.diags(np.where(np.arange(M.shape[0]) == i, 0.0, 1.0))
    msg = _error(_study(tmp_path, ka=keep @ ka @ keep, kb=keep @ kb @ keep, M=keep @ M @ keep))
    node, comp = m.dofmap.free_labels()[i]
    assert f"DOF {i + 1} (node {node}," in msg and "neither stiffness nor mass" in msg and "m.mtx" in msg, msg


def test_an_indefinite_piece_in_a_definite_sum_is_accepted():
    """A prestress (geometric) stiffness K0 may be indefinite: only the assembled K must be semi-definite."""
    m, ka, kb, M = _beam()
    kg = -1e-6 * (ka + kb)  # indefinite on its own (negative), the sum stays positive
    mm = model_from_matrices({"a": ka, "b": kb}, M, k0=kg)
    f = modes(mm.stiffness(), mm.mass(), 3).frequencies_hz
    f0 = modes(ka + kb, M, 3).frequencies_hz
    np.testing.assert_allclose(f, f0 * np.sqrt(1 - 1e-6), rtol=1e-8)
    with pytest.raises(InputError, match="stiffness matrix 'K0' is not positive semi-definite: diagonal entry"):
        model_from_matrices({"a": ka, "b": kb}, M, k0=-2 * (ka + kb))


def test_a_free_free_model_is_accepted_and_the_api_names_the_matrix():
    """Rigid-body modes (K singular, M definite) are fine; without files the error names the matrix label."""
    from recalage.model.from_matrices import semidefinite_violation

    k = sp.csr_matrix(np.array([[1.0, -1.0], [-1.0, 1.0]]))
    mm = model_from_matrices({"s": k}, sp.identity(2, format="csr"))
    assert modes(mm.stiffness(), mm.mass(), 2, dense=True).frequencies_hz[0] == pytest.approx(0.0, abs=1e-6)
    with pytest.raises(InputError, match=r"stiffness matrix 'K s' is not positive semi-definite: .*smallest eigen"):
        model_from_matrices({"s": sp.csr_matrix(np.array([[1.0, 0.0, 0.9], [0.0, 1.0, 0.9], [0.9, 0.9, 1.0]]))},
                            sp.identity(3, format="csr"))
    assert semidefinite_violation(sp.csr_matrix(np.diag([1.0, -1.0]))) == "diagonal entry -1 at DOF 2"
    assert json.dumps(semidefinite_violation(sp.csr_matrix((3, 3)))) == "null"


def test_load_matrix_model_names_the_file_of_the_bad_piece(tmp_path):
    from recalage.io.matrices import load_matrix_model

    m, ka, kb, M = _beam()
    bad = kb.tolil()
    i = int(np.flatnonzero(kb.diagonal() > 0)[0])
    bad[i, i] = -1.0
    scipy.io.mmwrite(str(tmp_path / "ka.mtx"), ka, precision=17)
    scipy.io.mmwrite(str(tmp_path / "kb.mtx"), bad.tocsr(), precision=17)
    scipy.io.mmwrite(str(tmp_path / "m.mtx"), M, precision=17)
    with pytest.raises(InputError, match=r"kb\.mtx: stiffness matrix 'K b' is not positive semi-definite: diagonal "):
        load_matrix_model({"a": tmp_path / "ka.mtx", "b": tmp_path / "kb.mtx"}, tmp_path / "m.mtx")
    assert load_matrix_model({"a": tmp_path / "ka.mtx", "b": tmp_path / "ka.mtx"}, tmp_path / "m.mtx").n_dof == m.n_dof
