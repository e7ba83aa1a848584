"""The numba hot loops of dem_core: plain functions on plain arrays.

Nothing here allocates per step or knows about specimens, rigs or the service; the
Python API in :mod:`dem_core.scene` owns the arrays and calls :func:`stepper.advance` (on
one thread its serial twin, :mod:`serial`).
Every kernel is compiled with ``cache=True`` and ``nogil=True``, so a Dask worker keeps
answering heartbeats while a run is stepping.
"""

import hashlib
import os
from pathlib import Path

import numba


def source_digest() -> str:
    """A digest of the kernels' sources, naming the folder that their numba cache lives in.

    numba checks a cached kernel against the time stamp of its own file only, but the
    kernels inline one another (the stepper inlines the contact and bond kernels): after an
    edit of contact.py alone, a cache next to the sources would go on serving the old
    stepper.
    """
    digest = hashlib.sha256()
    for path in sorted(Path(__file__).parent.glob("*.py")):
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


# Set before any kernel module is imported (their decorators fix the cache's folder):
# $NUMBA_CACHE_DIR, or ~/.cache/bondcal/numba, then the digest.
numba.config.CACHE_DIR = str(Path(os.environ.get("NUMBA_CACHE_DIR") or Path.home() / ".cache"
                                  / "bondcal" / "numba") / source_digest())
