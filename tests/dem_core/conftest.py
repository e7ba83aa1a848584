"""Fixtures of the engine's tests."""

import contextlib

import numba
import pytest


@contextlib.contextmanager
def _one_numba_thread():
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(threads)


@pytest.fixture(autouse=True, scope="module")
def one_thread_for_module_fixtures():
    """Module fixtures run before a function's fixtures: on one thread too (a bonded chain
    of 31 spheres took 140 s on two threads under the suite, 9 s on one)."""
    with _one_numba_thread():
        yield


@pytest.fixture(autouse=True)
def one_thread():
    """Every engine test runs on one thread unless it asks for more (``threads=`` of a run,
    ``numba.set_num_threads``): a parallel region per step costs more than a step of a few
    spheres, and under ``make test`` the other test processes hold the cores, where
    threads spinning at a barrier wait for each other (a 27-sphere block ran 1e5 steps in
    1.9 s on one thread, 4.8 s on two alone and 27 s on two with the engine tests in two
    processes)."""
    with _one_numba_thread():
        yield
