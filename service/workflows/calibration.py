"""Calibration campaigns: the seed paper's workflow as a resumable state machine.

Stages, each a set of designs queued like any other and analysed by doe/:

1. ``timing``: one run at the centre; its wall time gives the campaign's expected
   wall time before the real work starts;
2. ``screening``: a Plackett–Burman design over every candidate factor (dummy
   columns pooled into error); the factors significant by the chosen rule (at most
   ``max_factors``, largest |t| first) go on;
3. ``ascent``: the seed paper's equal-step path (Table 6), or the first-order
   model's gradient path, over the significant factors, toward the target (up if the
   target lies above the screening mean);
   it stops where the relative error of Eq. (5) turns upward, and is extended
   beyond the screening range while the best step is its last one;
4. ``box-behnken``: the best step is the centre and its neighbours the ±1 levels;
   second-order fit with Type III ANOVA, then desirability optimisation to the
   target (the most robust solution first);
5. ``verification``: the optimum re-run on the calibration's packings and on new
   ones, and each validation test the study measured, with relative errors, and the
   verdict (:func:`verdict`): verified, consistent but too imprecise, or not verified.
   When the surface is at another resolution, a correction round comes first
   (:func:`correct_optimum`).

Every design point is run once per calibration packing (the same ``specimens``
packings at every point, common random numbers; a stage may use the first few only).
Screening and ascent work on the points' means over the packings; the Box–Behnken
surface is fitted on the single runs with the packing as a block, so that its lack of
fit is tested against the packing-level error and its prediction interval, for a new
specimen, includes the between-packing variance. A simulation is deterministic for a
given packing, so the design has one centre point. With ``box_behnken.blocks`` the
design is split into orthogonal blocks instead, each run on one packing (the seed's
four factors in three blocks of nine: 27 runs instead of 25 per packing), which still
gives the between-packing variance but no lack-of-fit test (no point is run twice).

Each stage may run at its own resolution (``fidelity``): screening and path coarse,
the verification at the resolution being calibrated, the surface at either. The timing
stage then runs the centre at each resolution; a stage at another resolution than the
verification's aims at the target times the ratio of the two centre responses
(:func:`stage_target`), and the Box–Behnken stage reports how the factors' ranking and
the centre's response carried over from the screening (:func:`resolution_transfer`).
That ratio moves across the space (and one packing's scatter enters it), so the
verification first measures it where the surface's optimum lies and solves the surface
again through it.

Failure semantics: a run that did not fail within its travel (response ``failed`` = 0)
has a censored peak. Every stage lists its censored runs; the ascent stops if its best
step has any, the Box–Behnken stage if any of its runs has (naming them), and the
verification counts the packings that failed in flexure, as intended.

The state lives in the database (``storage.campaigns``); the driver only reads it
and applies guarded steps, so a restarted service continues where it stopped and
two service processes never create a stage twice.
"""

from __future__ import annotations

import logging
import time
from collections import defaultdict

import numpy as np
import pandas as pd
from scipy import stats

from doe.analysis import analyze_table, jsonable, optimize_table, records
from doe.coding import Factor
from doe.designs import box_behnken, box_behnken_blocks, plackett_burman
from doe.errors import DoeError
from doe.steepest import best_step, relative_error_percent
from service.workflows.design_factory import (
    make_runs,
    packing_seeds,
    region_factor,
    study_factor,
)
from service.workflows.driver import StageOutcome
from storage import studies
from storage.database import Database
from storage.models import FINISHED_STATES
from storage.studies import DesignSpec

log = logging.getLogger(__name__)
STAGES = ("timing", "screening", "ascent", "box-behnken", "verification")
CENTER_POINTS = 1


class CampaignError(DoeError):
    """The campaign cannot go on (a stage's result leaves no sensible next step)."""


def specimen_seeds(settings: dict) -> list[int]:
    """The calibration packings' seeds, drawn from the campaign seed."""
    return packing_seeds(settings["seed"], settings["specimens"])


def new_specimen_seeds(settings: dict, count: int) -> list[int]:
    """Seeds of packings that the calibration never saw (a separate seed stream)."""
    child = np.random.SeedSequence(settings["seed"]).spawn(1)[0]
    return [int(s) for s in child.generate_state(count)] if count else []


def simulated_externally(study: dict) -> bool:
    """Whether the study's runs are the user's to simulate (run sheets and uploads)."""
    return study.get("simulator") == "external"


def first_stage(study: dict) -> str:
    """Where a campaign on ``study`` starts: the timing run, or, when the user simulates
    (whose wall time the service cannot measure), the screening."""
    return "screening" if simulated_externally(study) else STAGES[0]


def campaign_settings(body: dict, study: dict) -> dict:
    """Validated, complete settings of a new campaign on ``study`` (JSON-ready).

    Raises CampaignError naming the field when the study cannot support them.
    """
    if simulated_externally(study):
        named = [f"{key}.fidelity" for key in STAGE_KEYS.values()
                 if (body.get(key) or {}).get("fidelity")]
        if named:
            raise CampaignError(f"{', '.join(named)}: study {study['id']} is simulated "
                                f"externally, at the resolution of the user's own model; "
                                f"the stages' resolutions are dem_core's")
    names = [f["name"] for f in study["factors"]]
    factors = body.get("factors") or names
    unknown = [n for n in [*factors, *body["ascent"]["hold"]] if n not in names]
    if unknown:
        raise CampaignError(f"factors: {', '.join(unknown)} are not factors of study "
                            f"{study['id']}")
    target = body.get("target")
    if target is None:
        target = (study.get("measured") or {}).get(body["response"])
    if not isinstance(target, int | float) or target == 0:
        raise CampaignError(f"target: give a non-zero target, or a measured value for "
                            f"{body['response']!r} in the study")
    validation = body.get("validation") or []
    if len(factors) < 2:
        raise CampaignError("factors: a screening needs at least 2 factors")
    return jsonable({**body, "factors": list(factors), "target": float(target),
                     "validation": validation})


def _held(study: dict, settings: dict, moving: list[str]) -> dict[str, float]:
    hold = settings["ascent"]["hold"]
    return {f["name"]: float(hold.get(f["name"], study_factor(f).midpoint))
            for f in study["factors"] if f["name"] not in moving}


def _levels(study: dict) -> dict[str, Factor]:
    return {f["name"]: study_factor(f) for f in study["factors"]}


STAGE_KEYS = {"screening": "screening", "ascent": "ascent", "box-behnken": "box_behnken",
              "verification": "verification"}


def stage_fidelity(study: dict, settings: dict, stage: str) -> str | None:
    """The specimen resolution of ``stage``'s runs: the stage's own ``fidelity``, else the
    study's (None when neither names one: the simulator's default)."""
    own = (settings.get(STAGE_KEYS[stage]) or {}).get("fidelity")
    return own or (study.get("specimen") or {}).get("fidelity")


def stage_seeds(settings: dict, stage: str) -> list[int]:
    """The calibration packings ``stage`` runs every point on: the first ``specimens``
    of them (the verification re-runs the Box–Behnken stage's)."""
    key = "box_behnken" if stage == "verification" else STAGE_KEYS[stage]
    own = settings.get(key) or {}
    count = (own.get("blocks") or own.get("specimens")
             or settings["specimens"])
    return specimen_seeds(settings)[:count]


def _design(kind: str, stage: str, chosen: list[Factor], coded, held: dict, study: dict,
            settings: dict, parameters: dict, seeds: list[int] | None = None,
            point_seeds: list[int] | None = None) -> DesignSpec:
    """A stage's design at the stage's resolution: every point on the stage's packings
    (or on ``seeds``), or each point on its own packing (``point_seeds``). Its parameters
    keep the ``levels`` its coded values refer to (the Box–Behnken stage's are narrower
    than the study's)."""
    seeds = stage_seeds(settings, stage) if seeds is None else seeds
    runs = make_runs(chosen, coded, held, settings["seed"], True,
                     None if point_seeds else seeds, point_seeds)
    fidelity = stage_fidelity(study, settings, stage)
    overrides = dict(parameters.pop("study_overrides", {}))
    if (settings.get(STAGE_KEYS[stage]) or {}).get("fidelity"):
        overrides["specimen"] = {"fidelity": fidelity}
    extra = {"study_overrides": overrides} if overrides else {}
    levels = [{"name": f.name, "low": f.low, "high": f.high, "scale": f.scale} for f in chosen]
    return DesignSpec(kind, [f.name for f in chosen], np.asarray(coded, float).tolist(), runs,
                      {"levels": levels, "responses": [settings["response"], FAILED],
                       **parameters,
                       **extra, "held": held, "specimen_seeds": seeds, "fidelity": fidelity,
                       "campaign": True},
                      external=simulated_externally(study), max_attempts=settings["max_attempts"])


FAILED = "failed"


def reported_failure(run: dict) -> bool | None:
    """Whether the run's simulator reported its specimen failed (its ``failed`` response,
    which a campaign's run sheets ask for: 1 if it broke, 0 if it reached its travel
    unbroken); None when it reported nothing either way."""
    responses = run.get("responses") or {}
    return None if FAILED not in responses else float(responses[FAILED]) != 0.0


def failed(run: dict) -> bool:
    """Whether a run's peak is a failure force. A run whose simulator said nothing either
    way counts as failed: its peak is taken as the failure force it was reported as."""
    return reported_failure(run) is not False


def stage_table(study: dict, settings: dict) -> list[dict]:
    """Each design stage's resolution and packings (the report's table)."""
    return [{"stage": stage, "fidelity": stage_fidelity(study, settings, stage),
             "packings": len(stage_seeds(settings, stage))
             + (settings["verification"]["extra_specimens"] if stage == "verification" else 0)}
            for stage in STAGE_KEYS]


def censored_runs(runs: list[dict], response: str) -> list[dict]:
    """The runs that did not fail within travel: their peaks are lower bounds (censored)."""
    return [{"run_id": r["id"], "seed": r["seed"], "coded": r["coded"],
             "actual": r["actual"], response: r["responses"].get(response)}
            for r in sorted(runs, key=lambda r: r["std_order"]) if not failed(r)]


def _refuse_censored(stage: str, censored: list[dict], response: str) -> None:
    """Stop the campaign naming the points whose runs did not fail."""
    if censored:
        points = "; ".join(
            f"run {c['run_id']} (packing {c['seed']}) at "
            + ", ".join(f"{k} = {v:.4g}" for k, v in c["actual"].items())
            for c in censored[:5])
        more = f" and {len(censored) - 5} more" if len(censored) > 5 else ""
        raise CampaignError(
            f"{stage}: {len(censored)} run(s) did not fail within the travel, so their "
            f"{response} is a lower bound, not a failure force: {points}{more}. Move the "
            f"study's ranges (weaker or stiffer bonds) or extend rig.max_displacement_m")


def point_means(runs: list[dict], response: str) -> pd.DataFrame:
    """Mean response per design point (runs sharing their coded values), in first-run order.

    Columns: the coded factors, their actual values (``<name>_actual``), the response,
    its standard deviation over the packings, the number of runs and of censored runs.
    """
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for run in sorted(runs, key=lambda r: r["std_order"]):
        groups[tuple(sorted(run["coded"].items()))].append(run)
    rows = []
    for key, members in groups.items():
        values = np.array([m["responses"][response] for m in members], float)
        row = dict(key)
        row |= {f"{k}_actual": members[0]["actual"][k] for k, _ in key}
        row |= {response: float(values.mean()),
                f"{response}_sd": float(values.std(ddof=1)) if len(values) > 1 else None,
                "n_runs": len(values),
                "n_censored": sum(not failed(m) for m in members)}
        rows.append(row)
    return pd.DataFrame(rows)


PACKING = "packing"


def packing_table(runs: list[dict], names: list[str], response: str) -> pd.DataFrame:
    """One row per run: the coded factors, the response and the packing (its seed), the
    block of a fit with common random numbers."""
    ordered = sorted(runs, key=lambda r: (r["std_order"], r["seed"]))
    return pd.DataFrame([{**{n: float(r["coded"][n]) for n in names},
                          response: float(r["responses"][response]), PACKING: str(r["seed"])}
                         for r in ordered])


def stage_runs(study: dict, settings: dict, screening_runs: int) -> dict[str, int]:
    """Runs each stage will queue (without path extensions; the verification's with its
    correction round)."""
    factors = min(settings["screening"]["max_factors"], len(settings["factors"]))
    bbd_packings = len(stage_seeds(settings, "box-behnken"))
    if settings["box_behnken"].get("blocks"):
        bbd_runs = box_behnken_blocks(factors, settings["box_behnken"]["blocks"]).n_runs
    else:
        bbd_runs = len(box_behnken(max(3, factors), CENTER_POINTS).matrix()) * bbd_packings
    return {"screening": screening_runs * len(stage_seeds(settings, "screening")),
            "ascent": settings["ascent"]["n_steps"] * len(stage_seeds(settings, "ascent")),
            "box-behnken": bbd_runs,
            "verification": bbd_packings * (1 + len(settings["validation"]))
            + settings["verification"]["extra_specimens"]
            + (bbd_packings if corrects_resolution(study, settings) else 0)}


def campaign_fidelities(study: dict, settings: dict) -> list[str | None]:
    """The distinct resolutions the campaign's stages use, in stage order."""
    return list(dict.fromkeys(stage_fidelity(study, settings, s) for s in STAGE_KEYS))


# ---- stages: each has the designs that start it and the analysis that finishes it ----

def start_timing(study: dict, settings: dict) -> list[DesignSpec]:
    """One run at the centre of every factor, on the first calibration packing, at each
    resolution the campaign uses."""
    levels = _levels(study)
    chosen = [levels[n] for n in settings["factors"]]
    held = _held(study, settings, settings["factors"])
    first = specimen_seeds(settings)[:1]
    designs = []
    for fidelity in campaign_fidelities(study, settings):
        stage = next(s for s in STAGE_KEYS if stage_fidelity(study, settings, s) == fidelity)
        designs.append(_design("user", stage, chosen, np.zeros((1, len(chosen))), held,
                               study, settings, {"role": "timing"}, seeds=first))
    return designs


def finish_timing(study: dict, settings: dict, runs_by_design: dict[int, list[dict]],
                  campaign: dict, designs: dict[int, dict], parallel_runs: int) -> StageOutcome:
    """The expected wall time: Σ over stages of the timing run's time at the stage's
    resolution × the stage's runs ÷ parallel runs, plus one more warm-up when other workers
    (each with its own kernel cache) will pay theirs, side by side, on their first runs."""
    per_fidelity, warmup_s = {}, 0.0
    for design_id, runs in runs_by_design.items():
        run = runs[0]
        warmup = float((run["curve"].get("diagnostics") or {}).get("warmup_s") or 0.0)
        warmup_s = max(warmup_s, warmup)
        per_fidelity[str(designs[design_id]["parameters"]["fidelity"])] = {
            "run_wall_s": float(run["finished_unix_s"] - run["started_unix_s"]) - warmup,
            **pilot_rig(run),
            "centre_response": float(run["responses"][settings["response"]]),
            "centre_failed": failed(run)}
    design = plackett_burman(settings["factors"], settings["screening"]["n_runs"])
    counts = stage_runs(study, settings, design.n_runs)
    work_s = sum(count * per_fidelity[str(stage_fidelity(study, settings, stage))]["run_wall_s"]
                 for stage, count in counts.items())
    others_warm_up_s = warmup_s if parallel_runs > 1 else 0.0
    expected = (work_s / max(1, parallel_runs) + others_warm_up_s
                + (time.time() - campaign["created_unix_s"]))
    return StageOutcome({"timing": {"by_fidelity": per_fidelity, "warmup_s": warmup_s,
                                    "runs_expected": counts, "parallel_runs": parallel_runs,
                                    "expected_wall_s": expected,
                                    "note": "from one run at the centre at each resolution, "
                                            "less its one-off kernel warm-up (added once for "
                                            "the other workers); path extensions add to it"}},
                        "screening", expected_wall_s=expected)


def stage_target(study: dict, settings: dict, campaign: dict, stage: str) -> float:
    """The target in ``stage``'s resolution: the campaign's target × F_stage/F_verified,
    the ratio of the timing runs' responses at the centre at the stage's resolution and at
    the verification's (the resolution being calibrated): a multiplicative correction
    between resolutions. The target itself when both are one resolution, or when either
    centre run did not fail (a censored peak says nothing about failure forces)."""
    by_fidelity = ((campaign.get("outputs") or {}).get("timing") or {}).get("by_fidelity") or {}
    here = str(stage_fidelity(study, settings, stage))
    there = str(stage_fidelity(study, settings, "verification"))
    own, verified = by_fidelity.get(here), by_fidelity.get(there)
    if here == there or own is None or verified is None or not (
            own["centre_failed"] and verified["centre_failed"]):
        return settings["target"]
    return settings["target"] * own["centre_response"] / verified["centre_response"]


def pilot_rig(run: dict) -> dict:
    """The first speed and T₁ for the campaign's automatic run control: the speed the
    timing run's simulator suggests for the next run like it, which that run reaches by a
    ramp over the timing run's T₁ (``first_speed_m_s`` and ``first_period_s``; None for
    each when the run suggests none)."""
    control = ((run.get("curve") or {}).get("diagnostics") or {}).get("quasi_static") or {}
    speed, period = control.get("suggested_speed_m_s"), control.get("lowest_period_s")
    if not (speed and period and failed(run)):
        return {"first_speed_m_s": None, "first_period_s": None}
    return {"first_speed_m_s": float(speed), "first_period_s": float(period)}


def _with_pilot_rig(designs: list[DesignSpec], campaign: dict) -> list[DesignSpec]:
    """Give the designs without rig overrides the first speed and T₁ of the timing run at
    their resolution."""
    timing = (campaign.get("outputs") or {}).get("timing") or {}
    for design in designs:
        pilot = (timing.get("by_fidelity") or {}).get(str(design.parameters["fidelity"]), {})
        overrides = design.parameters.setdefault("study_overrides", {})
        if pilot.get("first_speed_m_s") and "rig" not in overrides:
            overrides["rig"] = {name: pilot[name] for name in ("first_speed_m_s",
                                                               "first_period_s")
                                if pilot.get(name)}
    return designs


def start_screening(study: dict, settings: dict) -> list[DesignSpec]:
    """The Plackett–Burman design over the campaign's factors (study ranges)."""
    levels = _levels(study)
    design = plackett_burman(settings["factors"], settings["screening"]["n_runs"])
    chosen = [levels[n] for n in settings["factors"]]
    return [_design("plackett-burman", "screening", chosen, design.matrix(),
                    _held(study, settings, settings["factors"]), study, settings,
                    {"n_runs": design.n_runs, "dummies": list(design.dummies)})]


def finish_screening(study: dict, settings: dict, runs: list[dict], campaign: dict
                     ) -> StageOutcome:
    """Effects, ANOVA and the significant factors; the direction toward the target."""
    response, names = settings["response"], settings["factors"]
    design = plackett_burman(names, settings["screening"]["n_runs"])
    means = point_means(runs, response)
    coded = design.coded.reset_index(drop=True)
    by_point = {tuple(round(float(coded.loc[i, n]), 9) for n in names): i
                for i in range(len(coded))}
    table = coded.copy()
    table[response] = np.nan
    for _, row in means.iterrows():
        table.loc[by_point[tuple(round(float(row[n]), 9) for n in names)], response] = \
            row[response]
    rule = settings["screening"]["rule"]
    analysis = analyze_table(table, response, names, "plackett-burman",
                             levels=[_levels(study)[n] for n in names],
                             alpha=settings["screening"]["alpha"],
                             dummies=list(design.dummies))
    significant = analysis["significant"][rule]
    effects = {e["term"]: e for e in analysis["effects"]}
    by_size = sorted(names, key=lambda n: -abs(effects[n].get("t_value") or
                                               effects[n]["effect"]))
    ranked = [n for n in by_size if n in significant]
    limits = settings["screening"]
    chosen = ranked[:limits["max_factors"]]
    notes = []
    if len(ranked) > len(chosen):
        notes.append(f"{len(ranked)} factors are significant; the {len(chosen)} with the "
                     f"largest |t| go on: {', '.join(chosen)}")
    if len(chosen) < limits["min_factors"]:
        topped = [n for n in by_size if n not in chosen][:limits["min_factors"] - len(chosen)]
        notes.append(f"{len(ranked)} factor(s) significant by the {rule} rule; the next "
                     f"largest |t| ({', '.join(topped)}) go on too, to reach "
                     f"min_factors = {limits['min_factors']}")
        chosen += topped
    mean = float(table[response].mean())
    aim = stage_target(study, settings, campaign, "screening")
    upward = aim > mean
    censored = censored_runs(runs, response)
    if censored:
        notes.append(f"{len(censored)} of {len(runs)} runs did not fail within travel: their "
                     f"{response} is censored (a lower bound) and enters the screening's "
                     f"effects as such, which can only understate an effect that raises it")
    return StageOutcome({"screening": {
        "analysis": analysis, "table": records(table), "rule": rule, "significant": ranked,
        "chosen": chosen, "mean_response": mean, "censored": censored, "aim": aim,
        "direction": "ascent" if upward else "descent", "notes": notes}}, "ascent")


def path_line(campaign: dict, settings: dict) -> tuple[dict[str, float], dict[str, float]]:
    """Origin and step of the path in coded units: step i lies at origin + i·step.

    ``equal-step`` (seed Table 6): every factor moves from one end of its range to the
    other in ``n_steps`` equal steps, upward where its effect pushes toward the target.
    ``first-order`` (rsm::steepest): from the centre along the effects' gradient, in
    steps of ``step_coded`` (Euclidean, coded units).
    """
    screening = campaign["outputs"]["screening"]
    effects = {e["term"]: e["effect"] for e in screening["analysis"]["effects"]}
    up = 1.0 if screening["direction"] == "ascent" else -1.0
    chosen = screening["chosen"]
    ascent = settings["ascent"]
    if ascent["method"] == "first-order":
        gradient = np.array([effects[n] for n in chosen]) * up
        unit = gradient / np.linalg.norm(gradient)
        return (dict.fromkeys(chosen, 0.0),
                {n: float(u * ascent["step_coded"]) for n, u in zip(chosen, unit, strict=True)})
    delta = 2.0 / (ascent["n_steps"] - 1)
    signs = {n: float(np.sign(effects[n]) * up) for n in chosen}
    return {n: -signs[n] for n in chosen}, {n: signs[n] * delta for n in chosen}


def _path_design(study: dict, settings: dict, campaign: dict, indices: list[int]
                 ) -> DesignSpec:
    """Steps ``indices`` of the path (see :func:`path_line`)."""
    origin, step = path_line(campaign, settings)
    levels = _levels(study)
    chosen = [levels[n] for n in origin]
    coded = np.array([[origin[f.name] + i * step[f.name] for f in chosen] for i in indices])
    actual = np.array([[float(f.to_actual(c)) for f, c in zip(chosen, row, strict=True)]
                       for row in coded])
    if np.any(~np.isfinite(actual)) or np.any(actual <= 0):
        raise CampaignError("ascent: the path would take a bond parameter to zero or below")
    return _design("steepest-ascent", "ascent", chosen, coded,
                   _held(study, settings, list(origin)), study, settings,
                   {"path_indices": indices, "origin_coded": origin, "step_coded": step,
                    "method": settings["ascent"]["method"]})


def start_ascent(study: dict, settings: dict, campaign: dict) -> list[DesignSpec]:
    """The first ``n_steps`` steps of the path."""
    return [_path_design(study, settings, campaign,
                         list(range(settings["ascent"]["n_steps"])))]


def _path_table(settings: dict, campaign: dict, runs: list[dict]) -> pd.DataFrame:
    response = settings["response"]
    chosen = campaign["outputs"]["screening"]["chosen"]
    origin, step = path_line(campaign, settings)
    means = point_means(runs, response)
    first = max(chosen, key=lambda n: abs(step[n]))
    means["step_index"] = np.rint((means[first] - origin[first]) / step[first]).astype(int)
    table = means.sort_values("step_index").reset_index(drop=True)
    out = table[["step_index"]].copy()
    for name in chosen:
        out[name] = table[f"{name}_actual"]
    out[response] = table[response]
    return out


def finish_ascent(study: dict, settings: dict, runs: list[dict], campaign: dict
                  ) -> StageOutcome:
    """Stop where the relative error turns upward, or extend the path past its end."""
    response = settings["response"]
    target = stage_target(study, settings, campaign, "ascent")
    chosen = campaign["outputs"]["screening"]["chosen"]
    table = _path_table(settings, campaign, runs)
    levels = _levels(study)
    outcome = best_step(table, chosen, response, target,
                        {n: levels[n].scale for n in chosen})
    indices = table["step_index"].tolist()
    at_end = outcome.best_step in (1, len(table))
    extensions = len(campaign["designs"].get("ascent", [])) - 1
    step_table = outcome.table
    if at_end and extensions < settings["ascent"]["max_extensions"]:
        count = settings["ascent"]["extension_steps"]
        if outcome.best_step == len(table):
            more = list(range(indices[-1] + 1, indices[-1] + 1 + count))
        else:
            more = list(range(indices[0] - count, indices[0]))
        try:
            design = _path_design(study, settings, campaign, more)
        except CampaignError as err:
            log.info("campaign %s: path not extended: %s", campaign["id"], err)
        else:
            return StageOutcome({"ascent": {"steps": records(step_table), "extended": True}},
                                more_designs=[design])
    best_index = int(indices[outcome.best_step - 1])
    censored = censored_runs(runs, response)
    origin, step = path_line(campaign, settings)
    first = max(chosen, key=lambda n: abs(step[n]))
    at_best = [c for c in censored
               if round((c["coded"][first] - origin[first]) / step[first]) == best_index]
    _refuse_censored(f"ascent (best step {outcome.best_step})", at_best, response)
    notes = list(outcome.notes)
    if censored:
        notes.append(f"{len(censored)} run(s) on the path did not fail within travel "
                     f"(censored); none at the best step")
    next_levels = []
    for factor in outcome.next_levels:
        if factor.scale == "linear" and factor.low <= 0:
            centre, half = factor.midpoint, factor.midpoint / 2
            notes.append(f"{factor.name}: the extrapolated level {factor.low:g} is not "
                         f"positive; the Box–Behnken levels are {centre:g} ± {half:g}")
            factor = Factor(factor.name, centre - half, centre + half)
        next_levels.append(factor)
    if at_end:
        notes.append("the best step is still at an end of the path after "
                     f"{extensions} extension(s): the Box–Behnken region is centred there")
    return StageOutcome({"ascent": {
        "steps": records(step_table), "best_step": outcome.best_step,
        "best_step_index": best_index, "censored": censored,
        "next_levels": [{"name": f.name, "low": f.low, "center": f.midpoint,
                         "high": f.high, "scale": f.scale} for f in next_levels],
        "extensions": extensions, "aim": target, "notes": notes}}, "box-behnken")


def _bbd_levels(campaign: dict) -> list[Factor]:
    return [region_factor(f) for f in campaign["outputs"]["ascent"]["next_levels"]]


def start_box_behnken(study: dict, settings: dict, campaign: dict) -> list[DesignSpec]:
    """The Box–Behnken design around the best step of the path."""
    levels = _bbd_levels(campaign)
    names = [f.name for f in levels]
    if len(names) < 3:
        raise CampaignError(f"box-behnken: {len(names)} factor(s) went on from the "
                            "screening; a Box–Behnken design needs at least 3 (raise "
                            "screening.max_factors or use a looser screening.rule)")
    levels_out = campaign["outputs"]["ascent"]["next_levels"]
    held = _held(study, settings, names)
    n_blocks = settings["box_behnken"].get("blocks")
    if not n_blocks:
        return [_design("box-behnken", "box-behnken", levels,
                        box_behnken(names, CENTER_POINTS).matrix(), held, study, settings,
                        {"levels": levels_out, "center_points": CENTER_POINTS})]
    try:
        design = box_behnken_blocks(names, n_blocks)
    except DoeError as err:
        raise CampaignError(f"box_behnken.blocks: {err}") from err
    seeds = stage_seeds(settings, "box-behnken")
    return [_design("box-behnken", "box-behnken", levels, design.matrix(), held, study,
                    settings, {"levels": levels_out, "center_points": n_blocks,
                               "blocks": n_blocks},
                    point_seeds=[seeds[b - 1] for b in design.coded["block"]])]


def solve_surface(settings: dict, table: pd.DataFrame, levels: list[Factor], target: float,
                  near: dict[str, float] | None = None) -> dict:
    """The Box–Behnken fit on ``table`` (one row per run, the packing as a block when
    there are several) and its desirability optimum toward ``target``: the ranked
    solutions, the chosen one first, with the notes of a target not reached; with
    ``near`` (coded), the one solution nearest it."""
    response, names = settings["response"], [f.name for f in levels]
    blocks = PACKING if table[PACKING].nunique() > 1 else None
    model = settings["box_behnken"]["model"]
    tolerance = settings["optimisation"]["tolerance_percent"] / 100.0
    lower, upper = sorted((target * (1 - tolerance), target * (1 + tolerance)))
    solved = optimize_table(table, response, names, "target", target, "box-behnken", model,
                            levels, lower=min(lower, float(table[response].min())),
                            upper=max(upper, float(table[response].max())),
                            n_starts=settings["optimisation"]["n_starts"],
                            seed=settings["seed"], units="coded", blocks=blocks, near=near)
    best = solved["solutions"][0]
    notes = list(solved["notes"])
    if best["desirability"] < 1 - 1e-6:
        notes.append(f"the target is not reached inside the Box–Behnken region: the best "
                     f"prediction is {best['predicted']:.4g}")
    return {**solved, "notes": notes}


def _optimum(study: dict, settings: dict, solved: dict, aim: float, notes: list[str]) -> dict:
    """The campaign's optimum output: the first solution in actual units with the held
    factors, its prediction interval and the aim it was solved for."""
    best = solved["solutions"][0]
    held = _held(study, settings, list(best["coded"]))
    return {"solutions": solved["solutions"], "parameters": {**best["actual"], **held},
            "coded": best["coded"], "predicted": best["predicted"],
            "prediction_interval": best["prediction_interval"],
            "prediction_interval_for": solved.get("prediction_interval_for"),
            "limits": solved["limits"], "aim": aim, "notes": [*solved["notes"], *notes]}


def finish_box_behnken(study: dict, settings: dict, runs: list[dict], campaign: dict
                       ) -> StageOutcome:
    """Second-order fit, ANOVA, and the ranked settings that hit the target."""
    response = settings["response"]
    target = stage_target(study, settings, campaign, "box-behnken")
    levels = _bbd_levels(campaign)
    names = [f.name for f in levels]
    _refuse_censored("box-behnken", censored_runs(runs, response), response)
    means = point_means(runs, response)
    table = packing_table(runs, names, response)
    blocks = PACKING if table[PACKING].nunique() > 1 else None
    model = settings["box_behnken"]["model"]
    analysis = analyze_table(table, response, names, "box-behnken", model, levels,
                             units="coded", blocks=blocks)
    solved = solve_surface(settings, table, levels, target)
    notes = []
    if target != settings["target"]:
        notes.append(f"the surface is at the {stage_fidelity(study, settings, 'box-behnken')} "
                     f"resolution, so it aims at {target:.4g}: the target × the ratio of the "
                     "centre's responses there and at the verification's resolution")
    transfer = resolution_transfer(study, settings, campaign, runs, analysis, levels)
    if transfer and not transfer["ranking_agrees"]:
        notes.append("the factors' ranking at the Box–Behnken resolution differs from the "
                     "screening's (see resolution_transfer)")
    return StageOutcome({"box_behnken": {"analysis": analysis, "table": records(means),
                                         "runs": records(table),
                                         "resolution_transfer": transfer},
                         "optimum": _optimum(study, settings, solved, target, notes)},
                        "verification")


def resolution_transfer(study: dict, settings: dict, campaign: dict, runs: list[dict],
                        analysis: dict, levels: list[Factor]) -> dict | None:
    """How the screening's resolution carries over to the Box–Behnken's, when they differ.

    Each chosen factor's effect (high − low over the screening range, in the screening's
    coded units) from the screening, next to the same effect from the Box–Behnken fit's
    linear coefficient b (2·b per Box–Behnken half-range, rescaled to the screening's):
    the ranking by size and the signs should agree. And the response at the path's best
    step (at the path's resolution) next to the Box–Behnken centre, the same point at the
    surface's: their ratio is a resolution ratio when the two differ, the packings' scatter
    otherwise. None when the screening and the surface run at one resolution.
    """
    coarse = stage_fidelity(study, settings, "screening")
    fine = stage_fidelity(study, settings, "box-behnken")
    if coarse == fine:
        return None
    response = settings["response"]
    screening = {e["term"]: e["effect"] for e in
                 campaign["outputs"]["screening"]["analysis"]["effects"]}
    linear = {c["term"]: c["estimate"] for c in analysis["coefficients"]["coded"]}
    study_levels = _levels(study)
    rows = []
    for factor in levels:
        wide = study_levels[factor.name]
        half = (float(wide.to_coded(factor.high)) - float(wide.to_coded(factor.low))) / 2
        rows.append({"factor": factor.name, f"screening_effect_{coarse}": screening[factor.name],
                     f"box_behnken_effect_{fine}": 2 * linear[factor.name] / half})
    by_size = [sorted(rows, key=lambda r, k=k: -abs(r[k])) for k in
               (f"screening_effect_{coarse}", f"box_behnken_effect_{fine}")]
    signs = all(np.sign(r[f"screening_effect_{coarse}"]) == np.sign(r[f"box_behnken_effect_{fine}"])
                for r in rows)
    steps = campaign["outputs"]["ascent"]["steps"]
    best = steps[campaign["outputs"]["ascent"]["best_step"] - 1][response]
    centre = [r["responses"][response] for r in runs
              if all(abs(v) < 1e-9 for v in r["coded"].values())]
    return {"screening_fidelity": coarse, "box_behnken_fidelity": fine,
            "path_fidelity": stage_fidelity(study, settings, "ascent"), "effects": rows,
            "ranking": {k: [r["factor"] for r in order] for k, order in
                        zip(("screening", "box_behnken"), by_size, strict=True)},
            "ranking_agrees": [r["factor"] for r in by_size[0]]
            == [r["factor"] for r in by_size[1]] and signs,
            "signs_agree": signs, "best_step_response": best,
            "centre_response": float(np.mean(centre)),
            "centre_ratio": float(np.mean(centre)) / best}


DEFAULT_TOLERANCE_PERCENT = 3.0


def corrects_resolution(study: dict, settings: dict) -> bool:
    """Whether the verification starts with a correction round: the surface is at another
    resolution than the verification's, and the settings do not turn it off."""
    return bool(settings["verification"].get("correction", True)) and (
        stage_fidelity(study, settings, "box-behnken")
        != stage_fidelity(study, settings, "verification"))


def _verification_designs(study: dict, settings: dict, levels: list[Factor], optimum: dict
                          ) -> list[DesignSpec]:
    """``optimum`` on the calibration packings and on new ones; each validation test."""
    coded = np.array([[optimum["coded"][f.name] for f in levels]])
    held = _held(study, settings, [f.name for f in levels])
    calibration = stage_seeds(settings, "verification")
    fresh = new_specimen_seeds(settings, settings["verification"]["extra_specimens"])
    designs = [_design("user", "verification", levels, coded, held, study, settings,
                       {"role": "verification", "calibration_seeds": calibration},
                       seeds=calibration + fresh)]
    for test in settings["validation"]:
        designs.append(_design("user", "verification", levels, coded, held, study, settings,
                               {"role": "validation", "name": test["name"],
                                "responses": [test["response"], FAILED],
                                "study_overrides": {"rig": test["rig"]}},
                               seeds=calibration))
    return designs


def start_verification(study: dict, settings: dict, campaign: dict) -> list[DesignSpec]:
    """The optimum on the calibration packings and new ones, and each validation test; when
    the surface is at a coarser resolution, first the correction round: the optimum at
    the verification's resolution on the calibration packings (see :func:`correct_optimum`)."""
    optimum, levels = campaign["outputs"]["optimum"], _bbd_levels(campaign)
    if not corrects_resolution(study, settings) or \
            "runs" not in campaign["outputs"]["box_behnken"]:  # a surface fitted before the round
        return _verification_designs(study, settings, levels, optimum)
    coded = np.array([[optimum["coded"][f.name] for f in levels]])
    return [_design("user", "verification", levels, coded,
                    _held(study, settings, [f.name for f in levels]), study, settings,
                    {"role": "correction"}, seeds=stage_seeds(settings, "verification"))]


def correct_optimum(study: dict, settings: dict, campaign: dict, runs: list[dict]
                    ) -> StageOutcome:
    """The local correction between resolutions, then the verification at its result.

    The surface at resolution s predicts P₁ at its optimum x₁; the calibration packings at
    the verification's resolution v give a mean M₁ there. The ratio r = M₁/P₁ is the
    resolutions' ratio where the surface is used, not at the centre of the ranges (which
    only set the surface's first aim). The surface is solved again for target/r at the
    point x₂ nearest x₁ (where r was measured), and the verification runs there. Common
    random numbers: the same packings are re-run at x₂, so their scatter largely cancels
    in the correction.
    """
    response, target = settings["response"], settings["target"]
    _refuse_censored("verification (correction round)", censored_runs(runs, response),
                     response)
    first = campaign["outputs"]["optimum"]
    values = [float(r["responses"][response]) for r in sorted(runs, key=lambda r: r["seed"])]
    mean = float(np.mean(values))
    if not (mean > 0 and first["predicted"] > 0):
        raise CampaignError(f"verification (correction round): the ratio between resolutions "
                            f"needs positive responses, not {mean:.4g} against the surface's "
                            f"{first['predicted']:.4g}")
    ratio = mean / first["predicted"]
    aim = target / ratio
    levels = _bbd_levels(campaign)
    table = pd.DataFrame(campaign["outputs"]["box_behnken"]["runs"])
    table[PACKING] = table[PACKING].astype(str)
    solved = solve_surface(settings, table, levels, aim, near=first["coded"])
    fine = stage_fidelity(study, settings, "verification")
    note = (f"corrected at the {fine} resolution: the calibration packings gave "
            f"{mean:.4g} where the surface predicted {first['predicted']:.4g} (ratio "
            f"{ratio:.4g}), so the surface aims at {target:.4g}/{ratio:.4g} = {aim:.4g}")
    optimum = _optimum(study, settings, solved, aim, [note])
    correction = {"fidelity": fine, "coded_before": first["coded"],
                  "parameters_before": first["parameters"],
                  "surface_prediction_before": first["predicted"], "aim_before": first["aim"],
                  "runs": [{"run_id": r["id"], "seed": r["seed"],
                            response: r["responses"][response]} for r in runs],
                  "summary": summarise(values, target), "ratio": ratio, "aim": aim,
                  "coded": optimum["coded"], "surface_prediction": optimum["predicted"]}
    return StageOutcome({"correction": correction, "optimum": optimum},
                        more_designs=_verification_designs(study, settings, levels, optimum))


INTENDED_MODE = {"three-point-bending": "flexural tension at mid-span"}
NOT_REPORTED = "not reported"
MAX_PACKINGS = 10_000
MIN_INTENDED_SHARE = 0.9


def failure_mode(run: dict) -> str | None:
    """The failure mode a run's simulator reported (None when it reported none)."""
    diagnostics = (run.get("curve") or {}).get("diagnostics") or {}
    return (diagnostics.get("failure") or {}).get("mode")


def with_failure_mode(curve: dict | None, mode: str | None) -> dict | None:
    """A result's curve carrying the failure mode its user reported, as dem_core reports
    its own (``diagnostics.failure.mode``); the curve unchanged without a mode."""
    if mode is None:
        return curve
    diagnostics = (curve or {}).get("diagnostics") or {}
    return {**(curve or {}), "diagnostics": {**diagnostics, "failure": {
        **(diagnostics.get("failure") or {}), "mode": mode}}}


def failure_share(per_seed: list[dict], study: dict) -> dict:
    """How many verification packings failed, and in the rig's intended mode; the
    calibration is verified only when at least 90 % did. A packing whose mode was not
    reported (an external result without one) counts as ``not reported``, never as the
    intended mode; where the rig has no intended mode, failing is what counts."""
    rig = (study.get("rig") or {}).get("kind", "three-point-bending")
    intended = INTENDED_MODE.get(rig)
    modes: dict[str, int] = defaultdict(int)
    for p in per_seed:
        modes[p["failure_mode"] or NOT_REPORTED] += 1
    n = len(per_seed)
    failed_count = sum(p["failed"] for p in per_seed)
    hits = modes.get(intended, 0) if intended else failed_count
    share = hits / n if n else 0.0
    return {"failed": failed_count, "n": n, "intended_mode": intended,
            "intended_share": share, "verified": share >= MIN_INTENDED_SHARE,
            "not_reported": modes.get(NOT_REPORTED, 0), "modes": dict(modes)}


def verification_tolerance(settings: dict) -> float:
    """How close, in percent of the target, the verification packings' mean must come."""
    return float(settings["verification"].get("tolerance_percent",
                                              DEFAULT_TOLERANCE_PERCENT))


def packings_for_tolerance(sd: float, target: float, tolerance_percent: float) -> int | None:
    """The fewest packings whose mean's 95 % interval is within ±``tolerance_percent`` of
    ``target`` at the packings' scatter ``sd``: the least n with
    t(0.975, n − 1)·sd/√n ≤ tolerance·|target| (None beyond ``MAX_PACKINGS``)."""
    n = np.arange(2, MAX_PACKINGS + 1)
    fits = stats.t.ppf(0.975, n - 1) * sd / np.sqrt(n) <= tolerance_percent / 100 * abs(target)
    return int(n[np.argmax(fits)]) if fits.any() else None


def _failure_reason(failure: dict) -> str:
    text = (f"{100 * failure['intended_share']:.0f} % of the packings failed in the "
            f"intended mode (≥ {100 * MIN_INTENDED_SHARE:.0f} % required)")
    if failure["not_reported"]:
        text += (f"; the mode of {failure['not_reported']} of the {failure['n']} was not "
                 "reported, and a peak counts as the intended failure only where it is: "
                 "fill the run sheet's failure_mode column")
    return text


def verdict(verification: dict, settings: dict, fidelity: str | None = None) -> dict:
    """The verification's outcome, Design-Expert's confirmation logic with the packings'
    scatter:

    * ``verified``: the mean over every verification packing within
      ``verification.tolerance_percent`` of the target, and ≥ 90 % of the packings failing
      in the intended mode;
    * ``consistent but too imprecise``: failing as intended, the mean outside the
      tolerance but its 95 % interval holding the target (so wider than the tolerance);
      with how many packings at this resolution would bring the interval inside;
    * ``not verified``: the interval excludes the target, a single packing lies outside
      the tolerance, or too few packings failed as intended."""
    tolerance, target = verification_tolerance(settings), verification["target"]
    overall, failure = verification["all"], verification["failure"]
    error = overall["relative_error_percent"]
    within = abs(error) <= tolerance
    interval = overall.get("mean_ci95")
    holds = None if interval is None else bool(interval[0] <= target <= interval[1])
    off = (f"the mean of the {overall['n']} packings, {overall['mean']:.4g}, is "
           f"{error:+.3g} % from the target (tolerance ±{tolerance:g} %)")
    reasons = [] if failure["verified"] else [_failure_reason(failure)]
    needed = None
    if within and failure["verified"]:
        outcome = "verified"
    elif holds and failure["verified"]:
        outcome = "consistent but too imprecise"
        needed = packings_for_tolerance(overall["sd"], target, tolerance)
        where = f" at the {fidelity} resolution" if fidelity else ""
        reasons.append(
            f"{off}, but its 95 % interval [{interval[0]:.4g}, {interval[1]:.4g}] holds the "
            f"target: the packings scatter too much (CV {overall['cv_percent']:.3g} %) to "
            "tell; " + (f"about {needed} packings{where} would bring the interval within "
                        f"±{tolerance:g} %, or a resolution whose packings scatter less"
                        if needed else f"more than {MAX_PACKINGS} packings{where} would be "
                        "needed: a resolution whose packings scatter less"))
    else:
        outcome = "not verified"
        if not within:
            excluded = "" if holds is not False else (
                f", and its 95 % interval [{interval[0]:.4g}, {interval[1]:.4g}] excludes "
                "the target")
            reasons.append(off + excluded)
    return {"outcome": outcome, "verified": outcome == "verified",
            "tolerance_percent": tolerance, "mean_within_tolerance": within,
            "interval_holds_target": holds, "packings_needed": needed,
            "fidelity": fidelity, "reasons": reasons}


def summarise(values: list[float], target: float) -> dict:
    """Mean, spread, relative errors (Eq. 5) and a 95 % interval of the population mean."""
    v = np.asarray(values, float)
    out = {"n": len(v), "mean": float(v.mean()),
           "relative_error_percent": float(relative_error_percent(v.mean(), target))}
    if len(v) > 1:
        sd = float(v.std(ddof=1))
        half = float(stats.t.ppf(0.975, len(v) - 1) * sd / np.sqrt(len(v)))
        out |= {"sd": sd, "cv_percent": 100 * sd / abs(float(v.mean())),
                "mean_ci95": [float(v.mean()) - half, float(v.mean()) + half]}
    return out


def finish_verification(study: dict, settings: dict, runs_by_design: dict[int, list[dict]],
                        campaign: dict, designs: dict[int, dict]) -> StageOutcome:
    """Per-packing relative errors; in-sample, new-packing and overall summaries, and the
    verdict. After a correction round alone, the corrected optimum and its verification
    designs (:func:`correct_optimum`)."""
    response, target = settings["response"], settings["target"]
    roles = {designs[d]["parameters"]["role"] for d in runs_by_design}
    if roles == {"correction"}:
        return correct_optimum(study, settings, campaign,
                               [r for runs in runs_by_design.values() for r in runs])
    calibration = set(stage_seeds(settings, "verification"))
    verification, validation = {}, []
    for design_id, runs in runs_by_design.items():
        parameters = designs[design_id]["parameters"]
        if parameters["role"] == "correction":
            continue
        per_seed = [{"run_id": r["id"], "seed": r["seed"],
                     "calibration_packing": r["seed"] in calibration,
                     "value": r["responses"][response], "failed": failed(r),
                     "failure_mode": failure_mode(r),
                     "bonds_broken": sum((r["bond_breaks"] or {}).values())} for r in runs]
        if parameters["role"] == "verification":
            for item in per_seed:
                item["relative_error_percent"] = float(relative_error_percent(item["value"],
                                                                              target))
            values = [p["value"] for p in per_seed]
            verification = {"target": target, "response": response, "runs": per_seed,
                            "all": summarise(values, target),
                            "calibration_packings": summarise(
                                [p["value"] for p in per_seed if p["calibration_packing"]],
                                target)}
            fresh = [p["value"] for p in per_seed if not p["calibration_packing"]]
            if fresh:
                verification["new_packings"] = summarise(fresh, target)
            verification["failure"] = failure_share(per_seed, study)
            verification["verdict"] = verdict(
                verification, settings, stage_fidelity(study, settings, "verification"))
        else:
            test = next(t for t in settings["validation"] if t["name"] == parameters["name"])
            values = [r["responses"][test["response"]] for r in runs]
            validation.append({"name": test["name"], "rig": test["rig"],
                               "response": test["response"], "measured": test["measured"],
                               "values": values, **summarise(values, test["measured"])})
    wall = time.time() - campaign["created_unix_s"]
    return StageOutcome({"verification": verification, "validation": validation,
                         "wall_s": {"expected": campaign["expected_wall_s"], "real": wall}})


class Calibration:
    """The calibration workflow as the :class:`service.workflows.driver.WorkflowDriver` runs it.

    ``parallel_runs`` (the worker threads) turns the timing run into an expected wall time.
    """

    name = "calibration"
    first_stage = STAGES[0]

    def __init__(self, parallel_runs: int = 1):
        self.parallel_runs = parallel_runs

    def start(self, stage: str, study: dict, settings: dict, campaign: dict
              ) -> list[DesignSpec]:
        """The designs that start ``stage``."""
        if stage == "timing":
            return start_timing(study, settings)
        if stage == "screening":
            return _with_pilot_rig(start_screening(study, settings), campaign)
        return _with_pilot_rig({"ascent": start_ascent, "box-behnken": start_box_behnken,
                                  "verification": start_verification}[stage](
            study, settings, campaign), campaign)

    def finish(self, stage: str, study: dict, settings: dict, campaign: dict,
               runs_by_design: dict[int, list[dict]], designs: dict[int, dict]
               ) -> StageOutcome:
        """Analyse ``stage``'s finished runs."""
        runs = [r for group in runs_by_design.values() for r in group]
        if stage == "timing":
            return finish_timing(study, settings, runs_by_design, campaign, designs,
                                 self.parallel_runs)
        if stage == "verification":
            outcome = finish_verification(study, settings, runs_by_design, campaign, designs)
        else:
            outcome = {"screening": finish_screening, "ascent": finish_ascent,
                       "box-behnken": finish_box_behnken}[stage](study, settings, runs,
                                                                 campaign)
        _with_pilot_rig(outcome.more_designs, campaign)
        return outcome


def campaign_status(db: Database, campaign: dict) -> dict:
    """A campaign with its run counts (all designs together), per-stage design ids, and
    the designs awaiting the user's results (then its state reads ``awaiting_results``)."""
    designs = {d: studies.get_design(db, d) or {"counts": {}}
               for ids in campaign["designs"].values() for d in ids}
    counts: dict[str, int] = defaultdict(int)
    for design in designs.values():
        for state, n in design["counts"].items():
            counts[state] += n
    total = sum(counts.values())
    done = sum(counts.get(s, 0) for s in FINISHED_STATES)
    elapsed = (campaign["finished_unix_s"] or time.time()) - campaign["created_unix_s"]
    awaiting = awaiting_results(campaign, designs)
    return {**campaign, "state": "awaiting_results" if awaiting else campaign["state"],
            "awaiting_results": awaiting,
            "runs": {"total": total, "finished": done, "counts": dict(counts)},
            "elapsed_s": elapsed}


def awaiting_results(campaign: dict, designs: dict[int, dict]) -> list[dict]:
    """The current stage's external designs whose runs still wait for the user's results:
    each design's id, its role, the responses to fill in, the runs waiting and any rig or
    specimen it overrides."""
    if campaign["state"] != "running":
        return []
    waiting = []
    for design_id in campaign["designs"].get(campaign["stage"], []):
        design = designs[design_id]
        if design.get("external") and design["finished_fraction"] < 1.0:
            parameters = design["parameters"]
            waiting.append({"design_id": design_id, "kind": design["kind"],
                            "role": parameters.get("role") or campaign["stage"],
                            "name": parameters.get("name"),
                            "responses": parameters.get("responses", []),
                            "runs_waiting": design["counts"].get("queued", 0),
                            "overrides": parameters.get("study_overrides", {})})
    return waiting
