"""Multi-stage workflows (calibration, discrepancy) and the driver that advances them.

A workflow is a set of stages; each stage queues designs like any other and, once their
runs are done, analyses them and names the next stage.  Its state lives in a campaign row
(``storage.campaigns``): ``settings["workflow"]`` names the workflow.  The
:class:`WorkflowDriver` only reads that state and applies guarded steps, so a restarted
service continues where it stopped and two service processes never create a stage twice.

:func:`run_locally` runs the same stages without a database, each run executed in a local
process pool and memoised: the benchmark of the discrepancy workflow and its tests at many
noise seeds use it, where the simulations are shared between many analyses.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Callable, Mapping
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from multiprocessing import get_context
from typing import Protocol

from doe.errors import DoeError
from service.runner.loop import BackgroundLoop
from service.runner.simulation import SimulationError, SimulationRequest, load_simulator
from storage import campaigns, studies
from storage.database import Database
from storage.queue import RunQueue
from storage.studies import DesignSpec

log = logging.getLogger(__name__)


@dataclass
class StageOutcome:
    """What finishing (part of) a stage yields."""

    outputs: dict = field(default_factory=dict)
    next_stage: str | None = None
    more_designs: list[DesignSpec] = field(default_factory=list)
    expected_wall_s: float | None = None


class Workflow(Protocol):
    """The stages of one kind of campaign."""

    name: str
    first_stage: str

    def start(self, stage: str, study: dict, settings: dict, campaign: dict
              ) -> list[DesignSpec]:
        """The designs that start ``stage``."""

    def finish(self, stage: str, study: dict, settings: dict, campaign: dict,
               runs_by_design: dict[int, list[dict]], designs: dict[int, dict]
               ) -> StageOutcome:
        """Analyse ``stage``'s finished runs (every one succeeded)."""


def workflow_of(workflows: Mapping[str, Workflow], settings: dict) -> Workflow:
    """The workflow a campaign's settings name (calibration when they name none)."""
    return workflows[settings.get("workflow", "calibration")]


def _reason(error: Exception) -> str:
    if isinstance(error, DoeError):
        return str(error)
    log.exception("workflow stage failed")
    return f"internal error {type(error).__name__}: {error}"


def _unfinished(runs_by_design: dict[int, list[dict]]) -> str | None:
    for runs in runs_by_design.values():
        for run in runs:
            if run["state"] != "succeeded":
                return f"run {run['id']} {run['state']}: {run['last_error']}"
    return None


class WorkflowDriver(BackgroundLoop):
    """Advances every running campaign; a thread of the service process.

    The driver holds no state of its own: each pass re-reads the campaigns and applies at
    most one guarded step to each.
    """

    def __init__(self, database: Database, queue: RunQueue,
                 workflows: Mapping[str, Workflow], poll_s: float = 0.5):
        self.db = database
        self.queue = queue
        self.workflows = dict(workflows)
        super().__init__("campaigns", poll_s)

    def step(self) -> None:
        """Advance every running campaign by at most one step."""
        for campaign_id in campaigns.running_campaign_ids(self.db):
            self.advance(campaign_id)

    def advance(self, campaign_id: int) -> None:
        """Start the current stage's designs, or finish the stage once they are done.

        Reading the database may fail transiently and is retried on the next pass; the
        stage logic itself is deterministic, so an error there fails the campaign with
        its reason instead of repeating forever.
        """
        campaign = campaigns.get_campaign(self.db, campaign_id)
        if campaign is None or campaign["state"] != "running":
            return
        study = studies.get_study(self.db, campaign["study_id"])
        settings, stage, version = campaign["settings"], campaign["stage"], campaign["version"]
        workflow = workflow_of(self.workflows, settings)

        def fail(reason: str) -> None:
            campaigns.advance(self.db, campaign_id, version, state="failed",
                              error=f"stage {stage}: {reason}")

        ids = campaign["designs"].get(stage, [])
        if not ids:
            try:
                specs = workflow.start(stage, study, settings, campaign)
            except Exception as err:
                return fail(_reason(err))
            campaigns.advance(self.db, campaign_id, version,
                              new_designs=[(stage, s) for s in specs])
            return
        designs = {d: studies.get_design(self.db, d) for d in ids}
        if any(d["finished_fraction"] < 1.0 for d in designs.values()):
            return
        runs_by_design = {d: studies.run_results(self.db, d) for d in ids}
        reason = _unfinished(runs_by_design)
        if reason:
            return fail(reason)
        try:
            outcome = workflow.finish(stage, study, settings, campaign, runs_by_design,
                                      designs)
        except Exception as err:
            return fail(_reason(err))
        done = outcome.next_stage is None and not outcome.more_designs
        campaigns.advance(self.db, campaign_id, version, outputs=outcome.outputs,
                          stage=outcome.next_stage or ("done" if done else None),
                          new_designs=[(stage, s) for s in outcome.more_designs],
                          state="succeeded" if done else None,
                          expected_wall_s=outcome.expected_wall_s)


def study_view(study: dict, parameters: dict) -> dict:
    """The study a design's runs simulate: its ``study_overrides`` applied section-wise."""
    view = dict(study)
    for section, values in (parameters.get("study_overrides") or {}).items():
        view[section] = {**(study.get(section) or {}), **values}
    return view


def _execute(simulator: str, request: SimulationRequest) -> tuple[str, dict]:
    try:
        output = load_simulator(simulator)(request, lambda fraction: None)
    except SimulationError as err:
        return "failed", {"last_error": str(err)}
    return "succeeded", {"responses": output.responses, "bond_breaks": output.bond_breaks,
                         "curve": {}}


class LocalRunner:
    """Runs simulations in a local process pool, memoised by study, actual values and seed.

    Use as a context manager; results stay in ``cache`` (pass one dict to share it
    between runners).
    """

    def __init__(self, simulator: str, workers: int = 2, cache: dict | None = None):
        self.simulator = simulator
        self.workers = max(1, workers)
        self.cache = {} if cache is None else cache
        self._pool: ProcessPoolExecutor | None = None

    def __enter__(self) -> LocalRunner:
        # spawned, not forked: a fork of a process whose numba kernels have started
        # OpenMP threads aborts in the child
        self._pool = ProcessPoolExecutor(self.workers, mp_context=get_context("spawn"))
        return self

    def __exit__(self, *exc) -> None:
        self._pool.shutdown(cancel_futures=True)

    def submit(self, study: dict, actual: dict, seed: int, coded: dict | None = None) -> str:
        """Start a run unless it is known; returns its key for :meth:`result`."""
        key = json.dumps([study, actual, seed], sort_keys=True, default=str)
        if key not in self.cache:
            request = SimulationRequest(0, 1, dict(coded or {}), dict(actual), int(seed), study)
            self.cache[key] = self._pool.submit(_execute, self.simulator, request)
        return key

    def result(self, key: str) -> tuple[str, dict]:
        """(state, fields) of a submitted run, waiting for it."""
        value = self.cache[key]
        if hasattr(value, "result"):
            value = self.cache[key] = value.result()
        return value


def run_locally(workflow: Workflow, study: dict, settings: dict, runner: LocalRunner,
                progress: Callable[[str], None] | None = None) -> dict:
    """Run a workflow to its end without a database; returns the final campaign dict.

    Every stage's runs go to ``runner`` (memoised), then the stage is finished exactly as
    the :class:`WorkflowDriver` would: with every design of the stage so far, those a
    finish added included.
    """
    campaign = {"id": 0, "study_id": study.get("id", 0), "state": "running",
                "stage": workflow.first_stage, "settings": settings, "designs": {},
                "outputs": {}, "error": None, "expected_wall_s": None,
                "created_unix_s": 0.0, "finished_unix_s": None}
    next_id = 1
    while campaign["state"] == "running":
        stage = campaign["stage"]
        if progress:
            progress(stage)
        try:
            specs = workflow.start(stage, study, settings, campaign)
        except Exception as err:
            return {**campaign, "state": "failed", "error": f"stage {stage}: {_reason(err)}"}
        designs, runs_by_design = {}, {}
        while specs:
            for spec in specs:
                design_id, next_id = next_id, next_id + 1
                designs[design_id] = {"id": design_id, "parameters": spec.parameters}
                view = study_view(study, spec.parameters or {})
                runs_by_design[design_id] = []
                for run in spec.runs:
                    runs_by_design[design_id].append({
                        "id": next_id, "design_id": design_id, "std_order": run.std_order,
                        "coded": run.coded, "actual": run.actual, "seed": run.seed,
                        "attempt": 1, "last_error": None, "responses": None,
                        "key": runner.submit(view, run.actual, run.seed, run.coded)})
                    next_id += 1
            for runs in runs_by_design.values():
                for record in runs:
                    if "state" not in record:
                        state, fields = runner.result(record["key"])
                        record.update({"state": state, **fields})
            campaign["designs"][stage] = list(designs)
            reason = _unfinished(runs_by_design)
            if reason:
                return {**campaign, "state": "failed", "error": f"stage {stage}: {reason}"}
            try:
                outcome = workflow.finish(stage, study, settings, campaign, runs_by_design,
                                          designs)
            except Exception as err:
                return {**campaign, "state": "failed", "error": f"stage {stage}: {_reason(err)}"}
            campaign["outputs"] = {**campaign["outputs"], **outcome.outputs}
            specs = [] if outcome.next_stage else outcome.more_designs
            if outcome.next_stage:
                campaign["stage"] = outcome.next_stage
            elif not specs:
                campaign["stage"], campaign["state"] = "done", "succeeded"
    return campaign
