"""Updated parameters written back as Nastran cards, read again by pyNastran and by recalage."""

from __future__ import annotations

import numpy as np
import pytest
from pyNastran.bdf.bdf import BDF

from io_helpers import DATA, write_deck
from recalage.errors import InputError
from recalage.fe import modes
from recalage.io.bdf import read_bdf
from recalage.io.bdf_write import substructure_factors, write_bdf_patch, write_bdf_updated
from recalage.model import ParameterSpec

DECK = DATA / "nastran" / "beam_modes" / "beam_modes.dat"


def _f(model, values=None, n=6):
    return modes(model.stiffness(values), model.mass(values), n).frequencies_hz


def _read_punch(path):
    b = BDF(debug=None)
    b.read_bdf(str(path), punch=True, xref=False)
    return b


def test_patch_cards_carry_the_factors_and_reread_in_pynastran(tmp_path):
    r = read_bdf(DECK)
    values = {"K_PBARL 1": 1.1, "M_CONM2": 0.8}
    p = write_bdf_patch(tmp_path / "patch.bdf", r, values)
    orig = BDF(debug=None)
    orig.read_bdf(str(DECK), xref=False)
    patch = _read_punch(p)
    # MAT1 2 is shared by PBARL 1, PROD 2 and PBEAML 3: a new material for PBARL 1 only
    (new_mid,) = [m for m in patch.materials if m not in orig.materials]
    assert patch.properties[1].mid == new_mid
    assert patch.materials[new_mid].e == pytest.approx(1.1 * orig.materials[2].e)
    assert patch.materials[new_mid].g == pytest.approx(1.1 * orig.materials[2].g)
    assert patch.materials[new_mid].rho == pytest.approx(orig.materials[2].rho)
    assert patch.masses[21].mass == pytest.approx(0.8 * orig.masses[21].mass)
    assert patch.masses[21].I[0] == pytest.approx(0.8 * orig.masses[21].I[0])
    assert 3 not in patch.properties  # PBEAML 3 is unchanged


def test_updated_deck_reproduces_the_updated_model(tmp_path):
    r = read_bdf(DECK)
    values = {"K_PBARL 1": 1.1, "M_PBEAML 3": 1.3, "M_CONM2": 0.8}
    p = write_bdf_updated(tmp_path / "updated.bdf", r, values)
    r2 = read_bdf(p)
    np.testing.assert_allclose(_f(r2.model), _f(r.model, values), rtol=1e-7)


def test_element_set_substructure_clones_the_property(tmp_path):
    lines = ["MAT1,1,2.1+11,,0.3,7800.", "PBAR,1,1,1.-4,1.-9,2.-9,3.-9"]
    lines += [f"GRID,{i + 1},,{0.1 * i:.4f},0.,0." for i in range(11)]
    lines += [f"CBAR,{i + 1},1,{i + 1},{i + 2},0.,0.,1." for i in range(10)]
    lines += ["SPC1,1,123456,1", "PELAS,9,1000.", "CELAS1,50,9,11,2", "CELAS2,51,500.,11,3"]
    deck = write_deck(tmp_path, lines)
    r = read_bdf(deck, substructures={"root": [1, 2], "springs": [50, 51]})
    values = {"K_root": 0.7, "K_springs": 2.0}
    r2 = read_bdf(write_bdf_updated(tmp_path / "u.bdf", r, values))
    np.testing.assert_allclose(_f(r2.model), _f(r.model, values), rtol=1e-7)
    patch = _read_punch(write_bdf_patch(tmp_path / "p.bdf", r, values))
    assert patch.elements[1].pid == patch.elements[2].pid != 1  # a new PBAR for elements 1-2
    assert patch.elements[51].k == pytest.approx(1000.0)
    assert patch.properties[9].k == pytest.approx(2000.0)


def test_a_parameter_on_some_pieces_only_has_no_card(tmp_path):
    r = read_bdf(DECK, parameters=[ParameterSpec("bend", "PBARL 1", "stiffness_factor", pieces=("bending",))])
    assert substructure_factors(r, {"bend": 1.0})["PBARL 1"] == (1.0, 1.0)
    with pytest.raises(InputError, match="scale its stiffness pieces differently"):
        write_bdf_patch(tmp_path / "p.bdf", r, {"bend": 1.2})
    assert not (tmp_path / "p.bdf").exists()
