"""Solves that give bitwise the same results whatever the thread count or what ran before.

PARDISO's factorisations, whatever the number of MKL threads. The cause of the 6.0e-11 difference
between a 28k-DOF evaluation in this process and on Dask workers (docs/distributed.md): MKL
PARDISO's parallel factorisation rounds differently with its thread count (the process: all cores;
a worker: one thread). recalage factorises in PARDISO's conditional numerical reproducibility mode
(iparm(34), ``linalg.PARDISO_CNR_THREADS``); with it off, the tests below fail (1.0e-15 and 1.7e-15
relative between 1 and 2 threads on these matrices; 6e-12 to 3e-11 on the CRE fields of a 4.4k-DOF
shell model). A solve of several right-hand sides at once may still round differently from one
column at a time (MKL's kernels depend on the block: 1e-15 relative), within the 1e-12 that
distributed runs keep.

ARPACK's eigensolves, whatever eigensolves ran before in the process (its start vector is fixed).
"""

import numpy as np
import pytest
import scipy.sparse as sp

from recalage.fe import linalg

needs_pardiso = pytest.mark.skipif(not linalg.pardiso_available(), reason="PARDISO (pypardiso + MKL) not installed")


def _mkl_threads(n):
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController().select(internal_api="mkl").limit(limits=n)


def _laplacian_3d(k):
    """7-point Laplacian on a k^3 grid plus a small shift: SPD, nested dissection splits it."""
    d = sp.diags([-np.ones(k - 1), 2 * np.ones(k), -np.ones(k - 1)], [-1, 0, 1])
    eye = sp.identity(k)
    L = sp.kron(sp.kron(d, eye), eye) + sp.kron(sp.kron(eye, d), eye) + sp.kron(sp.kron(eye, eye), d)
    return (L + 1e-3 * sp.identity(k ** 3)).tocsr()


def _saddle(L):
    """A symmetric indefinite 2n system like the CRE's [[-B, Z], [Z, P]]."""
    n = L.shape[0]
    Z = (L - 0.7 * sp.identity(n)).tocsr()
    P = sp.diags(np.where(np.arange(n) % 7 == 0, 1.0, 0.0))
    return sp.bmat([[-L, Z], [Z, P]], format="csr")


def _solutions(A, positive, rhs):
    """Factorised and solved (one right-hand side at a time, as the per-mode CRE solves) with 2, 1, 2, 1 threads."""
    out = []
    for threads in (2, 1, 2, 1):
        with _mkl_threads(threads):
            fac = linalg.factorize(A, symmetric=True, positive=positive, solver="pardiso")
            out.append(np.column_stack([fac.solve(rhs[:, j]) for j in range(rhs.shape[1])]))
    return out


@needs_pardiso
@pytest.mark.parametrize("kind", ["spd", "saddle"])
def test_solutions_do_not_depend_on_the_thread_count(kind):
    L = _laplacian_3d(22)  # 10,648 unknowns (the saddle: 21,296)
    A = L if kind == "spd" else _saddle(L)
    rhs = np.random.default_rng(3).standard_normal((A.shape[0], 3))
    sols = _solutions(A, kind == "spd", rhs)
    for x in sols[1:]:
        assert np.array_equal(x, sols[0]), float(np.abs(x - sols[0]).max() / np.abs(sols[0]).max())
    # and they are solutions
    assert np.abs(A @ sols[0] - rhs).max() <= 1e-8 * np.abs(rhs).max()


def test_sparse_eigensolve_is_the_same_on_every_call():
    """ARPACK's start vector is fixed: the same modes whatever eigensolves ran before in the process
    (without v0 the second call differed from the first within the solver's tolerance)."""
    from recalage.fe.eigen import modes

    K = _laplacian_3d(12)  # 1,728 DOF: the sparse path
    M = sp.identity(K.shape[0], format="csr")
    a = modes(K, M, 6, dense=False, solver="superlu")
    b = modes(K, M, 6, dense=False, solver="superlu")
    assert np.array_equal(a.omega2, b.omega2) and np.array_equal(a.shapes, b.shapes)


@pytest.mark.parametrize("value, expected", [("0", "0"), ("4", "4"), ("two", "2")])
def test_reproducible_mode_from_the_environment(value, expected):
    """RECALAGE_PARDISO_CNR_THREADS sets iparm(34) at import (a bad value: a warning and the default 2)."""
    import os
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-c", "from recalage.fe import linalg; print(linalg.PARDISO_CNR_THREADS)"],
                       env={**os.environ, "RECALAGE_PARDISO_CNR_THREADS": value}, capture_output=True, text=True,
                       check=True)
    assert r.stdout.strip() == expected
    assert ("not a non-negative integer" in r.stderr) == (value == "two")
