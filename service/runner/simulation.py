"""The one narrow interface between a run and a simulator.

A simulator is any importable function ``simulate(request, progress) ->
SimulationOutput`` named by a ``"module:function"`` path, so that Dask workers
import it by name.  ``progress(fraction)`` reports how much of the loading path
is done; on a Dask worker it is published as an event on the topic
``bondcal-progress``, which the dispatcher stores with the next heartbeat, and
it raises :class:`RunCancelled` once the run has been cancelled, so that a
simulator which reports progress stops within one progress step.
A :class:`SimulationError` means the simulation itself failed (for example a
numerical blow-up): the run fails with that reason and is not retried.  Any
other exception is an infrastructure failure and is retried.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass, field


class SimulationError(Exception):
    """The simulation failed for a physical or numerical reason; retrying will not help."""


class RunCancelled(Exception):
    """Raised from ``progress`` when the run was cancelled: the simulation stops there."""


def cancel_event_name(run_id: int, attempt: int) -> str:
    """Name of the Dask event that asks attempt ``attempt`` of a run to stop."""
    return f"bondcal-cancel-{run_id}-{attempt}"


@dataclass(frozen=True)
class SimulationRequest:
    """What a worker needs to run one simulation."""

    run_id: int
    attempt: int
    coded: dict
    actual: dict
    seed: int
    study: dict = field(default_factory=dict)


@dataclass(frozen=True)
class SimulationOutput:
    """What a simulation returns: responses, the force–displacement curve, provenance."""

    responses: dict[str, float]
    engine_version: str
    curve: dict = field(default_factory=dict)
    bond_breaks: dict = field(default_factory=dict)


PROGRESS_TOPIC = "bondcal-progress"
Simulator = Callable[[SimulationRequest, Callable[[float], None]], SimulationOutput]


def load_simulator(path: str) -> Simulator:
    """Import the simulator named ``"module:function"``."""
    module_name, _, function_name = path.partition(":")
    if not module_name or not function_name:
        raise ValueError(f"a simulator is named 'module:function', not {path!r}")
    return getattr(importlib.import_module(module_name), function_name)


def progress_reporter(request: SimulationRequest) -> Callable[[float], None]:
    """``progress(fraction)`` for ``request``: a worker event, or nothing off a worker."""
    try:
        from distributed import Event, get_worker

        worker = get_worker()
    except ValueError:
        return lambda fraction: None
    cancelled = Event(cancel_event_name(request.run_id, request.attempt))

    def report(fraction: float) -> None:
        worker.log_event(PROGRESS_TOPIC, {"run_id": request.run_id,
                                          "attempt": request.attempt,
                                          "fraction": float(fraction)})
        if cancelled.is_set():
            raise RunCancelled(f"run {request.run_id} was cancelled")

    return report


def execute(simulator: str, request: SimulationRequest) -> SimulationOutput:
    """Worker-side entry point: run one simulation and check what it returned."""
    output = load_simulator(simulator)(request, progress_reporter(request))
    if not isinstance(output, SimulationOutput):
        raise TypeError(f"simulator {simulator} returned {type(output).__name__}, "
                        "not SimulationOutput")
    return output
