"""Sparse factorisations: PARDISO (pypardiso, pip) when it is installed, SuperLU otherwise.

Measured on this kind of machine (docs/solvers.md): PARDISO factorises a 30k-DOF stiffness 10-15x
faster than SuperLU and handles the 2n x 2n symmetric indefinite CRE systems; SuperLU is the
always-available fallback.
"""

from __future__ import annotations

import contextlib
import logging
from typing import Protocol

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..errors import ModelError

log = logging.getLogger(__name__)


def _cnr_threads() -> int:
    """iparm(34) from ``RECALAGE_PARDISO_CNR_THREADS`` (default 2; 0 turns the reproducible mode off)."""
    import os

    text = os.environ.get("RECALAGE_PARDISO_CNR_THREADS", "2").strip()
    if not text.isdigit():
        log.warning("environment variable RECALAGE_PARDISO_CNR_THREADS=%r is not a non-negative integer: "
                    "2 is used", text)
        return 2
    return int(text)


#: PARDISO's iparm(34), the thread count of its conditional numerical reproducibility (CNR) mode:
#: results then do not depend on how many threads MKL actually uses (this process, a one-thread
#: Dask worker); they do depend on this value, which must be the same in every process of a run
#: (environment variable RECALAGE_PARDISO_CNR_THREADS, read at import, inherited by local Dask
#: workers; 0: CNR off, results then vary in the 11th digit with the thread count). Measured on 2
#: cores only (docs/distributed.md).
PARDISO_CNR_THREADS = _cnr_threads()

SOLVERS = ("auto", "pardiso", "superlu", "dense")
DENSE_LIMIT = 1200
SMALL_SPARSE = 2000  # below this, SuperLU beats PARDISO's set-up (above it, shell fill makes SuperLU slow)


class Factorization(Protocol):
    """A factorised square matrix."""

    def solve(self, b: np.ndarray) -> np.ndarray:  # pragma: no cover - protocol
        """Solve ``A x = b`` for real or complex ``b`` of shape (n,) or (n, k) (dense, or sparse:
        a sparse ``b`` such as Pi^T is densified a block of columns at a time)."""


_MKL: dict = {}                       # where MKL was found (or why not), filled once
_USED: dict = {}                      # factorisations made in this process, by solver name


def mkl_runtime() -> str | None:
    """Path of the MKL runtime (mkl_rt) that pypardiso would load, or None.

    The search is pypardiso's own (pypardiso/pardiso_wrapper.py): the ``PYPARDISO_MKL_RT``
    environment variable, ``ctypes.util.find_library("mkl_rt")`` and ``("mkl_rt.1")``, then any
    ``*mkl_rt*`` under ``sys.prefix/[Ll]ib*/`` (recursively) or the user site's. recalage also looks
    under ``sys.base_prefix`` (a virtual environment made from an interpreter whose MKL is installed
    there). The path found is exported as ``PYPARDISO_MKL_RT`` so that every new PARDISO solver skips
    the recursive search (about 0.3 s each).
    """
    if "path" in _MKL:
        return _MKL["path"]
    import ctypes
    import glob
    import os
    import site
    import sys
    from ctypes.util import find_library

    path, how = os.environ.get("PYPARDISO_MKL_RT"), "PYPARDISO_MKL_RT"
    if path is None:
        path, how = find_library("mkl_rt") or find_library("mkl_rt.1"), "ctypes.util.find_library"
    if path is None:
        roots = dict.fromkeys([sys.prefix, getattr(site, "USER_BASE", None) or "", sys.base_prefix])
        for root in (r for r in roots if r):
            hits = sorted(glob.glob(os.path.join(root, "[Ll]ib*", "**", "*mkl_rt*"), recursive=True), key=len)
            for h in hits:
                try:
                    ctypes.CDLL(h)
                except OSError:
                    continue
                path, how = h, f"search under {root}"
                break
            if path is not None:
                break
    _MKL.update(path=path, how=how if path else "not found (PYPARDISO_MKL_RT, find_library, "
                "sys.prefix, user site, sys.base_prefix)")
    if path is not None:
        os.environ.setdefault("PYPARDISO_MKL_RT", path)
    return path


def _locate_mkl() -> None:
    """Point pypardiso at the MKL runtime (see :func:`mkl_runtime`)."""
    mkl_runtime()


def pardiso_available() -> bool:
    """True when pypardiso imports and finds MKL.

    When pypardiso is installed but cannot load MKL, a warning says so once (the sparse
    factorisations then use SuperLU, much slower on shell models): never a silent fallback.
    """
    if "available" in _MKL:
        return _MKL["available"]
    _locate_mkl()
    try:
        _import_pypardiso()
    except ImportError as exc:
        import importlib.util

        ok, why = False, ("pypardiso not installed" if importlib.util.find_spec("pypardiso") is None
                          else f"pypardiso installed but MKL not loaded: {exc}")
    except Exception as exc:  # MKL found but broken
        ok, why = False, f"pypardiso installed but MKL not loaded: {exc}"
    else:
        ok, why = True, f"MKL {_MKL.get('path')} ({_MKL.get('how')})"
    _MKL.update(available=ok, reason=why)
    if not ok and why.startswith("pypardiso installed"):
        log.warning("PARDISO unavailable, sparse factorisations use SuperLU (slow on shells): %s", why)
    else:
        log.info("sparse solver: %s", "PARDISO, " + why if ok else "SuperLU (" + why + ")")
    return ok


def _import_pypardiso():
    import pypardiso

    return pypardiso


def _record(name: str) -> None:
    _USED[name] = _USED.get(name, 0) + 1


def solver_report() -> dict:
    """Which factorisations ran in this process, for logs and result.json.

    Returns
    -------
    dict
        ``{"sparse": "pardiso" | "superlu", "pardiso": why (MKL path or the reason it is not
        used), "factorizations": {solver: count}}``.

    >>> sorted(solver_report())
    ['factorizations', 'pardiso', 'sparse']
    """
    ok = pardiso_available()
    return {"sparse": "pardiso" if ok else "superlu", "pardiso": _MKL.get("reason", ""),
            "factorizations": dict(sorted(_USED.items()))}


def default_solver() -> str:
    """Name of the solver that ``solver="auto"`` picks."""
    return "pardiso" if pardiso_available() else "superlu"


def _with_diagonal(a: sp.spmatrix) -> sp.csr_matrix:
    """Upper triangle in CSR with every diagonal entry stored (PARDISO's symmetric input)."""
    if sp.isspmatrix_csr(a) and a.has_canonical_format:
        # straight from the CSR arrays (no COO copies of the whole matrix); same result
        n = a.shape[0]
        rows = np.repeat(np.arange(n, dtype=a.indices.dtype), np.diff(a.indptr))
        keep = a.indices >= rows
        on_diag = np.bincount(rows[a.indices == rows], minlength=n)
        del rows
        if np.all(on_diag == 1):
            counts = np.add.reduceat(keep, a.indptr[:-1]) if a.nnz else np.zeros(n, dtype=np.int64)
            counts[np.diff(a.indptr) == 0] = 0
            indptr = np.concatenate([[0], np.cumsum(counts)]).astype(a.indptr.dtype)
            return sp.csr_matrix((a.data[keep], a.indices[keep], indptr), shape=a.shape)
        del keep, on_diag
    a = sp.triu(a, format="coo")
    n = a.shape[0]
    rows = np.concatenate([a.row, np.arange(n)])
    cols = np.concatenate([a.col, np.arange(n)])
    vals = np.concatenate([a.data, np.zeros(n)])
    out = sp.coo_matrix((vals, (rows, cols)), shape=a.shape).tocsr()
    out.sort_indices()
    return out


def _pardisoinit(solver, mtype: int) -> None:
    """Fill ``solver.iparm`` (a pypardiso solver, nothing factorised yet) with MKL's defaults for ``mtype``."""
    import ctypes

    init = solver.libmkl.pardisoinit
    init.restype = None
    pt_type = ctypes.c_int64 if ctypes.sizeof(ctypes.c_void_p) == 8 else ctypes.c_int32
    init.argtypes = [ctypes.POINTER(pt_type), ctypes.POINTER(ctypes.c_int32), ctypes.POINTER(ctypes.c_int32)]
    init(solver.pt.ctypes.data_as(ctypes.POINTER(pt_type)), ctypes.byref(ctypes.c_int32(mtype)),
         solver.iparm.ctypes.data_as(ctypes.POINTER(ctypes.c_int32)))


class _Pardiso:
    def __init__(self, a: sp.spmatrix, positive: bool, symmetric: bool):
        _locate_mkl()
        import pypardiso

        if symmetric and positive:
            self.mtype = 2
            self.a = _with_diagonal(a)
        else:
            # Symmetric indefinite systems (the CRE saddle point) also go through the
            # non-symmetric LU (mtype 11): PARDISO's symmetric indefinite mode (-2) perturbs
            # pivots, and on the beam example its solve was too poor an inverse for iterative
            # refinement to converge (error x7 per step); mtype 11 gives a 1e-11 residual at once,
            # for about 1.45 x the factorisation time (docs/method.md, "Solvers").
            self.mtype = 11
            self.a = sp.csr_matrix(a)
            self.a.sort_indices()
        self.solver = pypardiso.PyPardisoSolver(mtype=self.mtype)
        if self.mtype == 11:
            # pypardiso's set_iparm is 1-based. iparm(1)=1: use these values; (2)=2: METIS ordering;
            # (10)=13: pivot perturbation 1e-13; (11)=1, (13)=1: scaling and weighted matching.
            for i, v in ((1, 1), (2, 2), (10, 13), (11, 1), (13, 1)):
                self.solver.set_iparm(i, v)
        if PARDISO_CNR_THREADS:
            # iparm(34) > 0: conditional numerical reproducibility (CNR). Without it MKL's parallel
            # factorisation rounds differently with the number of OpenMP threads, and not always the
            # same from one run to the next: 6e-12 to 3e-11 relative on the CRE fields of a 4.4k-DOF
            # shell model, 6.0e-11 at 28k between this process (2 threads) and one-thread Dask
            # workers. With it every factor, hence every result, is bitwise the same whatever the
            # thread count (docs/distributed.md; tests/unit/test_reproducible_solves.py).
            if self.mtype == 2:
                # iparm(1)=0 would make MKL fill in its defaults over iparm(34): take them from
                # pardisoinit, then the sequential METIS ordering (the parallel one, MKL's default
                # iparm(2)=3 for this type, excludes CNR)
                _pardisoinit(self.solver, self.mtype)
                self.solver.set_iparm(2, 2)
            self.solver.set_iparm(34, PARDISO_CNR_THREADS)
        try:
            self.solver.factorize(self.a)
        except Exception as exc:  # PyPardisoError carries the code
            raise ModelError(f"PARDISO could not factorise the matrix (n={a.shape[0]}): {exc}") from exc
        if self.mtype == 2:
            # no unconditional iterative refinement (MKL's default for SPD): with it the solve is not
            # a fixed linear operator (1e-3 nonlinearity on a free-free beam's K - sigma M), which
            # spoiled shift-invert Lanczos eigenvalues by up to 1e-3
            self.solver.set_iparm(8, 0)

    def solve(self, b):
        if sp.issparse(b) or (np.ndim(b) == 2 and np.shape(b)[1] > 1):
            return _solve_columns(self._solve_dense, b, self.a.shape[0])
        return self._solve_dense(np.asarray(b))

    def _solve_dense(self, b):
        if np.iscomplexobj(b):
            return self._solve_real(b.real) + 1j * self._solve_real(b.imag)
        return self._solve_real(b)

    def _solve_real(self, b):
        x = self.solver.solve(self.a, np.asarray(b, dtype=float))
        return x

    def free(self) -> None:
        """Release PARDISO's factor now (the object cannot solve afterwards)."""
        with contextlib.suppress(Exception):
            self.solver.free_memory(everything=True)
        self.a = None

    def __del__(self):
        with contextlib.suppress(Exception):
            self.solver.free_memory(everything=True)


SOLVE_CHUNK_BYTES = 2**27  # right-hand sides solved per PARDISO call: 128 MiB of them


def _solve_columns(solve, b, n: int) -> np.ndarray:
    """Solve for the columns of ``b`` (dense, or sparse such as Pi^T) a block at a time.

    The solver's copies of the right-hand side and of the solution (pypardiso makes a Fortran
    copy, a zero output and a C copy of it) then cost one block, not the whole (n, k) array.
    """
    if sp.issparse(b):
        b = sp.csc_matrix(b)
        dtype = np.complex128 if np.iscomplexobj(b.data) else np.float64
    else:
        b = np.asarray(b)
        dtype = np.complex128 if np.iscomplexobj(b) else np.float64
    k = b.shape[1]
    step = max(1, int(SOLVE_CHUNK_BYTES // (8 * max(n, 1))))
    if k <= step and not sp.issparse(b):
        return solve(b)
    out = np.empty((n, k), dtype=dtype)
    for j in range(0, k, step):
        blk = b[:, j:j + step]
        out[:, j:j + step] = solve(blk.toarray() if sp.issparse(blk) else blk)
    return out


class _Dense:
    def __init__(self, a, positive: bool):
        import scipy.linalg as sla

        a = a.toarray() if sp.issparse(a) else np.asarray(a, dtype=float)
        self.positive = positive
        try:
            with single_thread_blas():  # reduced models: r of a few hundred, threads only cost
                self.f = sla.cho_factor(a) if positive else sla.lu_factor(a, check_finite=True)
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise ModelError(f"dense factorisation failed (n={a.shape[0]}): {exc}") from exc
        if not positive and np.any(np.diag(self.f[0]) == 0):
            raise ModelError(f"the matrix (n={a.shape[0]}) is singular")

    def solve(self, b):
        import scipy.linalg as sla

        b = b.toarray() if sp.issparse(b) else np.asarray(b)
        with single_thread_blas():
            return sla.cho_solve(self.f, b) if self.positive else sla.lu_solve(self.f, b)


class _SuperLU:
    def __init__(self, a: sp.spmatrix):
        try:
            self.lu = spla.splu(sp.csc_matrix(a), permc_spec="MMD_AT_PLUS_A")
        except RuntimeError as exc:
            raise ModelError(f"SuperLU: the matrix (n={a.shape[0]}) is singular: {exc}") from exc

    def solve(self, b):
        b = b.toarray() if sp.issparse(b) else np.asarray(b)
        if np.iscomplexobj(b):
            return self.lu.solve(np.ascontiguousarray(b.real)) + 1j * self.lu.solve(np.ascontiguousarray(b.imag))
        return self.lu.solve(b)


def _choose_solver(a, solver: str) -> str:
    """The factorisation ``solver="auto"`` stands for (:func:`factorize`); other names checked."""
    if solver not in SOLVERS:
        raise ValueError(f"unknown solver '{solver}', expected one of {SOLVERS}")
    if solver != "auto":
        return solver
    dense = not sp.issparse(a) or (a.shape[0] <= DENSE_LIMIT and a.nnz > 0.2 * a.shape[0] ** 2)
    return "dense" if dense else ("superlu" if a.shape[0] < SMALL_SPARSE else default_solver())


def factorize(a: sp.spmatrix, *, symmetric: bool = True, positive: bool = False,
              solver: str = "auto") -> Factorization:
    """Factorise a sparse square matrix.

    Parameters
    ----------
    a : sparse matrix, shape (n, n)
    symmetric : bool
        ``a`` is symmetric (only its upper triangle is used by PARDISO).
    positive : bool
        ``a`` is symmetric positive definite.
    solver : {"auto", "pardiso", "superlu", "dense"}
        "auto": dense LAPACK for a dense array or a sparse matrix more than 20% full (reduced
        models); SuperLU below 2000 unknowns; else PARDISO when installed, else SuperLU.

    Returns
    -------
    Factorization
        Object with ``solve(b)``.
    """
    solver = _choose_solver(a, solver)
    if solver == "dense":
        _record("dense")
        return _Dense(a, positive and symmetric)
    if solver == "pardiso":
        if not pardiso_available():
            raise ModelError(f"solver 'pardiso' requested but unavailable: {_MKL.get('reason')} "
                             "(pip install pypardiso, or set PYPARDISO_MKL_RT to libmkl_rt)")
        _record("pardiso")
        return _Pardiso(a, positive, symmetric)
    _record("superlu")
    return _SuperLU(a)


_BLAS_CTL: list = []


@contextlib.contextmanager
def single_thread_blas():
    """Limit the OpenBLAS that numpy, scipy and ARPACK call to one thread.

    Used around every dense reduced eigen/Cholesky problem (r of a few hundred: threads only cost,
    and under load they cost much: ``_ritz_modes``' eigh took 2.4 s instead of 0.23 s) and ARPACK
    (2-3x faster eigsh here). MKL, used by PARDISO, keeps its threads. Without threadpoolctl this
    does nothing.
    """
    try:
        from threadpoolctl import ThreadpoolController
    except ImportError:  # pragma: no cover - threadpoolctl is a dependency
        yield
        return
    if not _BLAS_CTL:  # scanning the loaded libraries costs about a millisecond: once
        _BLAS_CTL.append(ThreadpoolController().select(internal_api="openblas"))
    with _BLAS_CTL[0].limit(limits=1):
        yield


def symmetric_scaling(a: sp.spmatrix) -> np.ndarray:
    """Diagonal scaling ``s`` such that ``diag(s) a diag(s)`` has entries of order one.

    Uses the diagonal where it is non-zero and the row's largest entry elsewhere.
    """
    a = sp.csr_matrix(a)
    d = np.abs(a.diagonal())
    rowmax = np.asarray(abs(a).max(axis=1).todense()).ravel()
    ref = np.where(d > 1e-12 * rowmax, d, rowmax)
    if np.any(ref == 0):
        raise ModelError(f"matrix has {int(np.sum(ref == 0))} empty rows (unconnected DOF)")
    return 1.0 / np.sqrt(ref)


class _RealEquivalent:
    """A complex matrix A = Ar + i Ai factorised as the real 2n system [[Ar, -Ai], [Ai, Ar]]
    (PARDISO through pypardiso takes real matrices only)."""

    def __init__(self, a: sp.spmatrix, solver: str):
        a = sp.csr_matrix(a)
        ar, ai = a.real.tocsr(), a.imag.tocsr()
        self.n = a.shape[0]
        big = sp.bmat([[ar, -ai], [ai, ar]], format="csr")
        self.fac = factorize(big, symmetric=False, positive=False, solver=solver)

    def solve(self, b):
        b = b.toarray() if sp.issparse(b) else np.asarray(b)
        n = self.n
        x = self.fac.solve(np.concatenate([b.real, b.imag], axis=0))
        return x[:n] + 1j * x[n:]


class _ComplexSuperLU:
    def __init__(self, a: sp.spmatrix):
        try:
            self.lu = spla.splu(sp.csc_matrix(a, dtype=complex), permc_spec="MMD_AT_PLUS_A")
        except RuntimeError as exc:
            raise ModelError(f"SuperLU: the complex matrix (n={a.shape[0]}) is singular: {exc}") from exc

    def solve(self, b):
        b = b.toarray() if sp.issparse(b) else np.asarray(b)
        return self.lu.solve(np.asarray(b, dtype=complex))


class _ComplexDense:
    def __init__(self, a):
        import scipy.linalg as sla

        a = a.toarray() if sp.issparse(a) else np.asarray(a)
        try:
            self.f = sla.lu_factor(np.asarray(a, dtype=complex), check_finite=True)
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise ModelError(f"dense complex factorisation failed (n={a.shape[0]}): {exc}") from exc
        if np.any(np.diag(self.f[0]) == 0):
            raise ModelError(f"the complex matrix (n={a.shape[0]}) is singular")

    def solve(self, b):
        import scipy.linalg as sla

        b = b.toarray() if sp.issparse(b) else np.asarray(b)
        return sla.lu_solve(self.f, np.asarray(b, dtype=complex))


def factorize_complex(a, *, symmetric: bool = True, solver: str = "auto") -> Factorization:
    """Factorise a complex square matrix (a dynamic stiffness, a Hermitian CRE system).

    Parameters
    ----------
    a : sparse or ndarray, complex, shape (n, n)
    symmetric : bool
        Informative only: every path uses an LU (complex symmetric and Hermitian matrices alike).
    solver : {"auto", "pardiso", "superlu", "dense"}
        "auto" as in :func:`factorize`; PARDISO factorises the real 2n equivalent.

    Returns
    -------
    Factorization
        ``solve(b)`` returns complex solutions.
    """
    solver = _choose_solver(a, solver)
    if solver == "dense":
        return _ComplexDense(a)
    if solver == "pardiso":
        if not pardiso_available():
            raise ModelError("solver 'pardiso' requested but pypardiso is not installed (pip install pypardiso)")
        return _RealEquivalent(a, "pardiso")
    return _ComplexSuperLU(a)
