"""Viscous dampers from Nastran decks (CDAMP1/PDAMP, CDAMP2, CBUSH B, CVISC/PVISC) as the model's C."""

from __future__ import annotations

import numpy as np
import pytest

from recalage.errors import InputError
from recalage.fe.frf import direct_response
from recalage.io.bdf import read_bdf
from recalage.model.damping import damping_matrices

HEAD = "SOL 108\nCEND\nBEGIN BULK\n"


def f8(*fields) -> str:
    """One small-field card line."""
    return "".join(f"{str(x):<8}" for x in fields).rstrip() + "\n"


def deck(tmp_path, body: str, name="d.bdf"):
    p = tmp_path / name
    p.write_text(HEAD + body + "ENDDATA\n")
    return p


def _free(model, node, comp):
    lab = model.dofmap.free_labels()
    return int(np.nonzero((lab[:, 0] == node) & (lab[:, 1] == comp))[0][0])


def two_masses(extra: str) -> str:
    """Grids 1, 2 on the x axis, 1 kg each, springs to ground on T1..T3, rotations fixed."""
    out = f8("GRID", 1, "", 0.0, 0.0, 0.0, "", 456) + f8("GRID", 2, "", 1.0, 0.0, 0.0, "", 456)
    out += f8("CONM2", 101, 1, "", 1.0) + f8("CONM2", 102, 2, "", 1.0)
    eid = 201
    for g in (1, 2):
        for c in (1, 2, 3):
            out += f8("CELAS2", eid, 1000.0, g, c)
            eid += 1
    return out + extra


def test_cdamp1_between_two_nodes_gives_the_closed_form_entries(tmp_path):
    # B = 3.5 N s/m between T2 of grid 1 and T2 of grid 2: C = B [[1, -1], [-1, 1]] on those DOFs
    p = deck(tmp_path, two_masses(f8("CDAMP1", 10, 5, 1, 2, 2, 2) + f8("PDAMP", 5, 3.5)))
    r = read_bdf(p)
    m = r.model
    assert "PDAMP 5" in m.substructures and "c_PDAMP 5" in m.parameter_names
    C, D = damping_matrices(m)
    assert D is None
    a, b = _free(m, 1, 1), _free(m, 2, 1)
    Cd = C.toarray()
    assert Cd[a, a] == pytest.approx(3.5) and Cd[b, b] == pytest.approx(3.5)
    assert Cd[a, b] == pytest.approx(-3.5) and Cd[b, a] == pytest.approx(-3.5)
    assert np.count_nonzero(Cd) == 4
    # the factor parameter scales it (bounded, correctable)
    k = m.parameter_index(["c_PDAMP 5"])[0]
    assert (m.parameters[k].lower, m.parameters[k].upper) == (0.1, 10.0)
    C2, _ = damping_matrices(m, {"c_PDAMP 5": 2.0})
    assert abs(C2 - 2 * C).max() < 1e-12
    # its dissipation per element is readable (the damper is an element of the table)
    assert 10 in m.elements.ids
    x = np.zeros(m.n_dof)
    x[a] = 1.0
    e = m.element_energies(x, m.theta().coefficients["C"], "C")
    assert e[list(m.elements.ids).index(10)] == pytest.approx(3.5)
    assert r.conventions["dampers"] == 1


def test_sdof_with_a_cdamp2_has_the_closed_form_frf(tmp_path):
    # m = 2 kg, k = 8e4 N/m, b = 16 N s/m to ground on T1: H = 1 / (k - w^2 m + i w b)
    m_, k_, b_ = 2.0, 8.0e4, 16.0
    body = f8("GRID", 1, "", 0.0, 0.0, 0.0, "", 23456) + f8("CONM2", 1, 1, "", m_)
    body += f8("CELAS2", 2, k_, 1, 1) + f8("CDAMP2", 3, b_, 1, 1)
    r = read_bdf(deck(tmp_path, body))
    model = r.model
    assert model.n_dof == 1
    C, _ = damping_matrices(model)
    assert C.toarray()[0, 0] == pytest.approx(b_) and C.shape == (1, 1)
    wn = np.sqrt(k_ / m_)
    f = np.linspace(0.5, 2.0, 301) * wn / (2 * np.pi)
    res = direct_response(model.stiffness(), model.mass(), np.ones((1, 1)), f, C=C)
    w = 2 * np.pi * f
    exact = 1 / (k_ - w**2 * m_ + 1j * w * b_)
    assert np.allclose(res.response[0, 0], exact, rtol=1e-10)
    # the peak: |H|max = 1 / (b w_d) at w = wn sqrt(1 - 2 zeta^2)
    zeta = b_ / (2 * np.sqrt(k_ * m_))
    ff = np.linspace(0.98, 1.02, 4001) * wn / (2 * np.pi)
    h = np.abs(direct_response(model.stiffness(), model.mass(), np.ones((1, 1)), ff, C=C).response[0, 0])
    w_peak = 2 * np.pi * ff[np.argmax(h)]
    assert w_peak == pytest.approx(wn * np.sqrt(1 - 2 * zeta**2), rel=2e-5)
    assert h.max() == pytest.approx(1 / (2 * zeta * np.sqrt(1 - zeta**2) * k_), rel=1e-6)


def test_cvisc_acts_along_its_axis_and_about_it(tmp_path):
    # an oblique rod from (0,0,0) to (1,1,0): CE on the translations along n = (1,1,0)/sqrt(2)
    body = f8("GRID", 1, "", 0.0, 0.0, 0.0) + f8("GRID", 2, "", 1.0, 1.0, 0.0)
    body += f8("CONM2", 101, 1, "", 1.0, "", "", "", "") + f8("CONM2", 102, 2, "", 1.0)
    eid = 201
    for g in (1, 2):
        for c in range(1, 7):
            body += f8("CELAS2", eid, 1000.0, g, c)
            eid += 1
    body += f8("CVISC", 12, 6, 1, 2) + f8("PVISC", 6, 4.0, 2.0)
    m = read_bdf(deck(tmp_path, body)).model
    C = damping_matrices(m)[0].toarray()
    n = np.array([1.0, 1.0, 0.0]) / np.sqrt(2)
    t1 = [_free(m, 1, c) for c in range(3)]
    t2 = [_free(m, 2, c) for c in range(3)]
    r1 = [_free(m, 1, c) for c in range(3, 6)]
    r2 = [_free(m, 2, c) for c in range(3, 6)]
    assert np.allclose(C[np.ix_(t1, t1)], 4.0 * np.outer(n, n))
    assert np.allclose(C[np.ix_(t1, t2)], -4.0 * np.outer(n, n))
    assert np.allclose(C[np.ix_(r2, r2)], 2.0 * np.outer(n, n))
    assert np.allclose(C[np.ix_(r1, r2)], -2.0 * np.outer(n, n))
    # a rigid translation normal to the axis dissipates nothing
    v = np.zeros(m.n_dof)
    v[t1] = v[t2] = [1.0, -1.0, 0.0]
    assert v @ C @ v == pytest.approx(0.0, abs=1e-12)


def test_cbush_b_is_damping_of_the_same_substructure_as_its_stiffness(tmp_path):
    body = two_masses(f8("CBUSH", 13, 8, 1, 2, "", "", "", "", 0)
                      + f8("PBUSH", 8, "K", 100.0, 200.0, 300.0, "", "", "")
                      + f8("", "", "B", 0.5, 0.7, 0.9, "", "", ""))
    m = read_bdf(deck(tmp_path, body)).model
    assert "PBUSH 8" in m.substructures
    assert {"K_PBUSH 8", "c_PBUSH 8"} <= set(m.parameter_names)
    C = damping_matrices(m)[0].toarray()
    for c, b in zip(range(3), (0.5, 0.7, 0.9)):
        i, j = _free(m, 1, c), _free(m, 2, c)
        assert C[i, i] == pytest.approx(b) and C[i, j] == pytest.approx(-b)
    # the stiffness is unchanged by the B fields
    K = m.stiffness().toarray()
    i, j = _free(m, 1, 1), _free(m, 2, 1)
    assert K[i, j] == pytest.approx(-200.0)


def test_damper_options_and_an_undamped_deck(tmp_path):
    body = two_masses(f8("CDAMP2", 11, 7.0, 2, 3))
    p = deck(tmp_path, body)
    fixed = read_bdf(p, dampers="fixed").model
    assert "c_CDAMP2" not in fixed.parameter_names and fixed.c_pieces
    assert damping_matrices(fixed)[0].toarray()[_free(fixed, 2, 2), _free(fixed, 2, 2)] == pytest.approx(7.0)
    none = read_bdf(p, dampers="none").model
    assert not none.c_pieces and "CDAMP2" not in none.substructures
    # the modes do not depend on the dampers
    assert abs(read_bdf(p).model.stiffness() - none.stiffness()).max() == 0
    with pytest.raises(InputError, match="dampers must be"):
        read_bdf(p, dampers="yes")
    plain = read_bdf(deck(tmp_path, two_masses(""), "plain.bdf")).model
    assert not plain.c_pieces and not plain.damped


def test_bad_damper_cards_are_one_line_errors(tmp_path):
    with pytest.raises(InputError, match=r"CDAMP2 11: negative damping") as e:
        read_bdf(deck(tmp_path, two_masses(f8("CDAMP2", 11, -7.0, 2, 3))))
    assert "d.bdf" in str(e.value) and "\n" not in str(e.value)
    with pytest.raises(InputError, match=r"CDAMP1 10: property 5 is not a PDAMP"):
        read_bdf(deck(tmp_path, two_masses(f8("CDAMP1", 10, 5, 1, 2, 2, 2) + f8("PELAS", 5, 3.5)), "b.bdf"))
    # a damper on a DOF without stiffness or mass (rotation R1 of grid 1 is fixed by PS only
    # in two_masses; give it a free grid with nothing on it)
    body = two_masses(f8("GRID", 3, "", 2.0, 0.0, 0.0) + f8("CDAMP2", 11, 7.0, 3, 1))
    with pytest.raises(InputError, match=r"CDAMP2 11: grid 3 component 1 carries no stiffness or mass"):
        read_bdf(deck(tmp_path, body, "c.bdf"))


def test_a_damper_to_a_constrained_end_keeps_its_free_end(tmp_path):
    # CDAMP1 between grid 1 T2 and grid 2 T2, grid 2 clamped by SPC: C = B on grid 1 T2 only
    body = two_masses(f8("CDAMP1", 10, 5, 1, 2, 2, 2) + f8("PDAMP", 5, 3.5) + f8("SPC", 1, 2, 123))
    m = read_bdf(deck(tmp_path, body)).model
    C = damping_matrices(m)[0].toarray()
    a = _free(m, 1, 1)
    assert C[a, a] == pytest.approx(3.5) and np.count_nonzero(C) == 1


def test_corrected_damping_factors_are_written_back_to_the_cards(tmp_path):
    from recalage.io.bdf_write import write_bdf_patch, write_bdf_updated

    extra = (f8("CDAMP1", 10, 5, 1, 2, 2, 2) + f8("CDAMP1", 14, 5, 1, 3, 2, 3) + f8("PDAMP", 5, 3.5)
             + f8("CDAMP2", 11, 7.0, 2, 3) + f8("CVISC", 12, 6, 1, 2) + f8("PVISC", 6, 4.0, 2.0)
             + f8("CBUSH", 13, 8, 1, 2, "", "", "", "", 0) + f8("PBUSH", 8, "K", 100.0, 200.0, 300.0)
             + f8("", "", "B", 0.5, 0.7, 0.9))
    p = deck(tmp_path, two_masses(extra).replace(f8("GRID", 2, "", 1.0, 0.0, 0.0, "", 456),
                                                 f8("GRID", 2, "", 1.0, 0.0, 0.0)))
    # element 14 in a set of its own: PDAMP 5 is shared by two substructures, so it is cloned
    r = read_bdf(p, substructures={"extra": [14]})
    m = r.model
    new = {"c_PDAMP 5": 1.5, "c_CDAMP2": 0.5, "c_PVISC 6": 2.0, "c_PBUSH 8": 3.0, "c_extra": 1.0}
    C_expected = damping_matrices(m, new)[0]
    out = write_bdf_updated(tmp_path / "updated.bdf", r, new)
    back = read_bdf(out, substructures={"extra": [14]}).model
    assert abs(damping_matrices(back)[0] - C_expected).max() < 1e-9 * abs(C_expected).max()
    text = write_bdf_patch(tmp_path / "patch.bdf", r, new).read_text()
    assert "substructure PVISC 6: viscous damping x 2" in text
    assert "PDAMP" in text and "PVISC" in text and "CDAMP2" in text and "PBUSH" in text
