"""The serial twins of the parallel kernels: chosen on one thread, compiled apart, and
computing what the parallel kernels compute."""

import numba
import numpy as np

from dem_core.bench import lattice
from dem_core.kernels.neighbors import build_pairs, carry_history
from dem_core.kernels.serial import for_threads
from dem_core.kernels.stepper import advance, compute_forces, kick_check, kick_drift


def test_one_thread_gets_the_serial_twin_and_two_the_parallel_kernel():
    for kernel in (advance, compute_forces, kick_drift, kick_check, build_pairs,
                   carry_history):
        numba.set_num_threads(1)
        twin = for_threads(kernel)
        assert twin is not kernel and not twin.targetoptions["parallel"]
        assert kernel is advance or kernel.targetoptions["parallel"]
        assert twin.py_func.__qualname__ == f"{kernel.py_func.__qualname__}_serial"
        assert twin.py_func.__code__ is kernel.py_func.__code__
        numba.set_num_threads(2)
        assert for_threads(kernel) is kernel


def test_the_serial_advance_calls_the_serial_force_and_kick_kernels():
    numba.set_num_threads(1)
    called = for_threads(advance).py_func.__globals__
    for kernel in (kick_drift, compute_forces, kick_check):
        name = kernel.py_func.__name__
        assert name in advance.py_func.__code__.co_names
        assert called[name] is for_threads(kernel)


def test_the_serial_pair_search_finds_the_parallel_search_s_pairs():
    rng = np.random.default_rng(3)
    positions = lattice((6, 6, 6), 1e-3, (0.0, 0.0, 0.0)) + rng.normal(0.0, 5e-5, (216, 3))
    radii = np.full(216, 0.5e-3)
    numba.set_num_threads(1)
    serial = for_threads(build_pairs)(positions, radii, 2e-4)
    numba.set_num_threads(2)
    parallel = build_pairs(positions, radii, 2e-4)
    assert serial[0].size > 0
    assert np.array_equal(serial[0], parallel[0]) and np.array_equal(serial[1], parallel[1])
