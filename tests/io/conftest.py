"""tests/io: small factorisations run single-threaded (BLAS and OpenMP threads only cost at these sizes)."""

import pytest
from threadpoolctl import threadpool_limits


@pytest.fixture(autouse=True, scope="module")
def _single_thread_blas():
    with threadpool_limits(limits=1):
        yield
