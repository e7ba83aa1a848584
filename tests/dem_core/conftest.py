"""Fixtures of the engine's tests."""

import numba
import pytest


@pytest.fixture
def one_thread():
    """Scenes of a few spheres run on one thread: a parallel region per step costs far
    more than such a step, and waits on any other load of the machine."""
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(threads)
