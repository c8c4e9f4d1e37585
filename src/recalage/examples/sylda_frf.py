"""The SYLDA-like structure on FRFs: stiffness and loss-factor errors, two shakers, at any size.

The initial model: the nominal SYLDA-like model (:mod:`recalage.examples.sylda`) with a loss
factor of 0.02 in every substructure. The truth: two stiffness errors of the paper's Table 4
(``K_ACU_beam`` x 0.76, ``ground_Ry`` x 0.41) and the loss factor of the composite lashing
``ACU_lashing`` at 0.06 (model 0.02). The test: accelerances of the 260 channels for a lateral
shaker at the top of the payload dummy (x) and an axial one on the adapter ring (z), 1 % noise of
each reading (complex Gaussian), no defective channel. The lines are chosen in the test's FRFs
(:func:`recalage.measurement.frf_data.resonance_lines`, three per resonance) on a 0.1 Hz preview
spectrum of 5-100 Hz made by modal superposition (modal loss factors from the damping's Rayleigh
quotients, residual flexibility); the measured values at the chosen lines are the truth's direct
(full-order) responses.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..fe.eigen import modes
from ..fe.frf import direct_response, modal_response
from ..measurement.frf_data import FRFData, resonance_lines
from ..measurement.modal_data import Sensors
from ..model.damping import damping_matrices, with_loss_factors
from ..model.model import Model
from .sylda import DEFAULT_DOF, planted_values, sylda_model, sylda_sensors

#: planted stiffness errors (fractions of the nominal values, from the paper's Table 4)
STIFFNESS = {"K_ACU_beam": 0.76, "ground_Ry": 0.41}
#: loss factor of the model (every substructure) and the truth's of ACU_lashing
ETA_MODEL, ETA_TRUE = 0.02, {"ACU_lashing": 0.06}
SEED = 5006


@dataclass(frozen=True)
class SyldaFRFExample:
    """Initial model, truth, FRF test and what was planted.

    Attributes
    ----------
    model, truth : Model
        Damped models (loss factor per substructure).
    data : FRFData
        Accelerances of the 260 channels for the two shakers at the chosen lines.
    planted : dict
        ``{"parameters": {name: true value}}``.
    preview : FRFData
        The 0.1 Hz preview spectrum the lines were chosen in (modal superposition).
    """

    model: Model
    truth: Model
    data: FRFData
    planted: dict
    preview: FRFData


def sylda_excitations(mesh) -> Sensors:
    """Two shakers: lateral (x) at azimuth 0 of the payload dummy's top ring, axial (z) at 45 deg
    on the adapter ring."""
    n = mesh.n_circ
    top = int(mesh.node(mesh.ring_at(10.0), 0))
    acu = int(mesh.node(mesh.ring_at(7.25), n // 8))
    return Sensors(np.array(["F_CUHt_X", "F_ACU_Z"]), np.array([top, acu]),
                   np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]))


#: channel faults of :func:`sylda_frf_example` with ``faults=True``: the modal SYLDA case's two sign errors
#: on the adapter ring and a gain of 1.4 on a CUH channel (:func:`recalage.examples.sylda.sylda_measurements`)
FAULTS = {"ACU:045R": -1.0, "ACU:180Z": -1.0, "CUHt:090R": 1.4}


def sylda_frf_example(dof: int = DEFAULT_DOF, *, n_lines: int = 50, noise: float = 0.01, seed: int = SEED,
                      f_range=(5.0, 100.0), solver: str = "auto", faults=None) -> SyldaFRFExample:
    """The SYLDA-like FRF case (see the module's docstring).

    Parameters
    ----------
    dof : int
        Target model size.
    n_lines : int
        At most this many FRF lines: three per resonance (the strongest), more per half-power band
        and weaker resonances where that gives fewer.
    noise : float
        Standard deviation of the complex noise as a fraction of each reading's modulus.
    seed : int
    f_range : (float, float)
        Band of the test [Hz].
    faults : dict or True, optional
        Channel label -> gain (-1 for a sign error) applied to the readings after the noise
        (``True``: :data:`FAULTS`); ``planted["defective_sensors"]`` lists them. Default none.
    """
    base, mesh = sylda_model(dof)
    model = with_loss_factors(base, ETA_MODEL)
    v = dict(zip(model.parameter_names, model.values))
    true = planted_values(model, STIFFNESS) | {f"eta_{s}": e for s, e in ETA_TRUE.items()}
    truth = model.with_values({**v, **true})
    sensors, exc = sylda_sensors(mesh), sylda_excitations(mesh)
    Pi = sensors.observation(truth.dofmap)
    F = exc.observation(truth.dofmap).T
    K, M = truth.stiffness(), truth.mass()
    _, D = damping_matrices(truth)
    # preview spectrum: modes to 1.5 x the band, modal loss factors phi^T D phi / phi^T K phi
    md = modes(K, M, 40, solver=solver)
    keep = md.frequencies_hz <= 1.5 * f_range[1]
    md = dataclasses.replace(md, shapes=md.shapes[:, keep], omega2=md.omega2[keep]) if not keep.all() else md
    Phi = md.shapes
    eta_r = np.einsum("ij,ij->j", Phi, D @ Phi) / np.einsum("ij,ij->j", Phi, K @ Phi)
    grid = np.arange(f_range[0], f_range[1] + 1e-9, 0.1)
    prev = modal_response(md, F, grid, loss_factor=eta_r, K=K, observe=Pi, solver=solver)
    preview = FRFData(grid, prev.in_units("acceleration"), sensors, exc, quantity="acceleration")
    # three lines per resonance; where the band has fewer clear resonances than n_lines / 3, more
    # lines within each half-power band and weaker resonances, until n_lines are found
    lines = resonance_lines(preview, max_peaks=max(1, n_lines // 3), per_peak=3)
    for per_peak, prominence in ((5, 0.02), (7, 0.01), (9, 0.005)):
        if lines.size >= n_lines:
            break
        lines = resonance_lines(preview, max_peaks=max(1, n_lines // 3), per_peak=per_peak, prominence=prominence)
    lines = lines[:n_lines]
    f = grid[lines]
    r = direct_response(K, M, F, f, D=D, observe=Pi, solver=solver)
    acc = r.in_units("acceleration")
    rng = np.random.default_rng(seed)
    eps = (rng.standard_normal(acc.shape) + 1j * rng.standard_normal(acc.shape)) / np.sqrt(2)
    acc = acc * (1 + noise * eps)
    data = FRFData(f, acc, sensors, exc, quantity="acceleration", estimator="H1", std=noise * np.abs(acc))
    planted = {"parameters": true}
    if faults:
        faults = dict(FAULTS if faults is True else faults)
        # the standard deviations follow the readings (a test estimates them from its own readings)
        data = data.scale_sensors(list(faults), list(faults.values()))
        planted.update(defective_sensors=list(faults), sensor_faults=faults)
    return SyldaFRFExample(model, truth, data, planted, preview)
