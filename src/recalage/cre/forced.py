"""The CRE of a damped model against measured FRFs (docs/method.md, "Forced vibration and damping").

For every frequency line w and excitation e, with the dissipation operator E(w) = w C + D,
Z(w) = K + i E - w^2 M and H(w) = K / a_K + E / a_C + w^2 M / a_M, the Hermitian system

    [ -H      Z       -Pi_F^T   ] [lambda]   [        0        ]
    [ Z^H     c P      0        ] [  U   ] = [  c Pi^T G Ut    ]
    [ -Pi_F   0        c_F G_F  ] [  f   ]   [  c_F G_F f~     ]

is factorised once per line and solved for every excitation (one column each). The fields are
U - V = lambda / a_K, U - Y = -i lambda / a_C, U - W = -lambda / a_M; xi^2 = 1/2 lambda^H H lambda,
split over the pieces of K, M, C and D. Without damping and force it is the modal CRE
(:mod:`recalage.cre.system`, to round-off; tested).

A *case* is one (line, excitation) pair; results are stacked case by case, frequency-major
(case j = k n_exc + e), so that :class:`ForcedCREResult` is a :class:`~recalage.cre.CREResult`
whose "modes" are the cases: the updating loop, the localisation and the sensor check run on it
unchanged.
"""

from __future__ import annotations

import dataclasses
import logging
from concurrent.futures import Executor
from dataclasses import dataclass
from typing import Callable

import numpy as np
import scipy.sparse as sp

from ..errors import InputError, ModelError
from ..executors import run_all
from ..fe.linalg import DENSE_LIMIT, factorize, factorize_complex, single_thread_blas, symmetric_scaling
from ..measurement.frf_data import FRFData
from ..model.model import Model
from ..progress import Progress, ProgressHooks
from . import formulas
from .norms import measurement_norms
from .problem import CostResult, CREResult
from .settings import CRESettings

log = logging.getLogger(__name__)


def family_coefficients(name: str, omega: float, aK: float, aM: float, aC: float) -> tuple[float, complex, float]:
    """(h, z, nu): coefficients of an affine matrix in H, in Z and in D^2 at the frequency omega."""
    w = float(omega)
    if name == "K":
        return 1 / aK, 1.0, aK / 2
    if name == "M":
        return w * w / aM, -w * w, aM / 2 * w * w
    if name == "C":
        return w / aC, 1j * w, aC / 2 * w
    if name == "D":
        return 1 / aC, 1j, aC / 2
    raise InputError(f"unknown affine matrix '{name}'")


@dataclass(frozen=True)
class ForcedSystem:
    """What every frequency line shares (one object, sent once to an executor's workers).

    Attributes
    ----------
    matrices : dict of str to csr_matrix, shape (n, n)
        K, M and, for a damped model, C and D at the current parameters.
    Pi : csr_matrix, shape (m, n)
    PiF : csr_matrix, shape (n_exc, n)
        Unit loads of the excitations (rows).
    GF : ndarray, shape (n_exc, n_exc)
        Norm of the force amplitudes.
    c, cF : float
        Weights of the data and force terms.
    aK, aM, aC : float
        Weights of the elastic, kinetic and dissipation parts of the CRE.
    solver : str
    """

    matrices: dict
    Pi: sp.csr_matrix
    PiF: sp.csr_matrix
    GF: np.ndarray
    c: float
    cF: float
    aK: float
    aM: float
    aC: float
    solver: str = "auto"


@dataclass(frozen=True)
class ForcedLine:
    """One frequency line: omega [rad/s], G (m, m), measured receptances ut (m, n_exc) and forces ft (n_exc, n_exc)."""

    omega: float
    G: np.ndarray
    ut: np.ndarray
    ft: np.ndarray


@dataclass(frozen=True)
class LineResult:
    """Energies, indicators and derivatives of the n_exc cases of one line (columns = excitations).

    Attributes
    ----------
    U, lam : ndarray, complex, shape (n, n_exc)
    f : ndarray, complex, shape (n_exc, n_exc)
        Force amplitudes of the admissible solution.
    xi2, e2, D2 : ndarray, shape (n_exc,)
    sensor : ndarray, shape (m, n_exc)
        G_ss |Pi U - Ut|_s^2.
    force : ndarray, shape (n_exc, n_exc)
        (c_F / c) G_F,ee |f - f~|_e^2: the force term in the units of the sensor indicator.
    pieces : dict of str to ndarray, shape (n_pieces, n_exc)
        Share of every piece of every matrix in xi^2.
    grad_e2, grad_D2 : ndarray, shape (n_par, n_exc) or (0, n_exc)
    data_e2, data_D2 : ndarray, complex, shape (m, n_exc), or None
        With the gradient: de^2 = Re(data_e2^H dUt), dD^2 = Re(data_D2^H dUt) for a change dUt
        of the measured receptances (the data's sensitivity, for the parameter intervals).
    """

    U: np.ndarray
    lam: np.ndarray
    f: np.ndarray
    xi2: np.ndarray
    e2: np.ndarray
    D2: np.ndarray
    sensor: np.ndarray
    force: np.ndarray
    pieces: dict
    grad_e2: np.ndarray
    grad_D2: np.ndarray
    data_e2: np.ndarray | None = None
    data_D2: np.ndarray | None = None


class LineOperator:
    """The factorised Hermitian system of one frequency line (scaled, solves refined).

    Attributes
    ----------
    Z, H, N2 : csr_matrix, shape (n, n)
        Dynamic stiffness, CRE operator and 2 x the D^2 operator at the line.
    """

    def __init__(self, system: "ForcedSystem", line: "ForcedLine"):
        Z, H, N2 = _operators(system, line.omega)
        self.Z, self.H, self.N2 = Z, H, N2
        if isinstance(Z, np.ndarray):   # a reduced model's line: dense LAPACK, one thread
            Pi, PiF = system.Pi, system.PiF
            ne = PiF.shape[0]
            S = np.block([[-H, Z, -PiF.T], [Z.conj().T, system.c * (Pi.T @ line.G @ Pi), np.zeros((Z.shape[0], ne))],
                          [-PiF, np.zeros((ne, Z.shape[0])), system.cF * system.GF]])
            d = np.abs(np.diag(S))
            rowmax = np.abs(S).max(axis=1)
            ref = np.where(d > 1e-12 * rowmax, d, rowmax)
            if np.any(ref == 0):
                raise ModelError(f"the reduced CRE system has {int(np.sum(ref == 0))} empty rows")
            s = 1.0 / np.sqrt(ref)
            self.S, self.s, self.dense = s[:, None] * S * s[None, :], s, True
            with single_thread_blas():
                self.fac = factorize_complex(self.S, solver="dense")
            return
        P = (system.Pi.T @ sp.csr_matrix(line.G) @ system.Pi).tocsr()
        S = sp.bmat([[-H, Z, -system.PiF.T], [Z.conj().T, system.c * P, None],
                     [-system.PiF, None, sp.csr_matrix(system.cF * system.GF)]], format="csr")
        s = symmetric_scaling(S)
        Ss = (sp.diags(s) @ S @ sp.diags(s)).tocsr()
        self.dense = Ss.shape[0] <= DENSE_LIMIT and Ss.nnz > 0.2 * Ss.shape[0] ** 2
        if self.dense:   # a small model with a dense pattern: dense LAPACK, one thread
            Ss = Ss.toarray()
            with single_thread_blas():
                self.fac = factorize_complex(Ss, solver="dense")
        elif np.iscomplexobj(Ss.data) and np.any(Ss.data.imag != 0):
            self.fac = factorize_complex(Ss, solver=system.solver)
        else:
            self.fac = factorize(Ss.real.tocsr(), symmetric=True, positive=False, solver=system.solver)
        self.S, self.s = Ss, s

    def solve(self, rhs: np.ndarray, steps: int = 3) -> np.ndarray:
        """x = S^-1 rhs for a block of right-hand sides (2n + n_exc, k), with iterative refinement
        of the block (it stops once the residual no longer decreases)."""
        if self.dense:
            with single_thread_blas():
                return self._solve(rhs, steps)
        return self._solve(rhs, steps)

    def _solve(self, rhs, steps):
        rhs = np.asarray(rhs, dtype=complex)
        bs = self.s[:, None] * rhs
        y = np.asarray(self.fac.solve(bs)).reshape(bs.shape)
        r = bs - self.S @ y
        rn, ref = np.linalg.norm(r), np.linalg.norm(bs)
        for _ in range(steps):
            if rn <= 1e-15 * ref:
                break
            y2 = y + np.asarray(self.fac.solve(r)).reshape(bs.shape)
            r2 = bs - self.S @ y2
            rn2 = np.linalg.norm(r2)
            if rn2 >= rn:
                break
            y, r, rn = y2, r2, rn2
        return self.s[:, None] * y


def forced_system(problem, theta) -> ForcedSystem:
    """What every line of ``problem`` shares at the parameters of ``theta``. A reduced model's
    packed matrices (a ``dense`` method) are assembled as dense arrays, with a dense Pi and Pi_F."""
    ops = problem.model.matrices
    dense = all(hasattr(A, "dense") for A in ops.values())
    if dense:
        mats = {name: A.dense(theta.coefficients[name]) for name, A in ops.items()}
        Pi = problem.Pi.toarray() if sp.issparse(problem.Pi) else np.asarray(problem.Pi)
        PiF = problem.PiF.toarray() if sp.issparse(problem.PiF) else np.asarray(problem.PiF)
    else:
        mats = {name: A.assemble(theta.coefficients[name]) for name, A in ops.items()}
        Pi, PiF = problem.Pi, problem.PiF
    s = problem.settings
    aK, aM = s.gamma, 1 - s.gamma
    aC = s.gamma if s.damping_weight is None else s.damping_weight
    return ForcedSystem(mats, Pi, PiF, problem.GF, s.c, s.r_force / (1 - s.r_force), aK, aM, aC, s.solver)


def line_operator(system: "ForcedSystem", line: "ForcedLine") -> LineOperator:
    """The factorised CRE system of one line (:class:`LineOperator`)."""
    return LineOperator(system, line)


def _operators(system: ForcedSystem, omega: float):
    """Z, H and 2N = sum 2 nu_A A at omega (dense arrays for dense matrices, CSR otherwise)."""
    Z = H = N2 = None
    for name, A in system.matrices.items():
        h, z, nu = family_coefficients(name, omega, system.aK, system.aM, system.aC)
        Z = z * A if Z is None else Z + z * A
        H = h * A if H is None else H + h * A
        N2 = 2 * nu * A if N2 is None else N2 + 2 * nu * A
    if isinstance(Z, np.ndarray):
        return Z.astype(complex), H, N2
    return sp.csr_matrix(Z, dtype=complex), sp.csr_matrix(H), sp.csr_matrix(N2)


def solve_line(system: ForcedSystem, line: ForcedLine, operators: dict, theta, *, gradient: bool) -> LineResult:
    """The fields, energies and indicators of one frequency line for all its excitations.

    Parameters
    ----------
    system : ForcedSystem
    line : ForcedLine
    operators : dict of str to AffineMatrix
        The model's affine matrices (per-piece forms).
    theta : ThetaValues
    gradient : bool
        Also d e^2/dk and d D^2/dk (one adjoint solve with the same factorisation).
    """
    w = line.omega
    n = system.Pi.shape[1]
    ne = system.PiF.shape[0]
    op = line_operator(system, line)
    rhs = np.zeros((2 * n + ne, ne), dtype=complex)
    rhs[n:2 * n] = system.c * (system.Pi.T @ (line.G @ line.ut))
    rhs[2 * n:] = system.cF * (system.GF @ line.ft)
    x = op.solve(rhs)
    N2 = op.N2
    lam, U, f = x[:n], x[n:2 * n], x[2 * n:]
    d = system.Pi @ U - line.ut
    df = f - line.ft
    data = np.real(np.einsum("ie,ie->e", d.conj(), line.G @ d))
    fdata = np.real(np.einsum("ie,ie->e", df.conj(), system.GF @ df))
    sensor = np.real(np.diag(line.G))[:, None] * np.abs(d) ** 2
    force = system.cF / system.c * np.real(np.diag(system.GF))[:, None] * np.abs(df) ** 2
    npar = next(iter(theta.jacobians.values())).shape[1]
    if gradient:
        g = np.zeros((2 * n + ne, ne), dtype=complex)
        g[n:2 * n] = N2 @ U
        mu = op.solve(g)
        mu1, mu2 = mu[:n], mu[n:2 * n]
        # derivatives of e^2 and D^2 with respect to the measured receptances (envelope theorem for
        # e^2; D^2 through U, whose adjoint is mu): d(.) = Re(g^H d ut)
        data_e2 = -system.c * (line.G @ d)
        data_D2 = system.c * (line.G @ (system.Pi @ mu2))
    pieces, xi2, D2 = {}, np.zeros(ne), np.zeros(ne)
    ge2, gD2 = (np.zeros((npar, ne)), np.zeros((npar, ne))) if gradient else (np.zeros((0, ne)),) * 2
    for name, A in operators.items():
        h, z, nu = family_coefficients(name, w, system.aK, system.aM, system.aC)
        th = theta.coefficients[name]
        if gradient:   # every form this matrix takes part in, in one pass over its pieces
            zc = np.conj(z)
            F = A.forms(np.concatenate([lam, zc * lam, U, mu1, zc * mu1, z * mu2], axis=1),
                        np.concatenate([lam, U, U, lam, U, lam], axis=1))
            ll, zlu, uu, m1l, m1u, m2l = (F[:, k * ne:(k + 1) * ne] for k in range(6))
            J = theta.jacobians[name]
            ge2 += J.T @ (zlu - h / 2 * ll)
            gD2 += J.T @ (nu * uu - (-h * m1l + m1u + m2l))
        else:
            ll = A.forms(lam, lam)
        pieces[name] = h / 2 * th[:, None] * ll
        xi2 += pieces[name].sum(axis=0)
        D2 += nu * np.real(np.einsum("ie,ie->e", U.conj(), system.matrices[name] @ U))
    e2 = xi2 + system.c / 2 * data + system.cF / 2 * fdata
    if not gradient:
        data_e2 = data_D2 = None
    return LineResult(U, lam, f, xi2, e2, D2, sensor, force, pieces, ge2, gD2, data_e2, data_D2)


@dataclass(frozen=True)
class FRFCases:
    """The (line, excitation) cases of FRF data seen as the "modes" of the noise model
    (:mod:`recalage.cre.noise`): case j = k n_exc + e.

    Attributes
    ----------
    shapes : ndarray, complex, shape (m, N)
        Measured FRF values of each case, in ``quantity`` units per newton.
    quantity : str
    omega : ndarray, shape (N,)
        Circular frequency of each case's line [rad/s].
    weights : ndarray, shape (N,)
    mode_labels : ndarray of str, shape (N,)
    std : ndarray, shape (m, N), or None
        Standard deviations the data carry.
    case_line : ndarray of int, shape (N,)
    """

    shapes: np.ndarray
    quantity: str
    omega: np.ndarray
    weights: np.ndarray
    mode_labels: np.ndarray
    std: np.ndarray | None
    case_line: np.ndarray

    @property
    def n_modes(self) -> int:
        return int(self.shapes.shape[1])


@dataclass(frozen=True)
class ForcedCREResult(CREResult):
    """A :class:`~recalage.cre.CREResult` whose "modes" are the (line, excitation) cases.

    Extra attributes
    ----------------
    case_line : ndarray of int, shape (N,)
        Index of each case's frequency line.
    case_excitation : ndarray of int, shape (N,)
        Index of each case's excitation.
    excitation_labels : ndarray of str, shape (n_exc,)
    force : ndarray, shape (n_exc, N)
        Force indicator (c_F / c) G_F,ee |f - f~|_e^2 / D^2 (a badly placed or measured force).
    Y : ndarray, complex, shape (n, N)
        Dissipation-defining displacement.
    f_admissible : ndarray, complex, shape (n_exc, N)
        Force amplitudes of the admissible solution (measured: 1 at the case's excitation).
    sensor_noise : ndarray, shape (m, N), or None
        What noise alone puts in :attr:`sensor`, channel by channel: G_ss s_sj^2 / D_j^2 with
        s_sj^2 = sigma_sj^2 + median_s(sigma_sj)^2 (:func:`sensor_noise_scale`). The sensor check
        scores ``sensor / sensor_noise``: FRF readings span decades within one case, and their
        misfits with them, where a mode's channels share one noise level.
    """

    case_line: np.ndarray
    case_excitation: np.ndarray
    excitation_labels: np.ndarray
    force: np.ndarray
    Y: np.ndarray
    f_admissible: np.ndarray
    sensor_noise: np.ndarray | None = None

    @property
    def force_T(self) -> np.ndarray:
        """Force indicator weighted over the cases, shape (n_exc,)."""
        return self.force @ self.weights

    def line_xi(self) -> np.ndarray:
        """CRE [%] of every frequency line over its excitations, shape (n_lines,)."""
        nl = int(self.case_line.max()) + 1
        num = np.bincount(self.case_line, self.weights * self.xi_r2, minlength=nl)
        den = np.bincount(self.case_line, self.weights, minlength=nl)
        return 100 * np.sqrt(np.clip(num / den, 0, None))

    def to_dict(self) -> dict:
        out = super().to_dict()
        f = self.f_test.reshape(-1)
        lines = np.unique(self.case_line)
        out["frf"] = {
            "frequencies_hz": [float(f[np.argmax(self.case_line == k)]) for k in lines],
            "xi_per_line": [float(x) for x in self.line_xi()],
            "excitations": {str(l): float(v) for l, v in zip(self.excitation_labels, self.force_T)},
        }
        return out


class ForcedCREProblem:
    """A damped model paired with measured FRFs and CRE settings.

    Duck-compatible with :class:`~recalage.cre.CREProblem` (``model``, ``data``, ``settings``,
    ``Pi``, ``G``, ``ut``, ``with_data``, ``evaluate``, ``cost``): the updating loop, the sensor
    check and the correction run on it as on modes. G_j (per case) and G_F are frozen at the
    parameter values the problem is created with.

    Parameters
    ----------
    model : Model
        With structural and/or viscous damping (:mod:`recalage.model.damping`), or undamped.
    data : FRFData
    settings : CRESettings, optional
        r, gamma, the measurement norm, solver; ``r_force`` (trust in the measured forces) and
        ``damping_weight`` (a_C, default gamma).
    executor : concurrent.futures.Executor, optional
        One task per frequency line.
    progress : ProgressHooks or callable, optional
        The hooks' ``frequencies`` (else ``modes``) counter ``(done, total)`` as lines finish; a
        callable ``progress(text)`` receives them as lines (:mod:`recalage.progress`).
    norms : ndarray, shape (n_freq, m, m), optional
        Measurement norms G of the lines, frozen elsewhere (a reduced problem takes the full
        model's); default computed on ``model``.
    force_norm : ndarray, shape (n_exc, n_exc), optional
        G_F, likewise (default :func:`force_norm` on ``model``).
    """

    def __init__(self, model: Model, data: FRFData, settings: CRESettings | None = None, *,
                 executor: Executor | None = None, progress: Progress = None,
                 norms: np.ndarray | None = None, force_norm: np.ndarray | None = None):
        if not isinstance(data, FRFData):
            raise InputError("ForcedCREProblem needs FRFData (use CREProblem for modes)")
        self.model = model
        self.data = data
        self.settings = settings or CRESettings()
        self.executor = executor
        self.hooks = ProgressHooks.of(progress, legacy="modes")
        self.progress = self.hooks.solves(data)  # the per-line counter (done, total) or None
        dm = model.dofmap
        self.Pi = data.sensors.observation(dm)
        self.PiF = data.excitations.observation(dm).tocsr()
        empty = np.nonzero(np.asarray(abs(self.PiF).sum(axis=1)).ravel() == 0)[0]
        if empty.size:
            raise InputError(f"excitation '{data.excitations.labels[empty[0]]}' acts on no free DOF "
                             "(a constrained node?)")
        nf, ne = data.n_freq, data.n_excitations
        self.ut = data.displacement_frf().transpose(0, 2, 1).reshape(self.Pi.shape[0], nf * ne)
        self.weights = np.repeat(data.weights, ne) / ne
        m = self.Pi.shape[0]
        # a reduced model's norms are the full model's (the sensor masses are nodal)
        full = getattr(model, "full", None)
        nmodel = model if full is None else full
        if norms is None:
            Pn = self.Pi if full is None else data.sensors.observation(full.dofmap)
            Gl = measurement_norms(nmodel, data.sensors, Pn, data.omega, self.settings)
        else:
            Gl = np.asarray(norms, dtype=float)
            if Gl.shape != (nf, m, m):
                raise InputError(f"array 'norms' has shape {Gl.shape}, expected ({nf}, {m}, {m})")
        self.G_lines = Gl
        self.G = np.repeat(Gl, ne, axis=0)
        if force_norm is None:
            PF = self.PiF if full is None else data.excitations.observation(full.dofmap).tocsr()
            self.GF = _force_norm(nmodel, PF, self.settings.solver)
        else:
            self.GF = np.asarray(force_norm, dtype=float)
            if self.GF.shape != (ne, ne):
                raise InputError(f"array 'force_norm' has shape {self.GF.shape}, expected ({ne}, {ne})")

    @property
    def n_cases(self) -> int:
        return self.data.n_freq * self.data.n_excitations

    def with_data(self, data: FRFData) -> "ForcedCREProblem":
        """The same problem with other data (a sensor correction, a frequency selection); the
        force norm is kept when the excitations are the same."""
        same = (data.excitations.n == self.data.excitations.n
                and np.array_equal(data.excitations.labels, self.data.excitations.labels))
        return type(self)(self.model, data, self.settings, executor=self.executor, progress=self.hooks,
                          force_norm=self.GF if same else None)

    def with_model(self, model: Model) -> "ForcedCREProblem":
        """The same data, settings and frozen norms (G of the lines, G_F) on another model of the
        same structure (a reduced basis, :class:`recalage.reduction.forced.ForcedBasis`)."""
        return type(self)(model, self.data, self.settings, executor=self.executor, progress=self.hooks,
                          norms=self.G_lines, force_norm=self.GF)

    def with_receptances(self, ut: np.ndarray) -> "ForcedCREProblem":
        """The same problem (model, settings, frozen norms) on other measured receptances [m/N],
        shape (m, n_cases) in case order (a parametric bootstrap draw)."""
        m, nf, ne = self.Pi.shape[0], self.data.n_freq, self.data.n_excitations
        ut = np.asarray(ut, dtype=complex)
        if ut.shape != (m, nf * ne):
            raise InputError(f"array 'ut' has shape {ut.shape}, expected ({m}, {nf * ne})")
        frf = ut.reshape(m, nf, ne).transpose(0, 2, 1)
        data = dataclasses.replace(self.data, frf=frf, quantity="displacement", std=None)
        return type(self)(self.model, data, self.settings, executor=self.executor, progress=self.hooks,
                          norms=self.G_lines, force_norm=self.GF)

    def cases(self) -> "FRFCases":
        """The (line, excitation) cases as the noise model sees them (:class:`FRFCases`)."""
        d = self.data
        m, nf, ne = self.Pi.shape[0], d.n_freq, d.n_excitations
        flat = lambda a: a.transpose(0, 2, 1).reshape(m, nf * ne)  # noqa: E731 - case order
        line = np.repeat(np.arange(nf), ne)
        labels = np.array([f"{d.frequencies_hz[k]:g} Hz/{d.excitations.labels[e]}"
                           for k, e in zip(line, np.tile(np.arange(ne), nf))])
        return FRFCases(flat(d.frf), d.quantity, d.omega[line], self.weights, labels,
                        None if d.std is None else flat(d.std), line)

    def _run(self, values, gradient: bool):
        m = self.model
        v = m.parse(values)
        theta = m.theta(v)
        ops = m.matrices
        system = forced_system(self, theta)
        ne = self.data.n_excitations
        ut = self.data.displacement_frf()
        ft = np.eye(ne, dtype=complex)
        lines = [(system, ForcedLine(float(self.data.omega[k]), self.G_lines[k], ut[:, :, k], ft), ops, theta)
                 for k in range(self.data.n_freq)]

        out = run_all(self.executor, _line_task_grad if gradient else _line_task, lines, on_done=self.progress)
        self._check_finite(out)
        return v, theta, system, out

    def _check_finite(self, out) -> None:
        """Every line's energies finite and its normaliser positive: a breakdown is an error naming the
        line and the largest measured value, never a NaN in a result (an FRF value of 1e261 overflowed)."""
        for k, r in enumerate(out):
            xi2, e2, D2 = (np.asarray(x, float) for x in (r.xi2, r.e2, r.D2))
            if np.all(np.isfinite(xi2) & np.isfinite(e2) & np.isfinite(D2) & (D2 > 0)):
                continue
            h = np.abs(self.data.frf[:, :, k])
            s, e = np.unravel_index(int(np.argmax(h)), h.shape)
            raise ModelError(f"FRF line {k + 1} ({self.data.frequencies_hz[k]:g} Hz): the forced CRE is not finite "
                             f"(D^2 = {float(np.min(D2)):g}); the largest measured value there is {h[s, e]:.3g} at "
                             f"channel '{self.data.sensors.labels[s]}' for excitation "
                             f"'{self.data.excitations.labels[e]}' (a unit or file error?)")

    def evaluate(self, values=None, *, n_model_modes: int | None = None, element_maps: bool = True) -> ForcedCREResult:
        """All indicators at the given parameter values (default: the model's).

        ``n_model_modes`` is accepted for compatibility with :meth:`CREProblem.evaluate` (no
        modal correlation is computed on FRFs).
        """
        v, theta, system, out = self._run(values, gradient=False)
        m = self.model
        cat = lambda a: np.concatenate(a, axis=-1)  # noqa: E731 - cases, frequency-major
        U, lam = cat([r.U for r in out]), cat([r.lam for r in out])
        xi2, e2, D2 = cat([r.xi2 for r in out]), cat([r.e2 for r in out]), cat([r.D2 for r in out])
        pieces = {name: cat([r.pieces[name] for r in out]) for name in out[0].pieces}
        sub = formulas.substructure_energies(m.matrices, pieces) / D2
        N = D2.shape[0]
        if element_maps and m.elements is not None:
            elem = 0.0
            w_case = np.repeat(self.data.omega, self.data.n_excitations)
            for name in m.matrices:
                h = np.array([family_coefficients(name, w, system.aK, system.aM, system.aC)[0] for w in w_case])
                elem = elem + h[None, :] / 2 * m.element_energies(lam, theta.coefficients[name], name)
            elem, eids = elem / D2, m.elements.ids
        else:
            elem, eids = np.zeros((0, N)), np.zeros(0, dtype=np.int64)
        ne = self.data.n_excitations
        line = np.repeat(np.arange(self.data.n_freq), ne)
        exc = np.tile(np.arange(ne), self.data.n_freq)
        labels = np.array([f"{self.data.frequencies_hz[k]:g} Hz/{self.data.excitations.labels[e]}"
                           for k, e in zip(line, exc)])
        return ForcedCREResult(
            mode_labels=labels, f_test=self.data.frequencies_hz[line], weights=self.weights,
            xi2=xi2, e2=e2, D2=D2, substructure_names=m.substructures, substructure=sub, element_ids=eids,
            element=elem, sensor_labels=self.data.sensors.labels, sensor=cat([r.sensor for r in out]) / D2,
            U=U, V=U - lam / system.aK, W=U + lam / system.aM, correlation=None,
            parameters={p.name: float(x) for p, x in zip(m.parameters, v)},
            case_line=line, case_excitation=exc, excitation_labels=self.data.excitations.labels,
            force=cat([r.force for r in out]) / D2, Y=U + 1j * lam / system.aC, f_admissible=cat([r.f for r in out]),
            sensor_noise=sensor_noise_scale(self, D2))

    def cost(self, values=None) -> CostResult:
        """J(k) = sum_cases z e^2 / D^2 and its exact gradient."""
        v, theta, system, out = self._run(values, gradient=True)
        cat = lambda a: np.concatenate(a, axis=-1)  # noqa: E731
        e = formulas.Energies(cat([r.xi2 for r in out]), cat([r.D2 for r in out]), cat([r.e2 for r in out]))
        ge2, gD2 = cat([r.grad_e2 for r in out]), cat([r.grad_D2 for r in out])
        alpha, beta = formulas.cost_weights(self.weights, e)
        grad = ge2 @ alpha - gD2 @ beta
        return CostResult.of(self.weights, e, np.asarray(grad, float))

    def gauss_newton(self, values, free):
        """J, its exact gradient and the Gauss-Newton matrix over the parameter indices ``free``: the
        residual form of the forced CRE (:func:`recalage.cre.forced_gauss_newton.forced_gauss_newton`),
        which the Gauss-Newton correction (:func:`recalage.updating.correct.correct`) runs on."""
        from .forced_gauss_newton import forced_gauss_newton

        return forced_gauss_newton(self, values, free)

    def data_gradient(self, values=None) -> np.ndarray:
        """dJ/dUt: the sensitivity of J to the measured receptances, shape (m, n_cases), complex.

        dJ = Re(sum_j g_j^H dUt_j) for a change dUt [m/N] of the receptances of case j (frozen
        norms): g_j = z_j (de_j^2 / D_j^2 - e_j^2 dD_j^2 / D_j^4), de^2 = -c G (Pi U - Ut) by the
        envelope theorem, dD^2 = c G Pi mu with mu the adjoint of D^2 (the gradient's).
        """
        v, theta, system, out = self._run(values, gradient=True)
        cat = lambda a: np.concatenate(a, axis=-1)  # noqa: E731
        e = formulas.Energies(cat([r.xi2 for r in out]), cat([r.D2 for r in out]), cat([r.e2 for r in out]))
        alpha, beta = formulas.cost_weights(self.weights, e)
        return cat([r.data_e2 for r in out]) * alpha[None, :] - cat([r.data_D2 for r in out]) * beta[None, :]


def sensor_noise_scale(problem: "ForcedCREProblem", D2: np.ndarray) -> np.ndarray:
    """G_ss s_sj^2 / D_j^2: the scale of the sensor indicator under noise alone, shape (m, N).

    s_sj^2 = sigma_sj^2 + median_s(sigma_sj)^2, with sigma the standard deviations of the
    receptances the data carry, or, without them, a common fraction of each reading (the FRF
    noise model of :mod:`recalage.cre.forced_noise`; the fraction cancels in the robust scores).
    The median term stands for the noise the CRE fields carry to a channel from the others: a
    reading near a node of the response has almost no noise of its own, but its admissible field
    takes the neighbours' (without it such channels score as outliers on noise alone).
    """
    d = problem.data
    m, nf, ne = problem.Pi.shape[0], d.n_freq, d.n_excitations
    sd = d.displacement_std()
    sig = np.abs(d.displacement_frf()) if sd is None else sd
    sig = sig.transpose(0, 2, 1).reshape(m, nf * ne)
    s2 = sig ** 2 + np.median(sig, axis=0)[None, :] ** 2
    g = np.real(np.einsum("jss->sj", problem.G))
    out = g * s2 / np.asarray(D2, float)[None, :]
    return np.where(out > 0, out, np.max(out) if np.any(out > 0) else 1.0)


def _line_task(system, line, ops, theta):
    return solve_line(system, line, ops, theta, gradient=False)


def _line_task_grad(system, line, ops, theta):
    return solve_line(system, line, ops, theta, gradient=True)


def force_norm(model: Model, PiF: sp.csr_matrix, solver: str = "auto") -> np.ndarray:
    """G_F = Pi_F K^-1 Pi_F^T: the static compliance at the excitation points [m/N], shape (n_exc, n_exc).

    f^H G_F f is the strain energy of the forces f applied statically, the units of xi^2. A
    free-free model is shifted by a small multiple of M.
    """
    K, M = model.stiffness(), model.mass()
    kd, md = np.abs(K.diagonal()).max(), np.abs(M.diagonal()).max()
    shift = 1e-6 * kd / md if md > 0 else 0.0
    try:
        fac = factorize(K.tocsr(), symmetric=True, positive=True, solver=solver)
        X = fac.solve(PiF.T.toarray())
    except Exception:  # noqa: BLE001 - a free-free K: shifted
        fac = factorize((K + shift * M).tocsr(), symmetric=True, positive=True, solver=solver)
        X = fac.solve(PiF.T.toarray())
    G = np.asarray(PiF @ X)
    return 0.5 * (G + G.T)


_force_norm = force_norm  # ForcedCREProblem's keyword of the same name hides the function


def problem_for(model: Model, data, settings: CRESettings | None = None, **kw):
    """The CRE problem of the data's kind: :class:`~recalage.cre.CREProblem` for modes,
    :class:`ForcedCREProblem` for FRFs (keyword arguments passed on)."""
    if isinstance(data, FRFData):
        return ForcedCREProblem(model, data, settings, **kw)
    from .problem import CREProblem

    return CREProblem(model, data, settings, **kw)
