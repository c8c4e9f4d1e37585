"""A model in reduced coordinates: u = V q, each affine piece projected once (V^T K_q V).

The reduced model is itself a :class:`~recalage.model.Model`: its pieces are r x r, its DOF map
expands reduced coordinates to the raw DOF space through ``T_full @ V``, so the observation matrix,
the element maps (expand, then an einsum over the element stacks) and the parameters work
unchanged, and ``CREProblem(reduced, data, norms=G_full)`` gives the reduced CRE and its gradient
with the same API as at full order (Galerkin projection keeps the minimum structure, so the
envelope-theorem and adjoint formulas hold for the reduced functional).
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass
from typing import Sequence

import numpy as np
import scipy.sparse as sp

from ..errors import InputError
from ..fe.dofs import DofMap
from ..measurement.modal_data import Sensors
from ..model.model import Model, Piece
from .basis import candidate_vectors, orthonormalize, positive_shift, shifted_stiffness

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ReducedDofMap(DofMap):
    """DOF map of a reduced model: ``u_raw = T @ q`` with ``T = T_full @ V`` (dense content).

    ``free`` holds 0..r-1 (generalised coordinates have no node); :meth:`free_labels` raises.
    """

    def free_labels(self) -> np.ndarray:
        raise InputError("a reduced model's coordinates are not nodal DOFs (use the full model's DOF map)")


@dataclass(frozen=True)
class ReducedModel(Model):
    """A :class:`Model` whose DOFs are the coordinates q of a reduced basis, u_free = V q.

    Attributes
    ----------
    basis : ndarray, shape (n_full, r)
        The basis V in the full model's free DOF space ((K + s M)-orthonormal).
    full : Model
        The full-order model it was projected from (same parameters and terms).
    families : dict
        Number of candidate vectors of each family the basis was built from.
    """

    basis: np.ndarray | None = None
    full: Model | None = None
    families: dict = dataclasses.field(default_factory=dict)

    @property
    def n_basis(self) -> int:
        return int(self.dofmap.n_free)

    def expand(self, q: np.ndarray) -> np.ndarray:
        """Full free-space field V q, shape (n_full[, k])."""
        return self.basis @ q

    def with_values(self, values) -> "ReducedModel":
        out = super().with_values(values)
        return dataclasses.replace(out, full=self.full.with_values(values)) if self.full is not None else out


def project_matrix(a: sp.spmatrix, V: np.ndarray) -> np.ndarray:
    """V^T a V over the rows and columns a touches only, shape (r, r), symmetrised."""
    a = sp.csr_matrix(a)
    idx = np.unique(a.indices)
    if idx.size == 0:
        return np.zeros((V.shape[1], V.shape[1]))
    sub = a[idx][:, idx]
    Vi = V[idx]
    out = Vi.T @ (sub @ Vi)
    return 0.5 * (out + out.T)


def project(model: Model, V: np.ndarray, *, families: dict | None = None, name: str | None = None) -> ReducedModel:
    """The model projected on the basis V (each affine piece once).

    Parameters
    ----------
    model : Model
        Full-order model (not itself reduced).
    V : ndarray, shape (n_dof, r)
        Basis in the model's free DOF space.
    """
    if isinstance(model, ReducedModel):
        raise InputError("project() takes a full-order model; use its .full")
    V = np.ascontiguousarray(V, dtype=float)
    if V.ndim != 2 or V.shape[0] != model.n_dof:
        raise InputError(f"array 'V' has shape {V.shape}, expected ({model.n_dof}, r)")
    r = V.shape[1]
    dm = model.dofmap
    T = sp.csr_matrix(np.asarray(dm.T @ V))
    rdm = ReducedDofMap(dm.node_ids, dm.coords, dm.raw, np.arange(r, dtype=np.int64), T)

    def proj(pieces):
        return tuple(Piece(p.name, p.substructure, sp.csr_matrix(project_matrix(p.matrix, V)), p.stack)
                     for p in pieces)

    return ReducedModel(rdm, proj(model.k_pieces), proj(model.m_pieces), model.parameters, model.terms,
                        model.substructures, model.elements, name or f"{model.name}[reduced {r}]",
                        basis=V, full=model, families=dict(families or {}))


def reduce(model: Model, sensors: Sensors, *, values=None, n_modes: int = 20,
           enrich: Sequence[str] = ("sensors",), parameters: Sequence[str] | None = None,
           n_parameter_modes: int | None = None, tol: float = 1e-10, solver: str = "auto",
           extra: np.ndarray | None = None) -> ReducedModel:
    """Reduce a model on low modes plus static responses to unit loads at the sensors.

    Parameters
    ----------
    model : Model
        Full-order model.
    sensors : Sensors
        Measurement channels (their observation on the model gives Pi).
    values : array_like or dict, optional
        Parameter values where the basis vectors are computed (default: the model's).
    n_modes : int
        Lowest eigenmodes in the basis.
    enrich : sequence of {"sensors", "mass", "parameters"}
        Families added to the modes (see :func:`recalage.reduction.basis.candidate_vectors`):
        K^-1 Pi^T, K^-1 M K^-1 Pi^T, K^-1 K_q Phi for ``parameters``.
    parameters : sequence of str, optional
        Parameters whose pieces enrich the basis (family "parameters"; default all).
    n_parameter_modes : int, optional
        Number of modes Phi multiplied by the pieces (default all).
    tol : float
        Rank truncation of the Gram matrix (see :func:`orthonormalize`).
    extra : ndarray, shape (n_dof, k), optional
        Further vectors to include (e.g. an earlier basis, full-order CRE fields).

    Returns
    -------
    ReducedModel
        With r <= n_modes + m (+ enrichments) coordinates; ``basis`` is (K + s M)-orthonormal.
    """
    if isinstance(model, ReducedModel):
        model = model.full
    Pi = sensors.observation(model.dofmap)
    K, M = model.stiffness(values), model.mass(values)
    fac, A = shifted_stiffness(K, M, solver)
    fam = candidate_vectors(model, Pi, values=values, n_modes=n_modes, enrich=enrich, parameters=parameters,
                            n_parameter_modes=n_parameter_modes, solver=solver, factorization=fac)
    blocks = list(fam.values())
    if extra is not None:
        extra = np.asarray(extra, dtype=float).reshape(model.n_dof, -1)
        blocks.append(extra)
        fam["extra"] = extra
    V = orthonormalize(np.column_stack(blocks), A, tol=tol)
    counts = {k: int(v.shape[1]) for k, v in fam.items()}
    log.info("reduced basis: %d vectors from %s (n = %d)", V.shape[1], counts, model.n_dof)
    red = project(model.with_values(values) if values is not None else model, V, families=counts)
    return red


def enrich(reduced: ReducedModel, vectors: np.ndarray, *, tol: float = 1e-10) -> ReducedModel:
    """The reduced model with its basis extended by ``vectors`` (n_full, k); old directions kept.

    The new vectors are made orthogonal to the current basis in the inner product K + s M of the
    full model at its current parameters, then the pieces are projected again.
    """
    full = reduced.full
    K, M = full.stiffness(), full.mass()
    A = (K + positive_shift(K, M) * M).tocsr()
    X = np.asarray(vectors, float).reshape(full.n_dof, -1)
    V0 = orthonormalize(reduced.basis, A, tol=tol)
    V = orthonormalize(X, A, tol=tol, previous=V0)
    fam = dict(reduced.families)
    fam["enrichment"] = fam.get("enrichment", 0) + int(X.shape[1])
    return project(full, V, families=fam)
