"""Shared builders for the tests (not a test module)."""

from __future__ import annotations

import numpy as np

from recalage.examples.beam import beam_initial, beam_reference
from recalage.examples.beam_data import beam_measurements, beam_sensors
from recalage.fe.eigen import modes
from recalage.measurement import ModalData, Sensors


def exact_data(truth, sensors: Sensors, n_modes: int = 5) -> ModalData:
    """Noise-free modal data of ``truth`` at ``sensors``."""
    md = modes(truth.stiffness(), truth.mass(), n_modes)
    return ModalData(md.frequencies_hz, sensors.observation(truth.dofmap) @ md.shapes, sensors)


def all_dof_sensors(model) -> Sensors:
    """A sensor on every free DOF of a model (translations and rotations)."""
    lab = model.dofmap.free_labels()
    d = np.zeros((len(lab), 3))
    d[np.arange(len(lab)), lab[:, 1] % 3] = 1.0
    return Sensors(np.array([f"{n}:{c + 1}" for n, c in lab]), lab[:, 0], d, lab[:, 1] >= 3)


__all__ = ["all_dof_sensors", "beam_initial", "beam_measurements", "beam_reference", "beam_sensors", "exact_data"]
