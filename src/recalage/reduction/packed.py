"""The affine matrices of a reduced model, stored packed: one row of r(r+1)/2 numbers per piece.

The projected pieces V^T A_q V are dense and symmetric. :class:`PackedAffineMatrix` keeps their
upper triangles as one (n_pieces, r(r+1)/2) array, so that the two passes over them per cost
(assembly of A(theta) and the gradient contraction) read half the memory and are one matrix
product each: ``A(theta) = unpack(theta @ stack)`` and ``<A_q, C>_F = stack @ dual(C)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..model.affine import AffineMatrix


@dataclass(frozen=True)
class Packing:
    """Upper-triangle packing of symmetric r x r matrices (row-major, as ``np.triu_indices``)."""

    r: int
    flat: np.ndarray     # (r(r+1)/2,) flat indices i r + j, i <= j
    flat_t: np.ndarray   # (r(r+1)/2,) the transposed positions j r + i
    diag: np.ndarray     # (r,) positions of the diagonal entries in the packed vector
    rows: np.ndarray     # (r(r+1)/2,) i of each packed entry
    cols: np.ndarray     # (r(r+1)/2,) j of each packed entry

    @classmethod
    def of(cls, r: int) -> "Packing":
        i, j = np.triu_indices(r)
        return cls(r, (i * r + j).astype(np.intp), (j * r + i).astype(np.intp), np.nonzero(i == j)[0],
                   i.astype(np.intp), j.astype(np.intp))

    @property
    def size(self) -> int:
        return int(self.flat.shape[0])

    def pack(self, a: np.ndarray) -> np.ndarray:
        """The upper triangle of a symmetric (r, r) array, shape (r(r+1)/2,)."""
        return np.take(a.reshape(-1), self.flat)

    def unpack(self, v: np.ndarray) -> np.ndarray:
        """The symmetric (r, r) matrix of a packed vector."""
        out = np.empty(self.r * self.r)
        out[self.flat] = v
        out[self.flat_t] = v
        return out.reshape(self.r, self.r)

    def dual(self, c: np.ndarray) -> np.ndarray:
        """Packed weights w with w . pack(A) = <A, c>_F for every symmetric A; c is (r, r) or (r, r, k)."""
        cs = c + np.swapaxes(c, 0, 1)
        w = cs.reshape((self.r * self.r,) + c.shape[2:])[self.flat]
        w[self.diag] *= 0.5
        return w


def outer_dual(pk: Packing, left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """``pk.dual(outer_stack(left, right))`` without the (r, r, k) intermediates: the packed weights
    of the forms Re(l_j^H A r_j), shape (r(r+1)/2, k) (the same floating-point operations, so the
    same numbers)."""
    def prod(a, b, ia, ib):
        out = a.real[ia] * b.real[ib]
        if np.iscomplexobj(a) and np.iscomplexobj(b):
            out += a.imag[ia] * b.imag[ib]
        return out

    if left is right:   # c + c^T = 2 c on the upper triangle, c on the diagonal (exact)
        w = prod(left, left, pk.rows, pk.cols)
        d = w[pk.diag].copy()
        w *= 2.0
        w[pk.diag] = d
        return w
    w = prod(left, right, pk.rows, pk.cols) + prod(left, right, pk.cols, pk.rows)
    w[pk.diag] *= 0.5
    return w


def re_products(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """sum_t Re(conj(L_t) R_t^T) over the columns t of L, R (r, k), as one matmul, shape (r, r)."""
    if np.iscomplexobj(left) or np.iscomplexobj(right):
        left = np.concatenate([left.real, np.imag(left)], axis=1)
        right = np.concatenate([right.real, np.imag(right)], axis=1)
    return left @ right.T


def outer_stack(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """Re(conj(l_j) r_j^T) for every column j, shape (r, r, k)."""
    out = np.einsum("ij,kj->ikj", left.real, right.real)
    if np.iscomplexobj(left) and np.iscomplexobj(right):
        out += np.einsum("ij,kj->ikj", left.imag, right.imag)
    return out


class PackedAffineMatrix(AffineMatrix):
    """An :class:`~recalage.model.affine.AffineMatrix` of dense r x r pieces with a packed stack.

    The stack is built on first use and shared by every problem on the same reduced model (it
    lives in the model's affine cache, like the pattern sums of a full model).
    """

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.packing = Packing.of(self.n)
        self._rows: np.ndarray | None = None
        self._packed: np.ndarray | None = None

    def _pack(self) -> None:
        pk = self.packing
        rows = [q for q, p in enumerate(self.pieces) if not (sp.issparse(p.matrix) and p.matrix.nnz == 0)]
        out = np.empty((len(rows), pk.size))
        for t, q in enumerate(rows):
            a = self.pieces[q].matrix
            if sp.isspmatrix_csr(a) and a.nnz == self.n * self.n and a.has_sorted_indices:
                np.take(a.data, pk.flat, out=out[t])   # every entry stored: data is row-major
            else:
                out[t] = pk.pack(a.toarray())
        self._rows, self._packed = np.asarray(rows, dtype=np.intp), out

    @property
    def rows(self) -> np.ndarray:
        """Indices of the pieces that are not zero (those :attr:`packed` holds), shape (n_stored,).

        An :class:`~recalage.reduction.AdaptiveBasis` projects the pieces sharing a coefficient as
        one sum on the group's first piece and leaves the others zero (152 pieces, about 40 stored,
        on SYLDA): the passes over the stack then skip the zero ones."""
        if self._rows is None:
            self._pack()
        return self._rows

    @property
    def packed(self) -> np.ndarray:
        """Packed upper triangles of the non-zero pieces (:attr:`rows`), shape (n_stored, r(r+1)/2).

        Built on first use and shared by every problem on the same reduced model (it lives in the
        model's affine cache, like the pattern sums of a full model)."""
        if self._packed is None:
            self._pack()
        return self._packed

    @property
    def stack(self) -> np.ndarray:
        """Packed upper triangles of every piece (zero rows included), shape (n_pieces, r(r+1)/2)."""
        out = np.zeros((len(self.pieces), self.packing.size))
        out[self.rows] = self.packed
        return out

    def dense(self, theta: np.ndarray) -> np.ndarray:
        """sum_q theta_q A_q as a dense symmetric (r, r) array."""
        return self.packing.unpack(np.asarray(theta)[self.rows] @ self.packed)

    def contract(self, c: np.ndarray) -> np.ndarray:
        """<A_q, c>_F for every piece: c (r, r) -> (n_pieces,), c (r, r, k) -> (n_pieces, k)."""
        w = self.packing.dual(c)
        out = np.zeros((len(self.pieces),) + w.shape[1:])
        out[self.rows] = self.packed @ w
        return out

    def forms(self, left: np.ndarray, right: np.ndarray) -> np.ndarray:
        """Re(l_i^H A_q r_i) for every piece q and column i, shape (n_pieces, k)."""
        w = outer_dual(self.packing, left, right)
        out = np.zeros((len(self.pieces), w.shape[1]))
        out[self.rows] = self.packed @ w
        return out

    def forms_sum(self, left: np.ndarray, right: np.ndarray) -> np.ndarray:
        """sum_i Re(l_i^H A_q r_i) for every piece q, shape (n_pieces,): one product over all columns."""
        return self.contract(re_products(left, right))
