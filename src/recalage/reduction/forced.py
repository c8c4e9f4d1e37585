"""A reduced basis for the CRE on FRFs (docs/method.md, "Forced vibration and damping").

The fields of the forced CRE at a line w solve systems in Z(w) = K + i E(w) - w^2 M whose loads
are the excitations (Pi_F^T f) and the sensor data (Pi^T G Ut). The basis is the free-vibration
one (:class:`~recalage.reduction.AdaptiveBasis`: the undamped modes and the static responses
K^-1 Pi^T) with, in addition,

- the static responses to the excitations, K^-1 Pi_F^T (the forced part of the response);
- for each parameter of a correction, K^-1 (dK/dk) Phi, K^-1 (dM/dk) Phi w^2 and, for the
  damping parameters, K^-1 (dD/dk) Phi and K^-1 (dC/dk) Phi w (the responses to the pieces,
  which follow the correction to first order);

and the damping matrices C and D projected like K and M (a damped :class:`ReducedModel`). The
reduced problem is a :class:`~recalage.cre.forced.ForcedCREProblem` on the reduced model with the
full model's frozen norms (G of the lines, G_F): Galerkin projection keeps the saddle structure,
so the energies, indicators, exact gradient, noise floor and intervals are those of the reduced
functional with the same code.

As the ``adapter`` of :func:`recalage.updating.update` it is extended for the parameters of each
correction and rebuilt at the corrected values (:class:`AdaptiveBasis`); :func:`forced_adapter`
switches it on for models above :data:`REDUCE_ABOVE` DOF.
"""

from __future__ import annotations

import logging
from typing import Sequence

import numpy as np

from ..cre.forced import ForcedCREProblem
from ..cre.settings import CRESettings
from ..measurement.frf_data import FRFData
from ..measurement.modal_data import Sensors
from ..model.model import Model
from .adaptive import AdaptiveBasis

log = logging.getLogger(__name__)

#: models with more free DOFs than this are updated on FRFs through a :class:`ForcedBasis`
REDUCE_ABOVE = 5000


def _channels(sensors: Sensors, excitations: Sensors) -> Sensors:
    """One set of channels: the sensors and the excitation points (labels made unique)."""
    return Sensors(np.concatenate([[f"s:{l}" for l in sensors.labels], [f"f:{l}" for l in excitations.labels]]),
                   np.concatenate([sensors.nodes, excitations.nodes]),
                   np.concatenate([sensors.directions, excitations.directions]),
                   np.concatenate([sensors.rotational, excitations.rotational]))


class ForcedBasis(AdaptiveBasis):
    """The adaptive reduced basis of a damped model for FRF data.

    Parameters
    ----------
    model : Model
        Full-order model (damped or not).
    sensors, excitations : Sensors
        Response channels and force points: the static responses to unit loads at both are in
        the basis.
    n_modes : int
        Lowest undamped modes in the basis; take them beyond the highest FRF line (default 20).
    **kwargs
        As :class:`AdaptiveBasis` (``values``, ``n_parameter_modes``, ``tol``, ``solver``,
        ``rebuild_tol``, ``rebuild_modes``, ``progress``, ``executor``, ...).
    """

    def __init__(self, model: Model, sensors: Sensors, excitations: Sensors, *, n_modes: int = 20, **kwargs):
        self.excitations = excitations
        super().__init__(model, _channels(sensors, excitations), n_modes=n_modes, **kwargs)

    def _parameter_vectors(self, names: Sequence[str]) -> np.ndarray:
        X = super()._parameter_vectors(names)
        m = self.model
        fams = m.matrices
        if "C" not in fams and "D" not in fams:
            return X
        Phi = self._phi[:, :min(self.n_parameter_modes, self._phi.shape[1])]
        K, M = m.stiffness(), m.mass()
        w = np.sqrt(np.clip(np.einsum("ij,ij->j", Phi, K @ Phi) / np.einsum("ij,ij->j", Phi, M @ Phi), 0, None))
        th = m.theta()
        loads = []
        for p in m.parameter_index(list(names)):
            for name, scale in (("D", None), ("C", w)):
                if name not in fams:
                    continue
                jac = th.jacobians[name][:, p]
                if not np.any(jac != 0):
                    continue
                L = fams[name].assemble(jac) @ Phi
                loads.append(L if scale is None else L * scale)
        if not loads:
            return X
        Y = np.asarray(self._fac.solve(np.column_stack(loads))).reshape(m.n_dof, -1)
        return np.column_stack([X, Y]) if X.shape[1] else Y

    def problem(self, data: FRFData, settings: CRESettings | None = None, *, norms: np.ndarray | None = None,
                force_norm: np.ndarray | None = None) -> ForcedCREProblem:
        """The reduced forced CRE problem on the current basis (give the full problem's norms)."""
        return ForcedCREProblem(self.reduced, data, settings, norms=norms, force_norm=force_norm)


def modes_for_band(model: Model, f_max_hz: float, *, factor: float = 1.5, at_least: int = 20,
                   at_most: int = 200) -> int:
    """The number of undamped modes below ``factor`` x the highest line (a Lanczos count), bounded."""
    from ..fe.eigen import modes

    K, M = model.stiffness(), model.mass()
    k = min(at_least, model.n_dof - 1)
    while True:
        md = modes(K, M, k)
        if md.frequencies_hz[-1] > factor * f_max_hz or k >= at_most or k >= model.n_dof - 2:
            return int(min(max(np.count_nonzero(md.frequencies_hz <= factor * f_max_hz) + 4, at_least), at_most))
        k = min(2 * k, at_most, model.n_dof - 2)


def reduced_forced_problem(problem: ForcedCREProblem, *, n_modes: int | None = None, progress=None,
                           executor=None, **kwargs) -> tuple[ForcedCREProblem, ForcedBasis]:
    """(reduced problem, basis): ``problem`` on a :class:`ForcedBasis` with its frozen norms.

    ``n_modes`` defaults to the modes below 1.5 x the highest FRF line (at least 20,
    :func:`modes_for_band`).
    """
    if n_modes is None:
        n_modes = modes_for_band(problem.model, float(problem.data.frequencies_hz.max()))
    basis = ForcedBasis(problem.model, problem.data.sensors, problem.data.excitations, n_modes=n_modes,
                        progress=progress, executor=executor, **kwargs)
    return problem.with_model(basis.reduced), basis


def forced_adapter(problem, *, above: int | None = None, say=None, executor=None):
    """(problem, adapter) for :func:`recalage.updating.update`: an FRF problem on a model with more
    than ``above`` DOF (default :data:`REDUCE_ABOVE`) is reduced on a :class:`ForcedBasis` (the
    adapter); otherwise (problem, None)."""
    above = REDUCE_ABOVE if above is None else int(above)
    if not isinstance(problem, ForcedCREProblem) or problem.model.n_dof <= above:
        return problem, None
    red, basis = reduced_forced_problem(problem, progress=say, executor=executor)
    if say is not None:
        say(f"reduced basis for the FRF CRE: {basis.reduced.n_basis} vectors ({basis.families}) for "
            f"{problem.model.n_dof} DOF")
    return red, basis
