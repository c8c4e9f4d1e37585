"""Planar Euler-Bernoulli beam frequencies against closed forms, with mesh convergence.

Closed forms (docs/fe-verification.md): f = (beta L)^2 / (2 pi L^2) sqrt(EI / (rho A)).
"""

import numpy as np
import pytest

from recalage.examples.beam import beam_reference
from recalage.fe import beam2d, modes
from recalage.model import ModelBuilder

E, RHO, B, H, LENGTH = 210e9, 7850.0, 0.04, 0.01, 1.5
A, I = B * H, B * H**3 / 12

BETA_L = {
    "cantilever": np.array([1.875104, 4.694091, 7.854757, 10.995541, 14.137168]),
    "free-free": np.array([4.730041, 7.853205, 10.995608, 14.137165, 17.278760]),
    "simply-supported": np.pi * np.arange(1, 6),
}


def closed_form_hz(case: str) -> np.ndarray:
    return BETA_L[case] ** 2 / (2 * np.pi * LENGTH**2) * np.sqrt(E * I / (RHO * A))


def beam_frequencies(case: str, n_elem: int, n_modes: int, *, lumped: bool = False) -> np.ndarray:
    x = np.linspace(0.0, LENGTH, n_elem + 1)
    b = ModelBuilder(case)
    b.add_nodes(np.arange(n_elem + 1), np.column_stack([x, 0 * x, 0 * x]))
    conn = np.column_stack([np.arange(n_elem), np.arange(1, n_elem + 1)])
    b.add_block(beam2d(np.arange(n_elem), conn, b.coordinates(conn), E, I, A, RHO, "beam", lumped=lumped))
    if case == "cantilever":
        b.fix(0, (1, 5))
    elif case == "simply-supported":
        b.fix([0, n_elem], (1,))
    model = b.build(())
    return modes(model.stiffness(), model.mass(), n_modes).frequencies_hz


@pytest.mark.parametrize("case", ["cantilever", "simply-supported"])
def test_supported_beam_frequencies_converge_to_closed_form(case):
    ref = closed_form_hz(case)
    errors = []
    for n_elem in (4, 8, 16, 64):
        f = beam_frequencies(case, n_elem, 5)
        errors.append(np.abs(f / ref - 1))
    errors = np.array(errors)
    # error of every mode decreases with refinement (consistent mass: from above), down to the
    # precision of the tabulated beta L at 64 elements
    assert np.all(np.diff(errors[:3], axis=0) < 0)
    assert np.all(errors[-1] < 1e-5)
    assert np.all(errors[2] < 1e-3)
    assert np.all(beam_frequencies(case, 16, 5) >= ref * (1 - 1e-9))


def test_free_free_beam_has_two_rigid_body_modes_and_elastic_modes_of_closed_form():
    ref = closed_form_hz("free-free")
    elastic_ref_scale = ref[0]
    errors = []
    for n_elem in (4, 8, 16, 64):
        f = beam_frequencies("free-free", n_elem, 7)
        # planar bending beam: rigid translation and rotation
        assert np.all(f[:2] < 1e-4 * elastic_ref_scale)
        errors.append(np.abs(f[2:] / ref - 1))
    errors = np.array(errors)
    assert np.all(np.diff(errors[:3], axis=0) < 0)
    assert np.all(errors[-1] < 1e-5)


def test_lumped_mass_beam_converges_to_cantilever_closed_form():
    ref = closed_form_hz("cantilever")[:3]
    err = [np.max(np.abs(beam_frequencies("cantilever", n, 3, lumped=True) / ref - 1)) for n in (8, 32, 128)]
    assert err[0] > err[1] > err[2]
    assert err[2] < 5e-4


def test_bundled_beam_reference_has_180_dof_and_the_documented_frequencies():
    model = beam_reference()
    assert model.n_dof == 180
    f = modes(model.stiffness(), model.mass(), 5).frequencies_hz
    expected = np.array([3.0142, 29.321, 78.732, 155.53, 270.08])
    np.testing.assert_allclose(f, expected, rtol=5e-4)
