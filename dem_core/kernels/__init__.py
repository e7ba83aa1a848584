"""The numba hot loops of dem_core: plain functions on plain arrays.

Nothing here allocates per step or knows about specimens, rigs or the service; the
Python API in :mod:`dem_core.scene` owns the arrays and calls :func:`stepper.advance`.
Every kernel is compiled with ``cache=True`` and ``nogil=True``, so a Dask worker keeps
answering heartbeats while a run is stepping.
"""
