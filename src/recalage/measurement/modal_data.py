"""Measured modal data: frequencies, shapes at sensors, the sensors themselves."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..errors import InputError, check_array, shown
from ..fe.dofs import DofMap

QUANTITIES = ("displacement", "velocity", "acceleration")

#: Accepted measured frequencies [Hz] (docs/inputs.md): from a period of 11.6 days to 1 GHz. A
#: structural modal test lies far inside; a value outside is a unit or file error, and its square
#: (w^2 in K - w^2 M and in the kinetic norm) would over- or underflow before 1e+-154.
FREQUENCY_RANGE_HZ = (1e-6, 1e9)


def _peak(a: np.ndarray) -> np.ndarray:
    """Largest |real| or |imaginary| part of each column: a scale that never overflows."""
    p = np.max(np.abs(a.real), axis=0)
    if np.iscomplexobj(a):
        p = np.maximum(p, np.max(np.abs(a.imag), axis=0))
    return p


@dataclass(frozen=True)
class Sensors:
    """Measurement channels.

    Attributes
    ----------
    labels : ndarray of str, shape (m,)
        Unique channel labels (e.g. ``"10"`` or ``"101:+Y"``).
    nodes : ndarray of int, shape (m,)
        FE node id each channel sits on.
    directions : ndarray, shape (m, 3)
        Unit direction cosines in the basic system (oblique sensors allowed).
    rotational : ndarray of bool, shape (m,)
        True for a rotation channel (R1..R3), false for a translation.
    """

    labels: np.ndarray
    nodes: np.ndarray
    directions: np.ndarray
    rotational: np.ndarray | None = None

    def __post_init__(self):
        lab = np.asarray(self.labels).astype(str)
        m = check_array("sensors.labels", lab, (None,)).shape[0]
        nodes = check_array("sensors.nodes", self.nodes, (m,), "iu")
        d = check_array("sensors.directions", self.directions, (m, 3), "fiu").astype(float)
        big = np.max(np.abs(d), axis=1) if m else np.zeros(0)
        if np.any(big == 0):
            raise InputError(f"sensor '{lab[np.argmin(big)]}' has a zero direction vector")
        d = d / big[:, None]  # scaled first: a direction of 1e200 would overflow its norm to inf
        norm = np.linalg.norm(d, axis=1)
        rot = np.zeros(m, bool) if self.rotational is None else np.asarray(self.rotational, bool)
        if rot.shape != (m,):
            raise InputError(f"array 'sensors.rotational' has shape {rot.shape}, expected ({m},)")
        u, c = np.unique(lab, return_counts=True)
        if np.any(c > 1):
            raise InputError(f"sensor label '{u[c > 1][0]}' is used by {c[c > 1][0]} channels")
        object.__setattr__(self, "labels", lab)
        object.__setattr__(self, "nodes", nodes.astype(np.int64))
        object.__setattr__(self, "directions", d / norm[:, None])
        object.__setattr__(self, "rotational", rot)

    @property
    def n(self) -> int:
        return int(self.labels.shape[0])

    def index(self, labels) -> np.ndarray:
        """Positions of channels by label; an unknown label raises InputError."""
        pos = {l: i for i, l in enumerate(self.labels)}
        out = []
        for l in np.atleast_1d(np.asarray(labels).astype(str)):
            if l not in pos:
                raise InputError(f"unknown sensor {shown(str(l))}")
            out.append(pos[l])
        return np.asarray(out, dtype=np.int64)

    def subset(self, idx) -> "Sensors":
        return Sensors(self.labels[idx], self.nodes[idx], self.directions[idx], self.rotational[idx])

    def _observation(self, dofmap: DofMap) -> tuple[sp.csr_matrix, list[tuple[int, str]]]:
        """Pi and the channels it cannot observe: (index, reason) for a DOF the model lacks or
        a channel whose every measured component is constrained (an empty row of Pi)."""
        rows, cols, vals, problems = [], [], [], []
        names = ("T1", "T2", "T3", "R1", "R2", "R3")
        for i in range(self.n):
            for c in range(3):
                d = self.directions[i, c]
                if abs(d) < 1e-12:
                    continue
                comp = c + (3 if self.rotational[i] else 0)
                try:
                    r = dofmap.raw_index(self.nodes[i], comp)[0]
                except InputError as exc:
                    problems.append((i, str(exc)))
                    break
                rows.append(i)
                cols.append(r)
                vals.append(d)
        R = sp.csr_matrix((vals, (rows, cols)), shape=(self.n, dofmap.n_raw))
        Pi = (R @ dofmap.T).tocsr()
        Pi.eliminate_zeros()
        bad = {i for i, _ in problems}
        empty = np.diff(Pi.indptr) == 0
        for i in np.nonzero(empty)[0]:
            if int(i) in bad:
                continue
            comps = [names[c + (3 if self.rotational[i] else 0)] for c in range(3) if abs(self.directions[i, c]) >= 1e-12]
            problems.append((int(i), f"node {int(self.nodes[i])}, component {'/'.join(comps)} is constrained in "
                                     "the model (SPC, clamp or AUTOSPC): its reading cannot be compared"))
        return Pi, sorted(problems)

    def unobservable(self, dofmap: DofMap) -> list[tuple[str, str]]:
        """Channels the model cannot observe, as (label, reason): a DOF it lacks or a constrained one."""
        return [(str(self.labels[i]), why) for i, why in self._observation(dofmap)[1]]

    def observation(self, dofmap: DofMap) -> sp.csr_matrix:
        """Observation matrix Pi, shape (m, n_free): channel values = Pi @ u_free.

        A direction cosine of zero needs no DOF; a non-zero one on a DOF that the model lacks, or
        a channel on constrained DOFs only (an empty row), raises InputError naming the channel,
        the node and the component (:meth:`unobservable` lists them all).
        """
        Pi, problems = self._observation(dofmap)
        if problems:
            i, why = problems[0]
            more = f" ({len(problems) - 1} more channels alike)" if len(problems) > 1 else ""
            raise InputError(f"sensor '{self.labels[i]}': {why}{more}")
        return Pi


@dataclass(frozen=True)
class ModalData:
    """Identified modes of a test.

    Attributes
    ----------
    frequencies_hz : ndarray, shape (n_modes,)
        Measured eigenfrequencies [Hz] (the reliable data).
    shapes : ndarray, shape (m, n_modes), real or complex
        Mode shapes at the sensors (any scale, sign or phase).
    sensors : Sensors
    mode_labels : ndarray of str, shape (n_modes,), optional
    weights : ndarray, shape (n_modes,), optional
        z_j >= 0; normalised to sum 1 (default 1/n_modes).
    quantity : {"displacement", "velocity", "acceleration"}
        What the shapes measure; only their scale depends on it.
    std : ndarray, shape (m, n_modes), optional
        Standard deviation of each reading's noise, in the units of ``shapes`` (from a test that
        gives it, e.g. repeated runs); used by the noise floor and the parameter intervals
        (:mod:`recalage.cre.noise`).
    damping_ratios : ndarray, shape (n_modes,), optional
        Identified viscous damping ratio zeta of each mode (UFF 55 complex modes: -Re(lambda) /
        |lambda|), in [0, 1); ``frequencies_hz`` are then the undamped ones, |lambda| / 2 pi.
        Kept for the FRF side (modal damping of a modal-superposition model); the free-vibration
        CRE does not use it.
    """

    frequencies_hz: np.ndarray
    shapes: np.ndarray
    sensors: Sensors
    mode_labels: np.ndarray | None = None
    weights: np.ndarray | None = None
    quantity: str = "displacement"
    std: np.ndarray | None = None
    damping_ratios: np.ndarray | None = None

    def __post_init__(self):
        f = check_array("frequencies_hz", self.frequencies_hz, (None,), "fiu").astype(float)
        n = f.shape[0]
        if n == 0:
            raise InputError("modal data has no mode")
        if np.any(f <= 0):
            raise InputError(f"mode {int(np.argmin(f)) + 1} has a non-positive frequency {f.min():g} Hz")
        lo, hi = FREQUENCY_RANGE_HZ
        out = (f < lo) | (f > hi)
        if np.any(out):
            j = int(np.argmax(out))
            raise InputError(f"mode {j + 1} has the frequency {f[j]:g} Hz, outside [{lo:g}, {hi:g}] Hz "
                             "(a unit or file error?)")
        s = check_array("shapes", self.shapes, (self.sensors.n, n), "fciu")
        s = s.astype(complex if np.iscomplexobj(s) else float)
        empty = ~np.any(s != 0, axis=0)
        if np.any(empty):
            raise InputError(f"mode {int(np.argmax(empty)) + 1} has an all-zero (empty) shape")
        labels = np.array([str(j + 1) for j in range(n)]) if self.mode_labels is None else np.asarray(
            self.mode_labels).astype(str)
        if labels.shape != (n,):
            raise InputError(f"array 'mode_labels' has shape {labels.shape}, expected ({n},)")
        w = np.full(n, 1.0 / n) if self.weights is None else check_array("weights", self.weights, (n,), "fiu")
        w = np.asarray(w, float)
        if np.any(w < 0) or not 0 < w.sum() < np.inf:
            raise InputError("mode weights must be non-negative and not all zero")
        if self.quantity not in QUANTITIES:
            raise InputError(f"quantity '{self.quantity}' is not one of {QUANTITIES}")
        object.__setattr__(self, "frequencies_hz", f)
        object.__setattr__(self, "shapes", s)
        object.__setattr__(self, "mode_labels", labels)
        object.__setattr__(self, "weights", w / w.sum())
        if self.std is not None:
            sd = check_array("std", self.std, (self.sensors.n, n), "fiu").astype(float)
            if not np.all(np.isfinite(sd)) or np.any(sd < 0):
                raise InputError("array 'std' must hold finite, non-negative standard deviations")
            object.__setattr__(self, "std", sd)
        if self.damping_ratios is not None:
            z = check_array("damping_ratios", self.damping_ratios, (n,), "fiu").astype(float)
            bad = ~np.isfinite(z) | (z < 0) | (z >= 1)
            if np.any(bad):
                j = int(np.argmax(bad))
                raise InputError(f"mode {j + 1} has the damping ratio {z[j]:g}, outside [0, 1)")
            object.__setattr__(self, "damping_ratios", z)

    @property
    def n_modes(self) -> int:
        return int(self.frequencies_hz.shape[0])

    @property
    def omega(self) -> np.ndarray:
        """Circular frequencies [rad/s]."""
        return 2 * np.pi * self.frequencies_hz

    def displacement_shapes(self) -> np.ndarray:
        """Shapes converted to displacement (velocity / (i w), acceleration / (-w^2))."""
        if self.quantity == "velocity":
            return self.shapes / (1j * self.omega[None, :])
        if self.quantity == "acceleration":
            return self.shapes / (-(self.omega[None, :] ** 2))
        return self.shapes

    def normalised_displacement_shapes(self) -> tuple[np.ndarray, np.ndarray]:
        """Displacement shapes each scaled by a power of two to a largest component in [0.5, 1).

        The CRE indicators (xi_r^2 = xi^2 / D^2 and everything relative to D^2) do not depend on
        the scale of a measured shape, but the arithmetic does: shapes of 1e+-160 square beyond
        the double range. Solving with normalised shapes makes the result scale-free; a power of
        two keeps every operation exact, so in-range data give the same numbers to the last bit.
        Fields are scaled back by ``scale`` where a user reads them in the data's units.

        Returns
        -------
        shapes : ndarray, shape (m, n_modes)
            ``displacement_shapes() / scale``.
        scale : ndarray, shape (n_modes,)
            Powers of two; ``inf`` or ``0`` only where the displacement itself is not representable.
        """
        def ldexp(a, e):  # a * 2**e, exact, real or complex
            if np.iscomplexobj(a):
                return np.ldexp(a.real, e) + 1j * np.ldexp(a.imag, e)
            return np.ldexp(a, e)

        e0 = np.frexp(_peak(self.shapes))[1]
        s = ldexp(self.shapes, -e0[None, :])
        if self.quantity == "velocity":
            s = s / (1j * self.omega[None, :])
        elif self.quantity == "acceleration":
            s = s / (-(self.omega[None, :] ** 2))
        e1 = np.frexp(_peak(s))[1]
        with np.errstate(over="ignore", under="ignore"):
            return ldexp(s, -e1[None, :]), np.ldexp(1.0, e0 + e1)

    @property
    def complex(self) -> bool:
        """True when the shapes are complex (damped, identified modes)."""
        return bool(np.iscomplexobj(self.shapes))

    def complexity(self) -> np.ndarray:
        """Modal phase collinearity (MPC) of each shape, in [0, 1]: 1 for a normal (real up to a
        global phase) shape, 0 for a circular one; shape (n_modes,). Real shapes give 1.

        MPC = ((s_xx - s_yy)^2 + 4 s_xy^2) / (s_xx + s_yy)^2 with s the second moments of the
        real (x) and imaginary (y) parts of the shape (Pappa's modal phase collinearity).
        """
        x, y = self.shapes.real, (self.shapes.imag if self.complex else np.zeros_like(self.shapes))
        sxx, syy, sxy = (x * x).sum(0), (y * y).sum(0), (x * y).sum(0)
        return ((sxx - syy) ** 2 + 4 * sxy**2) / (sxx + syy) ** 2

    def realised(self) -> "ModalData":
        """Real shapes for the free-vibration CRE: each complex shape turned by the global phase
        that makes it most real (the principal axis of its points in the complex plane), then its
        real part. The damping ratios and the other fields are kept; real data are returned as
        they are.

        Examples
        --------
        >>> s = Sensors(["a", "b"], [1, 2], [[0, 1, 0], [0, 1, 0]])
        >>> d = ModalData([10.0], np.array([[1.0], [-2.0]]) * np.exp(0.7j), s, damping_ratios=[0.02])
        >>> np.round(d.realised().shapes.ravel(), 12), d.complexity().round(12)
        (array([-1.,  2.]), array([1.]))
        """
        if not self.complex:
            return self
        s = self.shapes
        # the phase t maximising |Re(e^{-it} s)|^2: half the argument of sum s^2
        t = 0.5 * np.angle((s * s).sum(axis=0))
        r = (s * np.exp(-1j * t)[None, :]).real
        sign = np.sign(r[np.argmax(np.abs(r), axis=0), np.arange(r.shape[1])])  # largest component positive
        return dataclasses.replace(self, shapes=r * np.where(sign == 0, 1.0, sign)[None, :])

    # ------------------------------------------------------------ edits return new objects
    def remove_sensors(self, labels) -> "ModalData":
        """A copy without the given channels."""
        drop = set(self.sensors.index(labels))
        keep = np.array([i for i in range(self.sensors.n) if i not in drop], dtype=np.int64)
        if keep.size == 0:
            raise InputError("removing these sensors leaves no sensor")
        return dataclasses.replace(self, shapes=self.shapes[keep], sensors=self.sensors.subset(keep),
                                   std=None if self.std is None else self.std[keep])

    def scale_sensors(self, labels, factors) -> "ModalData":
        """A copy with channels multiplied by ``factors`` (a gain or sign correction)."""
        idx = self.sensors.index(labels)
        s = self.shapes.copy()
        s[idx] *= np.asarray(factors, dtype=float).reshape(-1, 1)
        sd = None
        if self.std is not None:
            sd = self.std.copy()
            sd[idx] *= np.abs(np.asarray(factors, dtype=float)).reshape(-1, 1)
        return dataclasses.replace(self, shapes=s, std=sd)

    def swap_sensors(self, a: str, b: str) -> "ModalData":
        """A copy with the readings of two channels exchanged (a cabling correction)."""
        i, j = self.sensors.index([a, b])
        s = self.shapes.copy()
        s[[i, j]] = s[[j, i]]
        sd = None
        if self.std is not None:
            sd = self.std.copy()
            sd[[i, j]] = sd[[j, i]]
        return dataclasses.replace(self, shapes=s, std=sd)

    def select_modes(self, idx) -> "ModalData":
        """A copy with a subset of the modes (weights renormalised)."""
        idx = np.atleast_1d(np.asarray(idx, dtype=np.int64))
        return dataclasses.replace(self, frequencies_hz=self.frequencies_hz[idx], shapes=self.shapes[:, idx],
                                   mode_labels=self.mode_labels[idx], weights=self.weights[idx],
                                   std=None if self.std is None else self.std[:, idx],
                                   damping_ratios=None if self.damping_ratios is None else self.damping_ratios[idx])
