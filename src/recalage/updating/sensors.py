"""Defective sensors (paper eq. 20): detection, diagnosis (gain, sign, cabling swap), handling.

Detection rule (docs/sensors.md): on a = sqrt(xi_sens^2) — the size of each channel's misfit —
a channel is an outlier when its robust z-score (a - median(a)) / (1.4826 MAD(a)) exceeds
``z_threshold`` (default 6), over modes (weighted by z_j) or in a single mode
(``z_threshold_mode``, default 15). The square root makes noise misfits roughly half-normal.
"""

from __future__ import annotations

import dataclasses
import itertools
import logging
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..cre.problem import CREProblem, CREResult
from ..measurement.modal_data import ModalData
from ..progress import ProgressHooks

log = logging.getLogger(__name__)


def robust_z(values: np.ndarray) -> np.ndarray:
    """Robust z-scores of sqrt(values) against their median and MAD; shape of ``values``."""
    a = np.sqrt(np.clip(np.asarray(values, float), 0, None))
    med = np.median(a)
    mad = 1.4826 * np.median(np.abs(a - med))
    if mad <= 0:
        mad = max(1e-300, 1e-12 * max(a.max(), 1e-300))
    return (a - med) / mad


@dataclass(frozen=True)
class SensorScores:
    """Sensor indicator and outlier scores of one evaluation.

    Attributes
    ----------
    labels : ndarray of str, shape (m,)
    indicator : ndarray, shape (m,)
        xi_sens_T^2 (eq. 20 weighted over modes).
    per_mode : ndarray, shape (m, N)
    z : ndarray, shape (m,)
        Robust z-score over modes.
    z_mode : ndarray, shape (m, N)
        Robust z-score in each mode.
    outliers : tuple of str
        Channels flagged over modes or in some mode, worst first.
    """

    labels: np.ndarray
    indicator: np.ndarray
    per_mode: np.ndarray
    z: np.ndarray
    z_mode: np.ndarray
    outliers: tuple

    def ranking(self) -> list[tuple[str, float, float]]:
        """(label, indicator, z) by decreasing indicator."""
        o = np.argsort(-self.indicator)
        return [(str(self.labels[i]), float(self.indicator[i]), float(self.z[i])) for i in o]


def score_sensors(result: CREResult, *, z_threshold: float = 6.0, z_threshold_mode: float = 15.0) -> SensorScores:
    """Scores of every channel from a CRE evaluation."""
    ind = result.sensor_T
    per = result.sensor
    noise = getattr(result, "sensor_noise", None)   # FRFs: the misfits in units of their noise
    if noise is not None:
        per = per / noise
        z = robust_z(per @ result.weights)
    else:
        z = robust_z(ind)
    zm = np.column_stack([robust_z(per[:, j]) for j in range(per.shape[1])])
    flag = (z > z_threshold) | np.any(zm > z_threshold_mode, axis=1)
    order = np.argsort(-np.maximum(z / z_threshold, zm.max(axis=1) / z_threshold_mode))
    out = tuple(str(result.sensor_labels[i]) for i in order if flag[i])
    return SensorScores(result.sensor_labels, ind, result.sensor, z, zm, out)


@dataclass(frozen=True)
class SensorAction:
    """What was done to one channel (or a pair).

    Attributes
    ----------
    sensors : tuple of str
    diagnosis : str
        "gain", "sign", "swap" or "unexplained".
    action : str
        "corrected" or "removed".
    factor : float
        Correction factor applied to the readings (1/gain; -1 for a sign error); nan otherwise.
    z_before, z_after : float
        Robust score of the channel before and after (after: nan when removed).
    """

    sensors: tuple
    diagnosis: str
    action: str
    factor: float = float("nan")
    z_before: float = float("nan")
    z_after: float = float("nan")

    def to_dict(self) -> dict:
        return {"sensors": list(self.sensors), "diagnosis": self.diagnosis, "action": self.action,
                "factor": None if np.isnan(self.factor) else float(self.factor),
                "z_before": float(self.z_before), "z_after": None if np.isnan(self.z_after) else float(self.z_after)}


@dataclass(frozen=True)
class SensorReport:
    """Outcome of the sensor check.

    Attributes
    ----------
    initial : SensorScores
        Scores with all channels.
    final : SensorScores
        Scores after handling.
    actions : tuple of SensorAction
    data : ModalData
        The corrected data (channels corrected or removed).
    """

    initial: SensorScores
    final: SensorScores
    actions: tuple
    data: ModalData

    @property
    def defective(self) -> list[str]:
        """Channels found defective (corrected or removed), without those restored later
        (:func:`recheck_actions`)."""
        back = {s for a in self.actions if a.action == "restored" for s in a.sensors}
        return [s for a in self.actions if a.action != "restored" for s in a.sensors if s not in back]


def _z_of(result: CREResult, label: str, **kw) -> tuple[float, float]:
    """(over-modes z, largest of z / threshold over the two tests): below 1 means not an outlier."""
    sc = score_sensors(result, **kw)
    i = list(sc.labels).index(label)
    rel = max(sc.z[i] / kw.get("z_threshold", 6.0), sc.z_mode[i].max() / kw.get("z_threshold_mode", 15.0))
    return float(sc.z[i]), float(rel)


def gain_weights(problem: CREProblem, data: ModalData, label: str, values=None) -> np.ndarray:
    """The weights w_j of :func:`fit_factor`'s match of a channel, per mode (or FRF case), shape (N,),
    in the units of the channel's readings squared (G_ss z_j / D_j^2 of the CRE without the channel,
    with its shape scale)."""
    sub = problem.with_data(data.remove_sensors([label]))
    res = sub.evaluate(values, n_model_modes=0, element_maps=False)
    i = data.sensors.index([label])[0]
    full = problem if problem.data is data else problem.with_data(data)
    scale = np.ones(res.D2.shape[0]) if getattr(res, "shape_scale", None) is None else res.shape_scale
    gss = full.G[:, i, i] if full.G.shape[1] == data.sensors.n else np.ones(res.D2.shape[0])
    return res.weights * gss / res.D2 / scale**2


def fit_factor(problem: CREProblem, data: ModalData, label: str, values=None) -> float:
    """Correction factor a of a channel: readings times a best match the model-based prediction.

    The prediction is Pi U from the CRE fields computed without that channel, weighted as the
    indicator is (G_ss / D^2 per mode, times z_j).
    """
    reduced = data.remove_sensors([label])
    sub = problem.with_data(reduced)
    res = sub.evaluate(values, n_model_modes=0, element_maps=False)
    i = data.sensors.index([label])[0]
    row = data.sensors.subset([i]).observation(problem.model.dofmap)
    # in the units of res.D2 (shapes normalised by res.shape_scale): scale-free, no overflow
    scale = np.ones(res.D2.shape[0]) if getattr(res, "shape_scale", None) is None else res.shape_scale
    pred = (row @ res.U).ravel() / scale
    full = problem if problem.data is data else problem.with_data(data)
    with np.errstate(over="ignore"):
        meas = full.ut[i] / scale  # the channel's readings, one per mode (or FRF case)
    peak = float(np.max(np.abs(meas))) if np.all(np.isfinite(meas)) else np.inf
    if not 0 < peak < np.inf:  # a reading beyond the double range next to the others: nothing to fit
        return 0.0
    peak = float(np.ldexp(1.0, np.frexp(peak)[1]))  # a power of two: exact
    meas = meas / peak  # a = (sum w m p / peak) / (peak sum w |m / peak|^2): no overflow of |m|^2
    gss = full.G[:, i, i] if full.G.shape[1] == data.sensors.n else np.ones(res.D2.shape[0])
    w = res.weights * gss / res.D2
    num = np.sum(w * np.real(np.conj(meas) * pred))
    den = np.sum(w * np.abs(meas) ** 2)
    return float(num / den / peak)


def model_coherent(problem: CREProblem, result: CREResult, scores: SensorScores, labels, *,
                   neighbours: int = 4, share: float = 0.5, z_threshold: float = 6.0,
                   z_threshold_mode: float = 15.0) -> set:
    """The outliers among ``labels`` whose misfit the channels responding like them share.

    A channel fault (gain, sign, cable) is the channel's own: the channels next to it fit. A
    model error misfits a neighbourhood alike (on the SYLDA-like FRF case the initial model's
    ground spring, 2.4 x too stiff, gave the bottom axial channels factors 1.4-1.8 against their
    readings, smoothly up the structure). The neighbours of a channel are the ``neighbours``
    channels whose model responses over the cases are the most correlated with its own
    (|p_s^H p_t| / (|p_s| |p_t|), p = Pi U with each case's column scaled to unit norm, so that a
    resonant line does not make every channel alike: no coordinates needed); an outlier is model-coherent
    when their median misfit (in noise units, the square root of the score that flagged it: over
    the cases, or in the case where it scores worst) is at least ``share`` of its own. Such
    channels are left as they are (no correction, no removal).
    """
    lab = [str(x) for x in scores.labels]
    noise = getattr(result, "sensor_noise", None)
    per = result.sensor if noise is None else result.sensor / noise
    over = np.sqrt(np.clip(per @ result.weights, 0, None))
    each = np.sqrt(np.clip(per, 0, None))
    P = np.asarray(problem.Pi @ result.U)
    cn = np.linalg.norm(P, axis=0)
    P = P / np.where(cn > 0, cn, 1.0)[None, :]   # every case counts alike (not the resonant lines alone)
    nrm = np.linalg.norm(P, axis=1)
    nrm = np.where(nrm > 0, nrm, 1.0)
    out = set()
    for l in labels:
        i = lab.index(l)
        c = np.abs(P.conj() @ P[i]) / (nrm * nrm[i])
        c[i] = -1.0
        nb = np.argsort(-c)[:neighbours]
        j = int(np.argmax(scores.z_mode[i]))
        a = over if scores.z[i] / z_threshold >= scores.z_mode[i, j] / z_threshold_mode else each[:, j]
        if np.median(a[nb]) >= share * a[i]:
            out.add(l)
    return out


def check_sensors(problem: CREProblem, *, z_threshold: float = 6.0, z_threshold_mode: float = 15.0,
                  max_rounds: int = 10, sign_tolerance: float = 0.15, correct: bool = True,
                  progress=None, values=None,
                  remove: bool = True) -> SensorReport:
    """Find defective channels, diagnose them and correct or remove them.

    Each round: score the channels; for two or more outliers, try exchanging the readings of
    each pair (a cabling swap is accepted when both channels stop being outliers); for the worst
    remaining outlier, fit a correction factor against the model-based prediction computed
    without it: a factor near -1 is a sign error, another factor a gain error; the correction is
    kept when the channel stops being an outlier, otherwise the channel is removed.

    Parameters
    ----------
    problem : CREProblem
    z_threshold, z_threshold_mode : float
        Outlier thresholds over modes and per mode.
    max_rounds : int
    sign_tolerance : float
        |factor + 1| below this: a pure sign error.
    correct : bool
        Try corrections; False removes every flagged channel.
    values : array_like, optional
        Parameter values of the model the channels are checked against (default the model's own;
        :func:`recalage.updating.update` re-checks against the updated model).
    remove : bool
        Remove the outliers no gain, sign or swap explains (default). False leaves them as they
        are (the re-check after updating: a channel next to a remaining model error is an outlier
        that no fault of the channel explains).
    """
    kw = dict(z_threshold=z_threshold, z_threshold_mode=z_threshold_mode)
    data = problem.data
    cur = problem
    res = cur.evaluate(values, n_model_modes=0, element_maps=False)
    initial = score_sensors(res, **kw)
    scores = initial
    actions: list[SensorAction] = []
    say = ProgressHooks.of(progress).say  # one line per action (recalage.progress)
    left: set = set()  # unexplained outliers kept as they are (remove=False)
    frf = getattr(res, "sensor_noise", None) is not None
    for _ in range(max_rounds):
        out = tuple(o for o in scores.outliers if o not in left)
        if frf and out:   # FRFs: a neighbourhood misfitting alike is the model's error, not the channels'
            coherent = model_coherent(cur, res, scores, out, **kw)
            if coherent:
                say(f"sensor check: {', '.join(sorted(coherent))} misfit like their neighbours "
                    "(a model error there, not a channel fault): left as they are")
            left |= coherent
            out = tuple(o for o in out if o not in coherent)
        if not out:
            break
        handled = False
        if correct and len(out) >= 2:
            for a, b in itertools.combinations(out[:6], 2):
                trial = data.swap_sensors(a, b)
                tp = cur.with_data(trial)
                tr = tp.evaluate(values, n_model_modes=0, element_maps=False)
                (za, ra), (zb, rb) = _z_of(tr, a, **kw), _z_of(tr, b, **kw)
                if ra < 1 and rb < 1:
                    actions.append(SensorAction((a, b), "swap", "corrected", float("nan"),
                                                float(scores.z[list(scores.labels).index(a)]), max(za, zb)))
                    data, cur, res = trial, tp, tr
                    handled = True
                    break
        if not handled:
            s = out[0]
            zb = float(scores.z[list(scores.labels).index(s)])
            done = False
            if correct:
                fac = fit_factor(cur, data, s, values)
                if np.isfinite(fac) and fac != 0:
                    trial = data.scale_sensors([s], [fac])
                    tp = cur.with_data(trial)
                    tr = tp.evaluate(values, n_model_modes=0, element_maps=False)
                    za, ra = _z_of(tr, s, **kw)
                    if ra < 1:
                        diag = "sign" if abs(fac + 1) < sign_tolerance else "gain"
                        actions.append(SensorAction((s,), diag, "corrected", fac, zb, za))
                        data, cur, res = trial, tp, tr
                        done = True
            if not done and not remove:
                left.add(s)
                continue
            if not done:
                data = data.remove_sensors([s])
                cur = cur.with_data(data)
                res = cur.evaluate(values, n_model_modes=0, element_maps=False)
                actions.append(SensorAction((s,), "unexplained" if correct else "flagged", "removed",
                                            float("nan"), zb))
        say(f"sensor check: {actions[-1].diagnosis} {'/'.join(actions[-1].sensors)} {actions[-1].action}")
        scores = score_sensors(res, **kw)
    return SensorReport(initial, scores, tuple(actions), data)


def _apply(data: ModalData, action: SensorAction) -> ModalData:
    """``data`` with one correction or removal of :func:`check_sensors` applied."""
    if action.diagnosis == "swap":
        return data.swap_sensors(*action.sensors)
    if action.action == "removed":
        return data.remove_sensors(list(action.sensors))
    return data.scale_sensors(list(action.sensors), [action.factor] * len(action.sensors))


def replay(original: ModalData, actions) -> ModalData:
    """The original readings with ``actions`` applied in order (restored ones and what they undo left out)."""
    back = {s for a in actions if a.action == "restored" for s in a.sensors}
    data = original
    for a in actions:
        if a.action != "restored" and not (set(a.sensors) & back):
            data = _apply(data, a)
    return data


def recheck_actions(problem: CREProblem, original: ModalData, report: SensorReport, values, *,
                    z_threshold: float = 6.0, z_threshold_mode: float = 15.0,
                    progress: Callable[[str], None] | None = None) -> SensorReport | None:
    """Test the channels handled by the sensor check again, against the updated model.

    The first check scores the channels against the initial model, whose own error can make a
    healthy channel near it an outlier (SYLDA at 120k DOF: a radial channel of the adapter ring,
    where the joint's error concentrates). Once the model is updated, each action is tested again:
    the data with every other action replayed on the ``original`` readings and this one left out.
    The action is undone (a ``"restored"`` action is added) when the channel is then no outlier
    and, for a correction, its misfit with the original readings is no larger than with the
    corrected ones. A real fault (the paper's gain of 1.5, a sign, a swap) stays an outlier
    against the updated model and is kept.

    Parameters
    ----------
    problem : CREProblem
        The problem the loop works on (its data: ``report.data``).
    original : ModalData
        The data before the sensor check.
    report : SensorReport
    values : array_like
        Parameter values of the updated model.

    Returns
    -------
    SensorReport or None
        The report with the restored actions and the replayed data, None when nothing is restored.
    """
    kw = dict(z_threshold=z_threshold, z_threshold_mode=z_threshold_mode)
    actions = list(report.actions)
    restored = []
    for a in report.actions:
        if a.action == "restored" or a.diagnosis == "flagged":
            continue
        trial_actions = actions + [SensorAction(a.sensors, a.diagnosis, "restored")]
        trial = replay(original, trial_actions)
        tr = problem.with_data(trial).evaluate(values, n_model_modes=0, element_maps=False)
        rel = [_z_of(tr, s, **kw)[1] for s in a.sensors]
        if max(rel) >= 1:
            continue
        if a.action == "corrected":  # the original readings must fit at least as well as the corrected ones
            cur = problem.with_data(replay(original, actions)).evaluate(values, n_model_modes=0, element_maps=False)
            mis = lambda res, s: float(res.sensor_T[list(res.sensor_labels).index(s)])  # noqa: E731
            if sum(mis(tr, s) for s in a.sensors) > sum(mis(cur, s) for s in a.sensors):
                continue
        z_now = max(_z_of(tr, s, **kw)[0] for s in a.sensors)
        actions.append(SensorAction(a.sensors, a.diagnosis, "restored", float("nan"), a.z_before, z_now))
        restored.append(a)
        if progress is not None:
            progress(f"sensor re-check: {'/'.join(a.sensors)} restored (no outlier against the updated model, "
                     f"z = {z_now:.1f}: the first check's flag came from the initial model's error)")
    if not restored:
        return None
    data = replay(original, actions)
    res = problem.with_data(data).evaluate(values, n_model_modes=0, element_maps=False)
    return dataclasses.replace(report, final=score_sensors(res, **kw), actions=tuple(actions), data=data)
