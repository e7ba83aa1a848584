"""A discrepancy analysis's settings: their validation, and the model's coded levels."""

from __future__ import annotations

import math
from typing import Literal

from pydantic import Field

from dem_core.simulate import FIDELITIES
from doe.analysis import jsonable
from doe.discrepancy import pooled_cv
from doe.errors import DoeError
from service.workflows.discrepancy.catalogue import (
    DEFAULT_PARAMETERS,
    EFFECTS,
    candidates_of,
    find_parameter,
    parameter_candidate,
)
from service.workflows.discrepancy.requests import (
    DEFAULT_FEATURES,
    FEATURES,
    ConditionIn,
    DiscrepancyIn,
    Feature,
    GeometryIn,
)
from service.workflows.fields import Strict

STAGES = ("signatures", "calibration", "verification")


class DiscrepancyError(DoeError):
    """The discrepancy analysis cannot go on; the message names the field or the reason."""


class Measurement(ConditionIn):
    """A measured condition as the settings keep it: its replicates as feature values (its
    curves read into them), how many were curves, and the specimens' measured geometry."""

    replicates: list[dict[Feature, float]] = Field(min_length=1)
    geometry: GeometryIn | None = None
    curves_read: int = Field(default=0, ge=0)


class ParameterCandidate(Strict):
    """A model parameter the analysis may test: the run parameter it sets (``target``) and
    its calibrated value."""

    target: str
    value: float


class DiscrepancySettings(DiscrepancyIn):
    """A discrepancy analysis's settings, as its campaign stores them: the request resolved
    against the study (the candidates, the features, the measurements' replicates), with
    the calibrated model's factor values, the model parameters it may test and the coded
    parameters that move (``moving``: the candidates' parameters, then the re-tuned
    factors)."""

    measurements: list[Measurement] = Field(min_length=1)
    features: list[Feature] = Field(min_length=1)
    candidates: list[str] = Field(min_length=1)
    workflow: Literal["discrepancy"] = "discrepancy"
    parameter_candidates: dict[str, ParameterCandidate]
    model_parameters: dict[str, float]
    moving: list[str]


def discrepancy_settings(body: dict, study: dict, model_parameters: dict[str, float]
                         ) -> DiscrepancySettings:
    """Validated, complete settings of a new discrepancy analysis.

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
    # a curve is kept as its features (the settings are re-read on every pass)
    measurements = [{**{k: v for k, v in m.items() if k != "curves"},
                     "replicates": measured_replicates(m, f"measurements[{i}]"),
                     "curves_read": len(m.get("curves") or [])}
                    for i, m in enumerate(body["measurements"])]
    features = list(dict.fromkeys(body.get("features") or [])) or [
        f for f in DEFAULT_FEATURES if any(f in r for m in measurements for r in m["replicates"])]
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
    catalogue = {**EFFECTS, **{n: parameter_candidate(n, **p) for n, p in parameters.items()}}
    moving = [p.name for c in candidates for p in catalogue[c].parameters] + list(retune)
    return DiscrepancySettings.model_validate(jsonable(
        {**body, "workflow": "discrepancy", "candidates": candidates,
         "parameter_candidates": parameters,
         "add": add, "retune": list(retune), "features": list(features),
         "measurements": measurements,
         "extra_conditions": body.get("extra_conditions") or [],
         "model_parameters": {n: float(v) for n, v in model_parameters.items() if n in names},
         "moving": moving}))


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


def measured_replicates(measurement: dict, where: str) -> list[dict]:
    """A measurement's replicates as feature dicts; curves become their features.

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


def baseline(settings: DiscrepancySettings) -> dict[str, float]:
    """Coded levels of the calibrated model: every effect off, its parameters and
    re-tuned factors at their calibrated values (coded 0)."""
    return {n: (0.0 if n in settings.retune else find_parameter(settings, n).baseline)
            for n in settings.moving}


def probe_levels(settings: DiscrepancySettings, parameter: str) -> dict[str, float]:
    """Coded levels of ``parameter``'s signature probe: the calibrated model with that
    parameter at its probe level."""
    return {**baseline(settings), parameter: find_parameter(settings, parameter).probe}


def actual_values(settings: DiscrepancySettings, coded: dict[str, float]) -> dict[str, float]:
    """A run's actual values: the model's bond parameters, effects and re-tuned factors."""
    fraction = settings.retune_fraction
    model = settings.model_parameters
    actual = {n: v for n, v in model.items() if n not in settings.retune}
    for name, level in coded.items():
        if name in settings.retune:
            actual[name] = model[name] * (1.0 + fraction * level)
            continue
        parameter = find_parameter(settings, name)
        for target in parameter.dem_names:
            actual[target] = parameter.to_actual(level)
    return actual


def condition_overrides(study: dict, condition: ConditionIn, fidelity: str | None = None
                        ) -> dict:
    """The study sections a condition replaces (rig, specimen, effects of the material);
    the analysis's ``fidelity``, if any, sets the specimen's resolution."""
    overrides = {}
    if condition.rig:
        overrides["rig"] = dict(condition.rig)
    if condition.specimen:
        overrides["specimen"] = dict(condition.specimen)
    if fidelity:
        overrides["specimen"] = {**overrides.get("specimen", {}), "fidelity": fidelity}
    if condition.effects:
        effects = {**((study.get("material") or {}).get("effects") or {}),
                   **condition.effects}
        overrides["material"] = {"effects": effects}
    return overrides


def parameter_change(settings: DiscrepancySettings, name: str, coded: float
                     ) -> float | None:
    """How far a model-parameter candidate at ``coded`` lies from its calibrated value,
    relative (−0.15: 15 % below); None for an effect."""
    candidate = candidates_of(settings)[name]
    if candidate.kind != "parameter":
        return None
    return candidate.parameters[0].to_actual(coded) / candidate.value - 1.0
