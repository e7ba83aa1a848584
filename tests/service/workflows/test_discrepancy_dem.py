"""The discrepancy workflow on DEM data with a hidden effect.

The runs are those of a unit specimen: the scenario's stem made small (6 mm thick, 30 mm
long, on a 24 mm span: span/depth 4), loaded at set speeds with density scaling 100. They
are cheap and not quasi-static, which a test of the workflow's statistics does not need;
no calibration, demo or benchmark uses them. Every analysis shares one memoising local
runner, so the calibrated model's runs and the candidates' signatures are simulated once
for the whole module.
"""

import numpy as np
import pytest

from benchmarks.synthetic import CONDITIONS, HIDDEN, STUDY, analyse_synthetic
from service.workflows.driver import LocalRunner

pytestmark = pytest.mark.slow  # DEM campaigns: minutes

SIMULATOR = "service.runner.dem_simulator:simulate"
# The features every run has: a run that reaches its travel unbroken has no work to failure.
PRE_PEAK = ["peak_force_n", "displacement_at_peak_m", "initial_stiffness_n_per_m"]
UNIT_STUDY = {**STUDY,
              "specimen": {"fidelity": "coarse", "diameter_m": 0.006, "length_m": 0.03},
              "rig": {"kind": "three-point-bending", "span_m": 0.024,
                      "loading_speed_m_s": 0.2, "max_displacement_m": 0.012},
              "material": {"density_scale": 100.0}}


@pytest.fixture(scope="module")
def runner():
    with LocalRunner(SIMULATOR, workers=2) as local:
        yield local


# The scenario's hidden effects, with a stronger viscous damping: on the unit specimen
# ζ = 2.5 moves the measurements too little against the 3 % noise for a 60 % reduction.
UNIT_HIDDEN = {**HIDDEN, "viscous_damping": {"viscous_damping.normal_ratio": 3.5,
                                             "viscous_damping.shear_ratio": 3.5}}


def analyse(runner, hidden, noise_seed=0, conditions=CONDITIONS, **options):
    options.setdefault("features", PRE_PEAK)
    campaign, truth = analyse_synthetic(runner, hidden, noise_seed, conditions, UNIT_STUDY,
                                        **options)
    assert campaign["state"] == "succeeded", campaign["error"]
    return campaign["outputs"], truth


@pytest.mark.parametrize("effect", ["interface", "viscous_damping", "strength_scatter",
                                    "moisture"])
def test_a_hidden_effect_is_named_and_adding_it_closes_the_gap(runner, effect):
    outputs, _ = analyse(runner, UNIT_HIDDEN[effect])
    found = outputs["discrepancy"]
    # the premise: the hidden effect moves some measurement by 10–20 % or more
    moved = [abs(r["measured_mean"] / r["predicted"] - 1) for r in found["residuals"]]
    assert max(moved) > 0.10
    assert found["named"] == effect, found["finding"]
    assert outputs["calibration"]["effect"] == effect
    assert outputs["after"]["gap_reduction"] >= 0.60, outputs["after"]
    assert outputs["after"]["weighted_rms"] < found["weighted_rms"]


def test_without_a_hidden_effect_nothing_is_named_in_nine_of_ten_noise_seeds(runner):
    named = []
    for seed in range(10):
        outputs, _ = analyse(runner, {}, noise_seed=100 + seed)
        found = outputs["discrepancy"]
        named.append(found["named"] or found["indistinguishable"] or None)
        assert "calibration" not in outputs or found["named"]
    assert sum(n is None for n in named) >= 9, named


def test_effects_one_measurement_cannot_separate_are_reported_and_a_separating_one_named(
        runner):
    # one peak force of a wet specimen in bending: a softening with moisture and a scatter
    # of bond strengths both lower it
    wet = [{"name": "bending-mc60", "rig": {"kind": "three-point-bending"},
            "effects": {"moisture.content_percent": 60.0}}]
    others = [{"name": "bending-mc40", "rig": {"kind": "three-point-bending"},
               "effects": {"moisture.content_percent": 40.0}},
              {"name": "compression", "rig": {"kind": "compression"}}]
    outputs, _ = analyse(runner, HIDDEN["moisture"], conditions=wet,
                         features=["peak_force_n"], extra_conditions=others)
    found = outputs["discrepancy"]
    assert found["named"] is None, found["finding"]
    assert {"moisture", "strength_scatter"} <= set(found["indistinguishable"])
    assert "calibration" not in outputs
    best = found["separating"][0]
    assert best["separation"] > 3
    assert "cannot tell them apart" in found["finding"]
    assert f"measuring {best['feature']} in {best['condition']}" in found["finding"]


def test_the_calibrated_effect_parameter_brackets_the_hidden_value(runner):
    outputs, _ = analyse(runner, HIDDEN["moisture"])
    (row,) = outputs["calibration"]["parameters"]
    assert row["ci95_low"] < HIDDEN["moisture"]["moisture.softening_per_percent"] < \
        row["ci95_high"]
    assert set(PRE_PEAK) >= {r["feature"] for r in outputs["after"]["residuals"]}
    assert np.isfinite(outputs["after"]["weighted_rms"])


def test_an_effect_outside_the_catalogue_is_not_explained_and_nothing_is_named(runner):
    """A core bond radius ratio of 0.85 is no candidate (issue 18's case): the best
    candidate, added and calibrated to test it, leaves the disagreement, so the finding is
    "not explained" with that candidate as partial, not a confident wrong name."""
    outputs, _ = analyse(runner, {"core_core.radius_ratio": 0.85})
    found = outputs["discrepancy"]
    assert found["significant"] > 0, found["finding"]
    assert found["named"] is None and found["explained"] is False, found["finding"]
    assert found["finding"].startswith("not explained: no candidate explains")
    assert found["partial"] == found["tested"] == outputs["calibration"]["effect"]
    assert found["pattern"] and outputs["after"]["significant"] > 0
