"""The updating loop: localise, correct, re-evaluate until xi_T <= xi_0 (paper, 'Interruption')."""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np

from ..cre.problem import CREProblem, CREResult
from ..errors import InputError, check_number
from ..cre.forced_noise import is_forced
from ..cre.noise import check_stated_noise
from ..progress import Progress, ProgressHooks
from .correct import FTOL, GTOL, METHOD, METHODS, Correction, correct
from .identifiability import hold_for_scale
from .localise import Localisation, correctable_parts, localise
from .sensors import SensorReport, check_sensors, recheck_actions
from .stopping import final_statistics, stop_targets
from .support import CURVATURES, Support, correction_support

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class UpdateSettings:
    """Settings of the updating loop.

    Attributes
    ----------
    delta : float
        Localisation threshold (eq. 17).
    xi_0 : float or "auto"
        Target global CRE [%] (stop when xi_T <= xi_0), or "auto": stop at the noise floor.
        ``"auto"`` (default) stops when xi_T is within its 90 % band (:func:`recalage.cre.noise.noise_floor`, from the
        noise level given to :func:`update`, carried by the data or estimated from them).
    max_iterations : int
        Largest number of localisation-correction iterations.
    min_progress : float
        Stop when an iteration lowers xi_T by less than this fraction.
    include, exclude : tuple of str
        Substructures always / never selected.
    parameters : tuple of str, optional
        Only these parameters may be corrected (default: all of the selected substructures').
    recheck_sensors : bool
        Re-run the sensor check after each correction.
    final_sensor_check : bool
        Check the channels again against the updated model once the loop has converged. With
        ``update(check=True)``, the gain, sign or swap faults it finds are corrected (an outlier
        none of them explains is left: it may be a local model error) and the loop goes on from
        there (a fault of a few percent hides behind the initial model's own error). Not
        after "no progress" or "max iterations": the model's remaining error would be taken for
        faulty channels near it.
    method : {"gauss-newton", "L-BFGS-B", "BFGS"}
        Minimiser of each correction (:func:`recalage.updating.correct.correct`). "gauss-newton"
        (default): bounded trust-region Gauss-Newton on the residual form of J with its exact
        Jacobian; "L-BFGS-B": bounded, on J and its gradient; "BFGS": unbounded. Gauss-Newton
        reaches the optimum of a tightly converged L-BFGS-B (ftol 1e-15) to 4e-6 on a SYLDA 3k
        correction of 12 parameters in 11 evaluations, where L-BFGS-B with this loop's ftol/gtol
        stops 5e-4 from it after 50; on the whole SYLDA 3k update 139 evaluations instead of 547,
        0.59x the CPU time (docs/reduction.md). FRF data: the same driver on the residual form of the forced CRE
        (:mod:`recalage.cre.forced_gauss_newton`; beam-frf: the L-BFGS-B optimum to 2e-5, docs/frf.md).
    cumulative : bool
        Correct, in each iteration, the parameters selected in this and all earlier iterations.
        False: only this iteration's, as in the paper. Letting earlier corrections
        readjust undoes the compensation a parameter took on before the true source was selected.
    prune : bool
        Put back, when the loop stops, the corrections the data do not support. The test
        (:func:`recalage.updating.support.correction_support`) puts back to their initial values
        the largest set whose return would raise J by less than ``prune_threshold`` times J, the
        others re-adjusted (backward elimination on the quadratic model of J), and correct the
        others again, as one more iteration (no localisation), kept unless xi_T rises above
        max(xi_0, (1 + min_progress) xi_T).
    prune_threshold : float
        Fraction of J the corrections put back may be worth together (0.01: about 0.5 % of xi_T).
    prune_level : float or None
        Family-wise level of the statistical part of the significance step (default 0.05): of the
        corrections left by ``prune_threshold``, those whose change from the initial value is
        within the noise (|z| = |log(k / k_0)| / std below the Bonferroni critical value over the
        free parameters of the candidate parts, 2.99 for the beam's 18; std from the sandwich
        covariance with the noise level the floor uses) are put back too, the least significant
        first (:func:`recalage.updating.support.correction_support`). The fraction of J is not a
        statistic: without this, a second iteration that fitted the noise (after xi_T landed just
        above the floor's band, 1 draw in 20) kept corrections of 2-3 std that lay outside their
        95 % intervals. None: the fraction-of-J test alone.
    widen_factor : float
        Factor on the localisation threshold when a correction stalls or hits a bound. When a
        correction gains less than ``min_progress`` or puts a parameter at a bound, delta is
        multiplied by this (at least one more substructure each time) and the correction tried
        again on the wider selection, cumulatively.
    max_widen : int
        Most widenings per iteration (each one more correction).
    widen_level : float or None
        With ``xi_0 = "auto"``, the loop widens only while xi_T is above the noise floor's
        (1 - widen_level) quantile (default 1e-4: noise alone gives such a xi_T once in 10,000
        draws). Nearer the floor a plateau is the noise's: widening there frees many parameters
        and fits it (beam at 1 and 3 % noise: after E_7, xi_T just above the band, a widening to 8
        groups kept compensating corrections of 3-5 std; to all 18 parameters, the stiffness-and-
        mass scale of the whole beam, E and rho x 10 at their bounds). None: widen wherever.
    prune_curvature : {"finite-differences", "gauss-newton"}
        Hessian of the significance step. "finite-differences": of the exact gradient,
        2 n evaluations; "gauss-newton" (one evaluation; it neglects the second-order residual
        terms and on SYLDA put back the planted ACU beam, which the finite-difference Hessian keeps).
    ftol : float
        Stopping tolerance of each correction on the relative decrease of J (L-BFGS-B's
        ``ftol``). The defaults stop when J changes by less than 1e-9 of itself: on the beam the
        corrected values agree to six digits with 1e-14 / 1e-9, in half the evaluations.
    gtol : float
        Stopping tolerance of each correction on the largest gradient component of J / J_start
        in the log-parameters.
    """

    delta: float = 0.8
    xi_0: float | str = "auto"
    max_iterations: int = 10
    min_progress: float = 0.02
    include: tuple = ()
    exclude: tuple = ()
    parameters: tuple | None = None
    recheck_sensors: bool = False
    final_sensor_check: bool = True
    method: str = METHOD
    cumulative: bool = True
    prune: bool = True
    prune_threshold: float = 0.01
    prune_level: float | None = 0.05
    widen_factor: float = 0.25
    max_widen: int = 4
    widen_level: float | None = 1e-4
    prune_curvature: str = "finite-differences"
    ftol: float = FTOL
    gtol: float = GTOL

    def __post_init__(self):
        if not 0 < self.widen_factor < 1:
            raise InputError(f"setting 'widen_factor' must be in (0, 1), got {self.widen_factor}")
        if self.max_widen < 0:
            raise InputError(f"setting 'max_widen' must be >= 0, got {self.max_widen}")
        check_update_settings(self)

        if self.method not in METHODS:
            raise InputError(f"setting 'method' must be one of {', '.join(METHODS)}, got {self.method!r}")
        if self.prune_curvature not in CURVATURES:
            raise InputError(f"setting 'prune_curvature' must be one of {', '.join(CURVATURES)}, "
                             f"got {self.prune_curvature!r}")


def check_update_settings(s) -> None:
    """Ranges of the updating settings (docs/study-file.md, "Accepted ranges"); InputError names the setting."""
    if isinstance(s.xi_0, str):
        if s.xi_0 != "auto":
            raise InputError(f"setting 'xi_0' must be a number or 'auto', got {s.xi_0!r}")
    else:
        check_number("xi_0", s.xi_0, 0.0, 100.0, why="a target xi_T in percent")
    check_number("delta", s.delta, 0.0, 1.0, lo_open=True, why="a fraction of the largest contribution, eq. 17")
    check_number("max_iterations", s.max_iterations, 0, 1000, integer=True)
    check_number("min_progress", s.min_progress, 0.0, 1.0, hi_open=True, why="a fraction of xi_T")
    check_number("prune_threshold", s.prune_threshold, 0.0, 1.0, lo_open=True, hi_open=True,
                 why="a fraction of J")
    if getattr(s, "widen_level", None) is not None:
        check_number("widen_level", s.widen_level, 0.0, 1.0, lo_open=True, hi_open=True,
                     why="the probability of noise alone giving a xi_T above the widening threshold")
    if getattr(s, "prune_level", None) is not None:
        check_number("prune_level", s.prune_level, 0.0, 1.0, lo_open=True, hi_open=True,
                     why="a family-wise significance level")
    check_number("ftol", s.ftol, 0.0, 1.0, lo_open=True, hi_open=True)
    check_number("gtol", s.gtol, 0.0, 1.0, lo_open=True, hi_open=True)


@dataclass(frozen=True)
class Iteration:
    """One row of the paper's Tables 3 and 4.

    Attributes
    ----------
    number : int
        0 for the initial model.
    selected : tuple of str
        Substructures selected by the localisation that led to this model (empty for 0).
    corrected : tuple of str
        Parameters corrected in this iteration.
    parameters : dict
        Every parameter value after the iteration, by name (as ``CREResult.parameters``); the
        array in the model's order is ``values`` (as ``UpdateResult.values``).
    result : CREResult
        Evaluation of the model after the iteration.
    localisation : Localisation or None
    correction : Correction or None
    support : Support or None
        The significance test of the corrections (``UpdateSettings.prune``), on the final
        pruning iteration only.
    reason : str
        Why this iteration chose what it chose, in words (the localisation's leading shares, the
        corrections tried and why they were widened).
    """

    number: int
    selected: tuple
    corrected: tuple
    parameters: dict
    result: CREResult
    localisation: Localisation | None = None
    correction: Correction | None = None
    support: Support | None = None
    reason: str = ""

    @property
    def xi_T(self) -> float:
        return self.result.xi_T

    @property
    def values(self) -> np.ndarray:
        """Every parameter value after the iteration, shape (n_par,), in the model's order."""
        return np.array(list(self.parameters.values()), dtype=float)

    def to_dict(self) -> dict:
        return {"iteration": self.number, "selected": list(self.selected), "corrected": list(self.corrected),
                "parameters": {k: float(v) for k, v in self.parameters.items()}, "xi_T": float(self.xi_T),
                "modes": self.result.mode_table_rows(), "reason": self.reason,
                **({"uncorrectable": self.localisation.uncorrectable}
                   if self.localisation is not None and self.localisation.uncorrectable else {}),
                **({"support": self.support.to_dict()} if self.support is not None else {})}


@dataclass(frozen=True)
class UpdateResult:
    """History of an update.

    Attributes
    ----------
    iterations : tuple of Iteration
        Iteration 0 (initial model) first.
    sensors : SensorReport or None
    stop_reason : str
        "converged", "no progress", "max iterations" or "nothing to correct".
    values : ndarray, shape (n_par,)
        Final parameter values.
    noise_floor : NoiseFloor or None
        The noise floor of xi_T at the final values (:mod:`recalage.cre.noise`).
    uncertainty : ParameterUncertainty or None
        Standard deviations, 95 % intervals and correlations of the corrected parameters at the
        final values (:mod:`recalage.updating.uncertainty`); None when nothing was corrected.
    noise_check : str
        When the noise level was stated (given, or carried by the data) and the sensor residuals
        of the final model scatter significantly more (or less) than it, that in words
        (:func:`recalage.cre.noise.check_stated_noise`; one of :meth:`limits`); "" otherwise.
    """

    iterations: tuple
    sensors: SensorReport | None
    stop_reason: str
    values: np.ndarray
    problem: CREProblem = field(repr=False, default=None)
    noise_floor: object = None
    uncertainty: object = None
    noise_check: str = ""

    @property
    def initial(self) -> Iteration:
        return self.iterations[0]

    @property
    def final(self) -> Iteration:
        return self.iterations[-1]

    @property
    def parameters(self) -> dict:
        """Final values of the parameters that were corrected at least once."""
        names: dict = {}
        for it in self.iterations:
            if it.support is not None:  # put back to the initial value: no longer corrected
                for n in it.support.dropped:
                    names.pop(n, None)
            names.update(dict.fromkeys(it.corrected))
        return {n: self.final.parameters[n] for n in names}

    @property
    def at_bounds(self) -> list[dict]:
        """Corrected parameters that end at a bound: [{name, value, bound, side, meaning}]."""
        if self.problem is None:
            return []
        return [dict(b, meaning=BOUND_MEANING) for b in at_bounds(self.problem.model, self.values,
                                                                   list(self.parameters))]

    @property
    def uncorrectable(self) -> dict:
        """{substructure: share of the error} of the parts with no free parameter, after the last
        iteration (from its localisation when it has one, else the initial one)."""
        for it in reversed(self.iterations):
            if it.localisation is not None:
                return it.localisation.uncorrectable
        return {}

    def limits(self) -> list[str]:
        """The limits the procedure met, in words (one line each)."""
        lines = []
        for b in self.at_bounds:
            lines.append(f"{b['name']} ends at its {b['side']} bound ({b['bound']:.4g}): {b['meaning']}.")
        unc = self.uncorrectable
        if unc:
            share = 100 * sum(unc.values())
            lines.append(f"error in parts with no free parameter: {share:.0f} % of the final CRE ("
                         + ", ".join(f"{k} {100 * v:.0f} %" for k, v in list(unc.items())[:5])
                         + "): never selected, it falls only through the corrections elsewhere; what stays "
                         "there is either shared with them (the kinetic part of a stiffness error) or an "
                         "error of those parts: give them parameters or check their model.")
        if self.noise_check:
            lines.append(f"noise: {self.noise_check}.")
        line = self.model_form()
        if line:
            lines.append(line)
        return lines

    def model_form(self) -> str:
        """In words, when the loop ended on a plateau above the noise floor: the part of xi_T the noise
        does not explain and no free parameter could lower (a model-form error); "" otherwise."""
        fl = self.noise_floor
        if fl is None or self.stop_reason not in ("no progress", "max iterations") or len(self.iterations) < 2:
            return ""
        xi = self.final.xi_T
        top = fl.quantile(1 - MODEL_FORM_LEVEL) if hasattr(fl, "quantile") else _quantile(fl, 1 - MODEL_FORM_LEVEL)
        if not xi > top:  # within the noise's reach (a plateau there may be the noise's)
            return ""
        return (f"model form: xi_T stays at {xi:.3f} %, above the noise floor ({fl.value:.3f} %, 90 % band "
                f"{fl.low:.3f}-{fl.high:.3f} %; noise alone exceeds {top:.3f} % once in "
                f"{1 / MODEL_FORM_LEVEL:.0f} draws), after corrections that widened the selection until they "
                f"no longer lowered it ({self.stop_reason}): the {xi - fl.value:.3f} percentage points the noise "
                "does not explain are an error no free parameter represents, a model-form error (mesh, element "
                "formulation, joints, boundary conditions, a part without parameters). The 95 % intervals "
                "account for the noise only, not for it: a corrected value may carry part of it.")


@dataclass(frozen=True)
class LoopState:
    """Where :func:`update` stands after an iteration: what a checkpoint holds, what a resume starts from.

    Attributes
    ----------
    sensors : SensorReport or None
        The sensor check (its actions, the corrected data).
    data : ModalData
        The data the loop works on (after the sensor check).
    iterations : tuple of Iteration
        Iteration 0 first; on a resume their ``result`` is re-evaluated from their ``values``.
    done : tuple of str
        Parameters corrected so far (the ``cumulative`` option's set).
    stop_reason : str or None
        Set when the loop decided to stop after the last iteration.
    xi_0 : float or None
        The stopping target in effect (``xi_0 = "auto"``: the floor's band at the last fit).
    """

    sensors: SensorReport | None
    data: object
    iterations: tuple
    done: tuple = ()
    stop_reason: str | None = None
    xi_0: float | None = None


class ProblemAdapter(Protocol):
    """What :func:`update` asks of an object that adapts the problem as the parameters move
    (e.g. :class:`recalage.reduction.AdaptiveBasis`, a reduced basis that follows them)."""

    def for_correction(self, problem: CREProblem, names: tuple, values: np.ndarray) -> CREProblem:
        """The problem on which to correct the parameters ``names``, starting at ``values``."""

    def for_evaluation(self, problem: CREProblem, values: np.ndarray) -> CREProblem:
        """The problem on which to evaluate the model at the corrected ``values``."""


def update(problem: CREProblem, settings: UpdateSettings | None = None, *, check: bool = True,
           sensor_options: dict | None = None, progress: Progress = None,
           adapter: ProblemAdapter | None = None,
           on_evaluation: Callable[[int, float, float], None] | None = None, noise=None,
           on_iteration: Callable[[LoopState], None] | None = None, start: LoopState | None = None) -> UpdateResult:
    """Run the paper's procedure: sensor check, then localise / correct / re-evaluate.

    Each iteration localises among the substructures that own a free parameter (the others'
    share of the error is reported, :attr:`Iteration.localisation`), corrects the selected
    parameters (with ``cumulative``, those of the earlier iterations too) and keeps the
    correction when it lowers xi_T by at least ``min_progress`` with no parameter newly at a
    bound. Otherwise the selection is widened before the loop gives up: the threshold goes
    down by ``widen_factor`` at a time (at least one more substructure of the ranking each
    time; the earlier iterations' parameters stay free), down to every candidate; the first
    widened correction that passes is kept; if none passes, the best one that still gains
    ``min_progress`` is kept with its parameters at their bounds reported; if none gains that
    much the loop stops ("no progress"), keeping the best correction when it lowers xi_T at all.
    Each :class:`Iteration` says why it chose what it chose (``reason``).

    Parameters
    ----------
    problem : CREProblem
        Model (its parameter values are the starting point) and data.
    settings : UpdateSettings, optional
    check : bool
        Check (and correct or remove) defective sensors first.
    sensor_options : dict, optional
        Keyword arguments of :func:`check_sensors`.
    progress : ProgressHooks or callable, optional
        One step line per step (and the sensor check's actions); the correction's evaluations go
        to the hooks' ``evaluation`` unless ``on_evaluation`` is given (a callable ``progress(text)``
        receives them as lines too: :mod:`recalage.progress`).
    adapter : ProblemAdapter, optional
        Before each correction ``adapter.for_correction(problem, free, values)`` gives the problem
        the correction runs on, and after it ``adapter.for_evaluation(problem, new_values)`` the
        one the corrected model is evaluated on (and the next iteration starts from); with a
        reduced basis, an extension for the free parameters and a rebuild at the new values
        (:class:`recalage.reduction.AdaptiveBasis`). Default: the same problem throughout.
    on_evaluation : callable, optional
        ``on_evaluation(n, J, best_xi_T)`` after each cost evaluation of a correction.
    noise : NoiseModel, optional
        Noise level of the shapes (:class:`recalage.cre.noise.NoiseModel`); default: the data's
        ``std`` when they carry it, else estimated from the residuals of each fitted model. Used
        by ``xi_0 = "auto"``, ``UpdateResult.noise_floor`` and ``UpdateResult.uncertainty``.
    on_iteration : callable, optional
        Receives a :class:`LoopState` after iteration 0 and after every iteration kept (a checkpoint).
    start : LoopState, optional
        Continue from this state (a resume): no sensor check, iterations evaluated again from their
        values, the loop goes on after the last one. On a full-order problem the result equals
        the uninterrupted run's; with an ``adapter`` the basis is the adapter's current one.
    """
    s = settings or UpdateSettings()
    hooks = ProgressHooks.of(progress)
    say = hooks.say
    on_evaluation = hooks.evaluation if on_evaluation is None else on_evaluation
    original = problem.data  # the readings before the sensor check (recheck_actions)
    problem, report = _checked(problem, check, sensor_options, say, start)
    run = _Run.begin(problem, s, report, say, noise, adapter, on_evaluation, on_iteration, sensor_options, start)
    run.original = original
    reason = _rounds(run, check, None if start is None else start.stop_reason)
    return _finish(run, reason)


def _checked(problem, check: bool, sensor_options, say, start):
    """The problem on the data the loop works on, and the sensor report: (problem, report).

    A resume takes the checkpoint's data and report; otherwise the sensor check runs (``check``)."""
    if start is not None:
        return problem.with_data(start.data), start.sensors
    if not check:
        return problem, None
    report = check_sensors(problem, progress=say, **(sensor_options or {}))
    return (problem.with_data(report.data) if report.actions else problem), report


@dataclass
class _Run:
    """The state of one :func:`update` while it runs (what its steps share and change)."""

    problem: CREProblem
    s: UpdateSettings
    report: SensorReport | None
    say: Callable
    noise: object
    adapter: object
    on_evaluation: object
    sensor_options: dict | None
    saved: Callable
    model: object            # the model after the sensor check (fixed for the run)
    initial: np.ndarray      # its starting values
    names: list
    allowed: set | None
    candidates: tuple
    its: list
    values: np.ndarray
    res: CREResult
    done: list
    k: int
    xi_0: float = 0.0
    widen: float = 0.0
    original: object = None  # the data before the sensor check (the final re-check of its actions)

    @classmethod
    def begin(cls, problem, s, report, say, noise, adapter, on_evaluation, on_iteration, sensor_options,
              start: LoopState | None) -> "_Run":
        """Iteration 0 (or the iterations of a resumed loop) and the first stopping targets."""
        model = problem.model
        values = model.values.copy()
        names = model.parameter_names
        candidates = correctable_parts(model, s.parameters, s.exclude)
        if start is None:
            res = problem.evaluate(values, element_maps=False)  # element maps: for the final model only
            loc0 = localise(res, delta=s.delta, include=s.include, exclude=s.exclude, candidates=candidates)
            its = [Iteration(0, (), (), dict(zip(names, values)), res, loc0, reason="initial model; " + loc0.describe())]
            say(f"iteration 0: xi_T = {res.xi_T:.3f} %")
            if loc0.uncorrectable:
                say(f"iteration 0: {loc0.describe()}")
            its_v = values
        else:
            its, its_v, res = _restart(problem, start, names, say)
        if not candidates:
            say("no substructure owns a free parameter: nothing to correct")
        run = cls(problem, s, report, say, noise, adapter, on_evaluation, sensor_options,
                  on_iteration or (lambda state: None), model, values.copy(), names,
                  None if s.parameters is None else set(s.parameters), candidates, its, its_v, res,
                  [] if start is None else list(start.done), its[-1].number)
        if start is not None and start.xi_0 is not None:
            run.xi_0, run.widen = start.xi_0, _target(problem, run.values, s, run.done, noise)[1]
        else:
            run.retarget()
        if start is None:
            run.save(None)
        return run

    def retarget(self) -> None:
        """The stopping and widening targets [%] at the current values."""
        self.xi_0, self.widen = _target(self.problem, self.values, self.s, self.done, self.noise, self.say)

    def save(self, stop_reason: str | None) -> None:
        """A checkpoint of where the loop stands."""
        self.saved(LoopState(self.report, self.problem.data, tuple(self.its), tuple(self.done), stop_reason,
                             self.xi_0))


def _rounds(run: _Run, check: bool, stopped: str | None) -> str:
    """The localise-correct iterations, and once more after the final sensor check changed the data:
    the stop reason."""
    s = run.s
    reason = "max iterations" if run.candidates else "nothing to correct"
    for round_ in range(2):  # the second round only after the final sensor re-check changed the data
        reason = stopped or _iterations(run, stopped, reason)
        if reason == "max iterations" and run.res.xi_T <= run.xi_0:
            reason = "converged"
        if not (check and s.final_sensor_check and round_ == 0 and len(run.its) > 1):
            break
        if reason == "converged":
            if not _final_sensor_check(run):
                break
        elif reason != "no progress" or not _restore_first_actions(run):
            break
    return reason


def _iterations(run: _Run, stopped: str | None, reason: str) -> str:
    """Iterate until xi_T <= xi_0, no progress or max_iterations: the stop reason (``reason`` unchanged
    when no iteration could run)."""
    while run.k < run.s.max_iterations and run.candidates and stopped is None:
        if run.res.xi_T <= run.xi_0:
            return "converged"
        run.k += 1
        if not _one_iteration(run):
            return "no progress"
    if run.candidates and stopped is None:
        return "converged" if run.res.xi_T <= run.xi_0 else "max iterations"
    return reason


def _one_iteration(run: _Run) -> bool:
    """Localise, correct (with the widening ladder), re-evaluate: False when the loop must stop."""
    s, k = run.s, run.k
    loc = localise(run.res, delta=s.delta, include=s.include, exclude=s.exclude, candidates=run.candidates)
    run.problem, best, accepted = _iterate(run.problem, run.adapter, loc, run.res, run.values, run.done, s,
                                           run.allowed, run.say, k, run.on_evaluation, run.widen)
    if best is None:  # no correction lowered xi_T at all
        return False
    cor, new, sel, free, why = best
    run.done = list(dict.fromkeys(run.done + list(free)))
    run.values, run.res = cor.values, new
    run.its.append(Iteration(k, tuple(sel), tuple(free), dict(zip(run.names, run.values)), run.res, loc, cor,
                             reason=why))
    run.say(f"iteration {k}: xi_T = {run.res.xi_T:.3f} % ({why})")
    run.retarget()
    if not accepted:
        run.save("no progress")
        return False
    if s.recheck_sensors:
        rep2 = check_sensors(run.problem, progress=run.say, values=run.values, **(run.sensor_options or {}))
        if rep2.actions:
            run.problem = run.problem.with_data(rep2.data)
            run.res = run.problem.evaluate(run.values, element_maps=False)
            run.report = _merge_reports(run.report, rep2)
    run.save(None)
    return True


def _final_sensor_check(run: _Run) -> bool:
    """The channels again, against the updated (converged) model: True when it changed the data.

    A small fault (a gain of a few percent) hides behind the initial model's own error and shows
    once that is corrected; a model that did not converge still has an error of its own that would
    look like faulty channels next to it (SYLDA at 3.9k DOF: a radial ACU channel), so it is not
    re-checked (the caller's condition).

    First the channels the first check handled (:func:`recalage.updating.sensors.recheck_actions`):
    a healthy channel next to the initial model's error (SYLDA at 120k DOF: a radial channel of the
    adapter ring) is no outlier against the updated model, and its readings are restored.
    """
    handled = _recheck_first_actions(run)
    rep2 = check_sensors(run.problem, progress=run.say, values=run.values, remove=False,
                         **(run.sensor_options or {}))
    if not rep2.actions and not handled:
        return False
    if rep2.actions:
        run.say("final sensor check against the updated model: " + ", ".join(
            f"{'/'.join(a.sensors)} {a.diagnosis}" for a in rep2.actions))
        run.problem = run.problem.with_data(rep2.data)
        run.report = _merge_reports(run.report, rep2)
        handled += ["/".join(a.sensors) for a in rep2.actions]
    _re_evaluated(run, "the final sensor check against the updated model handled " + ", ".join(handled))
    return True


def _restore_first_actions(run: _Run) -> bool:
    """After a plateau ("no progress"): only the first check's actions tested again at the updated
    model (no new channel flagged: the model's own remaining error would look like faults next to
    it); True when a channel was restored, and the iterations go on with its readings back.
    """
    handled = _recheck_first_actions(run)
    if not handled:
        return False
    _re_evaluated(run, "the first sensor check's actions tested against the updated model: " + ", ".join(handled))
    return True


def _re_evaluated(run: _Run, note: str) -> None:
    """The model evaluated again on the changed data, the targets with it, and the last iteration's
    reason extended by ``note``."""
    run.res = run.problem.evaluate(run.values, element_maps=False)
    run.retarget()
    last = run.its[-1]
    run.its[-1] = dataclasses.replace(last, result=run.res, reason=f"{last.reason}; then {note}")


def _recheck_first_actions(run: _Run) -> list[str]:
    """The first check's actions tested again at the updated model; the channels restored (their
    readings back in ``run.problem``'s data, the restorations in ``run.report``): ["A/B restored", ...]."""
    report = run.report
    if report is None or not report.actions or run.original is None:
        return []
    opts = {k: v for k, v in (run.sensor_options or {}).items() if k in ("z_threshold", "z_threshold_mode")}
    back = recheck_actions(run.problem, run.original, report, run.values, progress=run.say, **opts)
    if back is None:
        return []
    n0 = len(report.actions)
    run.report = back
    run.problem = run.problem.with_data(back.data)
    return [f"{'/'.join(a.sensors)} restored" for a in back.actions[n0:]]


def _finish(run: _Run, reason: str) -> UpdateResult:
    """The significance step, the final evaluation (with element maps), the floor, the intervals and
    the check of a stated noise level."""
    s, problem, values, its = run.s, run.problem, run.values, run.its
    if s.prune and len(its) > 1:
        step = _prune(problem, its, values, run.initial, dataclasses.replace(s, xi_0=run.xi_0), run.adapter,
                      run.say, run.noise, len(_free_of(run.model, run.candidates, run.allowed)))
        if step is not None:
            problem, it = step
            its.append(it)
            values = it.correction.values
    last = its[-1]
    its[-1] = dataclasses.replace(last, result=problem.evaluate(values))  # with the element maps
    out = UpdateResult(tuple(its), run.report, reason, values, problem)
    floor, unc = final_statistics(problem, values, list(out.parameters), run.noise, run.say, xi_T=its[-1].xi_T,
                                  gains=_estimated_gains(run.report, problem.data))
    stated = check_stated_noise(problem, values, floor.noise, n_parameters=len(out.parameters))
    if stated:
        run.say(f"noise: {stated}")
    return dataclasses.replace(out, noise_floor=floor, uncertainty=unc, noise_check=stated)


def _estimated_gains(report: SensorReport | None, data) -> list[str]:
    """Channels whose readings the sensor check multiplied by a factor fitted to these data (gain and
    sign corrections) and that are still in ``data``."""
    if report is None:
        return []
    have = set(data.sensors.labels)
    return list(dict.fromkeys(a.sensors[0] for a in report.actions if a.action == "corrected"
                              and a.diagnosis in ("gain", "sign") and a.sensors[0] in have))


def _restart(problem: CREProblem, start: LoopState, names, say):
    """Iterations of a resumed loop, evaluated again from their values: (iterations, values, result)."""
    its = []
    for it in start.iterations:
        v = np.array([it.parameters[n] for n in names], dtype=float)
        its.append(dataclasses.replace(it, result=problem.evaluate(v, element_maps=False)))
    say(f"resumed after iteration {its[-1].number}: xi_T = {its[-1].xi_T:.3f} %")
    return its, v, its[-1].result


def _target(problem, values, s: UpdateSettings, done, noise=None, say=None) -> tuple[float, float]:
    """(stop, widen) [%] after the corrections of ``done``: the xi_T at which the loop stops
    (``s.xi_0``, or the noise floor's upper band for "auto") and the xi_T above which it may widen
    (:func:`recalage.updating.stopping.stop_targets`)."""
    return stop_targets(problem, values, s, noise, len(done), say)


def _merge_reports(first: SensorReport | None, later: SensorReport) -> SensorReport:
    """One report: the first check's initial scores, every action, the last scores and data."""
    if first is None:
        return later
    return dataclasses.replace(first, final=later.final, actions=tuple(first.actions) + tuple(later.actions),
                               data=later.data)


def _free_of(model, substructures, allowed) -> list:
    return [n for n in model.parameters_of(substructures) if allowed is None or n in allowed]


def _iterate(problem, adapter, loc: Localisation, res, values, done, s: UpdateSettings, allowed, say, k,
             on_evaluation=None, widen: float = 0.0):
    """One iteration of :func:`update` with its widening ladder.

    Returns (problem, best, accepted): best = (Correction, CREResult, selected, free, reason) of
    the correction kept (None when none lowered xi_T), accepted False when the loop must stop.
    """
    model = problem.model
    start = problem
    rungs, near = _ladder(model, loc, s, allowed, res.xi_T, widen)
    if not rungs:
        return start, None, False
    target = res.xi_T * (1 - s.min_progress)
    tried = []  # (xi_T, problem, cor, new, sel, free, note)
    why_prev = ""
    first = True
    order = [lab for lab, _ in loc.ranking()]
    for d, sel in rungs:
        own = _free_of(model, sel, allowed)
        free = list(dict.fromkeys(done + own)) if (s.cumulative or not first) else own
        held = []
        if not is_forced(problem):  # modal data do not see K and M scaled together: never free that scale
            free, held = hold_for_scale(model, free, values, order, keep=done)
        if done and set(free) <= set(done) and (s.cumulative or not first):
            # the same parameters as the last correction, from where it ended: nothing to gain
            what = (f"delta {s.delta:g}: " if first else f"widened to delta {d:.3g}: ") + ", ".join(sel)
            why_prev = f"{what} adds no parameter to those already corrected"
            say(f"iteration {k}: {why_prev}")
            first = False
            continue
        prob = start if adapter is None else adapter.for_correction(start, tuple(free), values)
        head = ("selected " if first else f"widened (delta {d:.3g}) to ") + ", ".join(sel)
        say(f"iteration {k}: {head}; correcting {len(free)} parameter(s): {', '.join(free)}")
        cor = correct(prob, free, values, method=s.method, ftol=s.ftol, gtol=s.gtol,
                      progress=ProgressHooks(evaluation=on_evaluation))
        if adapter is not None:
            prob = adapter.for_evaluation(prob, cor.values)
        new = prob.evaluate(cor.values, element_maps=False)
        gain = 1 - new.xi_T / res.xi_T if res.xi_T > 0 else 0.0
        hit = [b["name"] for b in at_bounds(model, cor.values, free) if b["name"] not in
               {c["name"] for c in at_bounds(model, values, free)}]
        lead = (f"{loc.describe()}; " if first else "") + (why_prev + "; " if why_prev else "")
        what = (f"delta {s.delta:g}: " if first else f"widened to delta {d:.3g}: ") + ", ".join(sel)
        note = f"{what}; xi_T {res.xi_T:.3f} -> {new.xi_T:.3f} % ({100 * gain:+.1f} %)"
        if held:
            note += (f" ({', '.join(held)} held at {'its' if len(held) == 1 else 'their'} value: with "
                     f"{'it' if len(held) == 1 else 'them'} free too, the stiffness and mass of the model could "
                     "scale together, which leaves the modes unchanged)")
        if new.xi_T <= target and not hit:
            return prob, (cor, new, sel, free, lead + note), True
        tried.append((new.xi_T, prob, cor, new, sel, free, lead + note, hit))
        if hit:
            why_prev = f"{what} put {', '.join(hit)} at a bound"
        else:
            why_prev = f"{what} gained {100 * gain:.1f} % < min_progress {100 * s.min_progress:g} %"
        say(f"iteration {k}: {why_prev}")
        first = False
    if not tried:
        return start, None, False
    return _best_tried(tried, start, target, near, res.xi_T, widen, s, say, k)


def _ladder(model, loc: Localisation, s: UpdateSettings, allowed, xi_T: float, widen: float):
    """The selections an iteration may try, ([(delta, selection)], near): the localisation's, then
    wider ones (delta times ``widen_factor``, at least one more substructure each), at most
    ``max_widen`` more, none once xi_T is within the noise's reach (``near``: xi_T <= ``widen``)."""
    rungs = []  # (delta, selection)
    sel = tuple(loc.selected)
    d = s.delta
    cands = set(loc.candidates or loc.labels)
    while True:
        if _free_of(model, sel, allowed):
            rungs.append((d, sel))
        near = bool(rungs) and xi_T <= widen
        if set(sel) >= cands or len(rungs) > s.max_widen or near:
            break
        d = d * s.widen_factor
        sel = loc.widened(d)
    return rungs, near


def _best_tried(tried, start, target: float, near: bool, xi_T: float, widen: float, s: UpdateSettings, say, k):
    """When no correction passed outright: the best that gained ``min_progress`` with a parameter at a
    bound (kept), else the best that lowered xi_T at all (kept, the loop stops), else none."""
    good = [t for t in tried if t[0] <= target]
    if good:  # every passing correction put a parameter at a bound: keep the best, say so
        xi, prob, cor, new, sel, free, note, hit = min(good, key=lambda t: t[0])
        return prob, (cor, new, sel, free, note + f"; kept with {', '.join(hit)} at a bound "
                      "(no widening avoided it)"), True
    xi, prob, cor, new, sel, free, note, hit = min(tried, key=lambda t: t[0])
    if near:
        note += (f"; not widened: xi_T {xi_T:.3f} % is within what noise alone gives once in "
                 f"{1 / s.widen_level:.0f} draws (below {widen:.3f} %), a plateau there is the noise's")
        say(f"iteration {k}: not widened (xi_T {xi_T:.3f} % below the floor's widening threshold {widen:.3f} %)")
    if new.xi_T < xi_T:
        return prob, (cor, new, sel, free, note + "; no widening gained min_progress: kept, stop"), False
    return start, None, False


def at_bounds(model, values, names=None, *, rtol: float = 1e-6) -> list[dict]:
    """Parameters at (within ``rtol`` of) a bound: [{name, value, bound, side}], in ``names``' order."""
    vals = np.asarray(values, float)
    out = []
    for i, p in enumerate(model.parameters):
        if names is not None and p.name not in names:
            continue
        for side, b in (("lower", p.lower), ("upper", p.upper)):
            if np.isfinite(b) and abs(vals[i] - b) <= rtol * max(abs(b), abs(vals[i]), 1e-300):
                out.append({"name": p.name, "value": float(vals[i]), "bound": float(b), "side": side})
    return out


#: a final xi_T above the floor's (1 - this) quantile after a plateau is attributed to the model form
MODEL_FORM_LEVEL = 1e-4


def _quantile(fl, p: float) -> float:
    """The p-quantile of xi_T under noise alone [%]: xi_T^2 as a scaled chi-square with the floor's
    mean (``value``^2) and 95 % point (``high``), as the band (Satterthwaite)."""
    from scipy.optimize import brentq
    from scipy.stats import chi2

    if not (fl.value > 0 and fl.high > fl.value):
        return float(fl.high)
    r = (fl.high / fl.value) ** 2
    f = lambda k: chi2.ppf(0.95, k) / k - r  # noqa: E731 - decreasing in k
    lo, hi = 0.5, 1e7
    if f(hi) > 0:
        return float(fl.high)
    k = brentq(f, lo, hi) if f(lo) > 0 else lo
    return float(fl.value * np.sqrt(chi2.ppf(p, k) / k))

BOUND_MEANING = ("the data ask for more than the allowed range: a modelling error of another kind than "
                 "this parameter represents (e.g. a missing mass, joint or boundary condition), or a "
                 "bound set too tight")


def _prune(problem, its, values, initial, s: UpdateSettings, adapter, say, noise=None, n_family=None):
    """The final significance step of :func:`update`: (problem, Iteration) or None."""
    res = its[-1].result
    names = list(dict.fromkeys(n for it in its for n in it.corrected))
    if not names:
        return None
    level = s.prune_level
    sup = correction_support(problem, names, values, initial, threshold=s.prune_threshold,
                             curvature=s.prune_curvature, noise=noise, level=level, n_family=n_family)
    k = its[-1].number + 1
    if not sup.dropped:
        say(f"significance: every correction is supported by the data ({len(names)} parameters)")
        return None
    say(f"significance: corrections not supported by the data, put back: {', '.join(sup.dropped)}")
    model = problem.model
    back = model.parameter_index(sup.dropped)
    v = np.asarray(values, float).copy()
    v[back] = initial[back]
    kept = [n for n in names if n not in sup.dropped]
    if kept:
        if adapter is not None:
            problem = adapter.for_correction(problem, tuple(kept), v)
        cor = correct(problem, kept, v, method=s.method, ftol=s.ftol, gtol=s.gtol)
    else:
        c = problem.cost(v)
        cor = Correction((), np.zeros(0), np.zeros(0), v, c.J, c.J, 1, True, "all corrections put back")
    n_sup = 1 if s.prune_curvature == "gauss-newton" else 2 * len(names) + 1
    cor = dataclasses.replace(cor, n_evaluations=cor.n_evaluations + n_sup)
    if adapter is not None:
        problem = adapter.for_evaluation(problem, cor.values)
    new = problem.evaluate(cor.values, element_maps=False)
    # kept when xi_T stays near the target, or when J rose as the quadratic model predicted for
    # corrections within the noise (the prediction is checked, not trusted: a rise beyond twice it
    # means the quadratic model was wrong, and the corrections are kept)
    rise_ok = sup.z is not None and cor.J_final - sup.J <= 2 * sup.delta_J_dropped + s.prune_threshold * sup.J
    log.info("significance: J %.6g -> %.6g after the put-back, predicted rise %.3g", sup.J, cor.J_final, sup.delta_J_dropped)
    if new.xi_T > max(s.xi_0, res.xi_T * (1 + s.min_progress)) and not rise_ok:
        say(f"significance: xi_T would rise to {new.xi_T:.3f} %; the corrections are kept")
        return None
    say(f"iteration {k} (significance): xi_T = {new.xi_T:.3f} %")
    names_all = model.parameter_names
    test = (f" < {100 * s.prune_threshold:g} %" if sup.z is None else
            f": below {100 * s.prune_threshold:g} % of J, or each within the noise, |z| < {sup.z_critical:.2f} "
            f"(family-wise level {s.prune_level:g} over {n_family} parameters)")
    why = (f"significance step: put back {', '.join(sup.dropped)} (together worth "
           f"{100 * sup.delta_J_dropped / sup.J if sup.J > 0 else 0:.2g} % of J{test}), "
           f"corrected the other {len(kept)} again; xi_T {res.xi_T:.3f} -> {new.xi_T:.3f} %")
    return problem, Iteration(k, (), tuple(kept), dict(zip(names_all, cor.values)), new, None, cor, sup, reason=why)
