"""The effect fit: a candidate's calibration design, and its parameters fitted to it."""

from __future__ import annotations

import math

import numpy as np

from doe.designs import central_composite, default_factor_names
from doe.discrepancy import fit_parameters, hold_out
from service.workflows.discrepancy.catalogue import candidates_of, find_parameter
from service.workflows.discrepancy.evaluation import (
    measured_points,
    point_key,
    replicate_values,
    residuals,
)
from service.workflows.discrepancy.settings import (
    DiscrepancySettings,
    actual_values,
    baseline,
)

SINGLE_PARAMETER_LEVELS = (-1.0, -0.5, 0.0, 0.5, 1.0)
RANGE_EDGE = 1e-3  # coded: a value or a 95 % interval this near ±1 is at the range's bound


def calibration_points(settings: DiscrepancySettings, effect: str, centre: dict | None = None,
                       half_width: float = 1.0) -> tuple[list[str], list[dict]]:
    """The calibration design's points: ``half_width`` around ``centre`` (coded), clipped."""
    names = [p.name for p in candidates_of(settings)[effect].parameters] + list(
        settings.retune)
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


def fit_effect(settings: DiscrepancySettings, evaluations: dict, effect: str,
               centre: dict | None = None, half_width: float = 1.0) -> dict:
    """Calibrate the added effect's parameters (and re-tuned factors) on the surfaces.

    The surfaces are fitted to the evaluations inside the region ``half_width`` around
    ``centre`` (the whole coded range by default), and the optimum is searched there.
    ``hold_out`` predicts each measured condition from the calibration on the others
    (:func:`doe.discrepancy.hold_out`), the error's degrees of freedom those of the
    residuals.
    """
    names, _ = calibration_points(settings, effect)
    middle = _window_centre(names, centre, half_width)
    lower, upper = middle - half_width, middle + half_width
    others = {n: v for n, v in baseline(settings).items() if n not in names}
    points = measured_points(settings)
    inside = [e for e in evaluations.values()
              if all(abs(e["coded"][n] - v) < 1e-9 for n, v in others.items())
              and all(lower[j] - 1e-9 <= e["coded"][n] <= upper[j] + 1e-9
                      for j, n in enumerate(names))
              and all(c in e["predictions"] for c, _ in points)]
    x = np.array([[e["coded"][n] for n in names] for e in inside])
    y = np.array([[e["predictions"][c][f][0] for c, f in points] for e in inside])
    replicates = replicate_values(settings)
    mean = np.array([np.mean(replicates[p]) for p in points])
    # the residuals' error, in log units (the model's packing spread included)
    base = residuals(settings, evaluations[point_key(settings, baseline(settings))])
    se = base["residual_se"].to_numpy()
    factor_names = default_factor_names(len(names))
    fit = fit_parameters(x, y, mean, se, factor_names, lower, upper)
    held = hold_out(x, y, mean, se, factor_names, [c for c, _ in points],
                    float(np.median(base["df"])), settings.alpha, lower, upper)
    interval = np.clip(fit.interval(), -1.0, 1.0)
    coded = {n: float(v) for n, v in zip(names, fit.coded, strict=True)}
    full = {**baseline(settings), **coded}
    table = []
    for j, name in enumerate(names):
        def actual(level: float, name=name) -> float:
            if name in settings.retune:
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
            "surface_se": list(fit.surface_se), "hold_out": held.as_dict(),
            "half_width": half_width}
