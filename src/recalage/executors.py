"""Executors for independent solves (per mode, per frequency).

Every function that loops over independent solves takes a ``concurrent.futures.Executor``; the
default runs tasks in the calling thread, so results are deterministic and nothing is pickled.
A ``ThreadPoolExecutor``, a ``ProcessPoolExecutor`` or a Dask ``client.get_executor()`` can be
passed instead.
"""

from __future__ import annotations

from concurrent.futures import Executor, Future
from typing import Callable, Iterable


class SequentialExecutor(Executor):
    """Runs each submitted task immediately, in the caller's thread."""

    def submit(self, fn: Callable, /, *args, **kwargs) -> Future:
        f: Future = Future()
        try:
            f.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # noqa: BLE001 - re-raised by f.result()
            f.set_exception(exc)
        return f


def run_all(executor: Executor | None, fn: Callable, tasks: Iterable[tuple]) -> list:
    """Submit ``fn(*task)`` for every task and return results in task order."""
    ex = executor if executor is not None else SequentialExecutor()
    futures = [ex.submit(fn, *t) for t in tasks]
    return [f.result() for f in futures]
