"""The discrepancy workflow: where a calibrated model misses its measurements, and why.

Stages (a campaign with ``settings["workflow"] == "discrepancy"``):

1. ``signatures``: the calibrated model at every measured condition (and at the
   unmeasured ``extra_conditions``), once as it is and once per parameter of every
   candidate at its probe value.  Then :mod:`doe.discrepancy` compares the model with the
   measurements (residuals, Holm), fits each candidate's signature to the residual pattern
   and ranks the candidates; when two cannot be told apart it says which extra measurement
   would separate them.  Else the candidates to test are queued (:func:`test_queue`).  A
   null finding ends the workflow here.
2. ``calibration``: a design over the tested candidate's coded parameters (five levels for
   one, a face-centred central composite for two or more, with any re-tuned bond
   parameters); quadratic surfaces of every prediction, fitted to the measurements by
   bounded least squares, with Gauss–Newton intervals.
3. ``verification``: the model with the candidate at its calibrated value at every
   measured condition: the residuals after and how much the weighted RMS gap shrank
   against its noise floor.  A candidate that does not explain the disagreement
   (:func:`confirms`) is followed by the next in the queue (stages ``calibration-2``,
   ``verification-2``, …); then the final finding (:func:`tested`): the candidate named,
   or the disagreement not explained.

The candidates, physical effects and the model's own parameters, and their coding are in
:mod:`service.workflows.discrepancy_catalogue`.
"""

from __future__ import annotations

import math
from collections import defaultdict

import numpy as np
import pandas as pd
from scipy import stats

from dem_core.simulate import FIDELITIES
from doe.analysis import jsonable, records
from doe.designs import central_composite, default_factor_names
from doe.discrepancy import (
    confirmation,
    fit_parameters,
    pooled_cv,
    pooled_packing_cv,
    rank_candidates,
    residual_table,
    separating_measurements,
    weighted_rms,
)
from doe.errors import DoeError
from service.workflows.calibration import specimen_seeds
from service.workflows.design_factory import runs_of_points
from service.workflows.discrepancy_catalogue import (
    DEFAULT_PARAMETERS,
    EFFECTS,
    candidates_of,
    find_parameter,
)
from service.workflows.driver import StageOutcome
from storage.studies import DesignSpec

FEATURES = ("peak_force_n", "displacement_at_peak_m", "initial_stiffness_n_per_m",
            "work_to_failure_j")
STAGES = ("signatures", "calibration", "verification")
SINGLE_PARAMETER_LEVELS = (-1.0, -0.5, 0.0, 0.5, 1.0)


class DiscrepancyError(DoeError):
    """The discrepancy analysis cannot go on; the message names the field or the reason."""


def discrepancy_settings(body: dict, study: dict, model_parameters: dict[str, float]) -> dict:
    """Validated, complete settings of a new discrepancy analysis (JSON-ready).

    ``model_parameters`` are the calibrated model's study factor values.  Raises
    DiscrepancyError naming the field when the body does not fit the study.
    """
    names = {f["name"] for f in study["factors"]}
    missing = sorted(names - set(model_parameters))
    if missing:
        raise DiscrepancyError(f"model.parameters: no value for {', '.join(missing)}")
    retune = list(dict.fromkeys(body.get("retune") or []))
    bad = [r for r in retune if r not in names]
    if bad:
        raise DiscrepancyError(f"retune: {bad} are not factors of study {study['id']}")
    asked = list(dict.fromkeys(body.get("candidates") or []))
    parameters = model_parameter_candidates(study, model_parameters, retune, asked)
    candidates = asked or [*EFFECTS, *parameters]
    unknown = [c for c in candidates if c not in EFFECTS and c not in parameters]
    if unknown:
        raise DiscrepancyError(f"candidates: unknown {unknown}; the effects are "
                               f"{sorted(EFFECTS)} and the model parameters "
                               f"{sorted(parameters)}")
    parameters = {n: v for n, v in parameters.items() if n in candidates}
    add = body.get("add", "auto")
    if add not in ("auto", "none", *candidates):
        raise DiscrepancyError(f"add: {add!r} is neither 'auto', 'none' nor a candidate")
    conditions = [*body["measurements"], *(body.get("extra_conditions") or [])]
    study_fidelity = (study.get("specimen") or {}).get("fidelity", "coarse")
    order = list(FIDELITIES)  # coarse, fast, paper: finer down the list
    if body.get("fidelity") and order.index(body["fidelity"]) < order.index(study_fidelity):
        raise DiscrepancyError(f"fidelity: {body['fidelity']!r} is coarser than the study's "
                               f"{study_fidelity!r}; the analysis runs at the study's "
                               "resolution or a finer one")
    candidate_names = {n for c in candidates if c in EFFECTS
                       for p in EFFECTS[c].parameters for n in p.dem_names}
    seen = set()
    for index, condition in enumerate(conditions):
        if condition["name"] in seen:
            raise DiscrepancyError(f"conditions[{index}].name: {condition['name']!r} "
                                   "is used twice")
        seen.add(condition["name"])
        check_condition(condition, f"conditions[{index}]", candidate_names)
    # a curve is kept as its four features (the settings are re-read on every pass)
    measurements = [{**{k: v for k, v in m.items() if k != "curves"},
                     "replicates": measured_replicates(m, f"measurements[{i}]"),
                     "curves_read": len(m.get("curves") or [])}
                    for i, m in enumerate(body["measurements"])]
    features = list(dict.fromkeys(body.get("features") or [])) or [f for f in FEATURES
                                        if any(f in r for m in measurements
                                               for r in m["replicates"])]
    replicates = {(m["name"], f): [r[f] for r in m["replicates"] if f in r]
                  for m in measurements for f in features}
    cv = pooled_cv({k: v for k, v in replicates.items() if v})
    unmeasured = [f for f in features if f not in cv or cv[f][1] == 0]
    if unmeasured:
        raise DiscrepancyError(f"features: {unmeasured[0]} needs replicates (≥ 2 in some "
                               "measurement) to estimate its measurement error")
    exact = [f for f in features if cv[f][0] == 0]
    if exact:
        raise DiscrepancyError(f"features: the replicates of {exact[0]} do not differ at "
                               "all, so they give no measurement error")
    catalogue = candidates_of({"parameter_candidates": parameters})
    moving = [p.name for c in candidates for p in catalogue[c].parameters] + list(retune)
    return jsonable({**body, "workflow": "discrepancy", "candidates": candidates,
                     "parameter_candidates": parameters,
                     "add": add, "retune": list(retune), "features": list(features),
                     "measurements": measurements,
                     "extra_conditions": body.get("extra_conditions") or [],
                     "model_parameters": {n: float(v) for n, v in model_parameters.items()
                                          if n in names},
                     "moving": moving})


def model_parameter_candidates(study: dict, model_parameters: dict[str, float],
                               retune: list[str], asked: list[str]) -> dict[str, dict]:
    """The model's own parameters an analysis may test, name → {"target", "value"}: the
    study's factors that are not effect parameters or re-tuned, the bond radius ratios and
    the particle friction, and any other bond parameter (``pair.field``) in ``asked``.

    A factor is tested at its calibrated value; any other parameter at the value the
    model's runs use (:func:`service.runner.dem_simulator.parameter_value`).
    """
    from service.runner.dem_simulator import (
        EFFECT_NAMES,
        PARAMETER_NAMES,
        RUN_FACTORS,
        parameter_value,
        run_parameter_name,
    )

    clash = sorted(set(asked) & set(retune))
    if clash:
        raise DiscrepancyError(f"candidates: {clash[0]} is re-tuned (retune) as well; a "
                               "re-tuned factor cannot also be a candidate")
    factors = [f["name"] for f in study["factors"]]
    run_names = {run_parameter_name(n) for n in factors}
    out = {n: {"target": n, "value": float(model_parameters[n])} for n in factors
           if n not in retune and run_parameter_name(n) not in EFFECT_NAMES}
    resolvable = {n: v for n, v in model_parameters.items()
                  if run_parameter_name(n) in PARAMETER_NAMES | EFFECT_NAMES | RUN_FACTORS}
    extra = [*DEFAULT_PARAMETERS,
             *(a for a in asked if a not in EFFECTS and a not in out and a not in run_names)]
    for name in dict.fromkeys(extra):
        run_name = run_parameter_name(name)
        if run_name in run_names or run_name not in PARAMETER_NAMES | RUN_FACTORS:
            continue
        out[name] = {"target": name,
                     "value": parameter_value(study, resolvable, name)}
    return out


def check_condition(condition: dict, where: str, candidate_names: set[str]) -> None:
    """Refuse a condition's unknown rig, specimen or effect keys, and effects that are a
    candidate's parameters (the workflow sets those itself)."""
    import dataclasses

    from dem_core.rigs import RigSpec
    from dem_core.specimen import SpecimenSpec
    from service.runner.dem_simulator import EFFECT_NAMES

    known = {"rig": {f.name for f in dataclasses.fields(RigSpec)},
             "specimen": {f.name for f in dataclasses.fields(SpecimenSpec)} | {"fidelity"},
             "effects": EFFECT_NAMES}
    for section, names in known.items():
        unknown = sorted(set(condition.get(section) or {}) - names)
        if unknown:
            raise DiscrepancyError(f"{where}.{section}.{unknown[0]}: unknown; known: "
                                   f"{sorted(names)}")
    taken = sorted(set(condition.get("effects") or {}) & candidate_names)
    if taken:
        raise DiscrepancyError(f"{where}.effects.{taken[0]}: is a parameter of a candidate "
                               "effect; a condition sets condition variables only (such as "
                               "moisture.content_percent)")


GEOMETRY_TOLERANCE = 0.02  # a measured size this far from the model's is named


def geometry_differences(study: dict, settings: dict) -> list[dict]:
    """Each measured condition's specimen size (``geometry``) against the model's for that
    condition (its ``specimen``, else the study's, else dem_core's default), where they
    differ by more than 2 %."""
    import dataclasses

    from dem_core.specimen import SpecimenSpec

    defaults = {f.name: f.default for f in dataclasses.fields(SpecimenSpec)}
    out = []
    for m in settings["measurements"]:
        model = {**defaults, **(study.get("specimen") or {}), **(m.get("specimen") or {})}
        for size, measured in (m.get("geometry") or {}).items():
            if measured is not None and abs(measured / model[size] - 1) > GEOMETRY_TOLERANCE:
                out.append({"condition": m["name"], "size": size, "measured": measured,
                            "model": model[size], "difference": measured / model[size] - 1})
    return out


def geometry_words(differences: list[dict]) -> str:
    """The geometry differences, in words, or nothing."""
    if not differences:
        return ""
    parts = "; ".join(
        f"in {d['condition']} the specimens' {d['size'].removesuffix('_m')} is "
        f"{1e3 * d['measured']:.3g} mm against the model's {1e3 * d['model']:.3g} mm "
        f"({100 * d['difference']:+.0f} %)" for d in differences)
    return (f"The measured specimens are not the model's: {parts}. A size difference, not a "
            "bond parameter, may explain the disagreement: simulate the measured size (the "
            "condition's specimen) to test it. ")


def measured_replicates(measurement: dict, where: str) -> list[dict]:
    """A measurement's replicates as feature dicts; curves become the four features.

    A curve's features follow the simulator's own definitions
    (:func:`dem_core.simulate.responses_of`), so model and measurement are read alike.
    """
    from dem_core.simulate import responses_of

    replicates = [dict(r) for r in measurement.get("replicates") or []]
    for j, replicate in enumerate(replicates):
        for feature, value in replicate.items():
            if feature not in FEATURES:
                raise DiscrepancyError(f"{where}.replicates[{j}].{feature}: unknown "
                                       f"feature; known: {list(FEATURES)}")
            if not (isinstance(value, int | float) and math.isfinite(value)):
                raise DiscrepancyError(f"{where}.replicates[{j}].{feature}: must be a "
                                       "finite number")
    for j, curve in enumerate(measurement.get("curves") or []):
        d, f = curve["displacement_m"], curve["force_n"]
        if len(d) != len(f) or len(d) < 3:
            raise DiscrepancyError(f"{where}.curves[{j}]: needs ≥ 3 points and as many "
                                   "forces as displacements")
        features = responses_of(d, f)
        bad = [k for k, v in features.items() if not math.isfinite(v)]
        if bad:
            raise DiscrepancyError(f"{where}.curves[{j}]: its {bad[0]} is not finite (a "
                                   "curve needs a peak after its first point)")
        replicates.append(features)
    if not replicates:
        raise DiscrepancyError(f"{where}: give replicates or curves")
    return replicates


def baseline(settings: dict) -> dict[str, float]:
    """Coded levels of the calibrated model: every effect off, its parameters and
    re-tuned factors at their calibrated values (coded 0)."""
    return {n: (0.0 if n in settings["retune"] else find_parameter(settings, n).baseline)
            for n in settings["moving"]}


def actual_values(settings: dict, coded: dict[str, float]) -> dict[str, float]:
    """A run's actual values: the model's bond parameters, effects and re-tuned factors."""
    fraction = settings["retune_fraction"]
    model = settings["model_parameters"]
    actual = {n: v for n, v in model.items() if n not in settings["retune"]}
    for name, level in coded.items():
        if name in settings["retune"]:
            actual[name] = model[name] * (1.0 + fraction * level)
            continue
        parameter = find_parameter(settings, name)
        for target in parameter.dem_names:
            actual[target] = parameter.to_actual(level)
    return actual


def condition_overrides(study: dict, condition: dict, fidelity: str | None = None) -> dict:
    """The study sections a condition replaces (rig, specimen, effects of the material);
    the analysis's ``fidelity``, if any, sets the specimen's resolution."""
    overrides = {}
    for section in ("rig", "specimen"):
        if condition.get(section):
            overrides[section] = dict(condition[section])
    if fidelity:
        overrides["specimen"] = {**overrides.get("specimen", {}), "fidelity": fidelity}
    if condition.get("effects"):
        effects = {**((study.get("material") or {}).get("effects") or {}),
                   **condition["effects"]}
        overrides["material"] = {"effects": effects}
    return overrides


def _designs(study: dict, settings: dict, conditions: list[dict],
             points: list[dict[str, float]], role: str) -> list[DesignSpec]:
    moving = settings["moving"]
    seeds = specimen_seeds(settings)
    designs = []
    for condition in conditions:
        runs = runs_of_points([(p, actual_values(settings, p)) for p in points],
                              settings["seed"], True, seeds)
        designs.append(DesignSpec(
            "user", moving, [[p[n] for n in moving] for p in points], runs,
            {"role": role, "condition": condition["name"], "campaign": True,
             "specimen_seeds": seeds,
             "study_overrides": condition_overrides(study, condition,
                                                    settings.get("fidelity"))},
            max_attempts=settings["max_attempts"]))
    return designs


def _key(settings: dict, coded: dict[str, float]) -> str:
    return ",".join(f"{coded[n]:.9g}" for n in settings["moving"])


def _evaluations(settings: dict, campaign: dict, runs_by_design: dict[int, list[dict]],
                 designs: dict[int, dict]) -> dict[str, dict]:
    """Earlier evaluations merged with these runs: key → {coded, predictions}.

    A prediction is (mean, standard error, packings) of each feature over the packings.
    """
    merged = {e["key"]: e for e in campaign["outputs"].get("evaluations", [])}
    grouped: dict[tuple[str, str], list[dict]] = defaultdict(list)
    for design_id, runs in runs_by_design.items():
        condition = designs[design_id]["parameters"]["condition"]
        for run in runs:
            grouped[(_key(settings, run["coded"]), condition)].append(run)
    for (key, condition), runs in grouped.items():
        entry = merged.setdefault(key, {"key": key, "coded": runs[0]["coded"],
                                        "predictions": {}})
        values = {f: np.array([r["responses"].get(f, np.nan) for r in runs], float)
                  for f in FEATURES}
        entry["predictions"][condition] = {
            f: [float(v.mean()), float(v.std(ddof=1) / np.sqrt(len(v))) if len(v) > 1
                else 0.0, len(v)] for f, v in values.items()}
    return merged


def _points_measured(settings: dict) -> list[tuple[str, str]]:
    return [(m["name"], f) for m in settings["measurements"] for f in settings["features"]
            if any(f in r for r in m["replicates"])]


def _replicates(settings: dict) -> dict[tuple[str, str], list[float]]:
    return {(m["name"], f): [r[f] for r in m["replicates"] if f in r]
            for m in settings["measurements"] for f in settings["features"]
            if any(f in r for r in m["replicates"])}


def _test_of(settings: dict) -> dict[str, str]:
    """Each measured condition's test (its rig kind): the group whose packing scatter is
    pooled."""
    return {m["name"]: (m.get("rig") or {}).get("kind", "the study's rig")
            for m in settings["measurements"]}


def _residuals(settings: dict, evaluation: dict, error_from: dict | None = None
               ) -> pd.DataFrame:
    """The residuals of one evaluation. Its prediction's error is the between-packing
    scatter, pooled per test and feature, over √N: of its own packings, or of
    ``error_from``'s (the calibrated model's, so that the residuals before and after a
    candidate is added are weighed with one error model)."""
    points = _points_measured(settings)
    spread = evaluation_packing_cv(settings, error_from or evaluation)
    tests = _test_of(settings)
    predicted = {}
    for c, f in points:
        mean, _, n = evaluation["predictions"][c][f]
        cv, df = spread[(tests[c], f)]
        predicted[(c, f)] = (mean, cv * abs(mean) / math.sqrt(n), df)
    return residual_table(_replicates(settings), predicted, settings["alpha"])


def evaluation_packing_cv(settings: dict, evaluation: dict) -> dict[tuple[str, str], tuple]:
    """The model's between-packing CV of each measured (test, feature) at ``evaluation``,
    with its degrees of freedom (:func:`doe.discrepancy.pooled_packing_cv`)."""
    stored = {(c, f): evaluation["predictions"][c][f] for c, f in _points_measured(settings)}
    return pooled_packing_cv({k: (m, se * math.sqrt(n), n) for k, (m, se, n)
                              in stored.items()}, _test_of(settings))


def _probe(settings: dict, parameter: str) -> dict[str, float]:
    return {**baseline(settings), parameter: find_parameter(settings, parameter).probe}


def _change(evaluations: dict, settings: dict, parameter: str,
            points: list[tuple[str, str]]) -> np.ndarray:
    base = evaluations[_key(settings, baseline(settings))]["predictions"]
    probe = evaluations[_key(settings, _probe(settings, parameter))]["predictions"]
    return np.array([math.log(probe[c][f][0] / base[c][f][0]) for c, f in points])


def analyse(settings: dict, evaluations: dict, study: dict) -> dict:
    """Residuals of the calibrated model, the ranked candidates and the decision."""
    points = _points_measured(settings)
    table = _residuals(settings, evaluations[_key(settings, baseline(settings))])
    cv = pooled_cv(_replicates(settings))
    df_error = min(df for df in (cv[f][1] for f in settings["features"] if f in cv) if df)
    signatures, changes = {}, {}
    catalogue = candidates_of(settings)
    for name in settings["candidates"]:
        parameters = catalogue[name].parameters
        columns = np.column_stack([_change(evaluations, settings, p.name, points)
                                   for p in parameters])
        changes[name] = {p.name: columns[:, j].tolist() for j, p in enumerate(parameters)}
        # β = 1 is the probe; β's bounds keep each parameter within coded −1…+1
        signatures[name] = (columns, [list(p.beta_bounds) for p in parameters],
                            [p.name for p in parameters])
    significant = int(table["significant"].sum())
    ranking = rank_candidates(table["log_residual"], table["residual_se"], signatures, df_error,
                              settings["alpha"], point_df=table["df"],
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
                                 evaluations[_key(settings, baseline(settings))])
    out["geometry"] = geometry_differences(study, settings)
    out["headline"] = headline(out)
    out["finding"] = _finding(out, settings)
    return out


FEW_PACKING_DF = 5  # below it the finding says how uncertain the packing scatter is


def detection(table: pd.DataFrame, settings: dict, evaluation: dict) -> dict:
    """What these specimens and packings can see: each point's detection limit (the move
    its test finds with 80 % power, :func:`doe.discrepancy.detection_limit`), the least
    and largest of them, and per feature what would bring a move of ``detect_percent``
    into view at its least sensitive condition: more specimens at these packings, or more
    model packings, or both (none when the packings alone already hide it)."""
    limits = [{"condition": r["condition"], "feature": r["feature"],
               "percent": 100 * float(r["detectable"])} for _, r in table.iterrows()]
    target = math.log1p(settings["detect_percent"] / 100)
    helps = []
    for feature, rows in table.groupby("feature", sort=False):
        worst = rows.loc[rows["detectable"].idxmax()]
        if worst["detectable"] <= settings["detect_percent"] / 100:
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


def detection_words(found: dict, settings: dict) -> str:
    """The detection limit, in words, for every finding."""
    d = found["detection"]
    low, high = d["lowest"], d["highest"]
    words = (f"With these specimens and {settings['specimens']} model packing(s) a move is "
             f"seen (80 % power) from {low['percent']:.0f} % ({low['feature']} in "
             f"{low['condition']}) to {high['percent']:.0f} % ({high['feature']} in "
             f"{high['condition']}); smaller ones cannot be seen")
    helps = []
    for h in d["helps"]:
        ways = [f"{h['specimens']} specimens (now {h['specimens_now']})" if h["specimens"]
                else None,
                f"{h['packings']} model packings (now {h['packings_now']})" if h["packings"]
                else None]
        ways = [w for w in ways if w]
        helps.append(f"{h['feature']} in {h['condition']}: "
                     + (" or ".join(ways) if ways else "both more specimens and more model "
                        "packings, or a finer resolution"))
    if helps:
        words += (f". To see a {settings['detect_percent']:g} % move: " + "; ".join(helps))
    df = d["packing_df"]
    if 0 < df < FEW_PACKING_DF:
        factor = math.sqrt(df / stats.chi2.ppf(0.05, df))
        words += (f". The model's packing scatter rests on {df + 1} packings ({df} degrees "
                  f"of freedom): the true scatter may be up to {factor:.1f} times the "
                  "estimate (95 %), so more model packings would sharpen every test")
    return words + "."


def test_queue(found: dict, settings: dict) -> list[str]:
    """The candidates the workflow adds and calibrates in turn, until one explains the
    disagreement: with ``add: auto`` the one the signatures name (else the best partial
    one), then the other significant candidates by AIC, ``max_tested`` in all; none when
    candidates cannot be told apart or none is significant.  ``add: NAME`` tests NAME."""
    add = settings["add"]
    if add != "auto":
        return [] if add == "none" else [add]
    first = found["named"] or found["partial"]
    if not first:
        return []
    significant = [r["name"] for r in found["ranking"] if r["p_adjusted"] < settings["alpha"]]
    return list(dict.fromkeys([first, *significant]))[:settings.get("max_tested", 1)]


def stage_name(kind: str, test: int) -> str:
    """The stage of the ``test``-th candidate's ``kind`` ("calibration", "verification"):
    ``calibration`` for the first, ``calibration-2`` for the second, …"""
    return kind if test == 1 else f"{kind}-{test}"


RANGE_EDGE = 1e-3  # coded: a value or a 95 % interval this near ±1 is at the range's bound


def parameter_change(settings: dict, name: str, coded: float) -> float | None:
    """How far a model-parameter candidate at ``coded`` lies from its calibrated value,
    relative (−0.15: 15 % below); None for an effect."""
    candidate = candidates_of(settings)[name]
    if candidate.kind != "parameter":
        return None
    return candidate.parameters[0].to_actual(coded) / candidate.value - 1.0


def noise_floor(residual_se) -> float:
    """The weighted RMS gap a perfect model would leave: each residual pure noise of its
    standard error, E[Σ w r²] = m, so the floor is √(m / Σ w), w = 1/se²."""
    w = 1.0 / np.asarray(residual_se, float) ** 2
    return float(np.sqrt(len(w) / np.sum(w)))


def confirms(after: dict) -> bool:
    """Whether a calibrated candidate explains the disagreement: its confirmation
    (:func:`doe.discrepancy.confirmation`) under one error model, its value inside its
    range."""
    return bool(after["confirmation"]["confirmed"])


def tested(found: dict, tests: list[dict], settings: dict) -> dict:
    """The finding once the candidates have been calibrated in turn (``tests``: each
    {"candidate", "calibration", "after"}): the first that :func:`confirms` is named;
    otherwise the disagreement is not explained, and the one that left the smallest gap
    is the best partial candidate."""
    chosen = next((t for t in tests if confirms(t["after"])), None)
    best = chosen or min(tests, key=lambda t: t["after"]["weighted_rms"])
    added = best["candidate"]
    summary = [{"candidate": t["candidate"], "weighted_rms": t["after"]["weighted_rms"],
                "noise_floor": t["after"]["noise_floor"],
                **{k: t["after"]["confirmation"][k] for k in
                   ("improvement_f", "improvement_p", "consistency_p", "at_bound")},
                "interval_at_bound": t["after"]["interval_at_bound"],
                "significant": t["after"]["significant"],
                "parameter_change": parameter_change(settings, t["candidate"],
                                                     t["calibration"]["coded"].get(
                                                         t["candidate"], 0.0))}
               for t in tests]
    out = {**found, "named": added if chosen else None, "partial": None if chosen
           else added, "explained": chosen is not None, "tested": added, "tests": summary,
           "parameter_change": next(t["parameter_change"] for t in summary
                                    if t["candidate"] == added)}
    out["headline"] = headline(out)
    left = "; ".join(
        f"{_adding(settings, t['candidate'])}, the weighted RMS gap went from "
        f"{100 * found['weighted_rms']:.2f} % to {100 * t['weighted_rms']:.2f} % "
        f"(noise floor {100 * t['noise_floor']:.2f} %; {_tests_in_words(t, settings)}"
        f") and {t['significant']} of {found['points']} points still disagree"
        for t in (summary if not chosen else [s for s in summary if s["candidate"] == added]))
    evidence = (f"{geometry_words(out['geometry'])}{_sentence(_evidence(out, settings))} "
                f"{detection_words(out, settings)}")
    rule = (f"a significant improvement (p < {settings['alpha']}), what is left "
            "consistent with the error and a value inside its range would have named")
    if chosen:
        out["finding"] = f"{out['headline']}: {left}. {evidence}"
    elif len(tests) == 1:
        out["finding"] = (f"{out['headline']}. {added}, the best candidate, is only "
                          f"partial: {left} ({rule} it). {evidence}")
    else:
        out["finding"] = (f"{out['headline']}. None of the {len(tests)} candidates tested "
                          f"is more than partial: {left} ({rule} one); {added} came "
                          f"closest. {evidence}")
    return out


def _tests_in_words(test: dict, settings: dict) -> str:
    """A tested candidate's confirmation, in words."""
    alpha = settings["alpha"]
    words = (f"improvement F = {test['improvement_f']:.3g}, p = {test['improvement_p']:.2g}"
             + ("" if test["improvement_p"] < alpha else ", not significant")
             + f"; what is left against the error: p = {test['consistency_p']:.2g}"
             + (", consistent" if test["consistency_p"] > alpha else ", more than error"))
    if test["at_bound"]:
        words += "; it is calibrated at the bound of its range, so it is not confirmed"
    elif test["interval_at_bound"]:
        words += ("; its 95 % interval reaches the bound of its range (the range may not "
                  "hold the value)")
    return words


def _adding(settings: dict, name: str) -> str:
    """How a candidate is tested, in words: an effect is added, a parameter re-calibrated."""
    if candidates_of(settings)[name].kind == "parameter":
        return f"re-calibrating the model's {name}"
    return f"adding {name} and calibrating it"


def headline(out: dict) -> str:
    """The finding's first line: what the analysis can say, in a few words."""
    if out.get("added") and not out.get("tested"):
        return (f"testing: {out['added']} is calibrated to see whether it explains the "
                "disagreement")
    if out["named"]:
        change = out.get("parameter_change")
        what = (f"{out['named']} is the most likely missing effect" if change is None else
                f"the model's parameter {out['named']} is off, by about {100 * change:+.0f} %")
        how = ("re-calibrating" if change is not None else "adding and calibrating")
        return f"named: {what}" + (f", confirmed by {how} it" if out.get("tested") else "")
    if out["indistinguishable"]:
        return (f"indistinguishable: {' and '.join(out['indistinguishable'])} each explain "
                "the disagreement; these data cannot tell them apart")
    if out["significant"]:
        return "not explained: no candidate explains the disagreement"
    d = out["detection"]
    return (f"no significant discrepancy: none beyond the detection limits, "
            f"{d['lowest']['percent']:.0f}–{d['highest']['percent']:.0f} % by measured "
            "value, could be seen")


def residual_pattern(table: pd.DataFrame, settings: dict) -> list[dict]:
    """The points that disagree, largest first: each test's condition (rig, loading
    speed, effects), the feature and the sign and size of its relative residual."""
    conditions = {m["name"]: m for m in settings["measurements"]}
    rows = table[table["significant"]]
    rows = rows.loc[rows["residual"].abs().sort_values(ascending=False).index]
    return [{"condition": r["condition"], "feature": r["feature"],
             "rig": (conditions[r["condition"]].get("rig") or {}).get("kind"),
             "loading_speed_m_s": (conditions[r["condition"]].get("rig") or {}).get(
                 "loading_speed_m_s"),
             "effects": conditions[r["condition"]].get("effects") or {},
             "residual_percent": 100 * float(r["residual"]),
             "direction": "measured above the model" if r["residual"] > 0
             else "measured below the model"} for _, r in rows.iterrows()]


def unmeasured_where_it_disagrees(settings: dict, evaluations: dict, table: pd.DataFrame
                                  ) -> list[dict]:
    """Measurements that would help: the features not yet measured in the conditions
    that disagree (the shape of the disagreement across features tells effects apart)."""
    measured = set(_points_measured(settings))
    disagreeing = list(dict.fromkeys(table["condition"][table["significant"]]))
    return [{"condition": c, "feature": f} for c in disagreeing for f in FEATURES
            if (c, f) not in measured and _predicted_everywhere(evaluations, c, f)]


def _separating(settings: dict, evaluations: dict, ranking, cv) -> list[dict]:
    measured = set(_points_measured(settings))
    conditions = [m["name"] for m in settings["measurements"]] + [
        c["name"] for c in settings["extra_conditions"]]
    others = [(c, f) for c in conditions for f in FEATURES
              if (c, f) not in measured and _predicted_everywhere(evaluations, c, f)]
    if not others:
        return []
    n = float(np.median([len(v) for v in _replicates(settings).values()]))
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


def _finding(out: dict, settings: dict) -> str:
    """The headline, then the evidence behind it and the detection limit, in one
    paragraph."""
    return f"{out['headline']}. {geometry_words(out['geometry'])}" \
        f"{_sentence(_evidence(out, settings))} {detection_words(out, settings)}"


def _sentence(text: str) -> str:
    """``text`` ending with one full stop."""
    return text.rstrip(". ") + "."


def _evidence(out: dict, settings: dict) -> str:
    """What the headline rests on: the disagreement, the candidates' verdict and, when it
    is not explained, its pattern and the measurements that would help."""
    where = (f"{out['significant']} of {out['points']} measured values disagree with the "
             f"model beyond measurement error (Holm, α = {settings['alpha']})")
    if out["named"] and out.get("tested"):
        # the signatures' verdict spoke of linear probes, not of the calibrated candidate
        rank = [r["name"] for r in out["ranking"]].index(out["named"]) + 1
        return (f"{where}; by its linear signature {out['named']} ranked {rank} of "
                f"{len(out['ranking'])} candidates by AIC, and calibrated it is confirmed")
    if out["named"]:
        return f"{where}; {out['verdict']}"
    if out["indistinguishable"]:
        tip = ""
        if out["separating"]:
            best = out["separating"][0]
            tip = (f"; measuring {best['feature']} in {best['condition']} would separate "
                   f"them ({best['separation']:.1f} standard errors apart)")
        return f"{where}; {out['verdict']}{tip}"
    if out.get("added") and not out.get("tested"):
        chosen = ("the signatures explain the disagreement with it"
                  if out.get("signatures_named") else out["verdict"])
        return f"{where}; {chosen}"
    if out["significant"]:
        pattern = "; ".join(f"{p['condition']} {p['feature']} {p['residual_percent']:+.1f} %"
                            for p in out["pattern"][:6])
        helps = ", ".join(f"{h['feature']} in {h['condition']}" for h in out["would_help"][:4])
        advice = (f"measuring {helps} would show the disagreement's shape across features"
                  if helps else "every feature of the disagreeing tests is measured already: "
                  "a test in another rig or condition, or another candidate, is needed")
        return f"{where}: {pattern}; {out['verdict']}. {advice[0].upper()}{advice[1:]}"
    return (f"Every measured value lies within measurement error of the model (Holm, "
            f"α = {settings['alpha']}): {out['verdict']}")


def _calibration_points(settings: dict, effect: str, centre: dict | None = None,
                        half_width: float = 1.0) -> tuple[list[str], list[dict]]:
    """The calibration design's points: ``half_width`` around ``centre`` (coded), clipped."""
    names = [p.name for p in candidates_of(settings)[effect].parameters] + list(
        settings["retune"])
    if len(names) == 1:
        unit = np.array(SINGLE_PARAMETER_LEVELS).reshape(-1, 1)
    else:
        unit = central_composite(len(names), center_points=(1, 0), face="ccf").matrix()
    middle = _window_centre(names, centre, half_width)
    grid = np.unique(np.round(middle + half_width * unit, 9), axis=0)
    return names, [{**baseline(settings), **dict(zip(names, map(float, row), strict=True))}
                   for row in grid]


def _window_centre(names: list[str], centre: dict | None, half_width: float) -> np.ndarray:
    """The centre of a refinement window of ``half_width``, moved so that the window lies
    inside the coded range (a full design there can fit a quadratic)."""
    middle = np.array([(centre or {}).get(n, 0.0) for n in names])
    return np.clip(middle, -1.0 + half_width, 1.0 - half_width)


def fit_effect(settings: dict, evaluations: dict, effect: str, centre: dict | None = None,
               half_width: float = 1.0) -> dict:
    """Calibrate the added effect's parameters (and re-tuned factors) on the surfaces.

    The surfaces are fitted to the evaluations inside the region ``half_width`` around
    ``centre`` (the whole coded range by default), and the optimum is searched there.
    """
    names, _ = _calibration_points(settings, effect)
    middle = _window_centre(names, centre, half_width)
    lower, upper = middle - half_width, middle + half_width
    others = {n: v for n, v in baseline(settings).items() if n not in names}
    points = _points_measured(settings)
    inside = [e for e in evaluations.values()
              if all(abs(e["coded"][n] - v) < 1e-9 for n, v in others.items())
              and all(lower[j] - 1e-9 <= e["coded"][n] <= upper[j] + 1e-9
                      for j, n in enumerate(names))
              and all(c in e["predictions"] for c, _ in points)]
    x = np.array([[e["coded"][n] for n in names] for e in inside])
    y = np.array([[e["predictions"][c][f][0] for c, f in points] for e in inside])
    replicates = _replicates(settings)
    mean = np.array([np.mean(replicates[p]) for p in points])
    # the residuals' error, in log units (the model's packing spread included)
    se = _residuals(settings, evaluations[_key(settings, baseline(settings))])[
        "residual_se"].to_numpy()
    fit = fit_parameters(x, y, mean, se, default_factor_names(len(names)), lower, upper)
    interval = np.clip(fit.interval(), -1.0, 1.0)
    coded = {n: float(v) for n, v in zip(names, fit.coded, strict=True)}
    full = {**baseline(settings), **coded}
    table = []
    for j, name in enumerate(names):
        def actual(level: float, name=name) -> float:
            if name in settings["retune"]:
                return actual_values(settings, {**full, name: level})[name]
            parameter = find_parameter(settings, name)
            if parameter.reciprocal and level <= -1.0 + 1e-12:
                return math.inf  # 1/m = 0: no scatter (reported as null, unbounded)
            return parameter.to_actual(level)
        low, high = sorted((actual(interval[j, 0]), actual(interval[j, 1])))
        table.append({"parameter": name, "coded": coded[name], "value": actual(coded[name]),
                      "ci95_low": low, "ci95_high": high,
                      "at_region_bound": fit.at_bound[j],
                      "at_range_bound": bool(abs(coded[name]) >= 1.0 - RANGE_EDGE),
                      "interval_at_range_bound": bool(interval[j, 0] <= -1.0 + RANGE_EDGE
                                                      or interval[j, 1] >= 1.0 - RANGE_EDGE)})
    return {"effect": effect, "coded": full, "parameters": table, "chi2": fit.chi2,
            "dof": fit.dof, "scale": fit.scale, "design_points": len(inside),
            "surface_se": list(fit.surface_se),
            "half_width": half_width}


class Discrepancy:
    """The discrepancy workflow as the :class:`service.workflows.driver.WorkflowDriver` runs it."""

    name = "discrepancy"
    first_stage = STAGES[0]

    def start(self, stage: str, study: dict, settings: dict, campaign: dict
              ) -> list[DesignSpec]:
        """The designs that start ``stage``."""
        conditions = settings["measurements"]
        if stage == "signatures":
            points = [baseline(settings), *(_probe(settings, n) for n in settings["moving"]
                                            if n not in settings["retune"])]
            return _designs(study, settings, conditions + settings["extra_conditions"],
                            points, stage)
        outputs = campaign["outputs"]
        kind = stage.partition("-")[0]
        if kind == "calibration":
            done = {e["key"] for e in outputs["evaluations"]}
            _, points = _calibration_points(settings, outputs["discrepancy"]["added"])
            return _designs(study, settings, conditions,
                            [p for p in points if _key(settings, p) not in done], stage)
        return _designs(study, settings, conditions, [outputs["calibration"]["coded"]],
                        stage)

    def _calibrate(self, stage: str, study: dict, settings: dict, campaign: dict,
                   evaluations: dict, outputs: dict) -> StageOutcome:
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
        if len(rounds) <= settings["refinements"]:
            done = set(evaluations)
            _, points = _calibration_points(settings, effect, fit["coded"], half_width / 2)
            new = [p for p in points if _key(settings, p) not in done]
            if new:
                return StageOutcome(outputs, more_designs=_designs(
                    study, settings, settings["measurements"], new, stage))
        return StageOutcome(outputs, stage.replace("calibration", "verification"))

    def finish(self, stage: str, study: dict, settings: dict, campaign: dict,
               runs_by_design: dict[int, list[dict]], designs: dict[int, dict]
               ) -> StageOutcome:
        """Analyse ``stage``'s runs and name the next stage (none after a null finding)."""
        outcome = self._finish(stage, settings, study, campaign,
                               _evaluations(settings, campaign, runs_by_design, designs))
        outcome.outputs = jsonable(outcome.outputs)
        return outcome

    def _finish(self, stage: str, settings: dict, study: dict, campaign: dict,
                evaluations: dict) -> StageOutcome:
        outputs = {"evaluations": list(evaluations.values())}
        if stage == "signatures":
            found = analyse(settings, evaluations, study)
            found["queue"] = test_queue(found, settings)
            found["added"] = found["queue"][0] if found["queue"] else None
            if found["added"]:
                found["signatures_named"], found["named"] = found["named"], None
                found["headline"] = headline(found)
                found["finding"] = _finding(found, settings)
            outputs["discrepancy"] = found
            return StageOutcome(outputs, "calibration" if found["added"] else None)
        if stage.startswith("calibration"):
            return self._calibrate(stage, study, settings, campaign, evaluations, outputs)
        return self._verify(settings, campaign, evaluations, outputs)

    def _verify(self, settings: dict, campaign: dict, evaluations: dict, outputs: dict
                ) -> StageOutcome:
        """The residuals at the tested candidate's calibrated value; the next candidate
        is tested unless this one explains the disagreement or none is left."""
        calibration = campaign["outputs"]["calibration"]
        base = evaluations[_key(settings, baseline(settings))]
        before = _residuals(settings, base)
        after = _residuals(settings, evaluations[_key(settings, calibration["coded"])],
                           error_from=base)
        found = campaign["outputs"]["discrepancy"]
        se = before["residual_se"]
        gap = weighted_rms(after["log_residual"], se)

        tested_names = [p.name for p in candidates_of(settings)[found["added"]].parameters]
        rows = [r for r in calibration["parameters"] if r["parameter"] in tested_names]
        at_bound = any(r["at_range_bound"] for r in rows)
        check = confirmation(before["log_residual"], after["log_residual"], se,
                             len(calibration["parameters"]), float(np.median(before["df"])),
                             settings["alpha"], at_bound)
        result = {"residuals": records(after), "weighted_rms": gap,
                  "significant": int(after["significant"].sum()),
                  "gap_reduction": 1.0 - gap / found["weighted_rms"]
                  if found["weighted_rms"] else 0.0,
                  "noise_floor": noise_floor(se), "confirmation": check.as_dict(),
                  "interval_at_bound": any(r["interval_at_range_bound"] for r in rows)}
        tests = [*campaign["outputs"].get("tests", []),
                 {"candidate": found["added"], "calibration": calibration, "after": result}]
        queue = found.get("queue") or [found["added"]]
        outputs["tests"] = tests
        if not confirms(result) and len(tests) < len(queue):
            following = {**found, "added": queue[len(tests)]}
            following["headline"] = headline(following)
            following["finding"] = _finding(following, settings)
            outputs |= {"discrepancy": following, "calibration_rounds": [], "after": result}
            return StageOutcome(outputs, stage_name("calibration", len(tests) + 1))
        final = tested(found, tests, settings)
        chosen = next(t for t in tests if t["candidate"] == final["tested"])
        outputs |= {"discrepancy": final, "after": chosen["after"],
                    "calibration": chosen["calibration"]}
        return StageOutcome(outputs)
