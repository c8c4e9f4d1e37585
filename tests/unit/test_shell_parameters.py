"""Shell section parameters mapped onto the affine pieces (recalage.model.shell_parameters)."""

import numpy as np
import pytest

from recalage.errors import InputError
from recalage.fe import shell_meshes as sm
from recalage.fe.frame3d import frame3d
from recalage.fe.materials import OrthotropicMaterial, Ply, isotropic_section, laminate_section, orthotropic_section
from recalage.model import ModelBuilder, ParameterSpec
from recalage.model.shell_parameters import (OrthotropicParameterSpec, isotropic_parameters,
                                             orthotropic_parameters)

P = dict(E1=140e9, E2=10e9, nu12=0.3, G12=5e9, G1z=5e9, G2z=3e9, rho=1600.0, t=0.01, angle=30.0)
MESH = sm.plate(1.0, 0.8, 3, 2)


def _model(section, specs, *, triangles=None, beam=False, split="entries"):
    b = ModelBuilder()
    b.add_nodes(MESH.node_ids, MESH.coords)
    b.add_block(sm.mesh_block(MESH, section, "skin", triangles=triangles, split=split))
    if beam:  # a stiffener along the free edge, in another substructure
        edge = MESH.nodes_where(i=-1)
        conn = np.column_stack([edge[:-1], edge[1:]])
        b.add_block(frame3d(np.arange(len(conn)) + 1, conn, b.coordinates(conn), [1.0, 0, 0], E=70e9, G=26e9,
                            A=1e-4, Iy=1e-9, Iz=1e-9, J=2e-9, rho=2700, group="stiffener"))
    b.fix(MESH.nodes_where(i=0))
    return b.build(specs)


def _fd_check(model, index):
    v = model.values
    h = 1e-6 * abs(v[index])
    vp, vm = v.copy(), v.copy()
    vp[index] += h
    vm[index] -= h
    for get, dget in ((model.stiffness, model.stiffness_derivative), (model.mass, model.mass_derivative)):
        fd = (get(vp) - get(vm)) / (2 * h)
        an = dget(index)
        scale = max(abs(an).max(), abs(fd).max(), 1e-300)
        assert abs(fd - an).max() <= 1e-6 * scale + 1e-12 * abs(get()).max() / abs(v[index])


@pytest.mark.parametrize("triangles", [None, "alternate"])
def test_orthotropic_moduli_and_thickness_reproduce_the_rebuilt_model(triangles):
    spec = orthotropic_parameters("skin", **P, free=("E1", "E2", "G12", "nu12", "t"))
    m = _model(orthotropic_section(**P), [spec], triangles=triangles)
    assert m.parameter_names == ["E1_skin", "E2_skin", "G12_skin", "nu12_skin", "t_skin"]
    new = dict(P, E1=150e9, E2=8e9, G12=6e9, nu12=0.33, t=0.013)
    m2 = _model(orthotropic_section(**new), (), triangles=triangles)
    vals = [new[k] for k in ("E1", "E2", "G12", "nu12", "t")]
    for a, b in ((m.stiffness(vals), m2.stiffness()), (m.mass(vals), m2.mass())):
        assert abs(a - b).max() <= 1e-12 * abs(b).max()


@pytest.mark.parametrize("name", ["E1_skin", "E2_skin", "G12_skin", "nu12_skin", "t_skin"])
def test_orthotropic_parameter_derivatives_match_finite_differences(name):
    spec = orthotropic_parameters("skin", **P, free=("E1", "E2", "G12", "nu12", "t"))
    m = _model(orthotropic_section(**P), [spec])
    _fd_check(m, int(m.parameter_index(name)[0]))


def test_membrane_and_bending_moduli_are_separate_parameters():
    specs = [orthotropic_parameters("skin", **P, acts_on=("membrane",), tag="m"),
             orthotropic_parameters("skin", **P, acts_on=("bending",), tag="b")]
    m = _model(orthotropic_section(**P), specs)
    assert m.parameter_names == ["E1_skin_m", "E2_skin_m", "G12_skin_m", "E1_skin_b", "E2_skin_b", "G12_skin_b"]
    th = m.theta(dict(E1_skin_m=1.2 * P["E1"]))
    names = [p.name.rsplit("/", 1)[-1] for p in m.k_pieces]
    changed = {n for n, t in zip(names, th.k) if abs(t - 1) > 1e-12}
    assert changed and all(n.startswith("membrane:") for n in changed)
    dK = m.stiffness_derivative(int(m.parameter_index("E1_skin_b")[0]))
    bend = sum(p.matrix for p in m.k_pieces if "/bending:" in p.name)
    assert abs(dK).max() > 0 and abs(dK - dK.multiply(bend != 0)).max() == 0
    for i in range(6):
        _fd_check(m, i)


def test_isotropic_thickness_scales_membrane_by_t_and_bending_by_t_cubed():
    sec = isotropic_section(200e9, 0.3, 8000, 0.05, nsm=3.0)
    m = _model(sec, [isotropic_parameters("skin", 200e9, 0.3, 8000, 0.05, nsm=3.0, free=("E", "t"))])
    th = m.theta({"t_skin": 0.1})
    for p, t in zip(m.k_pieces, th.k):
        piece = p.name.rsplit("/", 1)[-1]
        expected = 8.0 if piece.startswith("bending") else 2.0
        assert t == pytest.approx(expected, rel=1e-12), piece
    for p, t in zip(m.m_pieces, th.m):
        piece = p.name.rsplit("/", 1)[-1]
        expected = 8.0 if piece == "rotation" else (8000 * 0.1 + 3.0) / (8000 * 0.05 + 3.0)
        assert t == pytest.approx(expected, rel=1e-12), piece
    for i in range(2):
        _fd_check(m, i)


def test_shell_specs_mix_with_power_law_specs_and_other_substructures():
    specs = [ParameterSpec("K_stiffener", "stiffener", "stiffness_factor"),
             orthotropic_parameters("skin", **P, free=("E1", "t")),
             ParameterSpec("M_stiffener", "stiffener", "mass_factor")]
    m = _model(orthotropic_section(**P), specs, beam=True)
    assert m.parameter_names == ["K_stiffener", "E1_skin", "t_skin", "M_stiffener"]
    for i in range(4):
        _fd_check(m, i)
    # the beam pieces follow only their own factors
    th = m.theta({"t_skin": 0.02, "K_stiffener": 2.0})
    for p, t in zip(m.k_pieces, th.k):
        if p.name.startswith("stiffener/"):
            assert t == pytest.approx(2.0)


def test_laminate_spec_updates_every_ply_of_the_material():
    mat = OrthotropicMaterial(P["E1"], P["E2"], P["nu12"], P["G12"], P["G1z"], P["G2z"], P["rho"])
    plies = tuple(Ply(mat, 0.002, a) for a in (0, 45, -45, 90, 90, -45, 45, 0))
    spec = OrthotropicParameterSpec("skin", plies, free=("E1", "G12"))
    m = _model(laminate_section(plies), [spec])
    mat2 = OrthotropicMaterial(1.1 * P["E1"], P["E2"], P["nu12"], 0.9 * P["G12"], P["G1z"], P["G2z"], P["rho"])
    m2 = _model(laminate_section([Ply(mat2, p.thickness, p.angle) for p in plies]), ())
    K = m.stiffness([1.1 * P["E1"], 0.9 * P["G12"]])
    assert abs(K - m2.stiffness()).max() <= 1e-12 * abs(K).max()


def test_spec_rejects_a_reference_that_the_elements_were_not_computed_with():
    spec = orthotropic_parameters("skin", **dict(P, E1=150e9))
    with pytest.raises(InputError, match="the elements were computed with"):
        _model(orthotropic_section(**P), [spec])


def test_entry_that_is_zero_at_the_reference_cannot_be_switched_on():
    # an isotropic-looking orthotropic material at 30 deg: A16 = 0 exactly only because E1 = E2
    # and G12 = E/(2(1+nu)); changing E1 makes A16 non-zero, which no piece carries
    iso = dict(E1=70e9, E2=70e9, nu12=0.3, G12=70e9 / 2.6, G1z=1e9, G2z=1e9, rho=2700.0, t=0.01, angle=0.0)
    spec = orthotropic_parameters("skin", **dict(iso, angle=30.0), free=("E1",))
    with pytest.raises(InputError, match="zero at the reference"):
        _model(orthotropic_section(**dict(iso, angle=30.0)), [spec])


def test_unknown_substructure_and_free_key_are_named():
    with pytest.raises(InputError, match="did you mean"):
        _model(orthotropic_section(**P), [orthotropic_parameters("skn", **P)])
    with pytest.raises(InputError, match="free key 'E3'"):
        orthotropic_parameters("skin", **P, free=("E3",))


def test_thickness_acts_on_family_pieces_but_a_modulus_needs_entry_pieces():
    sec = orthotropic_section(**P)
    m = _model(sec, [orthotropic_parameters("skin", **P, free=("t",))], split="groups")
    m2 = _model(orthotropic_section(**dict(P, t=0.012)), (), split="groups")
    K = m.stiffness([0.012])
    assert abs(K - m2.stiffness()).max() <= 1e-12 * abs(K).max()
    _fd_check(m, 0)
    with pytest.raises(InputError, match="split='entries'"):
        _model(sec, [orthotropic_parameters("skin", **P, free=("E1",))], split="groups")
