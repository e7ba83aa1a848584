"""A tiny deterministic stand-in simulator for the service tests (not a DEM).

Fb = 500 + 100·A − 40·B (coded), after ``delay_s`` of work (the run's actual
``delay_s`` if it has one, else ``BONDCAL_STANDIN_DELAY_S``); a run whose coded
A is exactly 0.5 raises a SimulationError, as a numerical blow-up would, and
one at −0.75 raises an infrastructure error (retried, then failed).
"""

import math
import os
import time

from dem_core.failure import FLEXURE, RIG_MODES
from service.runner.simulation import SimulationError, SimulationOutput, SimulationRequest

DELAY_S = float(os.environ.get("BONDCAL_STANDIN_DELAY_S", "0.05"))


def fb_n(coded: dict[str, float]) -> float:
    """The stand-in's Fb = 500 + 100·A − 40·B at the coded levels (0 for a factor left out)."""
    return 500 + 100 * coded.get("A", 0.0) - 40 * coded.get("B", 0.0)


def simulate(request: SimulationRequest, progress) -> SimulationOutput:
    """The stand-in response surface."""
    started_unix_s = time.time()
    delay_s = request.actual.get("delay_s", DELAY_S)
    for step in range(1, 5):
        time.sleep(delay_s / 4)
        progress(step / 4)
    a = request.coded.get("A", 0.0)
    if a == 0.5:
        raise SimulationError(f"non-finite velocity at step 812 (run {request.run_id})")
    if a == -0.75:
        raise RuntimeError("scratch disk full")
    if a == 0.125:
        return SimulationOutput({"Fb_N": float("nan"), "work_j": 1.0}, engine_version="standin-1")
    markers = os.environ.get("BONDCAL_STANDIN_MARKERS")
    if markers:
        tag = int(request.actual.get("tag", 0))
        with open(os.path.join(markers, f"run-{request.run_id}-{tag}"), "w") as handle:
            handle.write("finished")
    return SimulationOutput({"Fb_N": fb_n(request.coded)}, engine_version="standin-1",
                            curve={"pid": os.getpid(), "started_unix_s": started_unix_s})


PAPER_RESOLUTION_OFFSET = 1.05
FAST_RATIO_SLOPE = 0.1
SUGGESTED_SPEED_M_S = 0.5
LOWEST_PERIOD_S = 0.001


def campaign_surface(request: SimulationRequest, progress) -> SimulationOutput:
    """A smooth stand-in response of actual values, for campaign tests (not a DEM).

    Fb = 400 + 150·a − 60·b + 30·a·b − 40·a² + 10·c with a = (A − 7.81e11)/2e11,
    b = (B − 7.71e10)/2e10 and c = (C − 2.49e8)/6.1e7; H has no effect.  Each
    packing (the run's seed) shifts it by up to ±6 N. At the ``paper`` specimen fidelity
    the whole response is 5 % higher (a resolution offset for multi-fidelity campaigns); at
    ``fast`` it is (1 + 0.1·a) times the default's, so that the ratio between ``fast`` and
    ``paper`` moves across the space, as a DEM's does. Like dem_core, it suggests a
    loading speed for the next run (0.5 m/s) and reports a T₁ (1 ms), which a campaign
    takes as its pilot speed and period, and its specimen fails in the rig's own mode
    (flexure in bending).
    """
    time.sleep(float(os.environ.get("BONDCAL_STANDIN_DELAY_S", "0.05")))
    progress(1.0)
    x = request.actual
    a, b = (x["A"] - 7.81e11) / 2e11, (x["B"] - 7.71e10) / 2e10
    c = (x["C"] - 2.49e8) / 6.1e7
    packing = 2.0 * ((request.seed % 7) - 3)
    force = 400 + 150 * a - 60 * b + 30 * a * b - 40 * a * a + 10 * c + packing
    fidelity = (request.study.get("specimen") or {}).get("fidelity")
    rig = (request.study.get("rig") or {}).get("kind", "three-point-bending")
    mode = RIG_MODES.get(rig, FLEXURE)
    force *= {"paper": PAPER_RESOLUTION_OFFSET, "fast": 1 + FAST_RATIO_SLOPE * a}.get(fidelity, 1.0)
    return SimulationOutput({"Fb_N": force}, engine_version="standin-1",
                            curve={"displacement_m": [0.0, 0.001, 0.002],
                                   "force_n": [0.0, force, 0.3 * force],
                                   "diagnostics": {"quasi_static": {
                                       "suggested_speed_m_s": SUGGESTED_SPEED_M_S,
                                       "lowest_period_s": LOWEST_PERIOD_S},
                                       "failure": {"failed": True, "mode": mode}}})


def discrepancy_surface(request: SimulationRequest, progress) -> SimulationOutput:
    """A smooth stand-in stem for discrepancy tests (not a DEM): the four rigs' features as
    closed forms of the bond scale ``A`` (1 at 1e11) and the optional effects.

    Each effect leaves its own pattern: the interface weakens bending and compression;
    moisture scales everything by exp(−s (MC − 50.64)); scatter (Weibull m) lowers the
    peaks by 1/m; viscous damping (ζ) stiffens in proportion to the loading speed; rolling
    resistance (μ_r) raises the work in compression.
    """
    progress(1.0)
    study, x = request.study, request.actual
    effects = {**((study.get("material") or {}).get("effects") or {}),
               **{k: v for k, v in x.items() if "." in k}}
    rig = study.get("rig") or {}
    kind = rig.get("kind", "three-point-bending")
    speed = rig.get("loading_speed_m_s", 0.2)
    base = {"three-point-bending": 400.0, "tension": 1000.0, "compression": 800.0,
            "shear": 1400.0}[kind] * x.get("A", 1e11) / 1e11
    moisture = math.exp(-effects.get("moisture.softening_per_percent", 0.0)
                        * (effects.get("moisture.content_percent", 50.64) - 50.64))
    interface = 1.0 - 0.3 * (1.0 - effects.get("interface.strength_ratio", 1.0)) * (
        kind in ("three-point-bending", "compression"))
    modulus = effects.get("strength_scatter.weibull_modulus", 0.0)
    scatter = 1.0 - (1.0 / modulus if modulus else 0.0)
    viscous = 1.0 + 0.05 * effects.get("viscous_damping.normal_ratio", 0.0) * speed / 0.2
    rolling = 1.0 + 0.2 * effects.get("rolling.friction", 0.0) * (kind == "compression")
    peak = base * moisture * interface * scatter * viscous
    stiffness = 2e5 * base / 400.0 * moisture * viscous * interface
    displacement = peak / stiffness * 1.5
    packing = 1.0 + 0.002 * ((request.seed % 5) - 2)
    return SimulationOutput(
        {"peak_force_n": peak * packing, "initial_stiffness_n_per_m": stiffness * packing,
         "displacement_at_peak_m": displacement,
         "work_to_failure_j": 0.6 * peak * displacement * rolling * packing},
        engine_version="standin-1")


CENSOR_ABOVE_N = 520.0


def censoring_surface(request: SimulationRequest, progress) -> SimulationOutput:
    """:func:`campaign_surface` with a travel limit: a specimen that would carry more than
    520 N reaches the limit unbroken, so the run reports ``failed`` = 0 and its force at the
    limit, a censored peak."""
    out = campaign_surface(request, progress)
    force = out.responses["Fb_N"]
    failed = force <= CENSOR_ABOVE_N
    return SimulationOutput({"Fb_N": min(force, CENSOR_ABOVE_N), "failed": float(failed)},
                            engine_version=out.engine_version, curve=out.curve)
