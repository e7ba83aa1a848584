"""The model's evaluations against the measurements: residuals, detection, the analysis."""

from __future__ import annotations

import math
from collections import defaultdict

import numpy as np
import pandas as pd

from doe.analysis import records
from doe.discrepancy import (
    pooled_cv,
    pooled_packing_cv,
    rank_candidates,
    residual_table,
    separating_measurements,
    weighted_rms,
)
from service.workflows.discrepancy.catalogue import candidates_of
from service.workflows.discrepancy.findings import finding, headline
from service.workflows.discrepancy.requests import DEFAULT_FEATURES, FEATURES
from service.workflows.discrepancy.settings import (
    DiscrepancySettings,
    baseline,
    parameter_change,
    probe_levels,
)

GEOMETRY_TOLERANCE = 0.02  # a measured size this far from the model's is named


def geometry_differences(study: dict, settings: DiscrepancySettings) -> list[dict]:
    """Each measured condition's specimen size (``geometry``) against the model's for that
    condition (its ``specimen``, else the study's, else dem_core's default), where they
    differ by more than 2 %."""
    import dataclasses

    from dem_core.specimen import SpecimenSpec

    defaults = {f.name: f.default for f in dataclasses.fields(SpecimenSpec)}
    out = []
    for m in settings.measurements:
        model = {**defaults, **(study.get("specimen") or {}), **m.specimen}
        for size, measured in (m.geometry.model_dump() if m.geometry else {}).items():
            if measured is not None and abs(measured / model[size] - 1) > GEOMETRY_TOLERANCE:
                out.append({"condition": m.name, "size": size, "measured": measured,
                            "model": model[size], "difference": measured / model[size] - 1})
    return out


def point_key(settings: DiscrepancySettings, coded: dict[str, float]) -> str:
    """The key of a coded point among the evaluations: its moving levels, in order."""
    return ",".join(f"{coded[n]:.9g}" for n in settings.moving)


def merged_evaluations(settings: DiscrepancySettings, campaign: dict,
                       runs_by_design: dict[int, list[dict]], designs: dict[int, dict]
                       ) -> dict[str, dict]:
    """Earlier evaluations merged with these runs: key → {coded, predictions}.

    A prediction is (mean, standard error, packings) of each feature over the packings.
    """
    merged = {e["key"]: e for e in campaign["outputs"].get("evaluations", [])}
    grouped: dict[tuple[str, str], list[dict]] = defaultdict(list)
    for design_id, runs in runs_by_design.items():
        condition = designs[design_id]["parameters"]["condition"]
        for run in runs:
            grouped[(point_key(settings, run["coded"]), condition)].append(run)
    for (key, condition), runs in grouped.items():
        entry = merged.setdefault(key, {"key": key, "coded": runs[0]["coded"],
                                        "predictions": {}})
        values = {f: np.array([r["responses"].get(f, np.nan) for r in runs], float)
                  for f in FEATURES}
        entry["predictions"][condition] = {
            f: [float(v.mean()), float(v.std(ddof=1) / np.sqrt(len(v))) if len(v) > 1
                else 0.0, len(v)] for f, v in values.items()}
    return merged


def measured_points(settings: DiscrepancySettings) -> list[tuple[str, str]]:
    """The measured (condition, feature) points."""
    return [(m.name, f) for m in settings.measurements for f in settings.features
            if any(f in r for r in m.replicates)]


def replicate_values(settings: DiscrepancySettings) -> dict[tuple[str, str], list[float]]:
    """The replicate values of each measured (condition, feature) point."""
    return {(m.name, f): [r[f] for r in m.replicates if f in r]
            for m in settings.measurements for f in settings.features
            if any(f in r for r in m.replicates)}


def _test_of(settings: DiscrepancySettings) -> dict[str, str]:
    """Each measured condition's test (its rig kind): the group whose packing scatter is
    pooled."""
    return {m.name: m.rig.get("kind", "the study's rig") for m in settings.measurements}


def residuals(settings: DiscrepancySettings, evaluation: dict, error_from: dict | None = None
              ) -> pd.DataFrame:
    """The residuals of one evaluation. Its prediction's error is the between-packing
    scatter, pooled per test and feature, over √N: of its own packings, or of
    ``error_from``'s (the calibrated model's, so that the residuals before and after a
    candidate is added are weighed with one error model)."""
    points = measured_points(settings)
    spread = evaluation_packing_cv(settings, error_from or evaluation)
    tests = _test_of(settings)
    predicted = {}
    for c, f in points:
        mean, _, n = evaluation["predictions"][c][f]
        cv, df = spread[(tests[c], f)]
        predicted[(c, f)] = (mean, cv * abs(mean) / math.sqrt(n), df)
    return residual_table(replicate_values(settings), predicted, settings.alpha)


def evaluation_packing_cv(settings: DiscrepancySettings, evaluation: dict
                          ) -> dict[tuple[str, str], tuple]:
    """The model's between-packing CV of each measured (test, feature) at ``evaluation``,
    with its degrees of freedom (:func:`doe.discrepancy.pooled_packing_cv`)."""
    stored = {(c, f): evaluation["predictions"][c][f] for c, f in measured_points(settings)}
    return pooled_packing_cv({k: (m, se * math.sqrt(n), n) for k, (m, se, n)
                              in stored.items()}, _test_of(settings))


def _change(evaluations: dict, settings: DiscrepancySettings, parameter: str,
            points: list[tuple[str, str]]) -> np.ndarray:
    base = evaluations[point_key(settings, baseline(settings))]["predictions"]
    probe = evaluations[point_key(settings, probe_levels(settings, parameter))]["predictions"]
    return np.array([math.log(probe[c][f][0] / base[c][f][0]) for c, f in points])


def analyse(settings: DiscrepancySettings, evaluations: dict, study: dict) -> dict:
    """Residuals of the calibrated model, the ranked candidates and the decision."""
    points = measured_points(settings)
    table = residuals(settings, evaluations[point_key(settings, baseline(settings))])
    cv = pooled_cv(replicate_values(settings))
    df_error = min(df for df in (cv[f][1] for f in settings.features if f in cv) if df)
    signatures, changes = {}, {}
    catalogue = candidates_of(settings)
    for name in settings.candidates:
        parameters = catalogue[name].parameters
        columns = np.column_stack([_change(evaluations, settings, p.name, points)
                                   for p in parameters])
        changes[name] = {p.name: columns[:, j].tolist() for j, p in enumerate(parameters)}
        # β = 1 is the probe; β's bounds keep each parameter within coded −1…+1
        signatures[name] = (columns, [list(p.beta_bounds) for p in parameters],
                            [p.name for p in parameters])
    significant = int(table["significant"].sum())
    ranking = rank_candidates(table["log_residual"], table["residual_se"], signatures, df_error,
                              settings.alpha, point_df=table["df"],
                              points_disagree=significant > 0)
    out = {"residuals": records(table), "significant": significant, "points": len(table),
           "weighted_rms": weighted_rms(table["log_residual"], table["residual_se"]),
           "pooled_cv": {f: {"cv": v, "df": d} for f, (v, d) in cv.items()},
           "ranking": records(ranking.table), "verdict": ranking.verdict,
           "named": ranking.named, "indistinguishable": list(ranking.indistinguishable),
           "partial": ranking.partial, "signatures": changes,
           "fits": {f.name: f.as_dict() for f in ranking.fits}, "separating": []}
    if ranking.indistinguishable:
        out["separating"] = _separating(settings, evaluations, ranking, cv)
    out["explained"] = bool(ranking.named or ranking.indistinguishable)
    if ranking.named:
        fit = out["fits"][ranking.named]
        parameter = candidates_of(settings)[ranking.named].parameters[0]
        level = parameter.baseline + fit["beta"][0] * (parameter.probe - parameter.baseline)
        out["parameter_change"] = parameter_change(settings, ranking.named, level)
    if significant:
        out["pattern"] = residual_pattern(table, settings)
        out["would_help"] = unmeasured_where_it_disagrees(settings, evaluations, table)
    out["detection"] = detection(table, settings,
                                 evaluations[point_key(settings, baseline(settings))])
    out["geometry"] = geometry_differences(study, settings)
    out["headline"] = headline(out)
    out["finding"] = finding(out, settings)
    return out


def detection(table: pd.DataFrame, settings: DiscrepancySettings, evaluation: dict) -> dict:
    """What these specimens and packings can see: each point's detection limit (the move
    its test finds with 80 % power, :func:`doe.discrepancy.detection_limit`), the least
    and largest of them, and per feature what would bring a move of ``detect_percent``
    into view at its least sensitive condition: more specimens at these packings, or more
    model packings, or both (none when the packings alone already hide it)."""
    limits = [{"condition": r["condition"], "feature": r["feature"],
               "percent": 100 * float(r["detectable"])} for _, r in table.iterrows()]
    target = math.log1p(settings.detect_percent / 100)
    helps = []
    for feature, rows in table.groupby("feature", sort=False):
        worst = rows.loc[rows["detectable"].idxmax()]
        if worst["detectable"] <= settings.detect_percent / 100:
            continue
        multiplier = math.log1p(worst["detectable"]) / worst["residual_se"]
        allowed = (target / multiplier) ** 2  # the variance a 10 % move needs
        packings = evaluation["predictions"][worst["condition"]][feature][2]
        meas = (worst["measured_se"] / worst["measured_mean"]) ** 2 * worst["n"]
        pack = (worst["predicted_se"] / worst["predicted"]) ** 2 * packings
        specimens = (math.ceil(meas / (allowed - pack / packings))
                     if allowed > pack / packings else None)
        model_packings = (math.ceil(pack / (allowed - meas / worst["n"]))
                          if pack and allowed > meas / worst["n"] else None)
        helps.append({"feature": feature, "condition": worst["condition"],
                      "limit_percent": 100 * float(worst["detectable"]),
                      "specimens": specimens, "packings": model_packings,
                      "specimens_now": int(worst["n"]), "packings_now": int(packings)})
    lowest, highest = min(limits, key=lambda r: r["percent"]), max(
        limits, key=lambda r: r["percent"])
    scatter_df = min(df for _, df in evaluation_packing_cv(settings, evaluation).values())
    return {"limits": limits, "lowest": lowest, "highest": highest, "helps": helps,
            "packing_df": scatter_df}


def residual_pattern(table: pd.DataFrame, settings: DiscrepancySettings) -> list[dict]:
    """The points that disagree, largest first: each test's condition (rig, loading
    speed, effects), the feature and the sign and size of its relative residual."""
    conditions = {m.name: m for m in settings.measurements}
    rows = table[table["significant"]]
    rows = rows.loc[rows["residual"].abs().sort_values(ascending=False).index]
    return [{"condition": r["condition"], "feature": r["feature"],
             "rig": conditions[r["condition"]].rig.get("kind"),
             "loading_speed_m_s": conditions[r["condition"]].rig.get("loading_speed_m_s"),
             "effects": conditions[r["condition"]].effects,
             "residual_percent": 100 * float(r["residual"]),
             "direction": "measured above the model" if r["residual"] > 0
             else "measured below the model"} for _, r in rows.iterrows()]


def unmeasured_where_it_disagrees(settings: DiscrepancySettings, evaluations: dict,
                                  table: pd.DataFrame) -> list[dict]:
    """Measurements that would help: the features not yet measured in the conditions
    that disagree (the shape of the disagreement across features tells effects apart)."""
    measured = set(measured_points(settings))
    disagreeing = list(dict.fromkeys(table["condition"][table["significant"]]))
    return [{"condition": c, "feature": f} for c in disagreeing for f in DEFAULT_FEATURES
            if (c, f) not in measured and _predicted_everywhere(evaluations, c, f)]


def _separating(settings: DiscrepancySettings, evaluations: dict, ranking, cv) -> list[dict]:
    measured = set(measured_points(settings))
    conditions = [m.name for m in settings.measurements] + [
        c.name for c in settings.extra_conditions]
    others = [(c, f) for c in conditions for f in DEFAULT_FEATURES
              if (c, f) not in measured and _predicted_everywhere(evaluations, c, f)]
    if not others:
        return []
    n = float(np.median([len(v) for v in replicate_values(settings).values()]))
    typical = float(np.median([v for v, d in cv.values() if d]))
    se = np.array([cv.get(f, (typical, 0))[0] / np.sqrt(n) for _, f in others])
    fits = {f.name: f for f in ranking.fits}
    patterns = {}
    for name in ranking.indistinguishable:
        columns = np.column_stack([_change(evaluations, settings, p.name, others)
                                   for p in candidates_of(settings)[name].parameters])
        patterns[name] = columns @ np.array(fits[name].beta)
    return records(separating_measurements(others, patterns, se).head(5))


def _predicted_everywhere(evaluations: dict, condition: str, feature: str) -> bool:
    """Whether every evaluation predicts ``feature`` in ``condition`` (a run that did not
    fail has no work to failure, so a prediction can be missing)."""
    return all(np.isfinite(e["predictions"].get(condition, {}).get(feature, [np.nan])[0])
               for e in evaluations.values())


def noise_floor(residual_se) -> float:
    """The weighted RMS gap a perfect model would leave: each residual pure noise of its
    standard error, E[Σ w r²] = m, so the floor is √(m / Σ w), w = 1/se²."""
    w = 1.0 / np.asarray(residual_se, float) ** 2
    return float(np.sqrt(len(w) / np.sum(w)))
