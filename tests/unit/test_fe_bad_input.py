"""Bad FE input gives recalage errors that name the culprit."""

import numpy as np
import pytest

from recalage.errors import InputError, ModelError
from recalage.fe import beam2d, frame3d, modes, node_springs
from recalage.fe.linalg import pardiso_available
from recalage.model import ModelBuilder

SOLVERS = ["superlu", pytest.param("pardiso", marks=pytest.mark.skipif(not pardiso_available(),
                                                                        reason="pypardiso not installed"))]


def three_element_beam(fixed: bool = True) -> ModelBuilder:
    x = np.linspace(0.0, 1.0, 4)
    b = ModelBuilder("beam")
    b.add_nodes(np.arange(4), np.column_stack([x, 0 * x, 0 * x]))
    conn = np.column_stack([np.arange(3), np.arange(1, 4)])
    b.add_block(beam2d([1, 2, 3], conn, b.coordinates(conn), 70e9, 1e-8, 1e-4, 2700.0, "beam"))
    if fixed:
        b.fix(0, (1, 5))
    return b


def test_element_on_an_unknown_node_is_named():
    b = three_element_beam()
    coords = np.array([[[1.0, 0, 0], [1.4, 0, 0]]])
    b.add_block(beam2d([4], [[3, 99]], coords, 70e9, 1e-8, 1e-4, 2700.0, "beam"))
    with pytest.raises(InputError, match=r"element 4 uses node 99, which is not defined"):
        b.build()


def test_coordinates_of_an_unknown_node_are_refused():
    with pytest.raises(InputError, match="node 42"):
        three_element_beam().coordinates([[0, 42]])


def test_duplicate_node_is_named():
    b = three_element_beam()
    b.add_nodes([2], [[5.0, 0.0, 0.0]])
    with pytest.raises(InputError, match="node 2 is defined twice"):
        b.build()


def test_duplicate_element_is_named():
    b = three_element_beam()
    b.add_block(beam2d([2], [[1, 2]], b.coordinates([[1, 2]]), 70e9, 1e-8, 1e-4, 2700.0, "beam"))
    with pytest.raises(InputError, match="element 2 is defined twice"):
        b.build()


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_coordinates_are_refused(bad):
    with pytest.raises(InputError, match="node 2 has a non-finite coordinate"):
        ModelBuilder().add_nodes([1, 2], [[0.0, 0.0, 0.0], [bad, 0.0, 0.0]])


def test_frame_orientation_along_the_axis_is_refused():
    coords = np.array([[[0.0, 0, 0], [1.0, 1.0, 0]]])
    with pytest.raises(InputError, match="parallel to its axis"):
        frame3d([1], [[1, 2]], coords, [2.0, 2.0, 0.0], E=1.0, G=1.0, A=1.0, Iy=1.0, Iz=1.0, J=1.0, rho=1.0,
                group="g")


def test_zero_length_element_is_refused():
    coords = np.array([[[0.5, 0, 0], [0.5, 0, 0]]])
    with pytest.raises(InputError, match="zero length"):
        beam2d([7], [[1, 2]], coords, 70e9, 1e-8, 1e-4, 2700.0, "g")


def mechanism():
    """A clamped beam plus two massless nodes joined only to each other by a spring."""
    b = three_element_beam()
    b.add_nodes([10, 11], [[2.0, 0.0, 0.0], [3.0, 0.0, 0.0]])
    k = np.zeros((1, 6))
    k[0, 1] = 1e3
    b.add_block(node_springs([1], [[10, 11]], k, "loose"))
    return b.build(())


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("dense", [True, False], ids=["dense", "sparse"])
def test_mechanism_gives_a_model_error(dense, solver):
    model = mechanism()
    for _ in range(3):  # ARPACK starts from a random vector: the error must not depend on it
        with pytest.raises(ModelError, match="singular|mechanism"):
            modes(model.stiffness(), model.mass(), 3, dense=dense, solver=solver)


def test_too_many_modes_is_a_model_error():
    model = three_element_beam().build(())
    with pytest.raises(ModelError, match="requested"):
        modes(model.stiffness(), model.mass(), model.n_dof + 1)
