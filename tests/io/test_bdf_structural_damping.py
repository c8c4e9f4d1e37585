"""Structural damping from Nastran decks: PARAM,G and the element damping GE (MAT1, MAT8, PCOMP, PELAS).

Nastran's frequency response takes the complex stiffness K (1 + i G) + i sum_e GE_e K_e; recalage
reads it as the model's structural damping D, one loss factor eta_s = G + GE_s per substructure.
Verified against a closed form (uniform GE: the modal sum with complex eigenvalues
omega_r^2 (1 + i eta)), against the same model with the loss factors given directly (same FRF and
same forced CRE to round-off), and bad values are one-line errors naming the card's file and line.
"""

from __future__ import annotations

import logging

import numpy as np
import pytest
import scipy.linalg as sla

from recalage.cre.forced import ForcedCREProblem
from recalage.errors import InputError
from recalage.fe.frf import direct_response
from recalage.io.bdf import read_bdf
from recalage.measurement import Sensors
from recalage.measurement.frf_data import FRFData
from recalage.model.damping import damping_matrices, with_loss_factors


def f8(*fields) -> str:
    return "".join(f"{str(x):<8}" for x in fields).rstrip() + "\n"


def beam_deck(tmp_path, ge1="", ge2="", bulk="", name="b.bdf"):
    """Cantilever of 10 CBARs along x (1 m), PBAR 1 (MAT1 1) on elements 1-5, PBAR 2 (MAT1 2) on 6-10."""
    s = "SOL 108\nCEND\nBEGIN BULK\n" + bulk
    for i in range(11):
        s += f8("GRID", i + 1, "", round(0.1 * i, 3), 0.0, 0.0)
    for e in range(10):
        s += f8("CBAR", e + 1, 1 if e < 5 else 2, e + 1, e + 2, 0.0, 1.0, 0.0)
    s += f8("PBAR", 1, 1, "1.-4", "1.-9", "1.-9", "2.-9") + f8("PBAR", 2, 2, "1.-4", "1.-9", "1.-9", "2.-9")
    s += f8("MAT1", 1, "7.+10", "", 0.3, 2700.0, "", "", ge1) + f8("MAT1", 2, "7.+10", "", 0.3, 2700.0, "", "", ge2)
    s += f8("SPC1", 1, 123456, 1) + "ENDDATA\n"
    p = tmp_path / name
    p.write_text(s)
    return p


def _tip_frf(model, freqs):
    lab = model.dofmap.free_labels()
    tip = int(np.flatnonzero((lab[:, 0] == 11) & (lab[:, 1] == 1))[0])  # T2 of the tip
    load = np.zeros(model.n_dof)
    load[tip] = 1.0
    C, D = damping_matrices(model)
    r = direct_response(model.stiffness(), model.mass(), load, freqs, C=C, D=D)
    return np.asarray(r.response)[tip].ravel(), tip, load


def test_uniform_ge_is_the_closed_form_complex_stiffness(tmp_path):
    """GE = 0.04 on both materials: H(w) = [(1 + 0.04 i) K - w^2 M]^-1 = sum_r phi_r phi_r^T / ((1 + 0.04 i)
    - w^2 mu_r) over every mode of M phi = mu K phi (K-normalised; mu_r = 1 / w_r^2, 0 for the massless
    rotations of the lumped mass)."""
    m = read_bdf(beam_deck(tmp_path, 0.04, 0.04)).model
    assert sorted(p.name for p in m.parameters if p.name.startswith("eta")) == ["eta_PBAR 1", "eta_PBAR 2"]
    freqs = np.array([3.0, 17.0, 55.0, 140.0, 420.0])
    h, tip, load = _tip_frf(m, freqs)
    K, M = m.stiffness().toarray(), m.mass().toarray()
    mu, phi = sla.eigh(M, K)  # phi^T K phi = I, every mode
    w = 2 * np.pi * freqs
    closed = np.array([np.sum(phi[tip] * (phi.T @ load) / ((1 + 0.04j) - x * x * mu)) for x in w])
    np.testing.assert_allclose(h, closed, rtol=1e-8)
    assert np.all(np.abs(closed.imag) > 1e-3 * np.abs(closed))  # the damping is really there


def test_param_g_and_ge_add_per_substructure_and_equal_loss_factors_given_directly(tmp_path):
    """PARAM G 0.01 + GE 0.02 / 0.05 = eta 0.03 / 0.06: the same D, FRF and forced CRE as with_loss_factors."""
    r = read_bdf(beam_deck(tmp_path, 0.02, 0.05, f8("PARAM", "G", 0.01)))
    m = r.model
    assert r.conventions["loss_factors"] == pytest.approx({"PBAR 1": 0.03, "PBAR 2": 0.06})
    bare = read_bdf(beam_deck(tmp_path, name="bare.bdf")).model
    assert not bare.d_pieces and not any(p.name.startswith("eta") for p in bare.parameters)
    direct = with_loss_factors(bare, {"PBAR 1": 0.03, "PBAR 2": 0.06})
    freqs = np.linspace(2.0, 400.0, 41)
    h, tip, _ = _tip_frf(m, freqs)
    h0, _, _ = _tip_frf(direct, freqs)
    np.testing.assert_allclose(h, h0, rtol=1e-12, atol=1e-12 * np.abs(h0).max())
    # the forced CRE sees the same hysteretic damping: same xi and same gradient (eta included)
    lab = m.dofmap.free_labels()
    nodes = [3, 5, 7, 9, 11]
    sensors = Sensors(np.array([f"{n}:T2" for n in nodes]), np.array(nodes), np.tile([0.0, 1.0, 0.0], (5, 1)))
    exc = Sensors(np.array(["F11"]), np.array([11]), np.array([[0.0, 1.0, 0.0]]))
    lines = np.array([20.0, 60.0, 150.0])
    truth = with_loss_factors(bare, {"PBAR 1": 0.03, "PBAR 2": 0.09})  # the data: another eta_2, stiffer E
    Pi, F = sensors.observation(truth.dofmap), exc.observation(truth.dofmap).T
    C, D = damping_matrices(truth)
    frf = direct_response(1.05 * truth.stiffness(), truth.mass(), F, lines, D=1.05 * D, observe=Pi)
    data = FRFData(lines, np.asarray(frf.response), sensors, exc)
    a, b = ForcedCREProblem(m, data).cost(), ForcedCREProblem(direct, data).cost()
    assert a.xi_T > 1e-3
    np.testing.assert_allclose(a.J, b.J, rtol=1e-10)
    order = [direct.parameter_names.index(n) for n in m.parameter_names]
    np.testing.assert_allclose(a.gradient, np.asarray(b.gradient)[order], rtol=1e-8,
                               atol=1e-10 * np.abs(b.gradient).max())
    assert lab.shape[0] == m.n_dof


def test_dampers_fixed_keeps_the_deck_values_without_parameters_and_none_leaves_them_out(tmp_path):
    p = beam_deck(tmp_path, 0.02, 0.05, f8("PARAM", "G", 0.01))
    fixed = read_bdf(p, dampers="fixed").model
    assert not any(n.startswith("eta") for n in fixed.parameter_names)
    _, D = damping_matrices(fixed)
    _, D0 = damping_matrices(read_bdf(p).model)
    assert abs(D - D0).max() <= 1e-12 * abs(D0).max()
    # D follows the stiffness parameters: K_PBAR 2 x 2 doubles its part of D
    _, D2 = damping_matrices(fixed, {"K_PBAR 2": 2.0})
    _, D2f = damping_matrices(read_bdf(p).model, {"K_PBAR 2": 2.0})
    assert abs(D2 - D2f).max() <= 1e-12 * abs(D2f).max() and abs(D2 - D).max() > 0.1 * abs(D).max()
    none = read_bdf(p, dampers="none").model
    assert not none.d_pieces


def test_no_damping_in_the_deck_changes_nothing_and_w3_w4_are_reported_as_not_applied(tmp_path, caplog):
    r0 = read_bdf(beam_deck(tmp_path, name="a.bdf"))
    assert not r0.model.d_pieces and r0.conventions["loss_factors"] == {}
    with caplog.at_level(logging.INFO, logger="recalage"):
        r = read_bdf(beam_deck(tmp_path, 0.02, "", f8("PARAM", "W3", 100.0) + f8("PARAM", "W4", 0.0)))
    assert r.conventions["loss_factors"] == pytest.approx({"PBAR 1": 0.02, "PBAR 2": 0.0})
    assert "PARAM W3 = 100" in caplog.text and "transient response only" in caplog.text
    assert "PARAM W3 does not affect" not in caplog.text


@pytest.mark.parametrize("ge, match", [
    ("-0.01", r"b\.bdf, line \d+: MAT1 1: GE = -0.01 must be a finite number >= 0"),
    ("nan", r"b\.bdf, line \d+: MAT1 1: GE = nan must be a finite number"),
    ("abc", r"b\.bdf, line \d+: MAT1: ge = 'ABC' .* must be a float"),
    ("1.+300", r"b\.bdf, line \d+: MAT1 1: GE = 1e\+300 is not a structural damping coefficient \(expected 0 <= GE < 10"),
])
def test_bad_ge_values_name_the_card_file_and_line(tmp_path, ge, match):
    with pytest.raises(InputError, match=match) as exc:
        read_bdf(beam_deck(tmp_path, ge))
    assert "\n" not in str(exc.value) and len(str(exc.value)) < 200 + len(str(tmp_path))


@pytest.mark.parametrize("g, match", [
    ("-1.", r"b\.bdf, line 4: PARAM G = -1 must be a finite number >= 0"),
    ("nan", r"b\.bdf, line 4: PARAM G = nan must be a finite number"),
    ("x", r"b\.bdf, line 4: PARAM: value = 'X'"),
    ("12.", r"b\.bdf, line 4: PARAM G = 12 is not a structural damping coefficient"),
])
def test_bad_param_g_names_the_line(tmp_path, g, match):
    with pytest.raises(InputError, match=match):
        read_bdf(beam_deck(tmp_path, 0.02, "", f8("PARAM", "G", g)))


def test_a_substructure_mixing_ge_values_is_an_error_naming_two_elements(tmp_path):
    p = beam_deck(tmp_path, 0.02, 0.05)
    with pytest.raises(InputError, match=r"substructure 'all' mixes structural damping GE = 0.02 \(element 1, "
                                         r"MAT1 1\) and GE = 0.05 \(element 6, MAT1 2\)"):
        read_bdf(p, substructures={"all": list(range(1, 11))})


def test_shell_materials_with_different_ge_are_refused_and_pcomp_ge_is_read(tmp_path):
    def shell(prop, mats):
        s = "SOL 108\nCEND\nBEGIN BULK\n"
        for k, (x, y) in enumerate([(0, 0), (1, 0), (1, 1), (0, 1)]):
            s += f8("GRID", k + 1, "", float(x), float(y), 0.0)
        s += f8("CQUAD4", 1, 1, 1, 2, 3, 4) + prop + mats + f8("SPC1", 1, 123456, 1, 2) + "ENDDATA\n"
        p = tmp_path / "s.bdf"
        p.write_text(s)
        return p
    mats = f8("MAT1", 1, "7.+10", "", 0.3, 2700.0, "", "", 0.02) + f8("MAT1", 2, "7.+10", "", 0.3, 2700.0, "", "", 0.03)
    with pytest.raises(InputError, match=r"PSHELL 1: its materials have different GE \(MAT1 1: 0.02, MAT1 2: 0.03\)"):
        read_bdf(shell(f8("PSHELL", 1, 1, 0.002, 2, "", 1), mats))
    r = read_bdf(shell(f8("PSHELL", 1, 1, 0.002, 1, "", 1), mats))
    assert r.conventions["loss_factors"] == pytest.approx({"PSHELL 1": 0.02})
    pcomp = f8("PCOMP", 1, "", "", "", "", "", 0.07) + f8("", 1, 0.001, 0.0, "YES", 1, 0.001, 90.0, "YES")
    r = read_bdf(shell(pcomp, mats))
    assert r.conventions["loss_factors"] == pytest.approx({"PCOMP 1": 0.07})  # the laminate's GE, not the plies'


def _frf_study(tmp_path, damping=""):
    from recalage.io.frf_files import write_frf_npz

    deck = beam_deck(tmp_path, 0.02, 0.05, f8("PARAM", "G", 0.01))
    m = read_bdf(deck).model
    nodes = [5, 8, 11]
    sensors = Sensors(np.array([f"{n}:T2" for n in nodes]), np.array(nodes), np.tile([0.0, 1.0, 0.0], (3, 1)))
    exc = Sensors(np.array(["F11"]), np.array([11]), np.array([[0.0, 1.0, 0.0]]))
    lines = np.array([20.0, 60.0, 150.0])
    C, D = damping_matrices(m)
    frf = direct_response(m.stiffness(), m.mass(), exc.observation(m.dofmap).T, lines, D=D,
                          observe=sensors.observation(m.dofmap))
    write_frf_npz(tmp_path / "frf.npz", FRFData(lines, np.asarray(frf.response), sensors, exc))
    p = tmp_path / "study.toml"
    p.write_text(f'[model]\nsource = "bdf"\npath = "{deck.name}"\n\n[test]\nsource = "npz"\npath = "frf.npz"\n\n'
                 f'[frequencies]\nselect = "all"\n{damping}')
    return p


def test_a_frf_study_on_a_deck_with_ge_gets_the_loss_factors_and_a_clear_error_for_a_second_one(tmp_path):
    from recalage.study import load_study

    st = load_study(_frf_study(tmp_path))
    eta = {p.name: p.value for p in st.model.parameters if p.name.startswith("eta")}
    assert eta == pytest.approx({"eta_PBAR 1": 0.03, "eta_PBAR 2": 0.06})
    res = ForcedCREProblem(st.model, st.data).evaluate(element_maps=False)
    assert res.xi_T < 1e-5  # the data were made with the deck's damping: the model matches them
    with pytest.raises(InputError, match=r"study\.toml: damping\.loss_factor: the model has structural damping "
                                         r"already \(the deck's PARAM G / GE"):
        load_study(_frf_study(tmp_path, "\n[damping]\nloss_factor = 0.02\n"))
    st = load_study(_frf_study(tmp_path, "\n[damping]\nloss_factor_bounds = [0.0, 0.2]\n"))
    assert {p.upper for p in st.model.parameters if p.name.startswith("eta")} == {0.2}
    with pytest.raises(InputError, match=r"loss_factor_bounds \[0, 0.05\] exclude the deck's value of eta_PBAR 2"):
        load_study(_frf_study(tmp_path, "\n[damping]\nloss_factor_bounds = [0.0, 0.05]\n"))


def _one_material_deck(tmp_path, bulk=""):
    """The cantilever with both PBARs on MAT1 1 (GE 0.02): a shared material."""
    text = beam_deck(tmp_path, 0.02, 0.05, bulk).read_text().replace(
        f8("PBAR", 2, 2, "1.-4", "1.-9", "1.-9", "2.-9"), f8("PBAR", 2, 1, "1.-4", "1.-9", "1.-9", "2.-9"))
    p = tmp_path / "one.bdf"
    p.write_text(text)
    return p


@pytest.mark.parametrize("values", [{"eta_PBAR 2": 0.1}, {"eta_PBAR 2": 0.1, "K_PBAR 2": 1.2, "eta_PBAR 1": 0.01}])
def test_updated_loss_factors_are_written_back_as_ge_and_read_again(tmp_path, values):
    """The whole updated deck read again gives the new loss factors (GE = eta - G), a shared material copied."""
    from recalage.io.bdf_write import write_bdf_patch, write_bdf_updated

    r = read_bdf(_one_material_deck(tmp_path, f8("PARAM", "G", 0.01)))
    assert r.conventions["loss_factors"] == pytest.approx({"PBAR 1": 0.03, "PBAR 2": 0.03})
    out = write_bdf_updated(tmp_path / "updated.bdf", r, values)
    again = read_bdf(out)
    want = {"PBAR 1": values.get("eta_PBAR 1", 0.03), "PBAR 2": values["eta_PBAR 2"]}
    assert again.conventions["loss_factors"] == pytest.approx(want, rel=1e-9)
    _, D = damping_matrices(again.model)
    _, D0 = damping_matrices(r.model, values)
    assert abs(D - D0).max() <= 1e-9 * abs(D0).max()  # the updated deck's damping = the model's at the values
    patch = write_bdf_patch(tmp_path / "patch.bdf", r, values).read_text()
    assert "substructure PBAR 2: loss factor 0.03 -> 0.1" in patch


def test_a_loss_factor_below_param_g_cannot_be_written(tmp_path):
    from recalage.io.bdf_write import write_bdf_patch

    r = read_bdf(beam_deck(tmp_path, 0.02, 0.05, f8("PARAM", "G", 0.01)))
    with pytest.raises(InputError, match=r"substructure 'PBAR 1': loss factor 0.005 is below PARAM G = 0.01"):
        write_bdf_patch(tmp_path / "p.bdf", r, {"eta_PBAR 1": 0.005})


def test_spring_ge_celas2_and_pelas_and_its_write_back(tmp_path):
    """GE on springs: CELAS2 (field 8) and PELAS (field 4); D = GE K of the springs, written back to the cards."""
    from recalage.io.bdf_write import write_bdf_updated

    s = "SOL 108\nCEND\nBEGIN BULK\n" + f8("GRID", 1, "", 0.0, 0.0, 0.0, "", 23456) + f8("GRID", 2, "", 1.0, 0.0, 0.0,
                                                                                       "", 23456)
    s += f8("CONM2", 101, 1, "", 1.0) + f8("CONM2", 102, 2, "", 1.0)
    s += f8("CELAS2", 201, 1000.0, 1, 1, "", "", 0.05) + f8("CELAS1", 202, 7, 1, 1, 2, 1) + f8("PELAS", 7, 500.0, 0.02)
    s += "ENDDATA\n"
    p = tmp_path / "springs.bdf"
    p.write_text(s)
    r = read_bdf(p)
    assert r.conventions["loss_factors"] == pytest.approx({"CELAS2": 0.05, "PELAS 7": 0.02})
    m = r.model
    _, D = damping_matrices(m)
    K = m.stiffness()
    # D = 0.05 K_CELAS2 + 0.02 K_PELAS: ground spring on grid 1, T1 (1000) and the spring between 1 and 2 (500)
    lab = m.dofmap.free_labels()
    a = int(np.flatnonzero((lab[:, 0] == 1) & (lab[:, 1] == 0))[0])
    b = int(np.flatnonzero((lab[:, 0] == 2) & (lab[:, 1] == 0))[0])
    assert K[a, a] == pytest.approx(1500.0) and D[a, a] == pytest.approx(0.05 * 1000 + 0.02 * 500)
    assert D[a, b] == pytest.approx(-0.02 * 500) and D[b, b] == pytest.approx(0.02 * 500)
    again = read_bdf(write_bdf_updated(tmp_path / "u.bdf", r, {"eta_CELAS2": 0.08, "eta_PELAS 7": 0.01}))
    assert again.conventions["loss_factors"] == pytest.approx({"CELAS2": 0.08, "PELAS 7": 0.01})


def test_conrod_material_ge_is_read_and_written_back_on_a_copy_of_a_shared_material(tmp_path):
    from recalage.io.bdf_write import write_bdf_updated

    s = "SOL 108\nCEND\nBEGIN BULK\n"
    for i in range(4):
        s += f8("GRID", i + 1, "", float(i), 0.0, 0.0, "", 23456)
    s += f8("CONROD", 11, 1, 2, 1, "1.-4", "1.-8") + f8("CONROD", 12, 2, 3, 1, "1.-4", "1.-8")
    s += f8("CONROD", 13, 3, 4, 1, "1.-4", "1.-8")
    s += f8("MAT1", 1, "7.+10", "", 0.3, 2700.0, "", "", 0.03) + f8("SPC1", 1, 1, 1) + "ENDDATA\n"
    p = tmp_path / "rods.bdf"
    p.write_text(s)
    r = read_bdf(p, substructures={"a": [11, 12], "b": [13]})
    assert r.conventions["loss_factors"] == pytest.approx({"a": 0.03, "b": 0.03})
    again = read_bdf(write_bdf_updated(tmp_path / "u.bdf", r, {"eta_b": 0.07}), substructures={"a": [11, 12], "b": [13]})
    assert again.conventions["loss_factors"] == pytest.approx({"a": 0.03, "b": 0.07})  # MAT1 1 kept for a, a copy for b
