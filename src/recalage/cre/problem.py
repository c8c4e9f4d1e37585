"""The CRE of a model against modal data: indicators (eqs. 9-20), cost J(k) and its gradient."""

from __future__ import annotations

import logging
from concurrent.futures import Executor
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..correlation.correlate import Correlation, correlate
from ..executors import run_all
from ..fe.eigen import modes
from ..measurement.modal_data import ModalData
from ..model.model import Model
from ..progress import Progress, ProgressHooks
from . import formulas
from .checks import check_energies, check_parameters
from .norms import measurement_norms
from .settings import CRESettings
from .system import MeasuredMode, ModeSystem, cost_mode, evaluate_mode

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class CREResult:
    """Indicators of the CRE of a model against a test.

    Relative quantities are in units of xi_r^2 = xi^2 / D^2 (dimensionless); percentages as in
    the paper: xi_j[%] = 100 sqrt(xi_r,j^2), xi_T[%] = 100 sqrt(sum_j z_j xi_r,j^2).

    Attributes
    ----------
    mode_labels : ndarray of str, shape (N,)
    f_test : ndarray, shape (N,)
        Measured frequencies [Hz].
    weights : ndarray, shape (N,)
        z_j, summing to 1.
    xi2, e2, D2 : ndarray, shape (N,)
        CRE, modified CRE and normaliser of each mode, computed with each measured shape
        normalised by a power of two (multiply by ``shape_scale**2`` for the data's scale); every
        relative indicator is a ratio to D2 and does not depend on the scale.
    substructure_names : tuple of str
        Names of the substructures, the rows of ``substructure`` (``substructures`` is an alias).
    substructure : ndarray, shape (n_sub, N)
        Relative CRE of each substructure (eq. 12); columns add up to xi_r^2.
    element_ids : ndarray, shape (n_elem,)
    element : ndarray, shape (n_elem, N)
        Relative CRE of each element (empty for a model without element matrices).
    sensor_labels : ndarray of str, shape (m,)
    sensor : ndarray, shape (m, N)
        Sensor indicator (eq. 20), G_ss |(Pi U - Ut)_s|^2 / D^2.
    U, V, W : ndarray, shape (n_dof, N)
        Admissible fields, in the units of the measured displacement shapes.
    correlation : Correlation or None
        Model modes paired with the test modes (MAC, Delta f).
    parameters : dict
        Parameter values the result was computed at.
    shape_scale : ndarray, shape (N,), optional
        The power of two each measured displacement shape was divided by before solving (undone in
        U, V, W).
    """

    mode_labels: np.ndarray
    f_test: np.ndarray
    weights: np.ndarray
    xi2: np.ndarray
    e2: np.ndarray
    D2: np.ndarray
    substructure_names: tuple
    substructure: np.ndarray
    element_ids: np.ndarray
    element: np.ndarray
    sensor_labels: np.ndarray
    sensor: np.ndarray
    U: np.ndarray
    V: np.ndarray
    W: np.ndarray
    correlation: Correlation | None
    parameters: dict
    shape_scale: np.ndarray | None = field(default=None, kw_only=True)  # kw-only: subclasses add fields

    # ------------------------------------------------------------------ derived indicators
    @property
    def substructures(self) -> tuple:
        """The substructure names (as ``Model.substructures``): ``substructure_names``."""
        return self.substructure_names

    @property
    def xi_r2(self) -> np.ndarray:
        """Relative CRE per mode, xi^2 / D^2, shape (N,)."""
        return self.xi2 / self.D2

    @property
    def xi(self) -> np.ndarray:
        """Per-mode CRE [%], 100 sqrt(xi_r^2)."""
        return 100 * np.sqrt(np.clip(self.xi_r2, 0, None))

    @property
    def xi_T(self) -> float:
        """Global CRE [%] over the modes (eq. 14)."""
        return float(100 * np.sqrt(max(float(self.weights @ self.xi_r2), 0.0)))

    @property
    def J(self) -> float:
        """Cost sum_j z_j e_j^2 / D_j^2 (eq. 16)."""
        return float(self.weights @ (self.e2 / self.D2))

    @property
    def substructure_T(self) -> np.ndarray:
        """Substructure contributions weighted over modes (eq. 15), shape (n_sub,)."""
        return self.substructure @ self.weights

    @property
    def element_T(self) -> np.ndarray:
        """Element contributions weighted over modes, shape (n_elem,)."""
        return self.element @ self.weights if self.element.size else np.zeros(0)

    @property
    def sensor_T(self) -> np.ndarray:
        """Sensor indicator weighted over modes, shape (m,)."""
        return self.sensor @ self.weights

    def mode_table_rows(self) -> list[dict]:
        """Per mode: label, f_test, f_model, delta_f [%], MAC, xi [%] (None where unpaired)."""
        rows = []
        for j in range(self.f_test.shape[0]):
            row = {"mode": str(self.mode_labels[j]), "f_test": float(self.f_test[j]), "f_model": None,
                   "delta_f": None, "mac": None, "xi": float(self.xi[j])}
            if self.correlation is not None:
                p = self.correlation.pairing
                hit = np.nonzero(p.test_index == j)[0]
                if hit.size:
                    k = hit[0]
                    row.update(f_model=float(p.f_model[k]), delta_f=float(p.delta_f[k]), mac=float(p.mac[k]))
            rows.append(row)
        return rows

    def to_dict(self) -> dict:
        """JSON-ready summary: xi_T, per-mode table, substructure and sensor contributions."""
        return {
            "xi_T": self.xi_T,
            "J": self.J,
            "modes": self.mode_table_rows(),
            "substructures": {s: float(v) for s, v in zip(self.substructure_names, self.substructure_T)},
            "sensors": {s: float(v) for s, v in zip(self.sensor_labels, self.sensor_T)},
            "parameters": dict(self.parameters),
        }


@dataclass(frozen=True)
class CostResult:
    """J(k) = sum_j z_j e_j^2 / D_j^2 and its exact gradient.

    Attributes
    ----------
    J : float
    gradient : ndarray, shape (n_par,)
        dJ/dk for every model parameter (in the parameters' own units).
    xi_T : float
        Global CRE [%] at these parameters.
    e2, D2, xi2 : ndarray, shape (N,)
    """

    J: float
    gradient: np.ndarray
    xi_T: float
    e2: np.ndarray
    D2: np.ndarray
    xi2: np.ndarray

    @classmethod
    def of(cls, weights: np.ndarray, e: formulas.Energies, gradient: np.ndarray) -> "CostResult":
        """The cost of energies ``e`` (per mode) with weights z_j and the gradient dJ/dk."""
        return cls(float(weights @ (e.e2 / e.D2)), gradient, formulas.xi_total(weights, e.xi2, e.D2),
                   e.e2, e.D2, e.xi2)


class CREProblem:
    """A model paired with modal data and CRE settings.

    The measurement norms G_j are computed once, at the model's parameter values when the
    problem is created (or from ``norms``), and held fixed: J(k) and its gradient refer to them.

    Parameters
    ----------
    model : Model
    data : ModalData
    settings : CRESettings, optional
    norms : ndarray, shape (m, m) or (N, m, m), optional
        User norm (with ``settings.norm == "user"``) or precomputed norms.
    executor : concurrent.futures.Executor, optional
        Runs the per-mode solves (sequential by default).
    progress : ProgressHooks or callable, optional
        The hooks' ``modes`` counter ``(done, total)`` as each mode's solve finishes; a callable
        ``progress(text)`` receives them as lines (:mod:`recalage.progress`).

    Examples
    --------
    The paper's beam (+10 % stiffness in group 7, sensor 10 with a gain of 1.5):

    >>> from recalage.examples.registry import load_example
    >>> ex = load_example("beam")
    >>> p = CREProblem(ex.model, ex.data)
    >>> r = p.evaluate()
    >>> round(r.xi_T, 3), r.substructure_names[int(r.substructure_T.argmax())], r.sensor_labels[int(r.sensor_T.argmax())]
    (0.708, '7', '10')
    >>> c = p.cost()
    >>> round(c.J, 8) == round(r.J, 8), c.gradient.shape
    (True, (18,))
    """

    def __init__(self, model: Model, data: ModalData, settings: CRESettings | None = None, *,
                 norms: np.ndarray | None = None, executor: Executor | None = None,
                 progress: Progress = None):
        self.model = model
        self.data = data
        self.settings = settings or CRESettings()
        self.executor = executor
        self.hooks = ProgressHooks.of(progress, legacy="modes")
        self.progress = self.hooks.solves(data)  # the per-solve counter (done, total) or None
        check_parameters(model)
        self.Pi = data.sensors.observation(model.dofmap)
        with np.errstate(over="ignore", under="ignore"):
            self.ut = data.displacement_shapes()  # in the data's units (noise directions, bootstrap)
        # what is solved: each measured shape normalised by a power of two (exact), so that results do
        # not depend on its scale (xi_r^2 = xi^2/D^2 is scale-free; fields are scaled back)
        self.ut_normalised, self.ut_scale = data.normalised_displacement_shapes()
        if norms is not None and self.settings.norm != "user":
            G = np.asarray(norms, float)
            self.G = np.broadcast_to(G, (data.n_modes,) + G.shape[-2:]).copy()
        else:
            self.G = measurement_norms(model, data.sensors, self.Pi, data.omega, self.settings, user=norms)

    def with_data(self, data: ModalData) -> "CREProblem":
        """The same problem with other data (e.g. after a sensor correction); norms recomputed."""
        return CREProblem(self.model, data, self.settings, executor=self.executor, progress=self.hooks)

    def _run(self, fn, values):
        """fn(system, mode, model, theta) for every mode through the executor; per-mode progress.

        The arguments every mode shares are the same objects in every task (an executor that
        sends large arguments once sends them once); fn is a module-level function (it pickles).
        """
        m = self.model
        v = m.parse(values)
        theta = m.theta(v)
        ops = m.matrices
        K, M = ops["K"].assemble(theta.k), ops["M"].assemble(theta.m)
        s = self.settings
        system = ModeSystem(K, M, self.Pi, s.c, s.gamma, s.form, s.solver)
        tasks = [(system, MeasuredMode(self.G[j], self.ut_normalised[:, j], float(self.data.omega[j])), m, theta)
                 for j in range(self.data.n_modes)]
        sols = run_all(self.executor, fn, tasks, on_done=self.progress)
        check_energies([o.xi2 for o in sols], [o.e2 for o in sols], [o.D2 for o in sols], self.data, v, m)
        return v, theta, K, M, sols

    def evaluate(self, values=None, *, n_model_modes: int | None = None, element_maps: bool = True) -> CREResult:
        """All indicators at the given parameter values (default: the model's).

        Parameters
        ----------
        values : array_like or dict, optional
        n_model_modes : int, optional
            Model modes computed for the correlation (default N + max(4, N/2)); 0 skips it.
        element_maps : bool
            Compute the per-element map (default); False leaves ``element`` empty (shape (0, N))
            where only the global, substructure and sensor indicators are needed.
        """
        v, theta, K, M, sols = self._run(evaluate_mode, values)
        f = formulas.stack_fields([s.fields for s in sols])
        e = formulas.Energies(np.array([s.xi2 for s in sols]), np.array([s.D2 for s in sols]),
                              np.array([s.e2 for s in sols]))
        pieces = {name: np.column_stack([s.pieces[name] for s in sols]) for name in sols[0].pieces}
        sensor = np.column_stack([s.sensor for s in sols])
        return self._result(v, theta, f, e, pieces, sensor, K, M, n_model_modes, element_maps)

    def _result(self, v, theta, f: formulas.ModeFields, e: formulas.Energies, pieces: dict, sensor: np.ndarray,
                K, M, n_model_modes: int | None, element_maps: bool) -> CREResult:
        """The :class:`CREResult` of the fields of all modes (full and reduced problems alike)."""
        m = self.model
        D2 = e.D2
        N = D2.shape[0]
        sub = formulas.substructure_energies(m.matrices, pieces) / D2
        if element_maps and m.elements is not None:
            elem = formulas.element_energies(f, m, theta) / D2
            eids = m.elements.ids
        else:
            elem, eids = np.zeros((0, N)), np.zeros(0, dtype=np.int64)
        n_mod = self.data.n_modes + max(4, self.data.n_modes // 2) if n_model_modes is None else n_model_modes
        corr = self._correlation(K, M, n_mod) if n_mod else None
        return CREResult(
            mode_labels=self.data.mode_labels, f_test=self.data.frequencies_hz, weights=self.data.weights,
            xi2=e.xi2, e2=e.e2, D2=D2,
            substructure_names=m.substructures, substructure=sub, element_ids=eids, element=elem,
            sensor_labels=self.data.sensors.labels, sensor=sensor / D2,
            U=self._data_units(f.U), V=self._data_units(f.V), W=self._data_units(f.W), correlation=corr,
            parameters={p.name: float(x) for p, x in zip(m.parameters, v)}, shape_scale=self.ut_scale.copy(),
        )

    def _data_units(self, X: np.ndarray) -> np.ndarray:
        """Fields of the normalised shapes (columns = modes) back in the units of the measured shapes."""
        with np.errstate(over="ignore"):
            return X * self.ut_scale[None, :]

    def _correlation(self, K, M, n_modes: int) -> Correlation:
        """Model modes paired with the test modes."""
        mm = modes(K, M, min(n_modes, self.model.n_dof),
                   solver=self.settings.solver if self.settings.solver != "dense" else "auto")
        return correlate(self.Pi @ mm.shapes, mm.frequencies_hz, self.data)

    def cost(self, values=None) -> CostResult:
        """J(k) and dJ/dk (envelope theorem for e^2, one adjoint solve per mode for D^2)."""
        *_, sols = self._run(cost_mode, values)
        z = self.data.weights
        e = formulas.Energies(np.array([s.xi2 for s in sols]), np.array([s.D2 for s in sols]),
                              np.array([s.e2 for s in sols]))
        grad = np.zeros(len(self.model.parameters))
        for zj, s in zip(z, sols):
            grad += zj * (s.grad_e2 * s.D2 - s.e2 * s.grad_D2) / s.D2**2
        return CostResult.of(z, e, grad)
