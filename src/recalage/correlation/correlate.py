"""Test-analysis correlation in one call: MAC, pairing, Delta f, auto-MACs, close modes."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError, check_array
from ..measurement.modal_data import ModalData, Sensors
from .mac import auto_mac, mac_matrix
from .pairing import Pairing, pair_modes
from .subspace import SubspaceMatch, close_groups, subspace_mac
from ..text import text_table


def shapes_at_sensors(sensors: Sensors, dofmap, shapes: np.ndarray) -> np.ndarray:
    """Model shapes observed at the sensors, ``Pi @ Phi``.

    Parameters
    ----------
    sensors : Sensors
    dofmap : DofMap
        The model's DOF map (``model.dofmap``).
    shapes : ndarray, shape (n_free,) or (n_free, n_modes)
        Model shapes on the free DOFs (e.g. ``modes(...).shapes``).

    Returns
    -------
    ndarray, shape (m,) or (m, n_modes)
    """
    phi = np.asarray(shapes)
    if phi.shape[0] != dofmap.n_free:
        raise InputError(f"array 'shapes' has {phi.shape[0]} rows, the model has {dofmap.n_free} free DOF")
    return sensors.observation(dofmap) @ phi


@dataclass(frozen=True)
class Correlation:
    """Correlation of model modes with test modes.

    Attributes
    ----------
    mac : ndarray, shape (n_test, n_model)
        MAC of each test shape with each model shape at the sensors.
    pairing : Pairing
        Test-model pairs (MAC first, frequency as tie-break, each model mode once).
    test_automac : ndarray, shape (n_test, n_test)
    model_automac : ndarray, shape (n_model, n_model)
        Auto-MAC of the model shapes at the sensors (high off-diagonal values: the sensors
        cannot tell those modes apart).
    close : tuple of (int, SubspaceMatch)
        For each paired test mode (0-based) whose model partner belongs to a group of close
        model modes, its subspace MAC against that group.
    test_labels : ndarray of str, shape (n_test,)
    model_shapes : ndarray, shape (m, n_model), optional
        The model shapes at the sensors that were correlated (for pictures of the shapes).
    """

    mac: np.ndarray
    pairing: Pairing
    test_automac: np.ndarray
    model_automac: np.ndarray
    close: tuple = ()
    test_labels: np.ndarray | None = None
    model_shapes: np.ndarray | None = field(default=None, repr=False, compare=False)

    def __post_init__(self):
        c = check_array("mac", self.mac, (self.pairing.n_test, self.pairing.n_model), "f")
        check_array("test_automac", self.test_automac, (c.shape[0], c.shape[0]), "f")
        check_array("model_automac", self.model_automac, (c.shape[1], c.shape[1]), "f")
        labels = self.pairing.test_labels if self.test_labels is None else np.asarray(self.test_labels).astype(str)
        object.__setattr__(self, "test_labels", labels)

    def subspace(self, test: int) -> SubspaceMatch | None:
        """The close-mode match of test mode ``test`` (0-based), or None."""
        for j, s in self.close:
            if j == int(test):
                return s
        return None

    def table(self) -> str:
        """Pairing table, followed by the close-mode (subspace MAC) table when there is one."""
        out = self.pairing.table()
        if self.close:
            rows = []
            for j, s in self.close:
                rows.append([self.test_labels[j], "+".join(str(int(g) + 1) for g in s.group),
                             "/".join(f"{v:.3f}" for v in s.plain_mac), f"{s.mac:.3f}"])
            out += "\n\n" + text_table(["test", "model group", "plain MAC", "subspace MAC"], rows,
                                       title="close model modes")
        return out

    def to_dict(self) -> dict:
        """JSON-ready form: pairs, MAC matrix, close-mode matches."""
        d = self.pairing.to_dict()
        d["mac_matrix"] = [[float(v) for v in row] for row in self.mac]
        d["close_modes"] = [{"test": int(j), **s.to_dict()} for j, s in self.close]
        return d


def correlate(model_modes_at_sensors, model_freqs_hz, test: ModalData, *, min_mac: float = 0.0,
              frequency_weight: float = 1e-3, close_tol: float | None = 0.02, weight=None) -> Correlation:
    """Correlate model modes with the modes of a test.

    Parameters
    ----------
    model_modes_at_sensors : array_like, shape (m, n_model)
        Model shapes observed at the test's sensors, ``Pi @ Phi`` (:func:`shapes_at_sensors`),
        channels in the order of ``test.sensors``.
    model_freqs_hz : array_like, shape (n_model,)
        Model frequencies [Hz], ascending.
    test : ModalData
        Measured frequencies and shapes (real or complex, any scale).
    min_mac : float
        Refuse pairs below this MAC (those test modes are reported unpaired).
    frequency_weight : float
        Tie-break weight of the frequency deviation (see :func:`pair_modes`).
    close_tol : float or None
        Relative frequency spacing under which model modes count as close; a paired test mode
        whose partner is in such a group gets a subspace MAC. None: no close-mode analysis.
    weight : array_like, shape (m,) or (m, m), optional
        Channel weighting of the MAC.

    Returns
    -------
    Correlation
    """
    if not isinstance(test, ModalData):
        raise InputError(f"'test' must be a ModalData, not {type(test).__name__}")
    phi = np.asarray(model_modes_at_sensors)
    if phi.ndim == 1:
        phi = phi[:, None]
    phi = check_array("model_modes_at_sensors", phi, (test.sensors.n, None), "fciu")
    f = check_array("model_freqs_hz", np.atleast_1d(model_freqs_hz), (phi.shape[1],), "fiu").astype(float)
    mac = mac_matrix(test.shapes, phi, weight=weight)
    pairing = pair_modes(mac, test.frequencies_hz, f, min_mac=min_mac, frequency_weight=frequency_weight,
                         test_labels=test.mode_labels)
    close = []
    if close_tol is not None:
        for grp in close_groups(f, close_tol):
            for t, m in zip(pairing.test_index, pairing.model_index):
                if m in grp:
                    close.append((int(t), subspace_mac(test.shapes[:, t], phi[:, grp], group=grp, weight=weight)))
        close.sort(key=lambda x: x[0])
    return Correlation(mac, pairing, auto_mac(test.shapes, weight=weight), auto_mac(phi, weight=weight),
                       tuple(close), test.mode_labels, phi)
