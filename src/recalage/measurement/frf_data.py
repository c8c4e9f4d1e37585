"""Measured frequency response functions: responses per unit force at sensors, for several excitations."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..errors import InputError, check_array
from ..fe.dofs import DofMap
from .modal_data import QUANTITIES, Sensors

ESTIMATORS = ("H1", "H2", "Hv", "unknown")


@dataclass(frozen=True)
class FRFData:
    """FRFs of a test: H[s, e, k] = response of channel s / force of excitation e at frequency k.

    Attributes
    ----------
    frequencies_hz : ndarray, shape (n_freq,)
        Frequencies of the FRF lines [Hz] (reliable data), increasing, positive.
    frf : ndarray, complex, shape (m, n_exc, n_freq)
        Response per unit force, in ``quantity`` units over newtons (m/N, m/s/N or m/s^2/N).
    sensors : Sensors
        Response channels (m).
    excitations : Sensors
        Force points and directions (n_exc); labels name the excitations.
    quantity : {"displacement", "velocity", "acceleration"}
    estimator : {"H1", "H2", "Hv", "unknown"}
        How the FRFs were estimated (informative).
    std : ndarray, shape (m, n_exc, n_freq), optional
        Standard deviation of each FRF value (same units), when the data carry one.
    weights : ndarray, shape (n_freq,), optional
        z(w_k) >= 0 over the lines, normalised to sum 1 (default uniform).

    Examples
    --------
    >>> import numpy as np
    >>> s = Sensors(["a", "b"], [1, 2], [[0, 1, 0], [0, 1, 0]])
    >>> e = Sensors(["F1"], [2], [[0, 1, 0]])
    >>> d = FRFData([10.0, 20.0], np.ones((2, 1, 2)) * (1 + 1j), s, e, quantity="acceleration")
    >>> d.n_freq, d.n_excitations, d.displacement_frf().shape
    (2, 1, (2, 1, 2))
    """

    frequencies_hz: np.ndarray
    frf: np.ndarray
    sensors: Sensors
    excitations: Sensors
    quantity: str = "displacement"
    estimator: str = "unknown"
    std: np.ndarray | None = None
    weights: np.ndarray | None = None

    def __post_init__(self):
        f = check_array("frequencies_hz", self.frequencies_hz, (None,), "fiu").astype(float)
        nf = f.shape[0]
        if nf == 0:
            raise InputError("FRF data have no frequency line")
        if not np.all(np.isfinite(f)) or np.any(f <= 0):
            raise InputError("FRF frequencies must be finite and positive [Hz]")
        if np.any(np.diff(f) <= 0):
            raise InputError("FRF frequencies must be strictly increasing")
        m, ne = self.sensors.n, self.excitations.n
        h = check_array("frf", self.frf, (m, ne, nf), "fciu").astype(complex)
        if not np.all(np.isfinite(h)):
            raise InputError("array 'frf' holds non-finite values")
        if not np.any(h != 0):
            raise InputError("array 'frf' is all zero")
        if self.quantity not in QUANTITIES:
            raise InputError(f"quantity '{self.quantity}' is not one of {QUANTITIES}")
        if self.estimator not in ESTIMATORS:
            raise InputError(f"estimator '{self.estimator}' is not one of {ESTIMATORS}")
        std = None
        if self.std is not None:
            std = check_array("std", self.std, (m, ne, nf), "fiu").astype(float)
            if not np.all(np.isfinite(std)) or np.any(std < 0):
                raise InputError("array 'std' must be finite and non-negative")
        w = np.full(nf, 1.0 / nf) if self.weights is None else check_array("weights", self.weights, (nf,), "fiu")
        w = np.asarray(w, float)
        if not np.all(np.isfinite(w)) or np.any(w < 0) or w.sum() <= 0:
            raise InputError("frequency weights must be finite, non-negative and not all zero")
        object.__setattr__(self, "frequencies_hz", f)
        object.__setattr__(self, "frf", h)
        object.__setattr__(self, "std", std)
        object.__setattr__(self, "weights", w / w.sum())

    @property
    def n_freq(self) -> int:
        return int(self.frequencies_hz.shape[0])

    @property
    def n_excitations(self) -> int:
        return self.excitations.n

    @property
    def omega(self) -> np.ndarray:
        """Circular frequencies [rad/s], shape (n_freq,)."""
        return 2 * np.pi * self.frequencies_hz

    def _to_displacement(self, a: np.ndarray) -> np.ndarray:
        w = self.omega[None, None, :]
        if self.quantity == "velocity":
            return a / (1j * w)
        if self.quantity == "acceleration":
            return a / (-(w**2))
        return a

    def displacement_frf(self) -> np.ndarray:
        """Receptances [m/N], shape (m, n_exc, n_freq)."""
        return self._to_displacement(self.frf)

    def displacement_std(self) -> np.ndarray | None:
        """Standard deviations of the receptances [m/N], or None."""
        return None if self.std is None else np.abs(self._to_displacement(self.std))

    def load_matrix(self, dofmap: DofMap) -> sp.csr_matrix:
        """Unit loads of the excitations on the free DOFs, shape (n_free, n_exc) (= Pi_F^T)."""
        return self.excitations.observation(dofmap).T.tocsr()

    # ------------------------------------------------------------ edits return new objects
    def select_frequencies(self, idx) -> "FRFData":
        """A copy with a subset of the lines (weights renormalised)."""
        idx = np.atleast_1d(np.asarray(idx, dtype=np.int64))
        if idx.size == 0:
            raise InputError("no frequency line selected")
        idx = np.unique(idx)
        return dataclasses.replace(self, frequencies_hz=self.frequencies_hz[idx], frf=self.frf[:, :, idx],
                                   std=None if self.std is None else self.std[:, :, idx], weights=self.weights[idx])

    def select_band(self, f_min: float, f_max: float) -> "FRFData":
        """A copy with the lines in [f_min, f_max] Hz."""
        keep = np.nonzero((self.frequencies_hz >= f_min) & (self.frequencies_hz <= f_max))[0]
        if keep.size == 0:
            raise InputError(f"no FRF line between {f_min:g} and {f_max:g} Hz")
        return self.select_frequencies(keep)

    def remove_sensors(self, labels) -> "FRFData":
        """A copy without the given response channels."""
        drop = set(self.sensors.index(labels))
        keep = np.array([i for i in range(self.sensors.n) if i not in drop], dtype=np.int64)
        if keep.size == 0:
            raise InputError("removing these sensors leaves no sensor")
        return dataclasses.replace(self, frf=self.frf[keep], sensors=self.sensors.subset(keep),
                                   std=None if self.std is None else self.std[keep])

    def scale_sensors(self, labels, factors) -> "FRFData":
        """A copy with channels multiplied by ``factors`` (a gain or sign correction)."""
        idx = self.sensors.index(labels)
        h = self.frf.copy()
        h[idx] *= np.asarray(factors, dtype=float).reshape(-1, 1, 1)
        sd = None
        if self.std is not None:  # the standard deviations follow the gain
            sd = self.std.copy()
            sd[idx] *= np.abs(np.asarray(factors, dtype=float)).reshape(-1, 1, 1)
        return dataclasses.replace(self, frf=h, std=sd)

    def swap_sensors(self, a: str, b: str) -> "FRFData":
        """A copy with the readings of two channels exchanged (a cabling correction)."""
        i, j = self.sensors.index([a, b])
        h = self.frf.copy()
        h[[i, j]] = h[[j, i]]
        return dataclasses.replace(self, frf=h)


def resonance_lines(data: FRFData, *, max_peaks: int = 12, per_peak: int = 3, prominence: float = 0.05) -> np.ndarray:
    """Indices of the FRF lines to use: the resonances and their half-power points.

    The resonances are the peaks of the summed receptance modulus over every channel and
    excitation (a mode indicator); for each, the line at the peak and ``per_peak - 1`` lines
    within its half-power band (where the modulus is above peak / sqrt(2)), spread evenly.
    Anti-resonances (the minima, where the FRF is mostly noise) are never chosen. Peaks lower
    than ``prominence`` times the highest one (after scaling by frequency squared, so that high
    modes of a receptance are not drowned), or less than twice the minima on either side, are
    ignored.

    Parameters
    ----------
    data : FRFData
    max_peaks : int
        At most this many resonances, the strongest.
    per_peak : int
        Lines per resonance (1: the peak only).
    prominence : float

    Returns
    -------
    ndarray of int
        Sorted line indices (use :meth:`FRFData.select_frequencies`).

    Examples
    --------
    >>> f = np.linspace(1, 100, 991)
    >>> h = (1 / (30.0**2 - f**2 + 0.02j * 30.0**2))[None, None, :]
    >>> s = Sensors(["a"], [1], [[0, 1, 0]])
    >>> d = FRFData(f, h, s, s)
    >>> d.frequencies_hz[resonance_lines(d)]
    array([29.8, 30. , 30.3])
    """
    if per_peak < 1 or max_peaks < 1:
        raise InputError("per_peak and max_peaks must be at least 1")
    from scipy.signal import find_peaks

    h = np.abs(data.displacement_frf()).sum(axis=(0, 1)) * data.frequencies_hz**2
    n = h.size
    if n < 3:
        return np.arange(n)
    # a resonance stands out of its surroundings: at least twice the higher of the minima around it
    # (log prominence log 2); the wiggles of the summed modulus between modes do not
    peaks, _ = find_peaks(np.log(np.concatenate([[0.5 * h[0]], h, [0.5 * h[-1]]])), prominence=np.log(2.0))
    peaks = [int(k) - 1 for k in peaks]
    if not peaks:
        return np.array([int(np.argmax(h))])
    peaks = [k for k in peaks if h[k] >= prominence * max(h[p] for p in peaks)]
    peaks = sorted(sorted(peaks, key=lambda k: -h[k])[:max_peaks])
    out = set()
    for k in peaks:
        lo = k
        while lo > 0 and h[lo - 1] >= h[k] / np.sqrt(2) and h[lo - 1] <= h[lo]:
            lo -= 1
        hi = k
        while hi < n - 1 and h[hi + 1] >= h[k] / np.sqrt(2) and h[hi + 1] <= h[hi]:
            hi += 1
        out.add(k)
        if per_peak > 1:
            side = (per_peak - 1) // 2
            left = np.unique(np.round(np.linspace(lo, k, side + 1)).astype(int))[:-1] if k > lo else []
            right = np.unique(np.round(np.linspace(k, hi, per_peak - 1 - side + 1)).astype(int))[1:] if hi > k else []
            out.update(int(x) for x in left)
            out.update(int(x) for x in right)
    return np.array(sorted(out), dtype=np.int64)
