"""The web app: server-rendered pages over the same storage the API serves.

Studies, designs with their run sheets (live status through the API's event stream,
download, upload with a preview of what will be stored), campaigns and their reports,
and the login form that keeps the API token as a session cookie
(:mod:`service.api.session`). Every asset is served by this process
(:mod:`service.api.assets`), so the pages work offline.
"""

from __future__ import annotations

import base64
import binascii
from collections.abc import Callable
from importlib import resources
from pathlib import Path
from typing import Annotated, Literal
from urllib.parse import quote, urlsplit

from fastapi import APIRouter, Depends, Form, HTTPException, Request, UploadFile
from fastapi.responses import HTMLResponse, RedirectResponse
from pydantic import BaseModel

from dem_core.failure import MODES as FAILURE_MODES
from doe.analysis import MODELS
from doe.errors import DataError, DoeError
from service.api.analyses import analyse_design, optimise_design
from service.api.augmentations import augment_design
from service.api.confirmations import confirmation_result, create_confirmation
from service.api.creation import create_design, create_study
from service.api.evaluations import evaluate_new_design
from service.api.forms import (
    AUGMENT_FIELDS,
    DESIGN_FIELDS,
    EVALUATION_FIELDS,
    NEW_FACTOR_ROWS,
    STUDY_SECTIONS,
    design_request,
    evaluation_request,
    factor_ranges,
    field_errors,
    form_fields,
    integer_field,
    message_of,
    number_field,
    problem_fields,
    study_errors,
    study_request,
    validated,
)
from service.api.problems import found, token_equals
from service.api.results import correct_run_result, withdraw_run_result
from service.api.runsheets import SEED_NOTE, actual_header, response_names, with_sheet_urls
from service.api.scatter import study_scatter
from service.api.schemas import (
    AugmentationIn,
    ConfirmationIn,
    DesignEvaluationIn,
    DesignIn,
    DesignOptimisationIn,
    ResultCorrectionIn,
    StudyIn,
)
from service.api.session import COOKIE, session_value, signed_in
from service.api.uploads import conflicts, plan_upload, store_upload
from service.reports.analysis_view import factor_legend, settings_rows, stored_view
from service.reports.evaluation_figures import fds_figure
from service.reports.templating import environment
from service.workflows import calibration, discrepancy
from service.workflows.calibration import campaign_status, failure_mode
from storage import campaigns, corrections, studies
from storage.database import Database
from storage.queue import RunQueue

TEMPLATES = environment(Path(str(resources.files("service.api") / "templates")))


def path_steps(design: dict, runs: list[dict]) -> dict[int, int]:
    """For a steepest-ascent design, each run's step on its path, numbered from 1 at the
    path's start: its point's place in standard order, offset by the design's
    ``path_indices`` where a campaign extended its path (empty for other designs)."""
    if design["kind"] != "steepest-ascent":
        return {}

    def point(run: dict) -> tuple:
        return tuple(sorted(run["coded"].items()))

    points = list(dict.fromkeys(point(r) for r in sorted(runs, key=lambda r: r["std_order"])))
    indices = (design["parameters"] or {}).get("path_indices") or range(len(points))
    step = {p: indices[i] + 1 for i, p in enumerate(points)}
    return {r["id"]: step[point(r)] for r in runs}


WORKFLOW_STAGES = {"calibration": calibration.STAGES, "discrepancy": discrepancy.STAGES}


def stage_kind(label: str) -> str:
    """A campaign stage's kind: its label without the number of a repeated stage
    (``calibration-2``, the discrepancy workflow's second candidate, is ``calibration``)."""
    head, _, number = label.rpartition("-")
    return head if head and number.isdigit() else label


def campaign_place(database: Database, design: dict) -> dict | None:
    """Where a campaign's design stands in it: the campaign, the design's stage and the
    one after it, the workflow's stages in order (from the campaign's first) and the
    campaign's state and current stage; None for a design made by hand."""
    for campaign in campaigns.list_campaigns(database, design["study_id"]):
        stage = next((label for label, ids in campaign["designs"].items()
                      if design["id"] in ids), None)
        if stage is not None:
            workflow = campaign["settings"].get("workflow", "calibration")
            stages = WORKFLOW_STAGES[workflow]
            first = min(stages.index(stage_kind(label)) for label in campaign["designs"])
            at = stages.index(stage_kind(stage))
            return {"campaign_id": campaign["id"], "workflow": workflow, "stage": stage,
                    "next_stage": stages[at + 1] if at + 1 < len(stages) else None,
                    "base_stage": stage_kind(stage), "stages": stages[first:],
                    "state": campaign["state"], "current_stage": campaign["stage"]}
    return None


def safe_next(target: str | None) -> str:
    """Where a login goes on to: a path of this site only (no scheme, host or ``//``)."""
    if not target or not target.startswith("/") or target.startswith("//") \
            or urlsplit(target).netloc or "\\" in target:
        return "/"
    return target


def pages_router(database: Database, queue: RunQueue, token: str | None) -> APIRouter:
    """The web app's routes; with ``token`` every page but the login form needs the
    session cookie (or the bearer header)."""
    router = APIRouter(include_in_schema=False)

    def render(name: str, request: Request, status_code: int = 200, **context) -> HTMLResponse:
        context = {"logged_in": bool(token), **context}
        return HTMLResponse(TEMPLATES.get_template(name).render(request=request, **context),
                            status_code=status_code)

    def require_login(request: Request) -> None:
        """Send a visitor without the session to the login form (303)."""
        if not token or signed_in(request, token):
            return
        wanted = request.url.path + (f"?{request.url.query}" if request.url.query else "")
        raise HTTPException(303, "log in first",
                            headers={"Location": f"/login?next={quote(wanted, safe='/')}"})

    def same_origin(request: Request) -> None:
        """Refuse a form posted from another site's page (the Origin browsers send)."""
        origin = request.headers.get("origin")
        if origin and urlsplit(origin).netloc != request.headers.get("host"):
            raise HTTPException(403, f"a form of this site must be posted from it, not from "
                                     f"{origin}")

    @router.get("/login")
    def login_form(request: Request, next: str | None = None):
        return render("login.html.j2", request, next=safe_next(next), error=None,
                      logged_in=False)

    @router.post("/login")
    def login(request: Request, token_field: str = Form("", alias="token"),
              next: str = Form("/")):
        same_origin(request)
        if token and not token_equals(token_field, token):
            return render("login.html.j2", request, status_code=401, next=safe_next(next),
                          error="this is not the service's API token", logged_in=False)
        reply = RedirectResponse(safe_next(next), status_code=303)
        if token:
            reply.set_cookie(COOKIE, session_value(token), httponly=True, samesite="strict",
                             path="/", secure=request.url.scheme == "https")
        return reply

    @router.post("/logout")
    def logout(request: Request):
        same_origin(request)
        reply = RedirectResponse("/login", status_code=303)
        reply.delete_cookie(COOKIE, path="/")
        return reply

    @router.get("/")
    def study_list(request: Request):
        require_login(request)
        items, total = studies.list_studies(database, 500, 0)
        rows = [{**s, "designs": len(studies.design_ids(database, s["id"]))} for s in items]
        return render("studies.html.j2", request, studies=rows, total=total,
                      campaigns=[campaign_status(database, c)
                                 for c in campaigns.list_campaigns(database)])

    @router.get("/studies/new")
    def new_study_form(request: Request):
        require_login(request)
        return render("study_new.html.j2", request, form={"simulator": "dem_core"}, errors={},
                      rows=NEW_FACTOR_ROWS)

    @router.post("/studies/new")
    async def new_study(request: Request):
        """Create a study from the form (the API's validation), then show it."""
        require_login(request)
        same_origin(request)
        form = {k: v for k, v in (await request.form()).items() if isinstance(v, str)}
        body, errors, rows = study_request(form)
        valid, errors = validated(StudyIn, body, errors, lambda e: study_errors(e, rows))
        if valid is not None and not errors:
            try:
                study = create_study(database, valid)
                return RedirectResponse(f"/studies/{study['id']}", status_code=303)
            except HTTPException as err:
                errors["name"] = message_of(err)
        return render("study_new.html.j2", request, status_code=422, form=form, errors=errors,
                      rows=max(NEW_FACTOR_ROWS, len(rows) + 2, max(rows, default=0) + 3))

    def made(model: type[BaseModel], body: dict, errors: dict[str, str],
             fields: tuple[str, ...], make: Callable[[BaseModel], dict],
             data_errors: Callable[[DataError], dict[str, str]]
             ) -> tuple[RedirectResponse | None, dict[str, str]]:
        """``body`` validated as ``model`` and made (``make``, a design), answered by a
        redirect to the design's page; else None and the errors by form field (a
        DataError's by ``data_errors``, another refusal's on the first field; a missing
        study or design stays a 404)."""
        valid, errors = validated(model, body, errors, lambda e: field_errors(e, fields))
        if valid is None or errors:
            return None, errors
        try:
            design = make(valid)
        except DataError as err:
            return None, data_errors(err)
        except (DoeError, HTTPException) as err:
            if isinstance(err, HTTPException) and err.status_code == 404:
                raise
            return None, {fields[0]: message_of(err)}
        return RedirectResponse(f"/designs/{design['id']}", status_code=303), {}

    def study_context(study_id: int) -> dict:
        study = found(studies.get_study(database, study_id), "study", study_id)
        return {"study": study,
                "designs": [studies.get_design(database, d)
                            for d in studies.design_ids(database, study_id)],
                "sections": {name: settings_rows(study[name]) for name in STUDY_SECTIONS},
                "legend": factor_legend(study, [f["name"] for f in study["factors"]]),
                "scatter": study_scatter(database, study_id)["items"],
                "campaigns": [campaign_status(database, c)
                              for c in campaigns.list_campaigns(database, study_id)]}

    @router.get("/studies/{study_id}")
    def study_page(request: Request, study_id: int):
        require_login(request)
        context = study_context(study_id)
        defaults = {"kind": "box-behnken", "center_points": "3", "n_steps": "5", "seed": "0",
                    "packings": "1",
                    "factors": [f["name"] for f in context["study"]["factors"]]}
        return render("study.html.j2", request, design_form=defaults, errors={},
                      evaluation=None, **context)

    @router.post("/studies/{study_id}/designs/evaluate")
    async def evaluate_form(request: Request, study_id: int):
        """The new-design form's design judged before it runs (the API's evaluation),
        shown on the study page with the form kept as it was; nothing is stored."""
        require_login(request)
        same_origin(request)
        form = await request.form()
        context = study_context(study_id)
        body, errors = evaluation_request(form, context["study"])
        fields = (*DESIGN_FIELDS, *EVALUATION_FIELDS)
        valid, errors = validated(DesignEvaluationIn, body, errors,
                                  lambda e: field_errors(e, fields))
        evaluation = None
        if valid is not None and not errors:
            try:
                evaluation = evaluate_new_design(database, study_id, valid)
                evaluation["figure"] = fds_figure(evaluation)
            except DataError as err:
                errors = problem_fields(err, fields)
            except DoeError as err:
                errors = {"kind": str(err)}
        shown = ({k: form.get(k, "") for k in fields} | {"factors": form.getlist("factors")})
        return render("study.html.j2", request, status_code=422 if errors else 200,
                      **context, design_form=shown, errors=errors, evaluation=evaluation)

    @router.post("/studies/{study_id}/designs")
    async def new_design(request: Request, study_id: int):
        """Create a design from the study page's form (the API's validation), then show
        it."""
        require_login(request)
        same_origin(request)
        form = await request.form()
        body, errors = design_request(form)
        done, errors = made(DesignIn, body, errors, DESIGN_FIELDS,
                            lambda valid: create_design(database, study_id, valid),
                            lambda err: problem_fields(err, DESIGN_FIELDS))
        if done:
            return done
        shown = ({k: form.get(k, "") for k in (*DESIGN_FIELDS, *EVALUATION_FIELDS)}
                 | {"factors": form.getlist("factors")})
        return render("study.html.j2", request, status_code=422, evaluation=None,
                      **study_context(study_id), design_form=shown, errors=errors)

    def design_context(design_id: int) -> dict:
        design = found(studies.get_design(database, design_id), "design", design_id)
        study = studies.get_study(database, design["study_id"])
        runs = studies.design_runs(database, design_id)
        legend = factor_legend(study, design["factors"],
                               (design["parameters"] or {}).get("levels"))
        expected = response_names(design, study, None)
        seen = [k for r in runs for k in (r["responses"] or {})]
        responses = list(dict.fromkeys([*expected, *seen]))
        return {"design": design, "study": study, "runs": runs, "legend": legend,
                "responses": responses, "steps": path_steps(design, runs),
                "place": campaign_place(database, design), "seed_note": SEED_NOTE,
                "confirmation": confirmation_view(design),
                "headers": {f["name"]: actual_header(f["name"], f["unit"]) for f in legend}}

    def confirmation_view(design: dict) -> dict | None:
        """A confirmation design's origin and, once a run has a result, its table."""
        source = (design["parameters"] or {}).get("confirmation")
        if source is None:
            return None
        try:
            table = confirmation_result(database, design["id"])
        except HTTPException as err:
            if err.status_code != 409:
                raise
            table = None
        return {**source, "table": table}

    @router.get("/designs/{design_id}")
    def design_page(request: Request, design_id: int, stored: int | None = None):
        require_login(request)
        context = design_context(design_id)
        fittable = analysable(context)
        target = (context["study"]["measured"] or {}).get(next(iter(fittable), ""))
        return render("design.html.j2", request, stored=stored, analysable=fittable,
                      errors={}, models=MODELS,
                      form={"response": "", "model": "",
                            "target": "" if target is None else f"{target:g}"}, **context)

    @router.post("/designs/{design_id}/upload")
    async def upload_preview(request: Request, design_id: int, sheet: UploadFile):
        """What the filled sheet would store, shown before anything is."""
        require_login(request)
        same_origin(request)
        body = await sheet.read()
        context = design_context(design_id)
        try:
            plan = plan_upload(database, design_id, body, None)
        except DataError as err:
            return render("upload.html.j2", request, status_code=422, plan=None,
                          problems=err.problems, sheet_name=sheet.filename, sheet_b64="",
                          **context)
        return render("upload.html.j2", request, plan=plan, problems=[],
                      conflicts=conflicts(plan) if plan.changed else "",
                      sheet_name=sheet.filename,
                      sheet_b64=base64.b64encode(body).decode(), **context)

    @router.post("/designs/{design_id}/upload/store")
    def upload_store(request: Request, design_id: int, sheet_b64: str = Form(...)):
        """Store the previewed sheet (all or nothing), then show the design."""
        require_login(request)
        same_origin(request)
        try:
            body = base64.b64decode(sheet_b64, validate=True)
        except binascii.Error:
            raise HTTPException(422, "sheet_b64: not base64; upload the sheet again") from None
        outcome = store_upload(database, queue, design_id, body, None)
        return RedirectResponse(f"/designs/{design_id}?stored={outcome['upload']['stored']}",
                                status_code=303)

    def analysable(context: dict) -> list[str]:
        """The responses every run with a result has: those a fit can use."""
        done = [r["responses"] for r in context["runs"] if r["responses"]]
        return [n for n in context["responses"] if done and all(n in d for d in done)]

    @router.post("/designs/{design_id}/analyse")
    def analyse_form(request: Request, design_id: int, response: str = Form(...),
                     model: str = Form(""), target: str = Form("")):
        """Fit a response (the API's analysis, stored), then show it."""
        require_login(request)
        same_origin(request)
        errors: dict[str, str] = {}
        target_value = number_field(target, "target", errors)
        if model and model not in MODELS:
            errors["model"] = f"one of {', '.join(MODELS)}"
        if not errors:
            try:
                output = analyse_design(database, design_id, response, model or None,
                                        target_value)
                return RedirectResponse(f"/analyses/{output['id']}", status_code=303)
            except (DoeError, HTTPException) as err:
                if isinstance(err, HTTPException) and err.status_code == 404:
                    raise
                errors["response"] = message_of(err)
        return design_page_refusing(request, design_id, errors, {
            "response": response, "model": model, "target": target})

    def design_page_refusing(request: Request, design_id: int, errors: dict[str, str],
                             form: dict) -> HTMLResponse:
        """The design page again, answering 422, with a form's errors by its fields."""
        context = design_context(design_id)
        return render("design.html.j2", request, status_code=422, stored=None,
                      analysable=analysable(context), errors=errors, form=form,
                      models=MODELS, **context)

    @router.post("/designs/{design_id}/augment")
    def augment_form(request: Request, design_id: int, augmentation: str = Form(...),
                     packings: str = Form("1"), center_points: str = Form("2"),
                     added_runs: str = Form("4")):
        """Augment the design (the API's augmentation), then show the new design."""
        require_login(request)
        same_origin(request)
        form = {"augmentation": augmentation, "packings": packings,
                "center_points": center_points, "added_runs": added_runs}
        numbers: dict[str, str] = {}
        fields = {"packings": "packings", "center_points": "center_points",
                  "added_runs": "runs"}  # the form's field: the body's
        body = {"kind": augmentation} | {
            key: value for name, key in fields.items()
            if (value := integer_field(form[name], name, numbers)) is not None}
        done, errors = made(AugmentationIn, body, numbers, AUGMENT_FIELDS,
                            lambda valid: augment_design(database, design_id, valid),
                            lambda err: {"augmentation": "; ".join(
                                p.message for p in err.problems)})
        by_field = {name: errors[key] for name, key in fields.items() if key in errors}
        return done or design_page_refusing(
            request, design_id, {**errors, **by_field}, form)

    @router.get("/analyses/{analysis_id}")
    def analysis_page(request: Request, analysis_id: int):
        require_login(request)
        return render("analysis.html.j2", request, errors={}, form={},
                      **analysis_context(analysis_id))

    def analysis_context(analysis_id: int) -> dict:
        analysis = found(studies.get_analysis(database, analysis_id), "analysis", analysis_id)
        context = design_context(analysis["design_id"])
        view = stored_view(analysis, context["design"], context["study"], context["runs"],
                           context["legend"])
        return {**context, "view": view, "analysis": analysis}

    @router.post("/designs/{design_id}/optimise")
    def optimise_form(request: Request, design_id: int,
                      fields: Annotated[dict[str, str], Depends(form_fields)],
                      analysis_id: int = Form(...),
                      response: str = Form(...), goal: str = Form(...),
                      target: str = Form(""), lower: str = Form(""), upper: str = Form(""),
                      importance: str = Form("3")):
        """Optimise one response's goal within the factor ranges given (the API's
        optimisation, stored), then show it."""
        require_login(request)
        same_origin(request)
        form = {"response": response, "goal": goal, "target": target, "lower": lower,
                "upper": upper, "importance": importance,
                **{k: v for k, v in fields.items() if k.startswith("range-")}}
        errors: dict[str, str] = {}
        values = {k: number_field(form[k], k, errors)
                  for k in ("target", "lower", "upper", "importance")}
        goal_body = {"response": response, "goal": goal,
                     **{k: v for k, v in values.items() if v is not None}}
        ranges = factor_ranges(form, errors)
        body, errors = validated(DesignOptimisationIn,
                                 {"goals": [goal_body], "factors": ranges}, errors,
                                 lambda e: field_errors(e, (*form, "factors")))
        if body is not None and not errors:
            try:
                output = optimise_design(database, design_id, body.model_dump())
                return RedirectResponse(f"/analyses/{output['id']}", status_code=303)
            except (DoeError, HTTPException) as err:
                if isinstance(err, HTTPException) and err.status_code == 404:
                    raise
                ranged = isinstance(err, DataError) and all(
                    (p.column or "").startswith("factors.") for p in err.problems)
                errors["factors" if ranged else "goal"] = message_of(err)
        return render("analysis.html.j2", request, status_code=422, errors=errors, form=form,
                      **analysis_context(analysis_id))

    def run_context(run_id: int) -> dict:
        run = found(studies.get_run(database, run_id), "run", run_id)
        design = studies.get_design(database, run["design_id"])
        return {"run": run, "design": design,
                "study": studies.get_study(database, design["study_id"]),
                "mode": failure_mode(run["result"]) if run["result"] else None,
                "history": corrections.result_history(database, run_id),
                "modes": list(FAILURE_MODES)}

    def run_form(context: dict) -> dict:
        """The correction form as the stored result fills it."""
        result = context["run"]["result"] or {"responses": {}}
        return {**{f"response-{k}": f"{v!r}" for k, v in result["responses"].items()},
                "failure_mode": context["mode"] or ""}

    @router.get("/runs/{run_id}")
    def run_page(request: Request, run_id: int,
                 changed: Literal["corrected", "withdrawn"] | None = None):
        """A run: its factors, its result with the earlier versions, and, for an external
        run with a result, the forms that correct or withdraw it."""
        require_login(request)
        context = run_context(run_id)
        return render("run.html.j2", request, errors={}, form=run_form(context), refused=None,
                      changed=changed, **context)

    @router.post("/runs/{run_id}/correct")
    def correct_form(request: Request, run_id: int,
                     form: Annotated[dict[str, str], Depends(form_fields)]):
        """Replace the run's result through the API's validation and code."""
        require_login(request)
        same_origin(request)
        context = run_context(run_id)
        errors: dict[str, str] = {}
        names = list((context["run"]["result"] or {"responses": {}})["responses"])
        responses = {n: number_field(form.get(f"response-{n}", ""), f"response-{n}", errors)
                     for n in names}
        body = {"responses": {n: v for n, v in responses.items() if v is not None},
                "failure_mode": form.get("failure_mode") or None,
                "changed_by": form.get("changed_by", "").strip(),
                "reason": form.get("reason", "").strip() or None}
        fields = ("changed_by", "failure_mode", "reason", *(f"response-{n}" for n in names))
        valid, errors = validated(ResultCorrectionIn, body, errors,
                                  lambda e: field_errors(e, fields))
        refused = None
        if valid is not None and not errors:
            try:
                correct_run_result(database, run_id, valid)
                return RedirectResponse(f"/runs/{run_id}?changed=corrected", status_code=303)
            except HTTPException as err:
                if err.status_code != 409:
                    raise
                refused = message_of(err)
        return render("run.html.j2", request, status_code=409 if refused else 422,
                      errors=errors, form=form, refused=refused, changed=None, **context)

    @router.post("/runs/{run_id}/withdraw")
    def withdraw_form(request: Request, run_id: int,
                      changed_by: str = Form("", alias="withdraw-changed_by"),
                      reason: str = Form("", alias="withdraw-reason")):
        """Withdraw the run's result through the API's code; the run waits for a new one."""
        require_login(request)
        same_origin(request)
        context = run_context(run_id)
        form = {**run_form(context), "withdraw-changed_by": changed_by,
                "withdraw-reason": reason}
        if not changed_by.strip():
            return render("run.html.j2", request, status_code=422, refused=None, changed=None,
                          errors={"withdraw-changed_by": "who withdraws the result: required"},
                          form=form, **context)
        try:
            withdraw_run_result(database, run_id, changed_by.strip(), reason.strip() or None)
        except HTTPException as err:
            if err.status_code != 409:
                raise
            return render("run.html.j2", request, status_code=409, errors={}, form=form,
                          refused=message_of(err), changed=None, **context)
        return RedirectResponse(f"/runs/{run_id}?changed=withdrawn", status_code=303)

    @router.post("/analyses/{analysis_id}/confirm")
    def confirm_form(request: Request, analysis_id: int, solution: str = Form("1"),
                     runs: str = Form("3")):
        """Confirmation runs at an optimisation's solution (the API's), then their design."""
        require_login(request)
        same_origin(request)
        form = {"solution": solution, "runs": runs}
        body, errors = validated(ConfirmationIn, {"solution": solution, "runs": runs}, {},
                                 lambda e: field_errors(e, ("solution", "runs")))
        if body is not None:
            try:
                design = create_confirmation(database, analysis_id, body)
                return RedirectResponse(f"/designs/{design['id']}", status_code=303)
            except DataError as err:
                errors = {"solution": str(err)}
        return render("analysis.html.j2", request, status_code=422, errors=errors, form=form,
                      **analysis_context(analysis_id))

    @router.get("/campaigns/{campaign_id}")
    def campaign_page(request: Request, campaign_id: int):
        require_login(request)
        campaign = with_sheet_urls(campaign_status(database, found(
            campaigns.get_campaign(database, campaign_id), "campaign", campaign_id)))
        study = studies.get_study(database, campaign["study_id"])
        return render("campaign.html.j2", request, campaign=campaign, study=study)

    return router

