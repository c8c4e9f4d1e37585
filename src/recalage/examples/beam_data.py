"""Measured data of the beam example: the reference structure's modes with noise and a bad sensor."""

from __future__ import annotations

import numpy as np

from ..fe.eigen import modes
from ..measurement.modal_data import ModalData, Sensors
from .beam import SENSOR_NODES, beam_reference

SEED = 20021


def beam_sensors() -> Sensors:
    """The 23 transverse (T2) sensors at nodes 4, 8, ..., 88 and 90, labelled "1".."23"."""
    n = len(SENSOR_NODES)
    d = np.zeros((n, 3))
    d[:, 1] = 1.0
    return Sensors(np.array([str(i + 1) for i in range(n)]), np.array(SENSOR_NODES), d)


def beam_measurements(*, n_modes: int = 5, noise: float = 0.01, bad_sensor: str | None = "10",
                      bad_gain: float = 1.5, seed: int = SEED, truth=None) -> ModalData:
    """Synthetic test of the beam example (docs/beam-example.md).

    Parameters
    ----------
    n_modes : int
        First modes of the reference structure (5 in the paper).
    noise : float
        Gaussian noise, standard deviation as a fraction of each mode's largest sensor amplitude.
    bad_sensor : str or None
        Label of the defective sensor (gain error), "10" in the paper.
    bad_gain : float
        Its gain (1.5: a 50% error; the remark case uses 1.025).
    seed : int
        Random seed (fixed: the bundled example is reproducible).
    truth : Model, optional
        Structure to measure (default the reference structure).
    """
    ref = beam_reference() if truth is None else truth
    sensors = beam_sensors()
    Pi = sensors.observation(ref.dofmap)
    md = modes(ref.stiffness(), ref.mass(), n_modes)
    shapes = Pi @ md.shapes
    rng = np.random.default_rng(seed)
    amp = np.abs(shapes).max(axis=0)
    shapes = shapes + noise * amp[None, :] * rng.standard_normal(shapes.shape)
    if bad_sensor is not None:
        shapes[sensors.index([bad_sensor])[0]] *= bad_gain
    return ModalData(md.frequencies_hz, shapes, sensors)
