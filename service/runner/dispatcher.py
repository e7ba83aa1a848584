"""The dispatcher: the only writer of run state, between the queue and the executor.

A loop in a thread of the service process:

1. reap expired leases;
2. claim as many queued runs as there are free slots (twice the worker threads,
   so no worker waits for the next claim) and submit each to the Dask client
   under an explicit key ``run-<id>-attempt-<n>`` (so replicate runs are never
   merged);
3. renew the lease of every run in flight, with its latest progress (the
   simulations run in worker processes, so they cannot block this);
4. record finished futures: a result completes its attempt, a
   :class:`SimulationError` fails the run for good, any other failure (a killed
   worker, a lost connection) is retried by the queue;
5. stop runs whose cancellation was requested: a Dask event tells the
   simulation, whose next ``progress`` call raises, and the run ends cancelled.

The loop wakes as soon as a future finishes, and otherwise every ``poll_s``.
"""

from __future__ import annotations

import functools
import math
import time
import uuid
from dataclasses import dataclass

from distributed import Client, Event, Future

from service.runner.loop import BackgroundLoop
from service.runner.simulation import (
    PROGRESS_TOPIC,
    SimulationError,
    SimulationRequest,
    cancel_event_name,
    execute,
)
from storage.queue import Claim, RunQueue


@dataclass
class _InFlight:
    claim: Claim
    future: Future
    renewed_unix_s: float


def non_finite(responses: dict) -> str | None:
    """The first response that is not a finite number (``NAME = value``), or None."""
    for name, value in responses.items():
        if not isinstance(value, int | float) or not math.isfinite(value):
            return f"{name} = {value!r}"
    return None


class Dispatcher(BackgroundLoop):
    """Feeds queued runs to a Dask client and records their outcomes.

    Once stopped, runs still in flight keep their leases until they expire.
    """

    def __init__(self, queue: RunQueue, client: Client, simulator: str,
                 slots: int | None = None, poll_s: float = 0.2, study_of=None):
        self.queue = queue
        self.client = client
        self.simulator = simulator
        self.slots = slots or 2 * max(1, sum(client.nthreads().values()))
        self.owner = f"dispatcher-{uuid.uuid4().hex[:8]}"
        super().__init__(self.owner, poll_s)
        self.study_of = functools.lru_cache(maxsize=256)(study_of or (lambda design_id: {}))
        self.in_flight: dict[int, _InFlight] = {}
        self.progress: dict[tuple[int, int], float] = {}
        client.subscribe_topic(PROGRESS_TOPIC, self._on_progress)

    def _on_progress(self, event) -> None:
        _timestamp, message = event
        self.progress[(message["run_id"], message["attempt"])] = message["fraction"]

    def step(self) -> None:
        """One pass of the loop (public so that tests can drive it)."""
        self.queue.reap()
        self._collect()
        self._renew()
        free = self.slots - len(self.in_flight)
        if free > 0:
            for claim in self.queue.claim(self.owner, free):
                self._submit(claim)

    def _submit(self, claim: Claim) -> None:
        request = SimulationRequest(claim.run_id, claim.attempt, claim.coded, claim.actual,
                                    claim.seed, self.study_of(claim.design_id))
        future = self.client.submit(execute, self.simulator, request, pure=False,
                                    key=f"run-{claim.run_id}-attempt-{claim.attempt}")
        future.add_done_callback(lambda _future: self.wake())
        self.in_flight[claim.run_id] = _InFlight(claim, future, time.time())

    def _collect(self) -> None:
        for run_id, item in list(self.in_flight.items()):
            future = item.future
            if not future.done():
                continue
            del self.in_flight[run_id]
            claim = item.claim
            self.progress.pop((run_id, claim.attempt), None)
            if future.status == "finished":
                output = future.result()
                bad = non_finite(output.responses)
                if bad:
                    self.queue.fail(run_id, claim.attempt, f"the simulator returned a "
                                    f"non-finite response {bad}; nothing was stored",
                                    retryable=False)
                    continue
                self.queue.complete(run_id, claim.attempt, output.responses, output.curve,
                                    output.bond_breaks, output.engine_version)
                continue
            error = future.exception()
            simulation_failed = isinstance(error, SimulationError)
            message = f"{type(error).__name__}: {error}"
            self.queue.fail(run_id, claim.attempt, message, retryable=not simulation_failed)
            future.release()

    def _renew(self) -> None:
        now = time.time()
        interval_s = min(self.queue.lease_s / 3, 1.0)
        for run_id, item in list(self.in_flight.items()):
            if now - item.renewed_unix_s < interval_s:
                continue
            fraction = self.progress.pop((run_id, item.claim.attempt), None)
            beat = self.queue.heartbeat(run_id, item.claim.attempt, fraction)
            item.renewed_unix_s = now
            if not beat.held or beat.cancel_requested:
                Event(cancel_event_name(run_id, item.claim.attempt), client=self.client).set()
                item.future.cancel()
                del self.in_flight[run_id]
                if beat.held:
                    self.queue.fail(run_id, item.claim.attempt, "cancelled", retryable=False)
