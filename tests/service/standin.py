"""A tiny deterministic stand-in simulator for the service tests (not a DEM).

Fb = 500 + 100·A − 40·B (coded), after ``delay_s`` of work (the run's actual
``delay_s`` if it has one, else ``BONDCAL_STANDIN_DELAY_S``); a run whose coded
A is exactly 0.5 raises a SimulationError, as a numerical blow-up would, and
one at −0.75 raises an infrastructure error (retried, then failed).
"""

import os
import time

from service.simulation import SimulationError, SimulationOutput, SimulationRequest

DELAY_S = float(os.environ.get("BONDCAL_STANDIN_DELAY_S", "0.05"))


def simulate(request: SimulationRequest, progress) -> SimulationOutput:
    """The stand-in response surface."""
    started_unix_s = time.time()
    delay_s = request.actual.get("delay_s", DELAY_S)
    for step in range(1, 5):
        time.sleep(delay_s / 4)
        progress(step / 4)
    a, b = request.coded.get("A", 0.0), request.coded.get("B", 0.0)
    if a == 0.5:
        raise SimulationError(f"non-finite velocity at step 812 (run {request.run_id})")
    if a == -0.75:
        raise RuntimeError("scratch disk full")
    markers = os.environ.get("BONDCAL_STANDIN_MARKERS")
    if markers:
        tag = int(request.actual.get("tag", 0))
        with open(os.path.join(markers, f"run-{request.run_id}-{tag}"), "w") as handle:
            handle.write("finished")
    return SimulationOutput({"Fb_N": 500 + 100 * a - 40 * b}, engine_version="standin-1",
                            curve={"pid": os.getpid(), "started_unix_s": started_unix_s})


def campaign_surface(request: SimulationRequest, progress) -> SimulationOutput:
    """A smooth stand-in response of actual values, for campaign tests (not a DEM).

    Fb = 400 + 150·a − 60·b + 30·a·b − 40·a² + 10·c with a = (A − 7.81e11)/2e11,
    b = (B − 7.71e10)/2e10 and c = (C − 2.49e8)/6.1e7; H has no effect.  Each
    packing (the run's seed) shifts it by up to ±6 N.
    """
    time.sleep(float(os.environ.get("BONDCAL_STANDIN_DELAY_S", "0.05")))
    progress(1.0)
    x = request.actual
    a, b = (x["A"] - 7.81e11) / 2e11, (x["B"] - 7.71e10) / 2e10
    c = (x["C"] - 2.49e8) / 6.1e7
    packing = 2.0 * ((request.seed % 7) - 3)
    force = 400 + 150 * a - 60 * b + 30 * a * b - 40 * a * a + 10 * c + packing
    return SimulationOutput({"Fb_N": force}, engine_version="standin-1",
                            curve={"displacement_m": [0.0, 0.001, 0.002],
                                   "force_n": [0.0, force, 0.3 * force]})
