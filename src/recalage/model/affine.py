"""Fast evaluation of sum_q theta_q A_q on a fixed sparsity pattern."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp


class AffineSum:
    """Sparse matrices A_q with a common (union) pattern: ``A(theta).data = D @ theta``.

    Parameters
    ----------
    matrices : list of sparse, each (n, n)
    """

    def __init__(self, matrices, n: int):
        rows, cols, vals, piece = [], [], [], []
        for q, a in enumerate(matrices):
            c = sp.coo_matrix(a)
            rows.append(c.row.astype(np.int64))
            cols.append(c.col.astype(np.int64))
            vals.append(c.data)
            piece.append(np.full(c.nnz, q, dtype=np.int64))
        self.n = n
        self.n_pieces = len(matrices)
        if not matrices:
            self.indptr = np.zeros(n + 1, dtype=np.int32)
            self.indices = np.zeros(0, dtype=np.int32)
            self.D = sp.csr_matrix((0, 0))
            return
        r, c = np.concatenate(rows), np.concatenate(cols)
        key = r * n + c
        uk, inv = np.unique(key, return_inverse=True)
        pr, pc = uk // n, uk % n
        self.indptr = np.concatenate([[0], np.cumsum(np.bincount(pr, minlength=n))]).astype(np.int64)
        self.indices = pc.astype(np.int64)
        self.D = sp.csr_matrix((np.concatenate(vals), (inv, np.concatenate(piece))),
                               shape=(uk.shape[0], len(matrices)))

    def __call__(self, theta: np.ndarray) -> sp.csr_matrix:
        """The matrix sum_q theta_q A_q in CSR form."""
        if self.n_pieces == 0:
            return sp.csr_matrix((self.n, self.n))
        data = self.D @ np.asarray(theta, dtype=float)
        return sp.csr_matrix((data, self.indices, self.indptr), shape=(self.n, self.n))
