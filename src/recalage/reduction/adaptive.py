"""A reduced basis built once and extended in place while the updating goes on.

:class:`AdaptiveBasis` keeps what building the basis cost (the factorisation of K + s M, the
modes, the projected pieces) so that extending it costs only the new directions:

- :meth:`AdaptiveBasis.add_parameters` adds the responses K^-1 (dK/dk_p) Phi (and
  K^-1 (dM/dk_p) Phi w^2) to the pieces of parameters about to be corrected, made orthogonal to
  the current basis, and projects every piece on the new columns only (the old r x r blocks are
  kept), so the reduced functional follows the correction to first order in the parameters;
- :meth:`AdaptiveBasis.rebuild` recomputes the basis at other parameter values (modes, sensor
  statics and the responses of every parameter added so far), keeping the old directions.

As the ``adapter`` of :func:`recalage.updating.update` it extends the basis for the parameters of
each correction and rebuilds it at the corrected values, so the same loop runs at full order and
on a reduced basis (Galerkin bases drift: one built at the initial values and only extended
gave xi_T 0.49 % where the full order gave 1.93 % after the SYLDA corrections).
"""

from __future__ import annotations

import logging
from typing import Callable, Sequence

import numpy as np
import scipy.sparse as sp

from ..cre.settings import CRESettings
from ..errors import InputError
from ..fe.linalg import single_thread_blas
from ..measurement.modal_data import ModalData, Sensors
from ..model.model import Model
from ..progress import ProgressHooks
from .basis import (candidate_vectors, orthonormalize, parameter_responses, pod_extend, shifted_stiffness,
                    sparse_solver, static_responses)
from .problem import ReducedCREProblem
from .reduced import ReducedModel, reduced_model

log = logging.getLogger(__name__)


def _rows_touched(a: sp.csr_matrix) -> np.ndarray:
    return np.unique(a.indices)


def shared_coefficient_groups(model: Model, matrix: str) -> list[np.ndarray]:
    """Pieces of K (or M) whose coefficients theta_q(k) are the same function of the parameters.

    Two pieces of one substructure share their coefficient when the same power-law terms act on
    both and no general (``function``) term acts on either: their sum can then be projected once.

    Returns
    -------
    list of ndarray of int
        A partition of the piece indices; each group's first index is its leader.
    """
    pieces = model.piece_families[matrix]
    sig: list[list] = [[p.substructure] for p in pieces]
    for t, term in enumerate(model.terms):
        if term.matrix != matrix:
            continue
        for j, q in enumerate(term.pieces):
            sig[int(q)].append((t, j) if term.function is not None else t)
    groups: dict[tuple, list[int]] = {}
    for q, key in enumerate(sig):
        groups.setdefault(tuple(key), []).append(q)
    return [np.asarray(g, dtype=np.int64) for g in groups.values()]


class AdaptiveBasis:
    """A (K + s M)-orthonormal reduced basis of a model, extensible without re-projection.

    Parameters
    ----------
    model : Model
        Full-order model; the basis is built at its parameter values (or ``values``).
    sensors : Sensors
        Measurement channels: the static responses to unit loads at them are in the basis.
    values : array_like or dict, optional
        Parameter values where the basis is built.
    n_modes : int
        Lowest eigenmodes in the basis.
    n_parameter_modes : int
        Modes multiplied by the pieces of the parameters added with :meth:`add_parameters`.
    enrich : sequence of str
        Families of the initial basis besides the modes (see :func:`candidate_vectors`).
    tol : float
        Rank truncation of the orthonormalisation.
    solver : str
        Sparse solver for the factorisation of K + s M ("auto", "pardiso", "superlu").
    rebuild_tol : float
        As an updating adapter: rebuild the basis at the corrected parameters when one of them has
        moved by more than this fraction from the values the basis was built at.
    rebuild_modes : {"eigen", "ritz"}
        How a rebuild gets the modes at the new values: a new eigensolve, or the Ritz vectors of
        the current basis improved by one inverse iteration (no eigensolver; the static responses
        are recomputed exactly in both cases).
    carry_parameters : bool
        On a rebuild, keep the directions of the parameter responses already in the basis (made
        orthogonal to the new modes and statics, rank-truncated with ``tol``) instead of computing
        them again at the next correction: each parameter's responses are computed once. Off by
        default: measured on SYLDA (28k DOF) the basis then grows (372 to 456 vectors, never back
        to 276) and the update was not faster.
    estimate_tol : float or None
        When a parameter has moved by more than ``rebuild_tol``, first estimate the reduced
        functional's error at the new values (:func:`recalage.reduction.check.estimate_error`,
        through the factorisation the basis holds) and rebuild only when the estimated relative
        error of J exceeds this. None: rebuild whenever a parameter has moved.
    compress_tol : float or None
        POD compression of the parameter responses (and, with ``carry_parameters``, of the
        directions carried through a rebuild): of their part beyond the current basis only the
        POD directions with singular value above this are kept
        (:func:`recalage.reduction.basis.pod_extend`), so every response, scaled to unit
        (K + s M)-norm, is represented by the basis within this relative error. None (default):
        rank truncation only (``tol``). The modes and the sensor statics are never compressed
        (their snapshot set has full numerical rank: 256 of 260 statics kept at 1e-2 on SYLDA).
    progress : ProgressHooks or callable, optional
        One step line per change of basis (:mod:`recalage.progress`).
    executor : concurrent.futures.Executor, optional
        Solves the static responses to the sensor loads, and the responses to the pieces of the
        parameters added by :meth:`add_parameters`, in blocks on its workers
        (:func:`recalage.reduction.basis.static_responses`, :func:`~recalage.reduction.basis.parameter_responses`;
        :func:`recalage.compute.compute_executor`).

    Attributes
    ----------
    reduced : ReducedModel
        The current reduced model.
    history : list of int
        Basis size after every build or extension.
    rebuilds : int
    restores : int
        Times the basis went back to the one the last rebuild had replaced, instead of a rebuild,
        because the parameters went back to its values (a rejected correction of the updating's
        widening: the next one starts from the same values).
    estimates : list of (str, ErrorEstimate)
        The a-posteriori estimates made to decide rebuilds (what for, the estimate).
    compression : list of dict
        One entry per POD compression: ``{"what", "snapshots", "kept", "largest_dropped"}``.
    """

    def __init__(self, model: Model, sensors: Sensors, *, values=None, n_modes: int = 20,
                 n_parameter_modes: int = 12, enrich: Sequence[str] = ("sensors",), tol: float = 1e-10,
                 solver: str = "auto", rebuild_tol: float = 0.05, rebuild_modes: str = "ritz",
                 carry_parameters: bool = False, estimate_tol: float | None = None,
                 compress_tol: float | None = None,
                 progress=None, executor=None):
        if rebuild_modes not in ("eigen", "ritz"):
            raise InputError(f"rebuild_modes must be 'eigen' or 'ritz', not {rebuild_modes!r}")
        self.rebuild_modes = rebuild_modes
        if isinstance(model, ReducedModel):
            model = model.full
        self.sensors = sensors
        self.n_modes = int(n_modes)
        self.n_parameter_modes = int(n_parameter_modes)
        self.enrich = tuple(enrich)
        self.tol = float(tol)
        self.solver = solver
        self.rebuild_tol = float(rebuild_tol)
        self.carry_parameters = bool(carry_parameters)
        self.estimate_tol = None if estimate_tol is None else float(estimate_tol)
        self.estimates: list = []
        if compress_tol is not None and not 0 < compress_tol < 1:
            raise InputError(f"compress_tol must be in (0, 1) or None, not {compress_tol!r}")
        self.compress_tol = None if compress_tol is None else float(compress_tol)
        self.compression: list[dict] = []
        self._n_core = 0
        self._say = ProgressHooks.of(progress).say
        self.executor = executor
        self.added: list[str] = []
        self.rebuilds = 0
        self.restores = 0
        self._saved: dict | None = None   # the basis the last for_evaluation rebuild replaced (_restore)
        self.history: list[int] = []
        self._build(model.with_values(values) if values is not None else model)

    # ------------------------------------------------------------------ building
    def _build(self, model: Model, ritz: ReducedModel | None = None, carried: np.ndarray | None = None) -> None:
        if getattr(self, "model", None) is not None and model.k_pieces is not self.model.k_pieces:
            self.__dict__.pop("_sum_K", None)
            self.__dict__.pop("_sum_M", None)
        self.model = model
        self._fac = self._A = None  # the old factor is released before the new one is made
        K, M = model.stiffness(), model.mass()
        self._fac, self._A = shifted_stiffness(K, M, self.solver)
        Pi = self.sensors.observation(model.dofmap)
        if ritz is None:
            fam = candidate_vectors(model, Pi, n_modes=self.n_modes, enrich=self.enrich, solver=self.solver,
                                    factorization=self._fac, executor=self.executor)
        else:
            fam = {"modes": self._ritz_modes(ritz, model, M),
                   **static_responses(self._fac, Pi, M, self.enrich, executor=self.executor, A=self._A,
                                      solver=sparse_solver(self.solver, model.n_dof))}
        self._phi = fam["modes"]
        V = orthonormalize(np.column_stack(list(fam.values())), self._A, tol=self.tol)
        self._n_core = int(V.shape[1])
        counts = {k: int(v.shape[1]) for k, v in fam.items()}
        if carried is not None and carried.shape[1]:
            n0 = V.shape[1]
            V = self._add(carried, V, "carried")
            counts["parameters"] = int(V.shape[1] - n0)
        self.families = counts
        self.reduced = self._project(V)
        self.history.append(self.reduced.n_basis)

    def _parameter_vectors(self, names: Sequence[str]) -> np.ndarray:
        m = self.model
        Phi = self._phi[:, :min(self.n_parameter_modes, self._phi.shape[1])]
        K, M = m.stiffness(), m.mass()  # Rayleigh quotients: Ritz modes carry no eigenvalues
        w2 = np.clip(np.einsum("ij,ij->j", Phi, K @ Phi) / np.einsum("ij,ij->j", Phi, M @ Phi), 0, None)
        return parameter_responses(m, self._fac, Phi, w2, m.parameter_index(list(names)), executor=self.executor,
                                   A=self._A, solver=sparse_solver(self.solver, m.n_dof))

    def add_parameters(self, names: Sequence[str]) -> bool:
        """Extend the basis with the responses to the pieces of ``names`` (those not added yet).

        Returns True when the basis grew.
        """
        unknown = [n for n in names if n not in self.model.parameter_names]
        if unknown:
            raise InputError(f"unknown parameter {unknown[0]!r}")
        new = [n for n in dict.fromkeys(names) if n not in self.added]
        if not new:
            return False
        X = self._parameter_vectors(new)
        self.added.extend(new)
        if X.shape[1] == 0:
            return False
        V0 = self.reduced.basis
        V = self._add(X, V0, "parameters")
        if V.shape[1] == V0.shape[1]:
            return False
        self.families["parameters"] = self.families.get("parameters", 0) + int(V.shape[1] - V0.shape[1])
        self.reduced = self._extend(self.reduced, V)
        self.history.append(self.reduced.n_basis)
        log.info("basis extended with the pieces of %s: %d vectors", new, self.reduced.n_basis)
        return True

    def _add(self, X: np.ndarray, V0: np.ndarray, what: str) -> np.ndarray:
        """[V0, new directions of X]: POD-compressed with ``compress_tol``, else rank-truncated."""
        if self.compress_tol is None:
            return orthonormalize(X, self._A, tol=self.tol, previous=V0)
        V, sigma = pod_extend(X, self._A, V0, eps=self.compress_tol, tol=self.tol)
        kept = int(V.shape[1] - V0.shape[1])
        dropped = sigma[kept:]
        self.compression.append({"what": what, "snapshots": int(X.shape[1]), "kept": kept,
                                 "largest_dropped": float(dropped[0]) if dropped.size else 0.0})
        log.info("POD of %d %s snapshots: %d directions kept (eps %.1e)", X.shape[1], what, kept, self.compress_tol)
        return V

    def _sums(self, matrix: str) -> list[tuple[np.ndarray, sp.csr_matrix, np.ndarray]]:
        """(group, summed piece matrix, rows it touches) for the shared-coefficient groups."""
        key = "_sum_" + matrix
        if key not in self.__dict__:
            pieces = self.model.piece_families[matrix]
            out = []
            for g in shared_coefficient_groups(self.model, matrix):
                a = sp.csr_matrix(pieces[g[0]].matrix) if g.size == 1 else sp.csr_matrix(
                    sum(pieces[q].matrix for q in g))
                idx = _rows_touched(a)
                out.append((g, a[idx][:, idx].tocsr(), idx))
            self.__dict__[key] = out
        return self.__dict__[key]

    def _assemble(self, V: np.ndarray, blocks: dict) -> ReducedModel:
        """The reduced model with the projected sums on the group leaders, zero on the others."""
        r = V.shape[1]
        zero = sp.csr_matrix((r, r))
        # every entry stored (row-major, sorted indices: PackedAffineMatrix packs them with one take):
        # no scan of the dense blocks for non-zeros
        cols, ptr = np.tile(np.arange(r, dtype=np.int32), r), np.arange(0, r * r + 1, r, dtype=np.int32)

        def full(a: np.ndarray) -> sp.csr_matrix:
            m = sp.csr_matrix((np.ascontiguousarray(a, dtype=float).reshape(-1), cols.copy(), ptr.copy()),
                              shape=(r, r))
            m.has_sorted_indices = True
            return m

        projected = {name: [full(blocks[name][q]) if q in blocks[name] else zero for q in range(len(pieces))]
                     for name, pieces in self.model.piece_families.items()}
        return reduced_model(self.model, V, projected, families=self.families)

    def _project(self, V: np.ndarray) -> ReducedModel:
        """Every piece projected on V; pieces sharing a coefficient are projected as one sum
        (held by the group's first piece, the others zero: theta-weighted sums are the same)."""
        V = np.ascontiguousarray(V, dtype=float)
        blocks: dict = {name: {} for name in self.model.matrices}
        for matrix in blocks:
            for g, a, idx in self._sums(matrix):
                Vi = V[idx]
                P = Vi.T @ (a @ Vi)
                blocks[matrix][int(g[0])] = 0.5 * (P + P.T)
        return self._assemble(V, blocks)

    def _extend(self, red: ReducedModel, V: np.ndarray) -> ReducedModel:
        """``red`` with basis V = [V_old, V_new]: each projected sum gains only its new rows and columns."""
        r0, r = red.n_basis, V.shape[1]
        V = np.ascontiguousarray(V, dtype=float)
        blocks: dict = {name: {} for name in self.model.matrices}
        for matrix in blocks:
            old = red.piece_families[matrix]
            for g, a, idx in self._sums(matrix):
                q = int(g[0])
                out = np.zeros((r, r))
                a0 = old[q].matrix
                full_pattern = a0.nnz == r0 * r0 and a0.has_sorted_indices
                out[:r0, :r0] = a0.data.reshape(r0, r0) if full_pattern else a0.toarray()
                Vn = V[idx, r0:]
                AVn = a @ Vn
                cross = V[idx, :r0].T @ AVn
                nn = Vn.T @ AVn
                out[:r0, r0:] = cross
                out[r0:, :r0] = cross.T
                out[r0:, r0:] = 0.5 * (nn + nn.T)
                blocks[matrix][q] = out
        return self._assemble(V, blocks)

    def _ritz_modes(self, red: ReducedModel, model: Model, M: sp.spmatrix) -> np.ndarray:
        """Modes at the model's values from the current basis: Ritz vectors of the reduced model
        there, improved by one step of inverse iteration with the new factorisation, shape (n, k)."""
        import scipy.linalg as sla

        v = model.values
        Kr, Mr = red.stiffness(v).toarray(), red.mass(v).toarray()
        s = 1e-6 * np.abs(np.diag(Kr)).max() / max(np.abs(np.diag(Mr)).max(), 1e-300)
        k = min(self.n_modes, red.n_basis)
        with single_thread_blas():  # r x r: threads only cost (0.23 s quiet, 2.4 s under load with them)
            _, q = sla.eigh(Kr + s * Mr, Mr, subset_by_index=[0, k - 1])
        Phi = red.basis @ q
        X = np.asarray(self._fac.solve(M @ Phi)).reshape(model.n_dof, -1)
        return X / np.sqrt(np.einsum("ij,ij->j", X, M @ X))

    def rebuild(self, values) -> None:
        """Rebuild the basis at ``values``: modes and statics there; responses to parameter pieces
        are added again by :meth:`add_parameters`.

        With ``rebuild_modes="ritz"`` the modes are not recomputed by an eigensolver but taken as
        the current basis's Ritz vectors at ``values`` after one inverse iteration."""
        self.rebuilds += 1
        carried = None
        if self.carry_parameters and self.added:
            carried = self.reduced.basis[:, self._n_core:]
        else:
            self.added = []
        self._build(self.model.with_values(values), ritz=self.reduced if self.rebuild_modes == "ritz" else None,
                    carried=carried)
        log.info("basis rebuilt at the current parameters: %d vectors", self.reduced.n_basis)

    def _state(self) -> dict:
        """What defines the current basis (without its factorisation)."""
        return {"model": self.model, "reduced": self.reduced, "_phi": self._phi, "_n_core": self._n_core,
                "families": dict(self.families), "added": list(self.added)}

    def _restore(self, values: np.ndarray) -> bool:
        """Go back to the basis the last rebuild after a correction replaced when it was built at
        ``values`` (exactly) and the current one is not: its vectors, projections and parameter
        responses are kept, only K + s M is factorised again. Returns False (nothing changed)
        otherwise; either way the replaced basis is released."""
        saved, self._saved = self._saved, None   # kept only until the next correction starts
        if saved is None or not np.array_equal(saved["model"].values, values) or not self._moved(values):
            return False
        self.__dict__.update(saved)
        self._fac = None  # the other basis's factor is released first
        self._fac, self._A = shifted_stiffness(self.model.stiffness(), self.model.mass(), self.solver)
        self.restores += 1
        self.history.append(self.reduced.n_basis)
        log.info("basis restored to the one built at these parameters: %d vectors", self.reduced.n_basis)
        return True

    # ------------------------------------------------------------------ problems
    def problem(self, data: ModalData, settings: CRESettings | None = None, *,
                norms: np.ndarray | None = None) -> ReducedCREProblem:
        """The reduced CRE problem on the current basis."""
        return ReducedCREProblem(self.reduced, data, settings, norms=norms)

    # ------------------------------------------------------------------ the updating's adapter
    def for_correction(self, problem: ReducedCREProblem, names: Sequence[str], values) -> ReducedCREProblem:
        """The problem on this basis extended for the parameters ``names`` (the correction's).

        Called by :func:`recalage.updating.update` before each correction (``adapter=``).
        """
        v = np.asarray(values, float)
        if not self._restore(v) and self._needs_rebuild(problem, v, "correction"):
            self.rebuild(v)
        grew = self.add_parameters(names)
        self._say(f"basis for the correction: {self.reduced.n_basis} vectors")
        return problem.with_model(self.reduced) if grew or problem.model is not self.reduced else problem

    def for_evaluation(self, problem: ReducedCREProblem, values) -> ReducedCREProblem:
        """The problem on a basis valid at the corrected ``values``: rebuilt there when some
        parameter has moved by more than ``rebuild_tol`` (relative) from the basis's values."""
        v = np.asarray(values, float)
        if not self._needs_rebuild(problem, v, "evaluation"):
            return problem
        # the basis replaced here comes back if the correction is rejected and the next one starts
        # again from the values it was built at (for_correction, _restore): one more basis in memory
        # until then
        self._saved = self._state()
        self.rebuild(v)
        self._say(f"basis rebuilt at the corrected parameters: {self.reduced.n_basis} vectors")
        return problem.with_model(self.reduced)

    def estimate(self, problem: ReducedCREProblem, values=None):
        """A-posteriori error estimate of ``problem`` (on this basis) at ``values``, through the
        factorisation the basis holds (:func:`recalage.reduction.check.estimate_error`)."""
        from .check import estimate_error

        if problem.model is not self.reduced:
            problem = problem.with_model(self.reduced)
        return estimate_error(problem, values, self._fac)

    def _needs_rebuild(self, problem, v: np.ndarray, what: str) -> bool:
        if not self._moved(v):
            return False
        if self.estimate_tol is None:
            return True
        est = self.estimate(problem, v)
        self.estimates.append((what, est))
        keep = est.J_relative <= self.estimate_tol
        log.info("a-posteriori estimate before the %s: J relative error %.2e (%s)", what, est.J_relative,
                 "basis kept" if keep else "rebuild")
        return not keep

    def _moved(self, v: np.ndarray) -> bool:
        b = self.model.values
        with np.errstate(divide="ignore", invalid="ignore"):
            rel = np.where(b != 0, np.abs(v - b) / np.abs(b), np.abs(v - b))
        return bool(rel.size and rel.max() > self.rebuild_tol)
