"""The paper's cantilever beam (docs/beam-example.md): 9 groups, 180 DOF, 23 sensors."""

from __future__ import annotations

import numpy as np

from ..fe.beam2d import beam2d
from ..model import Model, ModelBuilder, ParameterSpec

LENGTH = 1.8
N_ELEM = 90
B, H = 0.05, 0.01
E_REF = 355e9
RHO_REF = 2700.0
SENSOR_NODES = tuple(range(4, 89, 4)) + (90,)


def beam_model(E=None, rho=None, *, name: str = "beam") -> Model:
    """The planar cantilever of the beam example.

    Parameters
    ----------
    E, rho : sequence of 9 floats, optional
        Young's modulus [Pa] and density [kg/m^3] of groups 1..9 (default: the reference 355e9, 2700).

    Returns
    -------
    Model
        180 free DOF; parameters ``E_1..E_9`` [Pa] and ``rho_1..rho_9`` [kg/m^3], substructures
        ``"1"``..``"9"`` (10 elements each, numbered from the clamped end).
    """
    E = np.full(9, E_REF) if E is None else np.asarray(E, dtype=float)
    rho = np.full(9, RHO_REF) if rho is None else np.asarray(rho, dtype=float)
    x = np.linspace(0.0, LENGTH, N_ELEM + 1)
    b = ModelBuilder(name)
    b.add_nodes(np.arange(N_ELEM + 1), np.column_stack([x, np.zeros_like(x), np.zeros_like(x)]))
    conn = np.column_stack([np.arange(N_ELEM), np.arange(1, N_ELEM + 1)])
    group = np.arange(N_ELEM) // 10
    I0 = B * H**3 / 12
    I = np.where(group < 2, I0 / 5, I0)
    b.add_block(beam2d(np.arange(1, N_ELEM + 1), conn, b.coordinates(conn), E[group], I, B * H, rho[group],
                       np.array([str(g + 1) for g in group], dtype=object)))
    b.fix(0, (1, 5))
    specs = []
    for g in range(9):
        specs.append(ParameterSpec(f"E_{g + 1}", str(g + 1), "property", matrix="K", property_name="E",
                                   lower=E[g] / 10, upper=E[g] * 10, unit="Pa"))
        specs.append(ParameterSpec(f"rho_{g + 1}", str(g + 1), "property", matrix="M", property_name="rho",
                                   lower=rho[g] / 10, upper=rho[g] * 10, unit="kg/m^3"))
    return b.build(specs)


def beam_reference() -> Model:
    """The reference ("true") structure: E = 355e9 Pa and rho = 2700 kg/m^3 everywhere."""
    return beam_model(name="beam-reference")


def beam_initial(stiffness_error: float = 0.10) -> Model:
    """The initial model: group 7 stiffer by ``stiffness_error`` (+10%: 390.5e9 Pa)."""
    E = np.full(9, E_REF)
    E[6] *= 1 + stiffness_error
    return beam_model(E=E, name="beam")
