"""tests/io: small dense factorisations run single-threaded (BLAS threads only cost here)."""

import pytest
from threadpoolctl import threadpool_limits


@pytest.fixture(autouse=True, scope="module")
def _single_thread_blas():
    with threadpool_limits(limits=1, user_api="blas"):
        yield
