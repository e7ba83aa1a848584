"""dem_core: a numba DEM engine for bonded-particle models (Hertz–Mindlin + parallel bonds).

It imports nothing from the service or storage. Public API: :class:`Scene` and its
parameter types (build, step and read a scene), the specimen generator, the four rigs and
:func:`run_simulation`, the one entry point the service calls.
"""

import os

import numba

# The OpenMP layer launches a parallel region in ~3 µs on our 2-core machines; TBB took
# 100–250 µs. A user's own NUMBA_THREADING_LAYER wins.
if "NUMBA_THREADING_LAYER" not in os.environ:
    numba.config.THREADING_LAYER = "omp"

from dem_core.errors import (
    DemError,
    InvalidSpecError,
    SimulationBlowUp,
    UnstableTimeStepError,
)
from dem_core.scene import BondParameters, ContactLaw, Material, Scene

__all__ = ["BondParameters", "ContactLaw", "DemError", "InvalidSpecError", "Material",
           "Scene", "SimulationBlowUp", "UnstableTimeStepError"]
