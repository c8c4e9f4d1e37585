"""Where the independent solves run: this process, a local Dask cluster, or a running scheduler.

``with compute_executor(ComputeSettings(workers=2)) as ex:`` gives a
:class:`concurrent.futures.Executor` (None: sequential, in this process) to pass as ``executor``
to :class:`recalage.cre.CREProblem`, :func:`recalage.workflow.run_procedure`, the basis's static
responses, Monte Carlo draws or robustness cases. Tasks are module-level functions with picklable
arguments; the large arguments shared by many tasks (the model, K, M, the observation matrix) are
sent to the workers once per object (:class:`DaskExecutor`). Results are those of the sequential
run: each task is the same computation, only its place changes (docs/distributed.md).

>>> with compute_executor(ComputeSettings()) as ex:
...     ex is None
True
"""

from __future__ import annotations

import logging
import os
import pickle
from collections import OrderedDict
from concurrent.futures import Executor, Future
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Iterator

import numpy as np
import scipy.sparse as sp

from .errors import InputError, MissingDependencyError

log = logging.getLogger(__name__)

#: arguments at least this large (estimated bytes) are scattered once instead of sent per task
SCATTER_BYTES = 1 << 20


@dataclass(frozen=True)
class ComputeSettings:
    """Where to run the independent solves.

    Attributes
    ----------
    scheduler : str, optional
        Address of a running dask.distributed scheduler (``tcp://host:8786``, or a scheduler file
        path ending in ``.json``).
    workers : int, optional
        Start a LocalCluster with this many worker processes (ignored with ``scheduler``).
    threads_per_worker : int
        Threads of each local worker (1: the BLAS inside each solve is the only parallelism).
    memory_limit : str
        Memory limit of each local worker (Dask's syntax, e.g. ``"4GiB"``; ``"auto"``: the
        machine's memory divided among the workers).
    """

    scheduler: str | None = None
    workers: int | None = None
    threads_per_worker: int = 1
    memory_limit: str = "auto"

    def __post_init__(self):
        if self.workers is not None and (not isinstance(self.workers, (int, np.integer)) or self.workers < 1):
            raise InputError(f"compute setting 'workers' must be a positive integer, got {self.workers!r}")
        if self.threads_per_worker < 1:
            raise InputError(f"compute setting 'threads_per_worker' must be >= 1, got {self.threads_per_worker}")
        if self.scheduler is not None and not str(self.scheduler).strip():
            raise InputError("compute setting 'scheduler' is empty")

    @property
    def distributed(self) -> bool:
        return self.scheduler is not None or self.workers is not None

    def describe(self) -> str:
        if self.scheduler is not None:
            return f"dask scheduler {self.scheduler}"
        if self.workers is not None:
            return f"local dask cluster, {self.workers} workers x {self.threads_per_worker} threads"
        return "this process"


def _importable(name: str) -> bool:
    """Whether module ``name`` can be imported here (run on the workers)."""
    import importlib.util

    try:
        return importlib.util.find_spec(name) is not None
    except (ImportError, ValueError):
        return False


def _nbytes(x, depth: int = 0) -> int:
    """Estimated bytes of ``x`` (arrays, sparse matrices, and containers / dataclasses of them)."""
    if isinstance(x, np.ndarray):
        return int(x.nbytes)
    if sp.issparse(x):
        return int(sum(getattr(x, k).nbytes for k in ("data", "indices", "indptr", "row", "col", "offsets")
                       if isinstance(getattr(x, k, None), np.ndarray)))
    if depth > 4 or isinstance(x, (int, float, complex, str, bytes, bool, type(None), np.generic)):
        return 0
    if isinstance(x, (tuple, list)):
        return sum(_nbytes(v, depth + 1) for v in x[:2000])
    if isinstance(x, dict):
        return sum(_nbytes(v, depth + 1) for v in list(x.values())[:2000])
    d = getattr(x, "__dict__", None)
    if d is not None:
        return sum(_nbytes(v, depth + 1) for v in list(d.values())[:2000])
    return 0


class DaskExecutor(Executor):
    """A concurrent.futures Executor on a dask.distributed Client, sending large shared arguments once.

    Arguments whose estimated size is at least :data:`SCATTER_BYTES` (a model, K, M) are scattered
    to the cluster the first time they appear and the same Dask future is reused for every task
    that gets the same object; the ``cache`` most recent ones are kept (older ones released, so
    the workers' memory holds a bounded number of shared objects).
    """

    def __init__(self, client, cache: int = 12):
        self.client = client
        self.cache = cache
        self._shared: OrderedDict = OrderedDict()  # id -> (object, dask future)
        self._importable: dict = {}  # module name -> importable on every worker

    def _check_importable(self, fn) -> None:
        """Refuse a task whose function the workers cannot import (InputError), once per module.

        A function is sent by reference (its module and name) unless it lives in the ``__main__``
        of a script (sent by value); a worker that cannot import its module would fail to read the
        task and the run would wait for it for ever.
        """
        while hasattr(fn, "func"):  # functools.partial
            fn = fn.func
        mod = getattr(fn, "__module__", None)
        if not mod or mod in ("__main__", "builtins") or mod in self._importable:
            if mod in self._importable and not self._importable[mod]:
                raise InputError(self._not_importable(fn, mod))
            return
        try:
            import cloudpickle

            if mod in cloudpickle.list_registry_pickle_by_value():
                return
        except (ImportError, AttributeError):  # pragma: no cover - cloudpickle comes with distributed
            pass
        answers = self.client.run(_importable, mod)
        self._importable[mod] = bool(answers) and all(answers.values())
        if not self._importable[mod]:
            raise InputError(self._not_importable(fn, mod))

    @staticmethod
    def _not_importable(fn, mod: str) -> str:
        return (f"distributed run: the workers cannot import module '{mod}' of task "
                f"{getattr(fn, '__qualname__', fn)!r}; put it in an installed package (the same on every "
                "worker), or run the study as a script (its functions are then sent by value)")

    def _arg(self, a):
        if _nbytes(a) < SCATTER_BYTES:
            return a
        key = id(a)
        hit = self._shared.get(key)
        if hit is not None and hit[0] is a:
            self._shared.move_to_end(key)
            return hit[1]
        fut = self.client.scatter(a, broadcast=False, hash=False)
        self._shared[key] = (a, fut)
        while len(self._shared) > self.cache:
            self._shared.popitem(last=False)
        return fut

    def submit(self, fn, /, *args, **kwargs) -> Future:
        self._check_importable(fn)
        df = self.client.submit(fn, *[self._arg(a) for a in args], pure=False,
                                **{k: self._arg(v) for k, v in kwargs.items()})
        out: Future = Future()

        def done(f):
            try:
                out.set_result(f.result())
            except BaseException as exc:  # noqa: BLE001 - re-raised by out.result()
                out.set_exception(exc)

        df.add_done_callback(done)
        return out

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self._shared.clear()


@contextmanager
def compute_executor(settings: ComputeSettings | None = None) -> Iterator[Executor | None]:
    """The executor of ``settings`` for the duration of the block (None: sequential).

    A LocalCluster is started (worker processes, ``threads_per_worker`` threads each, no
    dashboard) and shut down at the end; with ``scheduler``, a client connects to it and the
    cluster is left running.
    """
    s = settings or ComputeSettings()
    if not s.distributed:
        yield None
        return
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError as exc:
        raise MissingDependencyError("dask[distributed]", "--scheduler / --workers", extra="dask") from exc
    if not log.isEnabledFor(logging.INFO):  # distributed logs its start-up at INFO on its own handler
        for name in ("distributed", "distributed.scheduler", "distributed.nanny", "distributed.worker",
                     "distributed.core", "distributed.http.proxy"):
            logging.getLogger(name).setLevel(logging.WARNING)
    cluster = None
    if s.scheduler is not None:
        addr = str(s.scheduler)
        try:
            client = (Client(scheduler_file=addr, timeout="20s") if addr.endswith(".json")
                      else Client(addr, timeout="20s"))
        except (OSError, TimeoutError) as exc:
            raise InputError(f"--scheduler {addr}: cannot connect to a dask scheduler there ({exc})") from None
    else:
        # one BLAS thread per worker process unless asked otherwise: the workers are the parallelism
        env = {k: str(s.threads_per_worker) for k in ("OMP_NUM_THREADS", "MKL_NUM_THREADS",
                                                        "OPENBLAS_NUM_THREADS")}
        cluster = LocalCluster(n_workers=int(s.workers), threads_per_worker=s.threads_per_worker,
                               processes=True, memory_limit=s.memory_limit, dashboard_address=":0",
                               env=env)
        client = Client(cluster)
    log.info("compute: %s (%d workers)", s.describe(), len(client.scheduler_info().get("workers", {})))
    ex = DaskExecutor(client)
    try:
        yield ex
    finally:
        ex.shutdown()
        client.close()
        if cluster is not None:
            cluster.close()


def add_compute_arguments(parser) -> None:
    """``--workers N`` and ``--scheduler ADDRESS`` on a study's or benchmark's argparse parser."""
    g = parser.add_argument_group("distributed runs (docs/distributed.md)")
    g.add_argument("--workers", type=int, metavar="N", help="run the independent tasks on a local Dask cluster "
                   "of N worker processes")
    g.add_argument("--scheduler", metavar="ADDRESS", help="run them on a running dask.distributed scheduler "
                   "(tcp://host:8786 or a scheduler .json file)")


def settings_from_arguments(args) -> ComputeSettings:
    """The :class:`ComputeSettings` of :func:`add_compute_arguments`' options (none: this process)."""
    return ComputeSettings(scheduler=getattr(args, "scheduler", None), workers=getattr(args, "workers", None))


def pickled_size(obj) -> int:
    """Bytes of ``obj`` once pickled (what is shipped to a worker)."""
    return len(pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL))


def cpu_count() -> int:
    """CPUs this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1
