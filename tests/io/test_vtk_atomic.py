"""ParaView output and atomic writes."""

from __future__ import annotations

import meshio
import numpy as np
import pytest

from io_helpers import write_deck
from recalage.errors import InputError
from recalage.fe import modes
from recalage.io.atomic import atomic_open, write_text
from recalage.io.bdf import read_bdf
from recalage.io.vtk import write_vtu
from recalage.model.from_matrices import model_from_matrices


def test_vtu_holds_cells_error_map_and_basic_axis_shapes(tmp_path):
    lines = ["CORD2C,5,,0.,0.,0.,0.,0.,1.,+C", "+C,1.,0.,0.", "MAT1,1,2.1+11,,0.3,7800.", "PBAR,1,1,1.-4,1.-9,2.-9,3.-9",
             "PSHELL,2,1,0.01,1,,1", "GRID,1,,0.,0.,0.", "GRID,2,,1.,0.,0.,5", "GRID,3,,1.,1.,0.", "GRID,4,,0.,1.,0.",
             "CBAR,1,2,1,2,0.,0.,1.,BGG", "CQUAD4,2,2,1,2,3,4", "CONM2,3,3,,1.", "SPC1,1,123456,1,4"]
    lines[9] = "CBAR,1,1,1,2,0.,0.,1.,BGG"
    r = read_bdf(write_deck(tmp_path, lines))
    md = modes(r.model.stiffness(), r.model.mass(), 2)
    err = np.array([0.1, 0.7, 0.2])
    p = write_vtu(tmp_path / "out.vtu", r, element_values={"cre": err}, mode_shapes=md.shapes)
    m = meshio.read(p)
    types = {c.type: c.data for c in m.cells}
    assert set(types) == {"vertex", "line", "quad"}
    by_type = dict(zip([c.type for c in m.cells], m.cell_data["cre"]))
    ids = dict(zip([c.type for c in m.cells], m.cell_data["element_id"]))
    row = {int(e): i for i, e in enumerate(r.model.elements.ids)}
    for t in by_type:
        np.testing.assert_allclose(by_type[t], err[[row[int(e)] for e in ids[t]]])
    # grid 2 has cylindrical CD at azimuth 0: basic axes equal the CD axes there; the field round-trips
    nod = r.to_basic(r.model.dofmap.nodal(md.shapes[:, 0]))
    np.testing.assert_allclose(m.point_data["mode_1_T"], nod[:, :3], atol=1e-12)


def test_matrix_model_is_written_as_vertices(tmp_path):
    import scipy.sparse as sp

    mm = model_from_matrices({"a": sp.eye(3) * 2.0}, sp.eye(3))
    p = write_vtu(tmp_path / "m.vtu", mm, fields={"U": np.array([1.0, 2.0, 3.0]) * (1 + 2j)})
    m = meshio.read(p)
    assert m.cells[0].type == "vertex" and len(m.cells[0].data) == 3
    np.testing.assert_allclose(m.point_data["U_im_T"][:, 0], [2, 4, 6])
    with pytest.raises(InputError, match="rows"):
        write_vtu(tmp_path / "bad.vtu", mm, fields={"U": np.ones(4)})


def test_atomic_write_leaves_the_old_file_on_failure(tmp_path):
    p = write_text(tmp_path / "a.txt", "old")
    with pytest.raises(RuntimeError):
        with atomic_open(p) as f:
            f.write("new")
            raise RuntimeError("interrupted")
    assert p.read_text() == "old"
    assert [x.name for x in tmp_path.iterdir()] == ["a.txt"]
    write_text(p, "new")
    assert p.read_text() == "new"
