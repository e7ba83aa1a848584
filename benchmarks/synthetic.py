"""Synthetic "measurements" with a hidden effect, to test the discrepancy workflow.

The truth is the calibrated model with one candidate effect switched on at a chosen
strength, simulated at every condition on the same packings as the model; each replicate
then gets independent multiplicative Gaussian noise of coefficient of variation
``noise_cv`` on every feature.  The workflow is given the measurements and not told the
effect.
"""

from __future__ import annotations

import numpy as np

from service.studies.schemas import DiscrepancyIn
from service.workflows import design_factory
from service.workflows.discrepancy import (
    DEFAULT_FEATURES,
    Discrepancy,
    condition_overrides,
    discrepancy_settings,
)
from service.workflows.discrepancy.requests import ConditionIn
from service.workflows.local import LocalRunner, run_locally
from storage.studies import with_study_overrides


def synthetic_measurements(runner: LocalRunner, study: dict, model_parameters: dict,
                           conditions: list[dict], hidden: dict[str, float],
                           packing_seeds: list[int], noise_cv: float = 0.03,
                           replicates: int = 5, seed: int = 0,
                           fresh_packings: bool = False) -> tuple[list[dict], dict]:
    """(measurements, true means): one measurement per condition with ``replicates`` rows.

    ``hidden`` maps dem_core effect parameters to their true values (``{}`` for none).
    By default every replicate is the truth's mean over ``packing_seeds`` (the model's own
    packings) with noise.  With ``fresh_packings`` each replicate is a specimen of its
    own, a packing the model never saw (seeded by ``seed``, the condition and the
    replicate), as in a laboratory: the replicates' scatter is the specimens' and the
    noise together.
    """
    truth = {}
    for index, condition in enumerate(conditions):
        overrides = condition_overrides(study, ConditionIn.model_validate(condition))
        view = with_study_overrides(study, {"study_overrides": overrides})
        seeds = fresh_seeds(seed, index, replicates) if fresh_packings else packing_seeds
        truth[condition["name"]] = [runner.submit(view, {**model_parameters, **hidden}, s)
                                    for s in seeds]
    measurements, means = [], {}
    for index, condition in enumerate(conditions):
        outcomes = [runner.result(k) for k in truth[condition["name"]]]
        failed = [fields["last_error"] for state, fields in outcomes if state != "succeeded"]
        if failed:
            raise RuntimeError(f"condition {condition['name']}: {failed[0]}")
        present = [f for f in DEFAULT_FEATURES
                   if all(f in fields["responses"] for _, fields in outcomes)]
        values = {f: np.array([fields["responses"][f] for _, fields in outcomes])
                  for f in present}
        mean = {f: float(v.mean()) for f, v in values.items()}
        rng = np.random.default_rng([seed, index])
        rows = [{f: (values[f][j] if fresh_packings else mean[f])
                 * (1.0 + noise_cv * rng.standard_normal()) for f in present}
                for j in range(replicates)]
        measurements.append({**condition, "replicates": rows})
        means[condition["name"]] = mean
    return measurements, means


def fresh_seeds(seed: int, condition_index: int, count: int) -> list[int]:
    """Packing seeds of ``count`` laboratory specimens of one condition, from a stream
    apart from the model's (:func:`service.workflows.design_factory.packing_seeds`)."""
    stream = np.random.SeedSequence([seed, condition_index, 0x5EED])
    return [int(s) for s in stream.generate_state(count)]


# The scenario of `benchmarks/discrepancy.py` (the tests run it on a unit specimen).  Its
# calibrated model has a skin nearly as stiff and strong as the core, so that the
# skin–core interface carries load (with the seed paper's soft skin an interface effect
# moves no measurement by more than 5 %).
MODEL_PARAMETERS = {"core_core.normal_stiffness": 7.37e11,
                    "skin_skin.normal_stiffness": 2e11, "skin_skin.shear_stiffness": 3e10,
                    "skin_skin.critical_normal_stress": 6e7,
                    "skin_skin.critical_shear_stress": 6e7}
STUDY = {"id": 0, "name": "stiff-skin stem (synthetic measurements)",
         "factors": [{"name": n, "low": v / 2, "high": 2 * v, "scale": "linear", "unit": ""}
                     for n, v in MODEL_PARAMETERS.items()],
         "specimen": {"fidelity": "coarse"}, "rig": {"kind": "three-point-bending"},
         "material": {}}
# The unit specimen of the acceptance tests: the scenario's stem made small (6 mm thick,
# 30 mm long, on a 24 mm span), at set speeds with density scaling 100: cheap runs, not
# quasi-static, for tests of the workflow's statistics only.
UNIT_STUDY = {**STUDY,
              "specimen": {"fidelity": "coarse", "diameter_m": 0.006, "length_m": 0.03},
              "rig": {"kind": "three-point-bending", "span_m": 0.024,
                      "loading_speed_m_s": 0.2, "max_displacement_m": 0.012},
              "material": {"density_scale": 100.0}}
# The features every run has: a run that reaches its travel unbroken has no work to failure.
PRE_PEAK = ["peak_force_n", "displacement_at_peak_m", "initial_stiffness_n_per_m"]
CONDITIONS = [
    {"name": "bending", "rig": {"kind": "three-point-bending"}},
    {"name": "compression", "rig": {"kind": "compression"}},
    {"name": "tension", "rig": {"kind": "tension"}},
    {"name": "tension-fast", "rig": {"kind": "tension", "loading_speed_m_s": 0.8}},
    {"name": "shear", "rig": {"kind": "shear"}},
    {"name": "shear-fast", "rig": {"kind": "shear", "loading_speed_m_s": 0.8}},
    {"name": "tension-mc40", "rig": {"kind": "tension"},
     "effects": {"moisture.content_percent": 40.0}},
    {"name": "tension-mc60", "rig": {"kind": "tension"},
     "effects": {"moisture.content_percent": 60.0}},
]
# Hidden strengths that move some measurements by 10–20 % (between the design's levels).
HIDDEN = {
    "interface": {"interface.stiffness_ratio": 0.5, "interface.strength_ratio": 0.4},
    "viscous_damping": {"viscous_damping.normal_ratio": 2.5,
                        "viscous_damping.shear_ratio": 2.5},
    "strength_scatter": {"strength_scatter.weibull_modulus": 5.0},
    "moisture": {"moisture.softening_per_percent": 0.015},
    "rolling": {"rolling.friction": 1.0},
}


def analyse_synthetic(runner: LocalRunner, hidden: dict[str, float], noise_seed: int = 0,
                      conditions: list[dict] = CONDITIONS, study: dict = STUDY,
                      replicates: int = 5, fresh_packings: bool = False,
                      **options) -> tuple[dict, dict]:
    """(campaign, true means): the discrepancy workflow, run locally on ``runner``, on
    synthetic measurements of the scenario above with ``hidden`` effects (3 % noise,
    ``replicates`` per condition) of ``study`` (default: the scenario's, the seed's stem at
    the coarse resolution). ``options`` are the request's other fields (e.g. ``specimens``).

    The truth is simulated on the packings the analysis itself will use (the request's
    seeds), or with ``fresh_packings`` on one new packing per replicate.
    """
    model = {"parameters": MODEL_PARAMETERS}
    defaults = DiscrepancyIn(model=model, measurements=[{"name": "none", "replicates": [{}]}],
                             **options)
    seeds = design_factory.packing_seeds(defaults.seed, defaults.specimens)
    measurements, truth = synthetic_measurements(runner, study, MODEL_PARAMETERS, conditions,
                                                 hidden, seeds, noise_cv=0.03,
                                                 replicates=replicates, seed=noise_seed,
                                                 fresh_packings=fresh_packings)
    body = DiscrepancyIn(model=model, measurements=measurements, **options).model_dump()
    settings = discrepancy_settings(body, study, MODEL_PARAMETERS)
    return run_locally(Discrepancy(), study, settings, runner), truth
