"""Stacks of element matrices: the first-class storage of every assembled piece.

A stack keeps the element matrices ``(n_elem, n_dof_e, n_dof_e)`` and their DOF indices, so that
an assembled matrix and its per-element energies come from the same data (assembly is a scatter,
local error maps are an einsum).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..errors import check_array


@dataclass(frozen=True)
class ElementStack:
    """Element matrices with their global DOF indices.

    Attributes
    ----------
    element_index : ndarray, shape (n_elem,)
        Row of each element in the model's element table.
    dofs : ndarray, shape (n_elem, n_dof_e)
        Index of each element DOF in the DOF space the stack lives in (raw DOFs of a model).
    matrices : ndarray, shape (n_elem, n_dof_e, n_dof_e)
        Symmetric element matrices (SI units: N/m, kg, ...).
    """

    element_index: np.ndarray
    dofs: np.ndarray
    matrices: np.ndarray

    def __post_init__(self):
        ei = check_array("element_index", self.element_index, (None,), "iu")
        n = ei.shape[0]
        d = check_array("dofs", self.dofs, (n, None), "iu")
        m = check_array("matrices", self.matrices, (n, d.shape[1], d.shape[1]), "f")
        object.__setattr__(self, "element_index", ei.astype(np.int64))
        object.__setattr__(self, "dofs", d.astype(np.int64))
        object.__setattr__(self, "matrices", np.ascontiguousarray(m, dtype=np.float64))

    @property
    def n_elem(self) -> int:
        return int(self.element_index.shape[0])

    def assemble(self, n_dof: int) -> sp.csr_matrix:
        """Sum the element matrices into a sparse ``(n_dof, n_dof)`` CSR matrix."""
        nd = self.dofs.shape[1]
        rows = np.repeat(self.dofs, nd, axis=1).ravel()
        cols = np.tile(self.dofs, (1, nd)).ravel()
        a = sp.coo_matrix((self.matrices.ravel(), (rows, cols)), shape=(n_dof, n_dof)).tocsr()
        a.sum_duplicates()
        return a

    def energies(self, x: np.ndarray) -> np.ndarray:
        """Per-element quadratic forms ``x_e^H k_e x_e``.

        Parameters
        ----------
        x : ndarray, shape (n_dof,) or (n_dof, n_vec), real or complex
            Fields in the stack's DOF space.

        Returns
        -------
        ndarray, shape (n_elem,) or (n_elem, n_vec), real
        """
        xe = x[self.dofs]  # (n_elem, n_dof_e[, n_vec])
        if x.ndim == 1:
            return np.real(np.einsum("ei,eij,ej->e", xe.conj(), self.matrices, xe))
        return np.real(np.einsum("eiv,eij,ejv->ev", xe.conj(), self.matrices, xe))

    def subset(self, mask: np.ndarray) -> "ElementStack":
        """The stack restricted to the elements where ``mask`` is true."""
        return ElementStack(self.element_index[mask], self.dofs[mask], self.matrices[mask])

    def scaled(self, factor: float | np.ndarray) -> "ElementStack":
        """The stack with every matrix multiplied by ``factor`` (scalar or per element)."""
        f = np.asarray(factor, dtype=float)
        if f.ndim == 1:
            f = f[:, None, None]
        return ElementStack(self.element_index, self.dofs, self.matrices * f)


def concatenate(stacks: list[ElementStack]) -> ElementStack:
    """Join stacks that have the same number of DOF per element."""
    return ElementStack(
        np.concatenate([s.element_index for s in stacks]),
        np.concatenate([s.dofs for s in stacks]),
        np.concatenate([s.matrices for s in stacks]),
    )
