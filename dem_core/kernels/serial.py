"""Serial twins of the parallel kernels, for runs on one thread.

A ``parallel=True`` kernel enters and leaves the thread pool at every ``prange`` loop, about
ten times a step, and that costs the same whether the pool has one thread or many: on the
tests' 421-sphere tension specimen the twins' step is 1.11 times faster, at the paper
resolution no faster (``python -m benchmarks.serial_kernels``). The twin is the same Python
function compiled with ``parallel=False`` (``prange`` runs as ``range``), so it computes the
same sums in the same order.
"""

import types

import numba
from numba import njit

_twins = {}


def serial_twin(kernel, **calls):
    """``kernel`` (a numba dispatcher) compiled without ``parallel``, under its own name so
    that its cache entry stays apart from the parallel one's; ``calls`` replaces the kernels
    it calls by name (their own twins)."""
    func = kernel.py_func
    twin = types.FunctionType(func.__code__, {**func.__globals__, **calls},
                              f"{func.__name__}_serial", func.__defaults__, func.__closure__)
    twin.__qualname__ = f"{func.__qualname__}_serial"
    twin.__doc__ = func.__doc__
    options = {key: value for key, value in kernel.targetoptions.items() if key != "nopython"}
    _twins[kernel] = njit(cache=True, **{**options, "parallel": False})(twin)
    return _twins[kernel]


def for_threads(kernel):
    """``kernel``, or its serial twin while numba runs on one thread."""
    return _twins.get(kernel, kernel) if numba.get_num_threads() == 1 else kernel
