"""The FastAPI application: studies, designs, runs, analyses.

Every write goes through ``storage``; the dispatcher (started with the app)
executes queued runs on the Dask pool.  Errors are ``application/problem+json``
bodies that name the offending field.
"""

from __future__ import annotations

import asyncio
import json
import time
from contextlib import asynccontextmanager
from dataclasses import dataclass
from typing import Annotated

import pandas as pd
from fastapi import Depends, FastAPI, HTTPException, Path, Query, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import HTMLResponse, StreamingResponse
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from pydantic import ValidationError
from sqlalchemy.exc import OperationalError
from starlette.exceptions import HTTPException as StarletteHTTPException

from doe.analysis import analyze_table
from doe.coding import Factor
from doe.dataset import numeric_table, split_columns
from doe.errors import DataError, DoeError, Problem
from service.api import API_PREFIX
from service.api.analyses import analyse_design, optimise_design
from service.api.assets import mount_assets, swagger_page
from service.api.augmentations import augment_design
from service.api.confirmations import confirmation_result, create_confirmation
from service.api.creation import create_design, create_study
from service.api.downloads import csv_download, csv_text_download, file_download
from service.api.evaluations import evaluate_new_design
from service.api.pages import pages_router
from service.api.problems import (
    RETRY_AFTER_S,
    BodyLimit,
    JsonOnly,
    found,
    known_query_parameters,
    problem,
    unavailable_reason,
)
from service.api.results import correct_run_result, withdraw_run_result
from service.api.runsheets import (
    RESULTS_BODY,
    SEED_NOTE,
    XLSX_MEDIA_TYPE,
    response_names,
    sheet_rows,
    with_sheet_urls,
    xlsx_bytes,
)
from service.api.scatter import study_scatter
from service.api.schemas import (
    AnalysisIn,
    AugmentationIn,
    CampaignIn,
    ConfirmationIn,
    DesignEvaluationIn,
    DesignIn,
    DesignOptimisationIn,
    DiscrepancyIn,
    ResultCorrectionIn,
    ResultIn,
    StudyIn,
    ValidationIn,
)
from service.api.session import signed_in
from service.api.uploads import store_upload
from service.reports.design_report import design_report, latest_analyses
from service.reports.render import campaign_report, csv_table, html_report
from service.workflows.calibration import (
    Calibration,
    campaign_settings,
    campaign_status,
    failure_mode,
    first_stage,
    simulated_externally,
    with_failure_mode,
)
from service.workflows.discrepancy import Discrepancy, discrepancy_settings
from service.workflows.driver import WorkflowDriver
from storage import campaigns, corrections, studies
from storage.database import Database
from storage.migrate import upgrade
from storage.queue import RunQueue

Id = Annotated[int, Path(ge=1, le=2**63 - 1, description="a positive 64-bit id")]
BEARER = HTTPBearer(auto_error=False,
                    description="the service's API token (env BONDCAL_API_TOKEN)")
Credentials = Annotated[HTTPAuthorizationCredentials | None, Depends(BEARER)]

@dataclass(frozen=True)
class Settings:
    """How the service runs; ``bondcal serve`` fills it from flags and environment."""

    database_url: str
    simulator: str
    workers: int | None = None
    scheduler: str | None = None
    api_token: str | None = None
    max_body_bytes: int = 16 * 1024 * 1024
    lease_s: float = 30.0


def refuse_external_discrepancy(study: dict) -> None:
    """A discrepancy analysis simulates its candidate effects with dem_core, so an
    external study's is refused."""
    if simulated_externally(study):
        raise DataError([Problem(None, "simulator", f"study {study['id']} is external: a "
                                 "discrepancy analysis simulates its candidate effects "
                                 "with dem_core, which an external study's model is not")])


def create_app(settings: Settings, start_workers: bool = True) -> FastAPI:
    """The application; ``start_workers=False`` serves the API without executing runs."""
    database = Database(settings.database_url)
    upgrade(database)
    queue = RunQueue(database, lease_s=settings.lease_s)

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        client = dispatcher = driver = None
        if start_workers:
            from service.runner.dispatcher import Dispatcher
            from service.runner.executor import local_client, remote_client

            client = (remote_client(settings.scheduler) if settings.scheduler
                      else local_client(settings.workers))
            dispatcher = Dispatcher(queue, client, settings.simulator,
                                    study_of=lambda d: studies.study_of_design(database, d))
            dispatcher.start()
            workflows = {"calibration": Calibration(sum(client.nthreads().values())),
                         "discrepancy": Discrepancy()}
            driver = WorkflowDriver(database, queue, workflows)
            driver.start()
        app.state.ready = True
        yield
        if driver is not None:
            driver.stop()
        if dispatcher is not None:
            dispatcher.stop()
        if client is not None:
            cluster = getattr(client, "cluster", None)
            client.close()
            if cluster is not None and not settings.scheduler:
                cluster.close()
        database.dispose()

    def authorised(request: Request, _credentials: Credentials) -> None:
        """The bearer token, or the web app's session cookie (service/api/session.py);
        ``_credentials`` declares the bearer scheme in OpenAPI."""
        if settings.api_token and not signed_in(request, settings.api_token):
            raise HTTPException(401, "a valid bearer token is required",
                                headers={"WWW-Authenticate": 'Bearer realm="bondcal"'})

    app = FastAPI(title="bondcal", version="0.1.0", lifespan=lifespan, docs_url=None,
                  redoc_url=None, openapi_url=None)
    app.state.ready = False
    api = API_PREFIX
    # every API operation: the token first, then no query parameter it does not declare
    guard = [Depends(authorised), Depends(known_query_parameters)]

    app.add_middleware(BodyLimit, max_bytes=settings.max_body_bytes)
    # the results upload reads CSV itself; the web pages read their forms
    app.add_middleware(JsonOnly, raw_body_paths=(r"/designs/\d+/results$", r"^/(?!api/)"))
    mount_assets(app)
    app.include_router(pages_router(database, queue, settings.api_token))

    @app.get("/openapi.json", dependencies=guard, include_in_schema=False)
    def openapi_spec():
        return app.openapi()

    @app.get("/docs", dependencies=guard, include_in_schema=False)
    def swagger():
        return swagger_page()

    @app.exception_handler(RequestValidationError)
    async def invalid(_request, error: RequestValidationError):
        errors = [{"field": ".".join(str(p) for p in e["loc"][1:]) or str(e["loc"][0]),
                   "message": e["msg"]} for e in error.errors()]
        detail = "; ".join(f"{e['field']}: {e['message']}" for e in errors)
        return problem(422, "Unprocessable Content", detail, errors)

    @app.exception_handler(DataError)
    async def bad_data(_request, error: DataError):
        errors = [{"field": p.column, "run": p.run, "message": p.message}
                  for p in error.problems]
        return problem(422, "Unprocessable Content", str(error), errors)

    @app.exception_handler(DoeError)
    async def bad_design(_request, error: DoeError):
        return problem(422, "Unprocessable Content", str(error))

    @app.exception_handler(StarletteHTTPException)
    async def http_error(_request, error: StarletteHTTPException):
        return problem(error.status_code, str(error.detail).split(";")[0], str(error.detail),
                       headers=getattr(error, "headers", None))

    @app.exception_handler(OperationalError)
    async def database_unavailable(_request, error: OperationalError):
        """A busy, locked or read-only database: nothing was written (the transaction
        rolled back); the client may retry."""
        return problem(503, "Service Unavailable", f"the database cannot take the request "
                       f"now ({unavailable_reason(error)}); nothing was written, retry later",
                       headers={"Retry-After": str(RETRY_AFTER_S)})

    def campaign_view(campaign: dict) -> dict:
        return with_sheet_urls(campaign_status(database, campaign))

    @app.get("/health")
    def health():
        if not app.state.ready:
            raise HTTPException(503, "starting")
        return {"status": "ok"}

    @app.post(f"{api}/studies", status_code=201, dependencies=guard)
    def new_study(body: StudyIn):
        return create_study(database, body)

    @app.get(f"{api}/studies", dependencies=guard)
    def list_studies(limit: int = Query(50, ge=1, le=500),
                     offset: int = Query(0, ge=0, le=2**62)):
        items, total = studies.list_studies(database, limit, offset)
        return {"items": items, "total": total, "limit": limit, "offset": offset}

    @app.get(f"{api}/studies/{{study_id}}", dependencies=guard)
    def get_study(study_id: Id):
        return found(studies.get_study(database, study_id), "study", study_id)

    @app.post(f"{api}/studies/{{study_id}}/designs", status_code=201, dependencies=guard)
    def new_design(study_id: Id, body: DesignIn):
        return create_design(database, study_id, body)

    @app.post(f"{api}/designs/{{design_id}}/augmentation", status_code=201,
              dependencies=guard)
    def augmentation(design_id: Id, body: AugmentationIn):
        """A new design: this one's runs with results held fixed (copied), and new runs
        beside them (more packings, a fold-over, or axial points)."""
        return augment_design(database, design_id, body)

    @app.get(f"{api}/studies/{{study_id}}/scatter", dependencies=guard)
    def scatter(study_id: Id):
        """The scatter between packings measured from the study's runs (pilots, designs
        on several packings, campaigns' replicated packings), per response and
        resolution, with 95 % intervals."""
        return study_scatter(database, study_id)

    @app.post(f"{api}/studies/{{study_id}}/designs/evaluation", dependencies=guard)
    def evaluate_design(study_id: Id, body: DesignEvaluationIn):
        """The design the request would create, judged before it runs: degrees of
        freedom, VIF, leverage, the terms' correlation, power and the FDS curve; nothing
        is stored."""
        return evaluate_new_design(database, study_id, body)

    @app.get(f"{api}/studies/{{study_id}}/designs", dependencies=guard)
    def list_designs(study_id: Id):
        found(studies.get_study(database, study_id), "study", study_id)
        return {"items": [studies.get_design(database, d)
                          for d in studies.design_ids(database, study_id)]}

    @app.get(f"{api}/designs/{{design_id}}", dependencies=guard)
    def get_design(design_id: Id):
        return found(studies.get_design(database, design_id), "design", design_id)

    @app.get(f"{api}/designs/{{design_id}}/events", dependencies=guard)
    async def design_events(design_id: Id, request: Request,
                            interval_s: float = Query(0.5, ge=0.05, le=30),
                            max_s: float = Query(600.0, gt=0, le=3600)):
        """Server-sent status events until the design finishes (or ``max_s`` passes)."""
        found(studies.get_design(database, design_id), "design", design_id)

        last = request.headers.get("last-event-id", "")
        first_id = int(last) + 1 if last.isdigit() and len(last) < 18 else 1

        async def stream():
            deadline = time.monotonic() + max_s
            event_id = first_id
            while True:
                design = await asyncio.to_thread(_status_with_progress, design_id)
                yield f"id: {event_id}\nevent: status\ndata: {json.dumps(design)}\n\n"
                event_id += 1
                if design["finished_fraction"] >= 1.0 or time.monotonic() > deadline \
                        or await request.is_disconnected():
                    return
                await asyncio.sleep(interval_s)

        return StreamingResponse(stream(), media_type="text/event-stream")

    def _status_with_progress(design_id: int) -> dict:
        design = studies.get_design(database, design_id)
        runs = studies.design_runs(database, design_id)
        finished = ("succeeded", "failed", "cancelled")
        design["progress"] = sum(1.0 if r["state"] in finished else r["progress"]
                                 for r in runs) / max(1, len(runs))
        return design

    @app.get(f"{api}/designs/{{design_id}}/runs", dependencies=guard)
    def design_runs(design_id: Id, format: str = Query("json", pattern="^(json|csv|xlsx)$"),
                    responses: str | None = Query(None, max_length=2000)):
        """The runs; as a run sheet (``csv`` or ``xlsx``) with a column for each expected
        response (the design's, else the study's measured ones, plus ``responses``)."""
        design = found(studies.get_design(database, design_id), "design", design_id)
        runs = studies.design_runs(database, design_id)
        if format == "json":
            return {"items": runs}
        study = studies.get_study(database, design["study_id"])
        modes = {r["id"]: failure_mode(r) for r in studies.run_results(database, design_id)
                 } if design["external"] else None
        rows = sheet_rows(design, study, runs, response_names(design, study, responses), modes)
        name = f"design-{design_id}-runs"
        if format == "csv":
            return csv_download(rows, f"{name}.csv")
        return file_download(xlsx_bytes(rows, name, {"seed": SEED_NOTE}), XLSX_MEDIA_TYPE,
                             f"{name}.xlsx")

    @app.post(f"{api}/designs/{{design_id}}/cancel", dependencies=guard)
    def cancel_design(design_id: Id):
        found(studies.get_design(database, design_id), "design", design_id)
        return {"counts": queue.cancel_design(design_id)}

    @app.get(f"{api}/runs/{{run_id}}", dependencies=guard)
    def get_run(run_id: Id):
        return found(studies.get_run(database, run_id), "run", run_id)

    @app.post(f"{api}/runs/{{run_id}}/result", dependencies=guard)
    def post_result(run_id: Id, body: ResultIn):
        run = found(studies.get_run(database, run_id), "run", run_id)
        if not run["external"] or run["state"] != "queued":
            raise HTTPException(409, f"run {run_id} is {run['state']}"
                                     + ("" if run["external"] else " and not external")
                                     + "; it takes no posted result")
        if not queue.record_external(run_id, body.responses,
                                     with_failure_mode(body.curve, body.failure_mode),
                                     body.engine_version):
            raise HTTPException(409, f"run {run_id} took another result first; this one was "
                                     "not stored")
        return studies.get_run(database, run_id)

    @app.put(f"{api}/runs/{{run_id}}/result", dependencies=guard)
    def replace_result(run_id: Id, body: ResultCorrectionIn):
        """Replace an external run's result; the old version is kept in its history."""
        return correct_run_result(database, run_id, body)

    @app.delete(f"{api}/runs/{{run_id}}/result", dependencies=guard)
    def withdraw_result(run_id: Id,
                        changed_by: str = Query(..., min_length=1, max_length=200),
                        reason: str | None = Query(None, max_length=2000)):
        """Withdraw an external run's result (kept in its history); the run is queued for
        a new one."""
        return withdraw_run_result(database, run_id, changed_by, reason)

    @app.get(f"{api}/runs/{{run_id}}/result/history", dependencies=guard)
    def result_history(run_id: Id):
        """The replaced and withdrawn versions of a run's result, oldest first."""
        found(studies.get_run(database, run_id), "run", run_id)
        return {"items": corrections.result_history(database, run_id)}

    @app.post(f"{api}/designs/{{design_id}}/results", dependencies=guard,
              openapi_extra={"requestBody": RESULTS_BODY})
    async def upload_results(design_id: Id, request: Request,
                             responses: str | None = Query(None, max_length=2000),
                             dry_run: bool = Query(False)):
        """The run sheet with responses filled in: CSV (comma, semicolon or tab) or .xlsx,
        as the raw body or a multipart file. All or nothing; with ``dry_run`` the same
        checks and answer, but nothing is stored."""
        kind = request.headers.get("content-type", "").split(";")[0].strip().lower()
        if kind == "multipart/form-data":
            try:
                form = await request.form()
            except Exception as err:  # the multipart parser's errors have no common base
                raise DataError([Problem(None, "file", f"the multipart body cannot be "
                                                       f"read: {err}")]) from err
            files = [v for _, v in form.multi_items() if hasattr(v, "read")]
            if len(files) != 1:
                raise DataError([Problem(None, "file", f"a multipart upload holds one file "
                                                       f"part, not {len(files)}")])
            body = await files[0].read()
        else:
            body = await request.body()
        return await asyncio.to_thread(store_upload, database, queue, design_id, body,
                                       responses, dry_run)

    @app.post(f"{api}/runs/{{run_id}}/cancel", dependencies=guard)
    def cancel_run(run_id: Id):
        found(studies.get_run(database, run_id), "run", run_id)
        state = queue.cancel_run(run_id)
        if state in ("succeeded", "failed"):
            raise HTTPException(409, f"run {run_id} has {state}; a finished run cannot be "
                                     "cancelled")
        return studies.get_run(database, run_id)

    @app.post(f"{api}/runs/{{run_id}}/retry", dependencies=guard)
    def retry_run(run_id: Id):
        run = found(studies.get_run(database, run_id), "run", run_id)
        if not queue.retry(run_id):
            raise HTTPException(409, f"run {run_id} is {run['state']}; only failed or "
                                     "cancelled runs can be retried")
        return studies.get_run(database, run_id)

    @app.post(f"{api}/analyses", dependencies=guard)
    def stateless_analysis(body: AnalysisIn):
        raw = pd.DataFrame(body.rows, dtype=object)
        factors = split_columns(list(raw.columns), body.response, body.factors)
        table = numeric_table(raw, [*factors, body.response])
        levels = ([Factor(f.name, f.low, f.high, scale=f.scale) for f in body.levels]
                  if body.levels else None)
        return analyze_table(table, body.response, factors, body.design, body.model, levels,
                             target=body.target, alpha=body.alpha)

    @app.post(f"{api}/designs/{{design_id}}/analysis", dependencies=guard)
    def analyse(design_id: Id, response: str = Query(...), model: str | None = Query(None),
                target: float | None = Query(None, allow_inf_nan=False)):
        return analyse_design(database, design_id, response, model, target)

    @app.post(f"{api}/designs/{{design_id}}/optimisation", dependencies=guard)
    def optimise(design_id: Id, body: DesignOptimisationIn):
        """Settings that meet the goals (overall desirability), ranked, in coded and actual
        units; stored as an analysis with the result versions it used."""
        return optimise_design(database, design_id, body.model_dump())

    @app.post(f"{api}/analyses/{{analysis_id}}/confirmations", status_code=201,
              dependencies=guard)
    def new_confirmation(analysis_id: Id, body: ConfirmationIn):
        """Confirmation runs of a fitted surface: ``runs`` runs at the ``coded`` point, each
        on a new packing, as a design of their own (simulated, or waiting for the user's
        results as the analysed design did)."""
        return create_confirmation(database, analysis_id, body)

    @app.get(f"{api}/designs/{{design_id}}/confirmation", dependencies=guard)
    def confirmation(design_id: Id):
        """A confirmation design's table (Design-Expert's): the predicted mean, the 95 %
        prediction interval for the mean of its runs with results, their mean, and whether
        it lies inside."""
        return confirmation_result(database, design_id)

    @app.get(f"{api}/analyses/{{analysis_id}}", dependencies=guard)
    def get_analysis(analysis_id: Id):
        """A stored analysis with the inputs and result versions it used; ``stale`` when a
        result it used has been replaced or withdrawn since (``changed_runs``) or a run has
        a result it did not have then (``added_runs``); null for an analysis stored before
        analyses kept their result versions."""
        analysis = found(studies.get_analysis(database, analysis_id), "analysis", analysis_id)
        used = analysis["inputs"].get("result_versions")
        if used is None:  # stored before analyses kept their result versions
            return {**analysis, "stale": None, "changed_runs": None, "added_runs": None}
        current = {str(r["id"]): r["result_version"]
                   for r in studies.design_runs(database, analysis["design_id"])}
        changed = sorted(int(i) for i, version in used.items() if current.get(i) != version)
        added = sorted(int(i) for i, version in current.items()
                       if version is not None and i not in used)
        return {**analysis, "stale": bool(changed or added), "changed_runs": changed,
                "added_runs": added}

    @app.post(f"{api}/studies/{{study_id}}/campaigns", status_code=201, dependencies=guard)
    def create_campaign(study_id: Id, body: CampaignIn):
        """Start a calibration campaign; the service advances it stage by stage."""
        study = found(studies.get_study(database, study_id), "study", study_id)
        if body.validation is None:
            try:
                body.validation = [ValidationIn.model_validate(v) for v in
                                   (study["measured"] or {}).get("validation", [])]
            except ValidationError as err:
                raise HTTPException(422, f"study {study_id} measured.validation: "
                                         f"{err.errors()[0]['msg']}") from None
        settings = campaign_settings(body.model_dump(), study)
        campaign_id = campaigns.create_campaign(database, study_id, settings,
                                                first_stage(study))
        return campaign_view(campaigns.get_campaign(database, campaign_id))

    @app.post(f"{api}/studies/{{study_id}}/discrepancies", status_code=201,
              dependencies=guard)
    def create_discrepancy(study_id: Id, body: DiscrepancyIn):
        """Start a discrepancy analysis of a calibrated model against more measurements."""
        study = found(studies.get_study(database, study_id), "study", study_id)
        refuse_external_discrepancy(study)
        parameters = dict(body.model.parameters)
        if body.model.campaign_id is not None:
            source = found(campaigns.get_campaign(database, body.model.campaign_id),
                           "campaign", body.model.campaign_id)
            optimum = source["outputs"].get("optimum")
            if source["study_id"] != study_id or optimum is None:
                raise HTTPException(422, f"model.campaign_id: campaign "
                                         f"{body.model.campaign_id} has no calibrated "
                                         f"optimum of study {study_id}")
            parameters = {**optimum["parameters"], **parameters}
        settings = discrepancy_settings(body.model_dump(), study, parameters)
        campaign_id = campaigns.create_campaign(database, study_id, settings, "signatures")
        return campaign_view(campaigns.get_campaign(database, campaign_id))

    @app.get(f"{api}/campaigns", dependencies=guard)
    def list_campaigns(study_id: int | None = Query(None, ge=1, le=2**63 - 1)):
        return {"items": [campaign_view(c)
                          for c in campaigns.list_campaigns(database, study_id)]}

    @app.get(f"{api}/campaigns/{{campaign_id}}", dependencies=guard)
    def get_campaign(campaign_id: Id):
        campaign = found(campaigns.get_campaign(database, campaign_id), "campaign",
                         campaign_id)
        return campaign_view(campaign)

    @app.post(f"{api}/campaigns/{{campaign_id}}/cancel", dependencies=guard)
    def cancel_campaign(campaign_id: Id):
        campaign = found(campaigns.get_campaign(database, campaign_id), "campaign",
                         campaign_id)
        while campaign["state"] == "running":
            if campaigns.advance(database, campaign_id, campaign["version"],
                                 state="cancelled") is not None:
                for ids in campaign["designs"].values():
                    for design_id in ids:
                        queue.cancel_design(design_id)
                break
            campaign = campaigns.get_campaign(database, campaign_id)
        return campaign_view(campaigns.get_campaign(database, campaign_id))

    @app.get(f"{api}/designs/{{design_id}}/report", dependencies=guard,
             response_class=HTMLResponse)
    def design_report_page(design_id: Id):
        """The design's report as one self-contained HTML page: its factors, runs, the
        latest analysis of each response and the latest optimisation."""
        found(studies.get_design(database, design_id), "design", design_id)
        return HTMLResponse(design_report(database, design_id,
                                          latest_analyses(database, design_id)))

    @app.get(f"{api}/analyses/{{analysis_id}}/report", dependencies=guard,
             response_class=HTMLResponse)
    def analysis_report(analysis_id: Id):
        """The report of one stored analysis or optimisation, with its design's factors
        and runs, as one self-contained HTML page."""
        analysis = found(studies.get_analysis(database, analysis_id), "analysis", analysis_id)
        return HTMLResponse(design_report(database, analysis["design_id"], [analysis_id]))

    @app.get(f"{api}/campaigns/{{campaign_id}}/report", dependencies=guard)
    def report(campaign_id: Id, format: str = Query("json", pattern="^(json|html|csv)$"),
               table: str | None = Query(None, max_length=100)):
        """The campaign report: JSON, self-contained HTML, or one of its tables as CSV."""
        found(campaigns.get_campaign(database, campaign_id), "campaign", campaign_id)
        content = campaign_report(database, campaign_id)
        with_sheet_urls(content["campaign"])
        if format == "json":
            return content
        if format == "html":
            return HTMLResponse(html_report(content))
        if table not in content["tables"]:
            raise HTTPException(422, f"table: give one of {sorted(content['tables'])}")
        return csv_text_download(csv_table(content["tables"][table]),
                                 f"campaign-{campaign_id}-{table}.csv")

    return app
