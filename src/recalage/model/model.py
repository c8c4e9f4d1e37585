"""The frozen model: DOF map, substructures, affine stiffness and mass pieces, parameters."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Sequence

import numpy as np
import scipy.sparse as sp

from ..errors import InputError
from ..fe.dofs import DofMap
from ..fe.stack import ElementStack
from .affine import AffineMatrix, PatternSum
from .parameters import Parameter, Term, find_parameters


def _affine_cache(model) -> dict:
    """The dict holding a model's affine sums (created on first use, in the instance dict)."""
    return model.__dict__.setdefault("_affine_sums", {})


def share_affine_cache(src: "Model", dst: "Model") -> "Model":
    """Let ``dst`` (a copy of ``src`` with the same pieces) use ``src``'s affine sums; returns dst."""
    if (dst.k_pieces is src.k_pieces and dst.m_pieces is src.m_pieces and dst.c_pieces is src.c_pieces
            and dst.d_pieces is src.d_pieces and dst.n_dof == src.n_dof):
        dst.__dict__["_affine_sums"] = _affine_cache(src)
    return dst


@dataclass(frozen=True)
class Piece:
    """One affine piece of K or M.

    Attributes
    ----------
    name : str
        ``"<substructure>/<element kind>/<piece>"``.
    substructure : int
        Index into ``Model.substructures``.
    matrix : scipy.sparse.csr_matrix, shape (n_free, n_free)
        The piece in the free DOF space (constraints applied).
    stack : ElementStack or None
        Its element matrices in the raw DOF space, when the piece comes from elements.
    """

    name: str
    substructure: int
    matrix: sp.csr_matrix
    stack: ElementStack | None = None


@dataclass(frozen=True)
class ElementTable:
    """Elements of a model (for local maps and output).

    Attributes
    ----------
    ids : ndarray, shape (n_elem,)
    kind : ndarray of str, shape (n_elem,)
    substructure : ndarray of int, shape (n_elem,)
    nodes : tuple of ndarray
        Node ids of each element (ragged).
    """

    ids: np.ndarray
    kind: np.ndarray
    substructure: np.ndarray
    nodes: tuple

    @property
    def n(self) -> int:
        return int(self.ids.shape[0])


@dataclass(frozen=True)
class ThetaValues:
    """Coefficients of the pieces of every affine matrix and their derivatives at some parameters.

    Attributes
    ----------
    coefficients : dict of str to ndarray, shape (n_pieces,)
        theta_q of the pieces of each matrix ("K", "M").
    jacobians : dict of str to ndarray, shape (n_pieces, n_par)
        d theta_q / dk_p.
    """

    coefficients: dict
    jacobians: dict

    @property
    def k(self) -> np.ndarray:
        """Stiffness coefficients, shape (n_k_pieces,)."""
        return self.coefficients["K"]

    @property
    def dk(self) -> np.ndarray:
        """Their derivatives, shape (n_k_pieces, n_par)."""
        return self.jacobians["K"]

    @property
    def m(self) -> np.ndarray:
        """Mass coefficients, shape (n_m_pieces,)."""
        return self.coefficients["M"]

    @property
    def dm(self) -> np.ndarray:
        """Their derivatives, shape (n_m_pieces, n_par)."""
        return self.jacobians["M"]


@dataclass(frozen=True)
class Model:
    """A finite-element model in affine form, K(k) = sum_q theta_q(k) K_q, M likewise.

    Attributes
    ----------
    dofmap : DofMap
    k_pieces, m_pieces : tuple of Piece
    c_pieces, d_pieces : tuple of Piece
        Viscous damping C [N s/m] and structural damping D [N/m] (the imaginary part of the
        complex stiffness) in affine form, for forced vibration (:mod:`recalage.model.damping`);
        empty for an undamped model.
    parameters : tuple of Parameter
    terms : tuple of Term
    substructures : tuple of str
    elements : ElementTable or None
    name : str
    """

    dofmap: DofMap
    k_pieces: tuple
    m_pieces: tuple
    parameters: tuple
    terms: tuple
    substructures: tuple
    elements: ElementTable | None = None
    name: str = ""
    c_pieces: tuple = ()
    d_pieces: tuple = ()

    def __post_init__(self):
        n = self.dofmap.n_free
        for p in self.k_pieces + self.m_pieces + self.c_pieces + self.d_pieces:
            if p.matrix.shape != (n, n):
                raise InputError(f"piece '{p.name}' has shape {p.matrix.shape}, expected ({n}, {n})")
            if not 0 <= p.substructure < len(self.substructures):
                raise InputError(f"piece '{p.name}' refers to substructure {p.substructure}")
            if p.stack is not None and hasattr(p.stack, "pack"):
                p.stack.pack()  # the pieces are assembled: element matrices as upper triangles from here
        names = [p.name for p in self.parameters]
        dup = {x for x in names if names.count(x) > 1}
        if dup:
            raise InputError(f"duplicate parameter names: {sorted(dup)}")
        pieces = self.piece_families
        for t in self.terms:
            if t.matrix not in pieces:
                raise InputError(f"a parameter term acts on matrix {t.matrix!r}; the model has {tuple(pieces)}")
            npc = len(pieces[t.matrix])
            if t.pieces.size and (t.pieces.max() >= npc or t.parameters.max() >= len(self.parameters)):
                raise InputError("a parameter term refers to a piece or parameter that does not exist")

    # ----------------------------------------------------------------- sizes and names
    @property
    def n_dof(self) -> int:
        """Number of free DOF."""
        return self.dofmap.n_free

    @property
    def parameter_names(self) -> list[str]:
        return [p.name for p in self.parameters]

    @property
    def values(self) -> np.ndarray:
        """Current parameter values, shape (n_par,)."""
        return np.array([p.value for p in self.parameters], dtype=float)

    def parameter_index(self, names) -> np.ndarray:
        """Indices of parameters by name (InputError naming the nearest for an unknown one)."""
        return find_parameters(self.parameters, names)

    def substructure_index(self, name: str) -> int:
        if name not in self.substructures:
            import difflib

            near = difflib.get_close_matches(str(name), list(self.substructures), n=3)
            raise InputError(f"unknown substructure '{name}'" + (f"; did you mean {near}?" if near else ""))
        return self.substructures.index(name)

    def parameters_of(self, substructures: Sequence[str]) -> list[str]:
        """Names of the parameters that belong to the given substructures."""
        s = set(substructures)
        return [p.name for p in self.parameters if p.substructure in s]

    def parse(self, values=None) -> np.ndarray:
        """Parameter values as a vector, from any form a user gives them in.

        Parameters
        ----------
        values : None, array_like of shape (n_par,), or dict of name to value
            None: the model's current values; a dict sets the named parameters and keeps the
            others (an unknown name is an InputError naming the nearest ones).

        Returns
        -------
        ndarray, shape (n_par,)
            A new array (finite; InputError naming the first non-finite parameter otherwise).
        """
        if values is None:
            return self.values
        if isinstance(values, dict):
            v = self.values
            v[self.parameter_index(list(values))] = list(values.values())
            return v
        v = np.asarray(values, dtype=float)
        if v.shape != (len(self.parameters),):
            raise InputError(f"parameter vector has shape {v.shape}, expected ({len(self.parameters)},)")
        if not np.all(np.isfinite(v)):
            raise InputError(f"parameter '{self.parameters[int(np.argmax(~np.isfinite(v)))].name}' is not finite")
        return v

    _values = parse  # the former private name, kept while other branches move to ``parse``

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds of every parameter, two arrays of shape (n_par,)."""
        return (np.array([p.lower for p in self.parameters], dtype=float),
                np.array([p.upper for p in self.parameters], dtype=float))

    def with_values(self, values) -> "Model":
        """A copy whose parameters take new values (array or name -> value mapping).

        The copy shares this model's pieces and their affine sums (built once for all copies).
        """
        v = self.parse(values)
        params = tuple(dataclasses.replace(p, value=float(x)) for p, x in zip(self.parameters, v))
        return share_affine_cache(self, dataclasses.replace(self, parameters=params))

    # ----------------------------------------------------------------- affine evaluation
    @property
    def piece_families(self) -> dict:
        """The pieces of each affine matrix by name: {"K": k_pieces, "M": m_pieces} and, for a
        damped model, "C" (viscous) and "D" (structural) when it has such pieces."""
        out = {"K": self.k_pieces, "M": self.m_pieces}
        if self.c_pieces:
            out["C"] = self.c_pieces
        if self.d_pieces:
            out["D"] = self.d_pieces
        return out

    @property
    def damped(self) -> bool:
        """True when the model has viscous or structural damping pieces."""
        return bool(self.c_pieces or self.d_pieces)

    @property
    def matrices(self) -> dict:
        """The affine matrices of the model, {"K": AffineMatrix, "M": AffineMatrix}.

        Built on first use and shared with the copies :meth:`with_values` makes (same pieces).
        """
        cache = _affine_cache(self)
        if "matrices" not in cache:
            cache["matrices"] = {name: self._affine_matrix(name, pieces)
                                 for name, pieces in self.piece_families.items()}
        return cache["matrices"]

    def _affine_matrix(self, name: str, pieces) -> AffineMatrix:
        """The :class:`AffineMatrix` of one family of pieces (a reduced model makes a packed one)."""
        return AffineMatrix(name, pieces, self.n_dof, self.terms, len(self.substructures))

    def theta(self, values=None) -> ThetaValues:
        """Piece coefficients of every affine matrix and their parameter derivatives."""
        v = self.parse(values)
        coef, jac = {}, {}
        for name, A in self.matrices.items():
            coef[name], jac[name] = A.coefficients(v)
        return ThetaValues(coef, jac)

    @property
    def _k_sum(self) -> PatternSum:
        return self.matrices["K"].pattern_sum

    @property
    def _m_sum(self) -> PatternSum:
        return self.matrices["M"].pattern_sum

    def stiffness(self, values=None) -> sp.csr_matrix:
        """K(k), shape (n_dof, n_dof) [N/m]."""
        return self.matrices["K"].assemble(self.theta(values).k)

    def mass(self, values=None) -> sp.csr_matrix:
        """M(k), shape (n_dof, n_dof) [kg]."""
        return self.matrices["M"].assemble(self.theta(values).m)

    def stiffness_derivative(self, p: int, values=None, theta: ThetaValues | None = None) -> sp.csr_matrix:
        """dK/dk_p, shape (n_dof, n_dof)."""
        th = self.theta(values) if theta is None else theta
        return self.matrices["K"].assemble(th.dk[:, p])

    def mass_derivative(self, p: int, values=None, theta: ThetaValues | None = None) -> sp.csr_matrix:
        """dM/dk_p, shape (n_dof, n_dof)."""
        th = self.theta(values) if theta is None else theta
        return self.matrices["M"].assemble(th.dm[:, p])

    # ----------------------------------------------------------------- energies
    def element_energies(self, x: np.ndarray, theta: np.ndarray, matrix: str) -> np.ndarray:
        """Per-element forms sum_q theta_q x_e^H a_{e,q} x_e of the affine matrix ``matrix``
        (``"K"``, ``"M"``, ``"C"``, ``"D"``: :attr:`matrices`), shape (n_elem[, n_vec]).

        ``x`` is in the model's free DOF space (or reduced coordinates). Pieces without element
        matrices (imported sparse pieces) are not included.
        """
        if self.elements is None:
            raise InputError("this model has no element table (built from matrices)")
        return self.matrices[matrix].element_energies(self.dofmap.expand(x), theta, self.elements.n)
