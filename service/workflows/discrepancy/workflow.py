"""The discrepancy workflow: each stage's designs and analysis, as the driver calls them."""

from __future__ import annotations

import numpy as np

from doe.analysis import jsonable, records
from doe.discrepancy import confirmation, weighted_rms
from service.workflows.design_factory import packing_seeds, runs_of_points
from service.workflows.discrepancy.catalogue import candidates_of
from service.workflows.discrepancy.evaluation import (
    analyse,
    merged_evaluations,
    noise_floor,
    point_key,
    residuals,
)
from service.workflows.discrepancy.findings import confirms, finding, headline, tested
from service.workflows.discrepancy.fit import calibration_points, fit_effect
from service.workflows.discrepancy.requests import ConditionIn
from service.workflows.discrepancy.settings import (
    STAGES,
    DiscrepancySettings,
    actual_values,
    baseline,
    condition_overrides,
    probe_levels,
)
from service.workflows.driver import StageOutcome
from storage.studies import DesignSpec


def _designs(study: dict, settings: DiscrepancySettings, conditions: list[ConditionIn],
             points: list[dict[str, float]], role: str) -> list[DesignSpec]:
    moving = settings.moving
    seeds = packing_seeds(settings.seed, settings.specimens)
    designs = []
    for condition in conditions:
        runs = runs_of_points([(p, actual_values(settings, p)) for p in points],
                              settings.seed, True, seeds)
        designs.append(DesignSpec(
            "user", moving, [[p[n] for n in moving] for p in points], runs,
            {"role": role, "condition": condition.name, "campaign": True,
             "specimen_seeds": seeds,
             "study_overrides": condition_overrides(study, condition, settings.fidelity)},
            max_attempts=settings.max_attempts))
    return designs


def candidate_queue(found: dict, settings: DiscrepancySettings) -> list[str]:
    """The candidates the workflow adds and calibrates in turn, until one explains the
    disagreement: with ``add: auto`` the one the signatures name (else the best partial
    one), then the other significant candidates by AIC, ``max_tested`` in all; none when
    candidates cannot be told apart or none is significant.  ``add: NAME`` tests NAME."""
    add = settings.add
    if add != "auto":
        return [] if add == "none" else [add]
    first = found["named"] or found["partial"]
    if not first:
        return []
    significant = [r["name"] for r in found["ranking"] if r["p_adjusted"] < settings.alpha]
    return list(dict.fromkeys([first, *significant]))[:settings.max_tested]


def stage_name(kind: str, test: int) -> str:
    """The stage of the ``test``-th candidate's ``kind`` ("calibration", "verification"):
    ``calibration`` for the first, ``calibration-2`` for the second, …"""
    return kind if test == 1 else f"{kind}-{test}"


class Discrepancy:
    """The discrepancy workflow as the :class:`service.workflows.driver.WorkflowDriver` runs it."""

    name = "discrepancy"
    first_stage = STAGES[0]

    def start(self, stage: str, study: dict, settings: dict, campaign: dict
              ) -> list[DesignSpec]:
        """The designs that start ``stage`` (``settings``: the campaign's, as stored)."""
        settings = DiscrepancySettings.model_validate(settings)
        conditions = settings.measurements
        if stage == "signatures":
            points = [baseline(settings), *(probe_levels(settings, n) for n in settings.moving
                                            if n not in settings.retune)]
            return _designs(study, settings, [*conditions, *settings.extra_conditions],
                            points, stage)
        outputs = campaign["outputs"]
        kind = stage.partition("-")[0]
        if kind == "calibration":
            done = {e["key"] for e in outputs["evaluations"]}
            _, points = calibration_points(settings, outputs["discrepancy"]["added"])
            return _designs(study, settings, conditions,
                            [p for p in points if point_key(settings, p) not in done], stage)
        return _designs(study, settings, conditions, [outputs["calibration"]["coded"]],
                        stage)

    def _calibrate(self, stage: str, study: dict, settings: DiscrepancySettings,
                   campaign: dict, evaluations: dict, outputs: dict) -> StageOutcome:
        """Fit this round; refine around its optimum while refinements are left.

        Round r fits the region of half-width 2^−r around the previous optimum, with a
        new design there (sequential response-surface refinement).
        """
        effect = campaign["outputs"]["discrepancy"]["added"]
        rounds = list(campaign["outputs"].get("calibration_rounds", []))
        previous = rounds[-1] if rounds else None
        half_width = 0.5 ** len(rounds)
        fit = fit_effect(settings, evaluations, effect,
                         previous["coded"] if previous else None, half_width)
        rounds.append(fit)
        outputs |= {"calibration": fit, "calibration_rounds": rounds}
        if len(rounds) <= settings.refinements:
            done = set(evaluations)
            _, points = calibration_points(settings, effect, fit["coded"], half_width / 2)
            new = [p for p in points if point_key(settings, p) not in done]
            if new:
                return StageOutcome(outputs, more_designs=_designs(
                    study, settings, settings.measurements, new, stage))
        return StageOutcome(outputs, stage.replace("calibration", "verification"))

    def finish(self, stage: str, study: dict, settings: dict, campaign: dict,
               runs_by_design: dict[int, list[dict]], designs: dict[int, dict]
               ) -> StageOutcome:
        """Analyse ``stage``'s runs and name the next stage (none after a null finding);
        ``settings``: the campaign's, as stored."""
        settings = DiscrepancySettings.model_validate(settings)
        outcome = self._finish(stage, settings, study, campaign,
                               merged_evaluations(settings, campaign, runs_by_design, designs))
        outcome.outputs = jsonable(outcome.outputs)
        return outcome

    def _finish(self, stage: str, settings: DiscrepancySettings, study: dict, campaign: dict,
                evaluations: dict) -> StageOutcome:
        outputs = {"evaluations": list(evaluations.values())}
        if stage == "signatures":
            found = analyse(settings, evaluations, study)
            found["queue"] = candidate_queue(found, settings)
            found["added"] = found["queue"][0] if found["queue"] else None
            if found["added"]:
                found["signatures_named"], found["named"] = found["named"], None
                found["headline"] = headline(found)
                found["finding"] = finding(found, settings)
            outputs["discrepancy"] = found
            return StageOutcome(outputs, "calibration" if found["added"] else None)
        if stage.startswith("calibration"):
            return self._calibrate(stage, study, settings, campaign, evaluations, outputs)
        return self._verify(settings, campaign, evaluations, outputs)

    def _verify(self, settings: DiscrepancySettings, campaign: dict, evaluations: dict,
                outputs: dict) -> StageOutcome:
        """The residuals at the tested candidate's calibrated value; the next candidate
        is tested unless this one explains the disagreement or none is left."""
        calibration = campaign["outputs"]["calibration"]
        base = evaluations[point_key(settings, baseline(settings))]
        before = residuals(settings, base)
        after = residuals(settings, evaluations[point_key(settings, calibration["coded"])],
                          error_from=base)
        found = campaign["outputs"]["discrepancy"]
        se = before["residual_se"]
        gap = weighted_rms(after["log_residual"], se)

        tested_names = [p.name for p in candidates_of(settings)[found["added"]].parameters]
        rows = [r for r in calibration["parameters"] if r["parameter"] in tested_names]
        at_bound = any(r["at_range_bound"] for r in rows)
        check = confirmation(before["log_residual"], after["log_residual"], se,
                             len(calibration["parameters"]), float(np.median(before["df"])),
                             settings.alpha, at_bound)
        result = {"residuals": records(after), "weighted_rms": gap,
                  "significant": int(after["significant"].sum()),
                  "gap_reduction": 1.0 - gap / found["weighted_rms"]
                  if found["weighted_rms"] else 0.0,
                  "noise_floor": noise_floor(se), "confirmation": check.as_dict(),
                  "hold_out": calibration.get("hold_out"),
                  "interval_at_bound": any(r["interval_at_range_bound"] for r in rows)}
        tests = [*campaign["outputs"].get("tests", []),
                 {"candidate": found["added"], "calibration": calibration, "after": result}]
        queue = found.get("queue") or [found["added"]]
        outputs["tests"] = tests
        if not confirms(result) and len(tests) < len(queue):
            following = {**found, "added": queue[len(tests)]}
            following["headline"] = headline(following)
            following["finding"] = finding(following, settings)
            outputs |= {"discrepancy": following, "calibration_rounds": [], "after": result}
            return StageOutcome(outputs, stage_name("calibration", len(tests) + 1))
        final = tested(found, tests, settings)
        chosen = next(t for t in tests if t["candidate"] == final["tested"])
        outputs |= {"discrepancy": final, "after": chosen["after"],
                    "calibration": chosen["calibration"]}
        return StageOutcome(outputs)
