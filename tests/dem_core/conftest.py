"""Fixtures of the engine's tests."""

import numba
import pytest


@pytest.fixture(autouse=True)
def one_thread():
    """Every engine test runs on one thread unless it asks for more (``threads=`` of a run,
    ``numba.set_num_threads``): a parallel region per step costs more than a step of a few
    spheres, and under ``make test`` the other test processes hold the cores, where
    threads spinning at a barrier wait for each other (a 27-sphere block ran 1e5 steps in
    1.9 s on one thread, 4.8 s on two alone and 27 s on two with the engine tests in two
    processes)."""
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(threads)
