"""UFF files from acquisition software, the known dialects, sensor mapping, the UFF writer."""

from __future__ import annotations

import functools

from pathlib import Path

import numpy as np
import pytest

from io_helpers import DATA
from recalage.errors import InputError
from recalage.examples.beam import SENSOR_NODES, beam_initial
from recalage.fe import modes
from recalage.io.sensor_map import map_nodes, modal_data_from_uff
from recalage.io.uff import read_uff, write_uff
from recalage.measurement import ModalData, Sensors

UFF = DATA / "uff"
SHARED = Path(__file__).resolve().parents[3] / "shared" / "data" / "uff"


def shared_files():
    files = sorted(SHARED.glob("*.uff")) if SHARED.is_dir() else []
    return files or sorted(UFF.glob("*.uff"))


@pytest.mark.parametrize("path", shared_files(), ids=lambda p: p.name)
def test_every_shared_uff_file_reads(path):
    c = read_uff(path)
    assert c.dataset_types
    assert c.nodes is not None or c.modes
    if c.nodes is not None:
        assert np.all(np.isfinite(c.nodes.xyz))
        # displacement axes are rotations
        np.testing.assert_allclose(np.einsum("nji,njk->nik", c.nodes.frames, c.nodes.frames),
                                   np.broadcast_to(np.eye(3), c.nodes.frames.shape), atol=1e-9)
    for m in c.modes:
        assert m.frequency_hz > 0 and np.any(m.values != 0)


def test_testlab_nodes_use_their_displacement_systems():
    c = read_uff(UFF / "TestLab_161_164_18_15_82.uff")
    assert set(range(1, 7)) <= set(c.coordinate_systems)
    n = c.nodes
    i = n.index([1])[0]
    assert n.disp_cs[i] == 1
    # SYS1: X towards -X global, XZ-plane point below: z axis = -Z global
    np.testing.assert_allclose(n.frames[i][:, 0], [-1, 0, 0], atol=1e-6)
    np.testing.assert_allclose(n.frames[i][:, 2], [0, 0, -1], atol=1e-6)
    assert len(c.tracelines) == 3 and c.tracelines[0].nodes.size == 9
    assert c.units is not None and c.units["length"] == pytest.approx(1.0)


def test_complex_sample_mode_has_damping_and_touching_fields_read():
    m = read_uff(UFF / "uff55_sample_test_record10.uff").modes[0]
    assert m.complex
    lam = -0.1111111 + 41.11111j
    assert m.frequency_hz == pytest.approx(abs(lam) / (2 * np.pi))
    assert m.damping_ratio == pytest.approx(0.1111111 / abs(lam))
    assert m.values[0, 1] == pytest.approx(0.1111111 + 0.09111111j)
    assert m.values[1, 2] == pytest.approx(-0.04111111 - 0.01111111j)


@pytest.mark.parametrize("name", ["dialect_d_exponent_55.uff", "dialect_fused_55.uff"])
def test_dialects_read_like_the_standard_file(name):
    ref = read_uff(UFF / "uff55_translation.uff")
    got = read_uff(UFF / name)
    assert [m.frequency_hz for m in got.modes] == [m.frequency_hz for m in ref.modes]
    for a, b in zip(got.modes, ref.modes):
        np.testing.assert_array_equal(a.node_ids, b.node_ids)
        np.testing.assert_allclose(np.abs(a.values), np.abs(b.values), rtol=1e-6)
    if name == "dialect_fused_55.uff":
        np.testing.assert_allclose(got.nodes.xyz[0], [-1.5, -2.25, 0.125])
        assert np.all(got.modes[0].values < 0)


@functools.lru_cache(maxsize=1)
def _beam_modes():
    m = beam_initial()
    return m, modes(m.stiffness(), m.mass(), 4, dense=False)


def _beam_data(complex_=False, quantity="displacement"):
    m, md = _beam_modes()
    sens = Sensors(np.array([str(n) for n in SENSOR_NODES]), np.array(SENSOR_NODES),
                   np.tile([0.0, 1.0, 0.0], (len(SENSOR_NODES), 1)))
    shapes = sens.observation(m.dofmap) @ md.shapes
    if complex_:
        shapes = shapes * np.exp(0.4j)
    return m, ModalData(md.frequencies_hz, shapes, sens, quantity=quantity)


@pytest.mark.parametrize("complex_,quantity", [(False, "displacement"), (True, "acceleration")])
def test_uff_round_trip_keeps_frequencies_and_shapes(tmp_path, complex_, quantity):
    m, data = _beam_data(complex_, quantity)
    p = write_uff(tmp_path / "modes.uff", data, model=m)
    back = modal_data_from_uff(p, m)
    assert back.quantity == quantity
    np.testing.assert_allclose(back.frequencies_hz, data.frequencies_hz, rtol=2e-6)  # E13.5 fields
    np.testing.assert_array_equal(back.sensors.nodes, data.sensors.nodes)
    np.testing.assert_allclose(back.sensors.directions, data.sensors.directions)
    np.testing.assert_allclose(back.shapes, data.shapes, atol=1e-5 * np.abs(data.shapes).max())
    assert np.iscomplexobj(back.shapes) == complex_


def test_nearest_node_mapping_with_tolerance_and_transform(tmp_path):
    m, data = _beam_data()
    p = write_uff(tmp_path / "modes.uff", data, model=m)
    c = read_uff(p)
    shifted = {int(n): m.dofmap.coords[m.dofmap.node_index(n)[0]] + [0.003, 0.0, 0.0] for n in c.nodes.ids}
    p2 = write_uff(tmp_path / "shifted.uff", data, node_xyz=shifted)
    back = modal_data_from_uff(p2, m, mapping="nearest", tolerance=0.005)
    np.testing.assert_array_equal(back.sensors.nodes, data.sensors.nodes)
    with pytest.raises(InputError, match="more than the tolerance"):
        modal_data_from_uff(p2, m, mapping="nearest", tolerance=0.001)
    back = modal_data_from_uff(p2, m, mapping="nearest", tolerance=1e-6, transform=(np.eye(3), [-0.003, 0, 0]))
    np.testing.assert_array_equal(back.sensors.nodes, data.sensors.nodes)


def test_caller_channels_project_the_measured_vector(tmp_path):
    m, data = _beam_data()
    p = write_uff(tmp_path / "modes.uff", data, model=m)
    back = modal_data_from_uff(p, m, channels=[(8, "-Y"), (12, [0.0, 1.0, 0.0], "tip-ish")])
    np.testing.assert_allclose(back.shapes[0], -data.shapes[1], rtol=1e-5)
    assert list(back.sensors.labels) == ["8:-Y", "tip-ish"]


def test_sensor_map_errors_name_the_node(tmp_path):
    m, data = _beam_data()
    p = write_uff(tmp_path / "modes.uff", data, model=m)
    with pytest.raises(InputError, match="FE node 9999"):
        modal_data_from_uff(p, m, node_map={4: 9999})
    with pytest.raises(InputError, match="duplicate channel"):
        modal_data_from_uff(p, m, node_map={4: 8})
    with pytest.raises(InputError, match="test node 5 is not an FE node"):
        map_nodes([5], None, np.array([1, 2]), np.zeros((2, 3)))
    with pytest.raises(InputError, match="mode 9 requested"):
        modal_data_from_uff(p, m, modes=[9])


def test_nan_and_empty_modes_are_input_errors(tmp_path):
    text = (UFF / "uff55_translation.uff").read_text()
    bad = text.replace("-1.46518e+00 -1.46518e+00 -1.46518e+00", "          nan          nan          nan", 1)
    (tmp_path / "nan.uff").write_text(bad)
    with pytest.raises(InputError, match="nan.uff"):
        read_uff(tmp_path / "nan.uff")
    lines = text.splitlines()
    zero = [ln if not ln.startswith("  ") and not ln.startswith(" -") else ln for ln in lines]
    blk_end = zero.index("    -1", 1)
    for i in range(10, blk_end):
        if "e" in zero[i]:
            zero[i] = "  0.00000e+00  0.00000e+00  0.00000e+00"
    (tmp_path / "empty.uff").write_text("\n".join(zero) + "\n")
    with pytest.raises(InputError, match="empty mode"):
        read_uff(tmp_path / "empty.uff")
    with pytest.raises(InputError, match="does not exist"):
        read_uff(tmp_path / "nope.uff")


def test_frf_dataset_58_is_read_into_arrays(tmp_path):
    import pyuff

    f = 1.0 + 2.0 * np.arange(50)
    h = 1.0 / (40.0**2 - f**2 + 2j * 0.02 * 40.0 * f)
    d = pyuff.prepare_58(func_type=4, rsp_node=7, rsp_dir=3, ref_node=1, ref_dir=3, ord_data_type=6,
                         num_pts=f.size, abscissa_spacing=1, abscissa_min=f[0], abscissa_inc=f[1] - f[0],
                         data=h, x=f, id1="H 7+Z / 1+Z", rsp_ent_name="pt", ref_ent_name="pt",
                         abscissa_spec_data_type=18, ordinate_spec_data_type=12, orddenom_spec_data_type=13,
                         z_axis_spec_data_type=0, abscissa_len_unit_exp=0, abscissa_force_unit_exp=0,
                         abscissa_temp_unit_exp=0, ordinate_len_unit_exp=0, ordinate_force_unit_exp=0,
                         ordinate_temp_unit_exp=0, orddenom_len_unit_exp=0, orddenom_force_unit_exp=0,
                         orddenom_temp_unit_exp=0, z_axis_len_unit_exp=0, z_axis_force_unit_exp=0,
                         z_axis_temp_unit_exp=0, abscissa_axis_units_lab="Hz", ordinate_axis_units_lab="m/s2",
                         orddenom_axis_units_lab="N", z_axis_axis_units_lab="", z_axis_value=0.0, ver_num=0,
                         load_case_id=0)
    pyuff.UFF(str(tmp_path / "frf.uff")).write_sets([d], mode="overwrite")
    (fn,) = read_uff(tmp_path / "frf.uff").functions
    assert (fn.func_type, fn.response_node, fn.response_dir, fn.reference_node) == (4, 7, 3, 1)
    np.testing.assert_allclose(fn.x, f, rtol=1e-9)
    np.testing.assert_allclose(fn.data, h, rtol=1e-9)


def test_channels_follow_the_test_displacement_systems(tmp_path):
    """A node measured in a local system rotated 90 deg about Z: its local +X reads the FE +Y motion."""
    m, data = _beam_data()
    src = write_uff(tmp_path / "a.uff", data, model=m).read_text()
    blocks = src.split("    -1\n")
    # coordinate system 7: origin 0, X axis along global +Y, XZ plane containing global +Z
    cs = ("    -1\n    18\n         7         0         0         1         1\nCS7\n"
          "  0.00000e+00  0.00000e+00  0.00000e+00  0.00000e+00  1.00000e+00  0.00000e+00\n"
          "  0.00000e+00  0.00000e+00  1.00000e+00\n    -1\n")
    text = cs + src
    lines = text.splitlines(keepends=True)
    # node 4 uses system 7 for its displacements; its mode values move from Y to local X
    for i, ln in enumerate(lines):
        if ln.startswith("         4         0         0"):
            lines[i] = "         4         0         7" + ln[30:]
    out, k = [], 0
    while k < len(lines):
        out.append(lines[k])
        if lines[k].strip() == "4" and k + 1 < len(lines):
            v = lines[k + 1]
            f = [v[j: j + 13] for j in range(0, 39, 13)]
            out.append(f[1] + f[0] + f[2] + "\n")  # (x, y, z) -> (y, x, z): value on local X
            k += 2
            continue
        k += 1
    (tmp_path / "cs.uff").write_text("".join(out))
    assert blocks  # the writer produced datasets
    back = modal_data_from_uff(tmp_path / "cs.uff", m)
    i = list(back.sensors.labels).index("4:X")
    np.testing.assert_allclose(back.sensors.directions[i], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(back.shapes[i], data.shapes[0], rtol=1e-5)


def test_uff_round_trip_on_a_deck_with_cylindrical_displacement_systems(tmp_path):
    from io_helpers import write_deck

    from recalage.io.bdf import read_bdf

    lines = ["MAT1,1,2.1+11,,0.3,7800.", "PBAR,1,1,1.-4,1.-9,2.-9,3.-9", "CORD2C,5,,0.,0.,0.,0.,0.,1.,+C",
             "+C,1.,0.,0.", "SPC1,1,123456,1", "CONM2,100,11,,0.5"]
    lines += [f"GRID,{i + 1},,{0.1 * i * 0.6:.6f},{0.1 * i * 0.8:.6f},0.,{5 if i % 2 else 0}" for i in range(11)]
    lines += [f"CBAR,{i + 1},1,{i + 1},{i + 2},0.,0.,1.,BGG" for i in range(10)]
    deck = read_bdf(write_deck(tmp_path, lines))
    md = modes(deck.model.stiffness(), deck.model.mass(), 3)
    nodes = np.arange(2, 12)
    # sensors along basic Z and along basic (-0.8, 0.6, 0), expressed in each grid's CD axes
    F = deck.node_frames[deck.model.dofmap.node_index(np.r_[nodes, nodes])]
    d_basic = np.r_[np.tile([0, 0, 1.0], (10, 1)), np.tile([-0.8, 0.6, 0.0], (10, 1))]
    sens = Sensors(np.array([f"s{i}" for i in range(20)]), np.r_[nodes, nodes], np.einsum("sji,sj->si", F, d_basic))
    data = ModalData(md.frequencies_hz, sens.observation(deck.model.dofmap) @ md.shapes, sens)
    p = write_uff(tmp_path / "m.uff", data, model=deck)
    back = modal_data_from_uff(p, deck, channels=[(int(n), d) for n, d in zip(sens.nodes, d_basic)])
    np.testing.assert_allclose(back.shapes, data.shapes, atol=1e-5 * np.abs(data.shapes).max())
    np.testing.assert_allclose(back.sensors.directions, sens.directions, atol=1e-12)
