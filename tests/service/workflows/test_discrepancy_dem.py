"""The discrepancy workflow's logic on DEM data with a hidden effect.

The runs are those of a unit specimen (``benchmarks.synthetic.UNIT_STUDY``: the
scenario's stem made small, 6 mm thick and 30 mm long, loaded at set speeds with density
scaling 100). They are cheap and not quasi-static, which a test of the workflow's logic
does not need; no calibration, demo or benchmark of physics uses them. Each test measures
only the conditions its branch needs, all drawn from the same tensile and shear tests, and
every analysis shares one memoising local runner, so that each condition's runs are
simulated once for the whole module.

Most tests measure the truth on the model's own packing (``specimens: 1``): the residuals
then carry no specimen scatter, and the tests check the workflow's logic on effects of
10–20 %. The fresh-packing test measures every replicate on a packing the model never saw,
as a laboratory does. The rates over many noise seeds (nothing named on null data, on the
model's packing and on fresh packings) are measured by ``python -m
benchmarks.discrepancy_false_alarms`` (docs/discrepancy.md); one seed of each is a test
here.
"""

import numpy as np
import pytest

from benchmarks.synthetic import CONDITIONS, HIDDEN, PRE_PEAK, UNIT_STUDY, analyse_synthetic
from service.workflows.discrepancy.catalogue import EFFECTS
from service.workflows.local import LocalRunner

pytestmark = pytest.mark.slow  # DEM campaigns

SIMULATOR = "service.runner.dem_simulator:simulate"


@pytest.fixture(scope="module")
def runner():
    with LocalRunner(SIMULATOR, workers=2) as local:
        yield local


# The scenario's hidden effects, with a stronger viscous damping: on the unit specimen
# ζ = 2.5 moves the measurements too little against the 3 % noise for a 60 % reduction.
UNIT_HIDDEN = {**HIDDEN, "viscous_damping": {"viscous_damping.normal_ratio": 3.5,
                                             "viscous_damping.shear_ratio": 3.5}}
BY_NAME = {c["name"]: c for c in CONDITIONS}
SLOW = [BY_NAME["tension"], BY_NAME["shear"]]
FAST = [BY_NAME["tension-fast"], BY_NAME["shear-fast"]]  # the cheapest runs (0.8 m/s)
WET = [{"name": f"tension-fast-mc{content}", "rig": BY_NAME["tension-fast"]["rig"],
        "effects": {"moisture.content_percent": float(content)}} for content in (40, 60)]
# The conditions each effect's test measures. Viscous damping shows at the fast speeds;
# moisture needs other moisture contents. Strength scatter is tested at the slow speeds:
# with the fast ones as well, the calibrated scatter left 8 of 12 points disagreeing. The
# interface at the fast ones: with the slow ones as well, it left 2 of 12 (65 % of the
# removable gap removed).
EFFECT_CONDITIONS = {"interface": FAST, "viscous_damping": FAST, "strength_scatter": SLOW,
                     "moisture": [BY_NAME["tension-fast"], *WET]}


def analyse(runner, hidden, conditions, noise_seed=0, **options):
    options.setdefault("features", PRE_PEAK)
    if not options.get("fresh_packings"):
        options.setdefault("specimens", 1)  # the truth is on the model's packing
    campaign, truth = analyse_synthetic(runner, hidden, noise_seed, conditions, UNIT_STUDY,
                                        **options)
    assert campaign["state"] == "succeeded", campaign["error"]
    return campaign["outputs"], truth


# Named: the calibrated effect leaves only measurement error. Partial: the effect is the
# best candidate tested and closes most of the gap, but what it leaves is more than the
# measurement error, so nothing is named. The unit specimen's runs are not quasi-static,
# so its responses are rough functions of the effect parameters (the calibration
# surfaces miss their own runs by 5–22 %) and the calibrated value misses; with one model
# packing, the scatter of a Weibull strength distribution between runs is no part of the
# error model either.
OUTCOME = {"interface": "partial", "viscous_damping": "named",
           "strength_scatter": "partial", "moisture": "named"}


@pytest.mark.parametrize("effect", list(OUTCOME))
def test_a_hidden_effect_is_the_best_candidate_and_adding_it_closes_the_gap(runner, effect):
    outputs, _ = analyse(runner, UNIT_HIDDEN[effect], EFFECT_CONDITIONS[effect])
    found = outputs["discrepancy"]
    # the premise: the hidden effect moves some measurement by 10–20 % or more
    moved = [abs(r["measured_mean"] / r["predicted"] - 1) for r in found["residuals"]]
    assert max(moved) > 0.10
    assert found[OUTCOME[effect]] == effect, found["finding"]
    assert outputs["calibration"]["effect"] == effect
    assert outputs["after"]["gap_reduction"] >= 0.60, outputs["after"]
    check = outputs["after"]["confirmation"]
    assert check["improvement_p"] < 0.05
    assert check["confirmed"] is (OUTCOME[effect] == "named")
    if OUTCOME[effect] == "partial":
        assert found["named"] is None and check["consistency_p"] < 0.05
        assert "more than error" in found["finding"]
    # the calibrated values' intervals, widened by the calibration surfaces' own error,
    # hold the hidden ones (issue 34: the interface strength's [0.66, 0.76] missed 0.5)
    hidden = {p.name: UNIT_HIDDEN[effect][p.dem_names[0]] for p in EFFECTS[effect].parameters}
    for row in outputs["calibration"]["parameters"]:
        true = hidden[row["parameter"]]
        assert row["ci95_low"] <= true <= row["ci95_high"], (row, true)


def test_without_a_hidden_effect_nothing_is_named(runner):
    """One noise seed of the null on the model's packing (the rate over ten is
    benchmarks.discrepancy_false_alarms --model-packing): no point disagrees, so nothing
    is named, reported or calibrated."""
    outputs, _ = analyse(runner, {}, FAST, noise_seed=100)
    found = outputs["discrepancy"]
    assert found["significant"] == 0, found["finding"]
    assert found["named"] is None and not found["indistinguishable"] and not found["partial"]
    assert found["headline"].startswith("no significant discrepancy")
    assert "calibration" not in outputs


def test_on_fresh_packings_a_null_names_nothing_with_the_default_packings(runner):
    """Issue 18, one noise seed: with no hidden effect but each replicate a specimen the
    model never saw (the between-packing CV of the unit specimen's features is 10–40 %),
    one model packing flags points; the default number of packings, whose scatter enters
    the residuals' error, names nothing (the rate over ten seeds is
    benchmarks.discrepancy_false_alarms)."""
    fresh = {"replicates": 5, "fresh_packings": True, "add": "none"}
    outputs, _ = analyse(runner, {}, FAST, 300, **fresh)
    found = outputs["discrepancy"]
    assert not (found["named"] or found["indistinguishable"] or found["partial"]), \
        found["finding"]
    one, _ = analyse(runner, {}, FAST, 300, **fresh, specimens=1)
    # the premise: one packing is not enough
    assert one["discrepancy"]["significant"] > 0


def test_effects_one_measurement_cannot_separate_are_reported_and_a_separating_one_named(
        runner):
    # one peak force of a wet specimen in tension: a softening with moisture and a scatter
    # of bond strengths both lower it
    wet, others = [WET[1]], [WET[0], BY_NAME["tension-fast"]]
    outputs, _ = analyse(runner, HIDDEN["moisture"], wet, features=["peak_force_n"],
                         extra_conditions=others)
    found = outputs["discrepancy"]
    assert found["named"] is None, found["finding"]
    assert {"moisture", "strength_scatter"} <= set(found["indistinguishable"])
    assert "calibration" not in outputs
    best = found["separating"][0]
    assert best["separation"] > 3
    assert "cannot tell them apart" in found["finding"]
    assert f"measuring {best['feature']} in {best['condition']}" in found["finding"]


def test_the_calibrated_effect_parameter_brackets_the_hidden_value(runner):
    outputs, _ = analyse(runner, HIDDEN["moisture"], EFFECT_CONDITIONS["moisture"])
    (row,) = outputs["calibration"]["parameters"]
    assert row["ci95_low"] < HIDDEN["moisture"]["moisture.softening_per_percent"] < \
        row["ci95_high"]
    assert set(PRE_PEAK) >= {r["feature"] for r in outputs["after"]["residuals"]}
    assert np.isfinite(outputs["after"]["weighted_rms"])


HIDDEN_RADIUS = {"core_core.radius_ratio": 0.85}


def test_an_effect_outside_the_catalogue_is_not_explained_and_nothing_is_named(runner):
    """A core bond radius ratio of 0.85 with only the physical effects as candidates
    (issue 18's case): each candidate tested, added and calibrated, leaves the
    disagreement, so the finding is "not explained" with the closest one as partial, not a
    confident wrong name."""
    outputs, _ = analyse(runner, HIDDEN_RADIUS, FAST, candidates=list(EFFECTS))
    found = outputs["discrepancy"]
    assert found["significant"] > 0, found["finding"]
    assert found["named"] is None and found["explained"] is False, found["finding"]
    assert found["finding"].startswith("not explained: no candidate explains")
    assert found["partial"] == found["tested"] == outputs["calibration"]["effect"]
    assert found["tests"] and not any(t["improvement_p"] < 0.05 and t["consistency_p"] > 0.05
                                      and not t["at_bound"] for t in found["tests"])
    assert found["pattern"] and outputs["after"]["significant"] > 0


def test_a_mis_calibrated_core_bond_radius_is_named_as_the_parameter_and_how_far_off(runner):
    """The same data with the default candidates, which include the model's own
    parameters: the core bond radius ratio is named (it cannot be told from the core
    stiffness by its linear signature alone; the candidates are calibrated in turn), off by
    about −15 %, and its calibrated value brackets the hidden 0.85."""
    outputs, _ = analyse(runner, HIDDEN_RADIUS, FAST)
    found = outputs["discrepancy"]
    assert found["named"] == "core_core.radius_ratio", found["finding"]
    # two conditions: the hold-out has no two others to calibrate on, and says so
    assert outputs["after"]["hold_out"]["tested"] == []
    assert "no condition could be predicted from the others" in found["finding"]
    # off by about −15 %: −18 % here, within its interval (0.73–0.90, widened by the
    # calibration surfaces' own error on this rough specimen), which holds 0.85
    assert -0.25 < found["parameter_change"] < -0.10
    assert found["headline"].startswith("named: the model's parameter core_core.radius_ratio "
                                        "is off, by about -1")
    (row,) = outputs["calibration"]["parameters"]
    assert row["ci95_low"] < 0.85 < row["ci95_high"]
    assert outputs["after"]["confirmation"]["confirmed"]
