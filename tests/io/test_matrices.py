"""Matrix models: pieces from Matrix Market, .npz, MATLAB; DOF labels, measured DOFs, CSV data."""

from __future__ import annotations

import functools

import numpy as np
import pytest
import scipy.io
import scipy.sparse as sp

from recalage.errors import InputError
from recalage.examples.beam import SENSOR_NODES, beam_initial
from recalage.fe import modes
from recalage.io.matrices import (load_matrix_model, read_matrix, read_modal_arrays, read_text_table,
                                  sensors_from_dofs)
from recalage.model.from_matrices import model_from_matrices


@functools.lru_cache(maxsize=1)
def beam_pieces():
    m = beam_initial()
    k = {s: sum(p.matrix for p in m.k_pieces if p.substructure == i) for i, s in enumerate(m.substructures)}
    return m, k, m.mass()


def _freqs(model, values=None, n=4):
    return modes(model.stiffness(values), model.mass(values), n, dense=False).frequencies_hz


@pytest.mark.parametrize("fmt", ["mtx", "npz", "mat", "npz-coo"])
def test_beam_pieces_written_and_read_give_the_same_frequencies(tmp_path, fmt):
    m, k, M = beam_pieces()
    paths = {}
    if fmt == "mat":
        scipy.io.savemat(tmp_path / "beam.mat", {f"K{s}": a for s, a in k.items()} | {"M": M})
        paths = {s: f"{tmp_path / 'beam.mat'}:K{s}" for s in k}
        mpath = f"{tmp_path / 'beam.mat'}:M"
    else:
        for s, a in list(k.items()) + [("M", M)]:
            p = tmp_path / f"{s}.{fmt[:3]}"
            if fmt == "mtx":
                scipy.io.mmwrite(str(p), a)
            elif fmt == "npz":
                sp.save_npz(p, sp.csr_matrix(a))
            else:
                c = sp.coo_matrix(a)
                np.savez(p, row=c.row, col=c.col, data=c.data, shape=np.array(c.shape))
            paths[s] = p
        mpath = paths.pop("M")
    labels = np.column_stack([*m.dofmap.free_labels().T])
    labels[:, 1] += 1
    mm = load_matrix_model(paths, mpath, dof_labels=labels)
    assert mm.parameter_names == [f"K_{s}" for s in k]
    np.testing.assert_allclose(_freqs(mm), _freqs(m), rtol=1e-10)
    # a stiffness factor on group 7 equals the same factor on its modulus
    e7 = m.parameters[m.parameter_index(["E_7"])[0]].value
    np.testing.assert_allclose(_freqs(mm, {"K_7": 0.9}), _freqs(m, {"E_7": 0.9 * e7}), rtol=1e-10)


def test_measured_dofs_are_one_based_and_map_to_labels():
    m, k, M = beam_pieces()
    labels = m.dofmap.free_labels()
    mm = model_from_matrices(k, M, dof_labels=labels)
    want = [int(np.nonzero((labels[:, 0] == n) & (labels[:, 1] == 1))[0][0]) + 1 for n in SENSOR_NODES]
    s = sensors_from_dofs(mm, want)
    np.testing.assert_array_equal(s.nodes, SENSOR_NODES)
    np.testing.assert_allclose(s.directions, np.tile([0, 1, 0], (len(want), 1)))
    s2 = sensors_from_dofs(mm, np.column_stack([SENSOR_NODES, np.full(len(want), 2)]))
    np.testing.assert_array_equal(s2.labels, s.labels)
    with pytest.raises(InputError, match="outside 1..180"):
        sensors_from_dofs(mm, [0])
    with pytest.raises(InputError, match="duplicate channel"):
        sensors_from_dofs(mm, [want[0], want[0]])


def test_measured_data_from_csv_and_line_numbers_in_errors(tmp_path):
    m, k, M = beam_pieces()
    mm = model_from_matrices(k, M, dof_labels=m.dofmap.free_labels())
    md = modes(mm.stiffness(), mm.mass(), 3, dense=False)
    dofs = [int(i) + 1 for i in range(1, 180, 8)]
    sens = sensors_from_dofs(mm, dofs)
    shapes = sens.observation(mm.dofmap) @ md.shapes
    np.savetxt(tmp_path / "f.csv", md.frequencies_hz, header="frequency_hz", comments="")
    np.savetxt(tmp_path / "s.csv", shapes, delimiter=",", header="m1,m2,m3", comments="")
    data = read_modal_arrays(tmp_path / "f.csv", tmp_path / "s.csv", sens)
    np.testing.assert_allclose(data.shapes, shapes, rtol=1e-12)
    (tmp_path / "bad.csv").write_text("m1,m2\n1.0,2.0\n3.0,x\n")
    with pytest.raises(InputError, match=r"bad.csv, line 3"):
        read_text_table(tmp_path / "bad.csv")
    (tmp_path / "nan.csv").write_text("1.0,2.0\n3.0,nan\n")
    with pytest.raises(InputError, match=r"nan.csv, line 2: a value is not finite"):
        read_text_table(tmp_path / "nan.csv")
    with pytest.raises(InputError, match="expected \\(23 sensors, 3 modes\\)"):
        read_modal_arrays(md.frequencies_hz, shapes[:5], sens)
    z = shapes.copy()
    z[:, 1] = 0
    with pytest.raises(InputError, match="empty"):
        read_modal_arrays(md.frequencies_hz, z, sens)


def test_bad_matrices_are_named(tmp_path):
    a = sp.random(5, 5, density=0.5, random_state=1, format="csr")
    scipy.io.mmwrite(str(tmp_path / "a.mtx"), a)
    with pytest.raises(InputError, match="not symmetric"):
        model_from_matrices({"a": read_matrix(tmp_path / "a.mtx")}, sp.eye(5))
    with pytest.raises(InputError, match="expected \\(5, 5\\)"):
        model_from_matrices({"a": sp.eye(5), "b": sp.eye(4)}, sp.eye(5))
    scipy.io.savemat(tmp_path / "x.mat", {"K1": np.eye(2), "K2": np.eye(2)})
    with pytest.raises(InputError, match="name the matrix variable"):
        read_matrix(tmp_path / "x.mat")
    with pytest.raises(InputError, match="did you mean"):
        read_matrix(f"{tmp_path / 'x.mat'}:K3")
    with pytest.raises(InputError, match="used twice"):
        model_from_matrices({"a": sp.eye(2)}, sp.eye(2), dof_labels=[[1, 0], [1, 0]])
