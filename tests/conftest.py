"""Project-wide test set-up.

The test models are small: BLAS threads only cost there (two xdist workers on two cores), so every
test runs with single-threaded BLAS/OpenMP. Large-model speed is measured in benchmarks/.
"""

import os

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture(autouse=True, scope="module")
def _single_thread_blas():
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        yield
