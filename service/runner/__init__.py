"""Where runs are executed: the dispatcher feeding the run queue's claims to Dask
(``dispatcher``), the Dask clients (``executor``), the simulator protocol
(``simulation``) and its dem_core adapter (``dem_simulator``)."""
