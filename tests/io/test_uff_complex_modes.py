"""Complex modes with damping ratios (UFF 55): read, written, kept by ModalData, usable by the CRE."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from recalage.cre.problem import CREProblem
from recalage.errors import InputError
from recalage.examples.beam import SENSOR_NODES, beam_initial, beam_reference
from recalage.fe import modes
from recalage.io.sensor_map import modal_data_from_uff
from recalage.io.uff import read_uff, write_uff
from recalage.measurement import ModalData, Sensors

ZETA = np.array([0.01, 0.03, 0.05, 0.12])


@functools.lru_cache(maxsize=1)
def _beam():
    m = beam_reference()
    md = modes(m.stiffness(), m.mass(), 4, dense=False)
    sens = Sensors(np.array([str(n) for n in SENSOR_NODES]), np.array(SENSOR_NODES),
                   np.tile([0.0, 1.0, 0.0], (len(SENSOR_NODES), 1)))
    return m, md, sens, sens.observation(m.dofmap) @ md.shapes


def test_complex_modes_round_trip_with_their_damping_ratios(tmp_path):
    m, md, sens, real = _beam()
    rng = np.random.default_rng(3)
    # non-proportional damping: an imaginary part that is not collinear with the real part
    shapes = (real + 0.05j * real[::-1] * rng.uniform(0.5, 1.5, real.shape)) * np.exp(1j * np.array([0.3, 1.1, -2.0, 2.8]))
    data = ModalData(md.frequencies_hz, shapes, sens, damping_ratios=ZETA)
    p = write_uff(tmp_path / "complex.uff", data, model=m)
    raw = read_uff(p)
    assert all(x.complex for x in raw.modes)
    np.testing.assert_allclose([x.damping_ratio for x in raw.modes], ZETA, rtol=1e-5)
    back = modal_data_from_uff(p, m)
    assert back.complex
    np.testing.assert_allclose(back.damping_ratios, ZETA, rtol=1e-5)
    np.testing.assert_allclose(back.frequencies_hz, md.frequencies_hz, rtol=2e-6)
    np.testing.assert_allclose(back.shapes, shapes, atol=1e-5 * np.abs(shapes).max())
    # mode selection keeps each mode's own damping
    np.testing.assert_allclose(back.select_modes([3, 1]).damping_ratios, ZETA[[3, 1]], rtol=1e-5)


def test_real_modes_keep_their_viscous_damping_ratio(tmp_path):
    m, md, sens, real = _beam()
    data = ModalData(md.frequencies_hz, real, sens, damping_ratios=ZETA)
    back = modal_data_from_uff(write_uff(tmp_path / "real.uff", data, model=m), m)
    assert not back.complex
    np.testing.assert_allclose(back.damping_ratios, ZETA, rtol=1e-5)
    # without damping in the file there is none in the data
    plain = modal_data_from_uff(write_uff(tmp_path / "plain.uff", ModalData(md.frequencies_hz, real, sens), model=m), m)
    assert plain.damping_ratios is None


def test_realised_shapes_and_complexity():
    m, md, sens, real = _beam()
    phases = np.array([0.3, 1.1, -2.0, 2.8])
    normal = ModalData(md.frequencies_hz, real * np.exp(1j * phases), sens, damping_ratios=ZETA)
    # a normal mode under a global phase: complexity 1, realised = the real shape up to its sign
    np.testing.assert_allclose(normal.complexity(), 1.0, atol=1e-12)
    r = normal.realised()
    assert not r.complex and r.damping_ratios is not None
    for j in range(4):
        a, b = r.shapes[:, j], real[:, j]
        assert abs(abs(a @ b) / (np.linalg.norm(a) * np.linalg.norm(b)) - 1) < 1e-12
    # a circular (fully complex) shape has complexity near 0
    x = np.cos(np.linspace(0, 2 * np.pi, sens.n, endpoint=False))
    y = np.sin(np.linspace(0, 2 * np.pi, sens.n, endpoint=False))
    circ = ModalData([10.0], (x + 1j * y)[:, None], sens)
    assert circ.complexity()[0] < 1e-12
    # the free-vibration CRE does not depend on a mode's global phase: complex data of normal
    # modes give the CRE of their realised shapes
    wrong = beam_initial(0.10)  # group 7 stiffer by 10 %: a CRE well above round-off
    cre_c = CREProblem(wrong, normal).evaluate(element_maps=False)
    cre_r = CREProblem(wrong, r).evaluate(element_maps=False)
    assert cre_r.xi_T > 0.1
    np.testing.assert_allclose(cre_c.xi, cre_r.xi, rtol=1e-4)  # xi_1 = 0.008 %: solver round-off


def test_damping_ratios_are_checked():
    _, md, sens, real = _beam()
    with pytest.raises(InputError, match=r"mode 2 has the damping ratio 1\.5, outside \[0, 1\)"):
        ModalData(md.frequencies_hz, real, sens, damping_ratios=[0.01, 1.5, 0.0, 0.0])
    with pytest.raises(InputError, match=r"array 'damping_ratios' has shape"):
        ModalData(md.frequencies_hz, real, sens, damping_ratios=[0.01])
