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
from ..model.model import Model, Piece, share_affine_cache
from .basis import candidate_vectors, orthonormalize, positive_shift, shifted_stiffness

log = logging.getLogger(__name__)


class BasisExpansion:
    """The map ``T_full @ V`` from reduced coordinates to raw DOFs, kept as its two factors.

    It stores no product (V is the reduced model's own basis array, T_full the full model's sparse
    constraint map), and applies as a matrix: ``E @ q`` is ``T_full @ (V @ q)``, ``R @ E`` for a
    sparse R (an observation) is the sparse ``(R @ T_full) @ V``; :meth:`tocsr` builds the product.

    Parameters
    ----------
    T_full : sparse, shape (n_raw, n_free)
    V : ndarray, shape (n_free, r)
    """

    def __init__(self, T_full: sp.spmatrix, V: np.ndarray):
        if T_full.shape[1] != V.shape[0]:
            raise InputError(f"array 'V' has {V.shape[0]} rows, expected {T_full.shape[1]}")
        self.T_full = sp.csr_matrix(T_full)
        self.V = V
        self.shape = (T_full.shape[0], V.shape[1])
        self.dtype = np.result_type(self.T_full.dtype, V.dtype)

    def __matmul__(self, q):
        if sp.issparse(q):
            return sp.csr_matrix(self.T_full @ (self.V @ q))
        return self.T_full @ (self.V @ np.asarray(q))

    def __rmatmul__(self, R):
        if sp.issparse(R):
            return sp.csr_matrix((R @ self.T_full) @ self.V)
        return (np.asarray(R) @ self.T_full) @ self.V

    def tocsr(self) -> sp.csr_matrix:
        """The product as a CSR matrix (n_raw, r), 12 bytes per entry of its non-empty rows."""
        return expanded_basis(self.T_full, self.V)

    def toarray(self) -> np.ndarray:
        return np.asarray(self.T_full @ self.V)

    @property
    def T(self):
        return self.tocsr().T


@dataclass(frozen=True)
class ReducedDofMap(DofMap):
    """DOF map of a reduced model: ``u_raw = T @ q`` with ``T = T_full @ V``.

    ``T`` is a :class:`BasisExpansion` (the two factors, no stored product) when the model comes
    from :func:`project`, or any (n_raw, r) sparse matrix.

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

    def __post_init__(self):
        super().__post_init__()
        T = self.dofmap.T
        if (self.basis is not None and self.full is not None and sp.issparse(T)
                and T.shape == (self.full.dofmap.n_raw, self.basis.shape[1])):
            # a stored product T_full @ V (n_raw x r, dense content): keep its two factors instead
            object.__setattr__(self, "dofmap", dataclasses.replace(
                self.dofmap, T=BasisExpansion(self.full.dofmap.T, self.basis)))

    @property
    def n_basis(self) -> int:
        return int(self.dofmap.n_free)

    def expand(self, q: np.ndarray) -> np.ndarray:
        """Full free-space field V q, shape (n_full[, k])."""
        return self.basis @ q

    def _affine_matrix(self, name: str, pieces):
        """Packed affine matrices: the reduced problem assembles and contracts them densely."""
        from .packed import PackedAffineMatrix

        return PackedAffineMatrix(name, pieces, self.n_dof, self.terms, len(self.substructures))

    def with_values(self, values) -> "ReducedModel":
        out = super().with_values(values)
        if self.full is None:
            return out
        return share_affine_cache(self, dataclasses.replace(out, full=self.full.with_values(values)))


def expanded_basis(T_full: sp.spmatrix, V: np.ndarray) -> sp.csr_matrix:
    """``T_full @ V`` as a CSR matrix, shape (n_raw, r), built without dense-to-sparse copies.

    Rows of ``T_full`` that are empty (fixed DOFs) stay empty; the other rows are stored whole
    (the dense product is the CSR value array itself), so the matrix costs 12 bytes per entry of
    those rows and the only temporary is the index array.
    """
    T_full = sp.csr_matrix(T_full)
    n_raw, r = T_full.shape[0], V.shape[1]
    live = np.diff(T_full.indptr) > 0
    rows = np.nonzero(live)[0]
    data = np.asarray(T_full[rows] @ V, dtype=float)  # (n_live, r), C order: the CSR data
    counts = np.where(live, r, 0)
    idx_type = np.int32 if rows.size * r < 2**31 else np.int64
    indptr = np.concatenate([[0], np.cumsum(counts)]).astype(idx_type)
    indices = np.tile(np.arange(r, dtype=idx_type), rows.size)
    return sp.csr_matrix((data.reshape(-1), indices, indptr), shape=(n_raw, r), copy=False)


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

    projected = {name: A.project(V) for name, A in model.matrices.items()}
    return reduced_model(model, V, projected, families=families, name=name)


def reduced_model(model: Model, V: np.ndarray, projected: dict, *, families: dict | None = None,
                  name: str | None = None) -> ReducedModel:
    """The :class:`ReducedModel` of ``model`` on the basis V with the given projected pieces.

    Parameters
    ----------
    model : Model
        Full-order model.
    V : ndarray, shape (n_dof, r)
    projected : dict of str to sequence of sparse, shape (r, r)
        V^T A_q V for every affine matrix of the model ("K", "M" and, for a damped model, "C",
        "D"), in the order of its pieces.
    """
    r = V.shape[1]
    dm = model.dofmap
    T = BasisExpansion(dm.T, V)  # shares V with the reduced model's basis: no (n_raw, r) copy
    rdm = ReducedDofMap(dm.node_ids, dm.coords, dm.raw, np.arange(r, dtype=np.int64), T)

    pieces = {name: tuple(Piece(p.name, p.substructure, a, p.stack) for p, a in zip(full, projected[name]))
              for name, full in model.piece_families.items()}
    return ReducedModel(rdm, pieces["K"], pieces["M"],
                        model.parameters, model.terms, model.substructures, model.elements,
                        name or f"{model.name}[reduced {r}]", c_pieces=pieces.get("C", ()),
                        d_pieces=pieces.get("D", ()), basis=V, full=model, families=dict(families or {}))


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
    del K, M  # candidate_vectors assembles its own; only A (the inner product) is kept
    fam = candidate_vectors(model, Pi, values=values, n_modes=n_modes, enrich=enrich, parameters=parameters,
                            n_parameter_modes=n_parameter_modes, solver=solver, factorization=fac)
    del fac  # PARDISO's factor is freed with its object
    if extra is not None:
        fam["extra"] = np.asarray(extra, dtype=float).reshape(model.n_dof, -1)
    counts = {k: int(v.shape[1]) for k, v in fam.items()}
    X = np.column_stack(list(fam.values()))
    del fam
    V = orthonormalize(X, A, tol=tol)
    del X, A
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
