"""Dask clients for the embedded worker pool and for an existing cluster.

Embedded: a ``LocalCluster`` of worker processes, one thread each, on
loopback.  Scale-out: a client of ``tcp://HOST:PORT``.  Dask must not re-run a
task whose worker died (``allowed-failures = 0``): the run queue decides about
retries, so that a retried run carries a new attempt number and a new lease.

Every worker gets its own numba cache directory (``$BONDCAL_NUMBA_CACHE/<worker name>``,
default ``~/.cache/bondcal/numba``), so that workers never write the same cache file at
once; a worker whose name is stable (the embedded pool's 0, 1, …; ``dask worker --name``)
finds its compiled kernels again after a restart.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import dask
from distributed import Client, LocalCluster
from distributed.diagnostics.plugin import WorkerPlugin

DASK_SETTINGS = {"distributed.scheduler.allowed-failures": 0}


def numba_cache_root() -> Path:
    """Where the per-worker numba caches live."""
    return Path(os.environ.get("BONDCAL_NUMBA_CACHE",
                               Path.home() / ".cache" / "bondcal" / "numba"))


class NumbaCachePerWorker(WorkerPlugin):
    """Point numba's cache at a directory of this worker's own, before dem_core compiles."""

    name = "bondcal-numba-cache"

    def __init__(self, root: str):
        self.root = root

    def setup(self, worker) -> None:
        """Set NUMBA_CACHE_DIR (and numba's live config) for this worker process."""
        folder = Path(self.root) / re.sub(r"[^A-Za-z0-9_.-]", "_", str(worker.name))
        folder.mkdir(parents=True, exist_ok=True)
        os.environ["NUMBA_CACHE_DIR"] = str(folder)
        import numba

        numba.config.CACHE_DIR = str(folder)


def _prepared(client: Client) -> Client:
    client.register_plugin(NumbaCachePerWorker(str(numba_cache_root())))
    return client


def local_client(workers: int | None = None) -> Client:
    """A client of a new loopback ``LocalCluster`` with ``workers`` processes (default: cores)."""
    with dask.config.set(DASK_SETTINGS):
        cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                               processes=True, host="127.0.0.1", dashboard_address=None)
        return _prepared(Client(cluster))


def remote_client(address: str) -> Client:
    """A client of an existing Dask scheduler at ``address``."""
    with dask.config.set(DASK_SETTINGS):
        return _prepared(Client(address))
