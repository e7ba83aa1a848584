"""The durable run queue: claims, leases, heartbeats, completions, retries and the reaper.

The database is the only record.  Execution is at least once and results are
effectively once:

* a claim is one ``UPDATE … RETURNING`` that moves queued runs to ``running``,
  increments ``attempt`` and sets the lease (``FOR UPDATE SKIP LOCKED`` in the
  candidate query, which SQLite ignores and PostgreSQL honours);
* a completion is an ``UPDATE`` guarded by ``(id, attempt, state='running')``:
  it counts only while that attempt holds the run; a second completion, or one
  from an attempt the reaper already took back, changes nothing;
* the reaper requeues runs whose lease expired (with exponential backoff) and
  fails them once ``max_attempts`` is used up.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from sqlalchemy import select, update

from storage.corrections import next_result_version
from storage.database import Database
from storage.models import ResultRow, RunAttemptRow, RunRow
from storage.studies import state_counts


class _Refused(Exception):
    """Raised inside a write transaction to roll it back."""


@dataclass(frozen=True)
class Claim:
    """A run handed to a worker: what to simulate and which attempt this is."""

    run_id: int
    attempt: int
    design_id: int
    coded: dict
    actual: dict
    seed: int
    lease_expires_unix_s: float


@dataclass(frozen=True)
class Heartbeat:
    """Answer to a heartbeat: is the lease still held, and should the run stop?"""

    held: bool
    cancel_requested: bool


class RunQueue:
    """Queue operations on one database; ``clock`` is injectable for tests."""

    def __init__(self, database: Database, lease_s: float = 30.0,
                 backoff_base_s: float = 1.0, backoff_max_s: float = 60.0,
                 clock: Callable[[], float] = time.time):
        self.db = database
        self.lease_s = lease_s
        self.backoff_base_s = backoff_base_s
        self.backoff_max_s = backoff_max_s
        self.clock = clock

    def backoff_s(self, attempt: int) -> float:
        """Delay before attempt ``attempt + 1``: base·2^(attempt−1), capped."""
        return min(self.backoff_max_s, self.backoff_base_s * 2 ** max(0, attempt - 1))

    def claim(self, owner: str, limit: int = 1) -> list[Claim]:
        """Atomically take up to ``limit`` runnable runs for ``owner``."""
        now = self.clock()
        candidates = (select(RunRow.id)
                      .where(RunRow.state == "queued", RunRow.external.is_(False),
                             RunRow.cancel_requested.is_(False),
                             RunRow.not_before_unix_s <= now)
                      .order_by(RunRow.id).limit(limit)
                      .with_for_update(skip_locked=True))
        statement = (update(RunRow).where(RunRow.id.in_(candidates))
                     .values(state="running", attempt=RunRow.attempt + 1, lease_owner=owner,
                             lease_expires_unix_s=now + self.lease_s, heartbeat_unix_s=now,
                             started_unix_s=now, progress=0.0)
                     .returning(RunRow.id, RunRow.attempt, RunRow.design_id, RunRow.coded,
                                RunRow.actual, RunRow.seed))
        with self.db.write() as session:
            rows = session.execute(statement, execution_options={"synchronize_session": False})
            claims = [Claim(r.id, r.attempt, r.design_id, r.coded, r.actual, r.seed,
                            now + self.lease_s) for r in rows]
            session.add_all(RunAttemptRow(run_id=c.run_id, attempt=c.attempt, lease_owner=owner,
                                          started_unix_s=now) for c in claims)
        return sorted(claims, key=lambda c: c.run_id)

    def heartbeat(self, run_id: int, attempt: int, progress: float | None = None) -> Heartbeat:
        """Extend the lease of ``attempt``; tells whether it is still held or cancelled."""
        now = self.clock()
        values: dict[str, Any] = {"lease_expires_unix_s": now + self.lease_s,
                                  "heartbeat_unix_s": now}
        if progress is not None:
            values["progress"] = min(1.0, max(0.0, float(progress)))
        statement = (update(RunRow)
                     .where(RunRow.id == run_id, RunRow.attempt == attempt,
                            RunRow.state == "running")
                     .values(**values).returning(RunRow.cancel_requested))
        with self.db.write() as session:
            row = session.execute(statement,
                                  execution_options={"synchronize_session": False}).first()
        return Heartbeat(row is not None, bool(row.cancel_requested) if row else False)

    def complete(self, run_id: int, attempt: int, responses: dict, curve: dict | None = None,
                 bond_breaks: dict | None = None, engine_version: str = "",
                 source: str = "worker") -> bool:
        """Record the result of ``attempt``; False (and nothing written) if it lost the run."""
        now = self.clock()
        statement = (update(RunRow)
                     .where(RunRow.id == run_id, RunRow.attempt == attempt,
                            RunRow.state == "running", RunRow.cancel_requested.is_(False))
                     .values(state="succeeded", finished_unix_s=now, lease_owner=None,
                             lease_expires_unix_s=None, progress=1.0, last_error=None)
                     .returning(RunRow.id))
        with self.db.write() as session:
            if session.execute(statement, execution_options={"synchronize_session": False}
                               ).first() is None:
                self._cancel_if_requested(session, run_id, attempt, now)
                return False
            session.add(ResultRow(run_id=run_id, attempt=attempt, responses=responses,
                                  curve=curve or {}, bond_breaks=bond_breaks or {},
                                  engine_version=engine_version, source=source,
                                  created_unix_s=now))
            self._close_attempt(session, run_id, attempt, now, "succeeded", None)
        return True

    def record_external(self, run_id: int, responses: dict, curve: dict | None = None,
                        engine_version: str = "external") -> bool:
        """Store the result of an external run (simulated by the user); once only."""
        return not self.record_external_many([(run_id, responses, curve)], engine_version)

    def record_external_many(self, results: list[tuple[int, dict, dict | None]],
                             engine_version: str = "external",
                             dry_run: bool = False) -> list[int]:
        """Store results of several external runs in one transaction, all or nothing.

        Returns the ids of runs that could not take a result (not external, not
        queued, or already done); when any is refused, nothing is written. A
        ``dry_run`` makes the same writes and rolls them back: the refusals without
        the results.
        """
        now = self.clock()
        refused: list[int] = []
        try:
            self._record_external(results, engine_version, now, refused, dry_run)
        except _Refused:
            pass
        return refused

    def _record_external(self, results, engine_version: str, now: float,
                         refused: list[int], dry_run: bool) -> None:
        with self.db.write() as session:
            for run_id, responses, curve in results:
                statement = (update(RunRow)
                             .where(RunRow.id == run_id, RunRow.external.is_(True),
                                    RunRow.state == "queued")
                             .values(state="succeeded", attempt=RunRow.attempt + 1,
                                     progress=1.0, started_unix_s=now, finished_unix_s=now)
                             .returning(RunRow.attempt))
                row = session.execute(statement,
                                      execution_options={"synchronize_session": False}).first()
                if row is None:
                    refused.append(run_id)
                    continue
                session.add(ResultRow(run_id=run_id, attempt=row.attempt, responses=responses,
                                      curve=curve or {}, engine_version=engine_version,
                                      source="external", created_unix_s=now,
                                      version=next_result_version(session, run_id)))
            if refused or dry_run:
                raise _Refused

    def fail(self, run_id: int, attempt: int, error: str, retryable: bool) -> str | None:
        """End ``attempt`` with ``error``; requeue it if ``retryable`` and attempts remain.

        Returns the run's new state, or None when the attempt no longer held the run.
        """
        now = self.clock()
        with self.db.write() as session:
            run = session.execute(select(RunRow).where(
                RunRow.id == run_id, RunRow.attempt == attempt, RunRow.state == "running"
            ).with_for_update()).scalar_one_or_none()
            if run is None:
                return None
            self._end_attempt(run, now, error, retryable)
            self._close_attempt(session, run_id, attempt, now, "failed", error)
            return run.state

    def reap(self) -> list[int]:
        """Take back every run whose lease expired; returns their ids."""
        now = self.clock()
        with self.db.write() as session:
            expired = session.execute(select(RunRow).where(
                RunRow.state == "running", RunRow.lease_expires_unix_s < now
            ).with_for_update()).scalars().all()
            for run in expired:
                error = (f"lease of attempt {run.attempt} held by {run.lease_owner} expired "
                         "without a result")
                attempt = run.attempt
                self._end_attempt(run, now, error, retryable=True)
                self._close_attempt(session, run.id, attempt, now, "lease-expired", error)
            return [run.id for run in expired]

    def _end_attempt(self, run: RunRow, now: float, error: str, retryable: bool) -> None:
        run.lease_owner = None
        run.lease_expires_unix_s = None
        run.last_error = error
        if run.cancel_requested:
            run.state, run.finished_unix_s = "cancelled", now
        elif retryable and run.attempt < run.max_attempts:
            run.state = "queued"
            run.not_before_unix_s = now + self.backoff_s(run.attempt)
        else:
            run.state, run.finished_unix_s = "failed", now
            if retryable:
                run.last_error = f"{error}; gave up after {run.attempt} attempts"

    def _cancel_if_requested(self, session, run_id: int, attempt: int, now: float) -> None:
        run = session.execute(select(RunRow).where(
            RunRow.id == run_id, RunRow.attempt == attempt, RunRow.state == "running",
            RunRow.cancel_requested.is_(True)).with_for_update()).scalar_one_or_none()
        if run is not None:
            self._end_attempt(run, now, "cancelled while running", retryable=False)
            self._close_attempt(session, run_id, attempt, now, "cancelled", None)

    @staticmethod
    def _close_attempt(session, run_id: int, attempt: int, now: float, outcome: str,
                       error: str | None) -> None:
        session.execute(update(RunAttemptRow)
                        .where(RunAttemptRow.run_id == run_id, RunAttemptRow.attempt == attempt)
                        .values(finished_unix_s=now, outcome=outcome, error=error))

    def cancel_run(self, run_id: int) -> str | None:
        """Cancel a run: queued runs never execute; running ones are asked to stop."""
        now = self.clock()
        with self.db.write() as session:
            run = session.execute(select(RunRow).where(RunRow.id == run_id)
                                  .with_for_update()).scalar_one_or_none()
            if run is None:
                return None
            if run.state == "queued":
                run.state, run.finished_unix_s = "cancelled", now
            elif run.state == "running":
                run.cancel_requested = True
            return run.state

    def cancel_design(self, design_id: int) -> dict[str, int]:
        """Cancel every unfinished run of a design; returns the run counts by state."""
        now = self.clock()
        with self.db.write() as session:
            session.execute(update(RunRow).where(RunRow.design_id == design_id,
                                                 RunRow.state == "queued")
                            .values(state="cancelled", finished_unix_s=now))
            session.execute(update(RunRow).where(RunRow.design_id == design_id,
                                                 RunRow.state == "running")
                            .values(cancel_requested=True))
        return self.counts(design_id)

    def retry(self, run_id: int, extra_attempts: int = 1) -> bool:
        """Queue a failed or cancelled run again; its attempt history is kept."""
        with self.db.write() as session:
            run = session.execute(select(RunRow).where(
                RunRow.id == run_id, RunRow.state.in_(("failed", "cancelled"))
            ).with_for_update()).scalar_one_or_none()
            if run is None:
                return False
            run.state = "queued"
            run.cancel_requested = False
            run.max_attempts = run.attempt + extra_attempts
            run.not_before_unix_s = 0.0
            run.finished_unix_s = None
            return True

    def counts(self, design_id: int) -> dict[str, int]:
        """Number of runs of a design in each state."""
        with self.db.read() as session:
            return state_counts(session, design_id)
