"""The acceptance test of the DEM campaign: what ``make demo`` wrote into its output folder
(``--demo-output``, default of ``make acceptance``: ``demo-output/``), read back as a user
would: the JSON report, the CSV tables, the SQLite file the service kept and the HTML
report in headless Chromium.

The demo runs ``service/seed_paper/campaign.yaml`` (the seed's stem at the coarse
resolution, 3 calibration packings, 5 new ones, an axial tension validation test) on
dem_core through the service. These checks are the whole campaign's: every stage's
figures, the failures and censored runs, the curves, the verdict and its reasons.
"""

import json
import math

import numpy as np
import pandas as pd
import pytest
import yaml
from scipy import stats

from dem_core.failure import NONE as NO_FAILURE
from service.cli.demo import SEED_DATA
from service.reports.render import campaign_report
from storage import campaigns, studies
from storage.database import Database
from tests.service.browser import (
    chromium,
    console_errors,
    figure_data,
    overflowing_tables,
    requested_urls,
    screenshot,
    wait_for_figures,
)

CAMPAIGN_FILE = yaml.safe_load((SEED_DATA / "campaign.yaml").read_text())
SETTINGS = CAMPAIGN_FILE["campaign"]
TARGET_N = CAMPAIGN_FILE["study"]["measured"]["peak_force_n"]
PLACKETT_BURMAN_POINTS = 12  # 8 factors: the 12-run design
INTENDED_MODE = "flexural tension at mid-span"


@pytest.fixture(scope="module")
def report(demo_output) -> dict:
    return json.loads((demo_output / "report.json").read_text())


@pytest.fixture(scope="module")
def outputs(report) -> dict:
    return report["outputs"]


@pytest.fixture(scope="module")
def database(demo_output):
    db = Database(f"sqlite:///{demo_output / 'demo.sqlite3'}")
    yield db
    db.dispose()


@pytest.fixture(scope="module")
def stage_runs(report, database) -> dict[str, list[dict]]:
    """Every run the database holds for each of the campaign's stages."""
    designs = campaigns.get_campaign(database, report["campaign"]["id"])["designs"]
    return {stage: [r for d in ids for r in studies.run_results(database, d)]
            for stage, ids in designs.items()}


def broke(run: dict) -> bool:
    """The run's own ``failed`` response, as the DEM engine reported it."""
    return run["responses"]["failed"] != 0


def test_the_campaign_succeeded_and_the_database_holds_what_the_report_says(
        report, database, stage_runs):
    campaign = campaigns.get_campaign(database, report["campaign"]["id"])
    assert campaign["state"] == "succeeded", campaign["error"]
    assert report["campaign"]["state"] == "succeeded"
    runs = [r for stage in stage_runs.values() for r in stage]
    assert all(r["state"] == "succeeded" and r["responses"] is not None for r in runs)
    assert len({r["id"] for r in runs}) == len(runs) == report["campaign"]["runs"]["total"]
    # nothing lost or duplicated between the database and the files: the report rebuilt
    # from the SQLite file now is the one the demo wrote
    rebuilt = json.loads(json.dumps(campaign_report(database, campaign["id"])))
    assert rebuilt["outputs"] == report["outputs"]
    assert rebuilt["tables"] == report["tables"]


def test_every_run_is_a_dem_core_run_at_the_coarse_resolution(report, stage_runs):
    provenance = report["tables"]["provenance"]
    assert all(p["engine_version"].startswith("dem_core") and p["fidelity"] == "coarse"
               and p["time_step_s"] > 0 and p["particles"] > 0 and p["bonds"] > 0
               for p in provenance)
    assert len({p["run_id"] for p in provenance}) == report["campaign"]["runs"]["total"]
    by_id = {r["id"]: r for stage in stage_runs.values() for r in stage}
    assert {p["run_id"] for p in provenance} == set(by_id)
    assert all(p["failed"] == broke(by_id[p["run_id"]]) for p in provenance)


def test_a_run_that_did_not_break_is_censored_and_never_a_failure_force(
        report, outputs, stage_runs):
    provenance = report["tables"]["provenance"]
    # a peak is a failure force only where the specimen failed: it then has a failure
    # mode and broken bonds; a run that reached its travel unbroken says so as its mode
    assert all(p["failure_mode"] not in (None, NO_FAILURE) and p["bonds_broken"] > 0
               for p in provenance if p["failed"])
    assert all(p["failure_mode"] == NO_FAILURE for p in provenance if not p["failed"])
    unbroken = {r["id"] for r in stage_runs["screening"] if not broke(r)}
    assert unbroken, "the premise: some screening corners do not fail within the travel"
    assert {c["run_id"] for c in outputs["screening"]["censored"]} == unbroken
    assert any(f"{len(unbroken)} of {len(stage_runs['screening'])} runs did not fail" in n
               for n in outputs["screening"]["notes"])
    assert {c["run_id"] for c in outputs["ascent"]["censored"]} == \
        {r["id"] for r in stage_runs["ascent"] if not broke(r)}
    # the Box–Behnken stage and the verification refuse censored runs: all of theirs broke
    assert all(broke(r) for r in stage_runs["box-behnken"] + stage_runs["verification"]
               if r["responses"].get("failed") is not None)


def test_the_timing_run_sets_the_first_speed_and_the_expected_wall_time(outputs,
                                                                        stage_runs):
    timing = outputs["timing"]
    assert set(timing["by_fidelity"]) == {"coarse"}
    coarse = timing["by_fidelity"]["coarse"]
    assert coarse["first_speed_m_s"] > 0 and coarse["run_wall_s"] > 0
    (centre,) = stage_runs["timing"]
    assert coarse["centre_failed"] is broke(centre)
    assert coarse["centre_response"] == centre["responses"]["peak_force_n"] > 0
    assert timing["expected_wall_s"] > coarse["run_wall_s"]


def test_the_screening_stage(outputs, stage_runs):
    screening = outputs["screening"]
    packings = SETTINGS["screening"]["specimens"]
    assert len(screening["table"]) == PLACKETT_BURMAN_POINTS
    assert len(stage_runs["screening"]) == PLACKETT_BURMAN_POINTS * packings
    assert SETTINGS["screening"]["min_factors"] <= len(screening["chosen"]) <= \
        SETTINGS["screening"]["max_factors"]
    anova = {row["source"]: row for row in screening["analysis"]["anova"]}
    factors = [f["name"] for f in CAMPAIGN_FILE["study"]["factors"]]
    assert set(factors) <= set(anova)
    # the factors passing the rule go on (the largest |t| first, up to max_factors)
    significant = [f for f in factors if anova[f]["p_value"] < SETTINGS["screening"]["alpha"]]
    assert set(significant) == set(screening["significant"])
    assert set(significant) <= set(screening["chosen"]) or \
        len(screening["chosen"]) == SETTINGS["screening"]["max_factors"]
    # each point's mean is the mean of its packings' runs
    for row in screening["table"]:
        coded = {f: row[f] for f in factors}
        values = [r["responses"]["peak_force_n"] for r in stage_runs["screening"]
                  if r["coded"] == coded]
        assert len(values) == packings
        assert row["peak_force_n"] == pytest.approx(np.mean(values), rel=1e-12)


def test_the_path_stops_at_its_least_relative_error(outputs, stage_runs):
    ascent = outputs["ascent"]
    steps = ascent["steps"]
    assert len(steps) >= SETTINGS["ascent"]["n_steps"]
    assert len(stage_runs["ascent"]) == len(steps) * SETTINGS["ascent"]["specimens"]
    # the seed's Eq. 5, |Fb − 628 N| / 628 N, falls step by step to the best step and
    # rises after it
    errors = [100 * abs(s["peak_force_n"] - TARGET_N) / TARGET_N for s in steps]
    assert [s["relative_error_percent"] for s in steps] == pytest.approx(errors)
    best = ascent["best_step"]
    assert 1 <= best <= len(steps)
    assert all(errors[i + 1] <= errors[i] for i in range(best - 1))
    assert best == len(steps) or errors[best] > errors[best - 1]
    assert all(r["responses"]["peak_force_n"] > 0 for r in stage_runs["ascent"])


def test_the_box_behnken_surface(outputs, stage_runs, demo_output):
    bbd = outputs["box_behnken"]
    factors = len(outputs["screening"]["chosen"])
    points = 2 * factors * (factors - 1) + 1  # edge midpoints and one centre
    packings = SETTINGS["specimens"]
    assert len(stage_runs["box-behnken"]) == points * packings
    assert len({tuple(sorted(r["coded"].items())) for r in stage_runs["box-behnken"]}) == \
        points
    assert len(bbd["table"]) == points and len(bbd["runs"]) == points * packings
    analysis = bbd["analysis"]
    assert 0 < analysis["fit"]["r2"] <= 1
    anova = pd.DataFrame(analysis["anova"]).set_index("source")
    # the packing as a block, as Design-Expert lays it out; its residual tested for lack
    # of fit against the packing-level error
    assert anova.loc["Block", "df"] == packings - 1
    assert anova.loc["Cor Total", "df"] == len(stage_runs["box-behnken"]) - 1
    assert anova.loc["Residual", "df"] == \
        anova.loc["Lack of Fit", "df"] + anova.loc["Pure Error", "df"]
    assert anova.loc["Cor Total", "sum_sq"] == pytest.approx(
        anova.loc[["Block", "Model", "Residual"], "sum_sq"].sum(), rel=1e-9)
    assert anova["p_value"].dropna().between(0, 1).all()
    # the CSV table is the JSON's, as a user opening it in a spreadsheet sees it
    csv = pd.read_csv(demo_output / "box_behnken_anova.csv")
    assert list(csv["source"]) == list(anova.index)
    assert np.allclose(csv["sum_sq"], anova["sum_sq"], rtol=1e-9)


def test_the_optimum_is_predicted_at_the_target(outputs):
    optimum = outputs["optimum"]
    assert optimum["predicted"] == pytest.approx(TARGET_N, rel=0.01)
    low, high = optimum["prediction_interval"]
    assert low < TARGET_N < high


def test_the_verification_figures_are_the_runs(outputs, stage_runs):
    verification = outputs["verification"]
    runs = verification["runs"]
    calibration = [r for r in runs if r["calibration_packing"]]
    fresh = [r for r in runs if not r["calibration_packing"]]
    assert len(calibration) == SETTINGS["specimens"]
    assert len(fresh) == verification["new_packings"]["n"] == \
        SETTINGS["verification"]["extra_specimens"]
    assert all(r["failed"] and r["bonds_broken"] > 0 for r in runs)
    values = np.array([r["value"] for r in runs])
    overall = verification["all"]
    assert overall["n"] == len(values)
    assert overall["mean"] == pytest.approx(values.mean(), rel=1e-12)
    assert overall["sd"] == pytest.approx(values.std(ddof=1), rel=1e-9)
    half = stats.t.ppf(0.975, len(values) - 1) * values.std(ddof=1) / math.sqrt(len(values))
    assert overall["mean_ci95"] == pytest.approx([values.mean() - half, values.mean() + half])
    assert overall["relative_error_percent"] == \
        pytest.approx(100 * abs(values.mean() - TARGET_N) / TARGET_N)
    assert verification["calibration_packings"]["relative_error_percent"] == pytest.approx(
        100 * abs(np.mean([r["value"] for r in calibration]) - TARGET_N) / TARGET_N)
    # on the calibration's own packings the surface's optimum holds
    assert abs(verification["calibration_packings"]["relative_error_percent"]) < 5.0
    failure = verification["failure"]
    assert failure["n"] == len(runs) and failure["intended_mode"] == INTENDED_MODE
    assert sum(failure["modes"].values()) == len(runs)
    assert failure["intended_share"] == failure["modes"].get(INTENDED_MODE, 0) / len(runs)


VERDICT_HEADLINES = {"verified": "Verified", "not verified": "NOT verified",
                     "consistent but too imprecise":
                         "Consistent with the target, but too imprecise to verify"}


def test_the_verdict_follows_from_the_figures_and_gives_its_reasons(outputs, demo_output):
    verification = outputs["verification"]
    verdict, overall, failure = (verification["verdict"], verification["all"],
                                 verification["failure"])
    tolerance = verdict["tolerance_percent"]
    within = abs(overall["relative_error_percent"]) <= tolerance
    modes_ok = failure["intended_share"] >= 0.9
    assert verdict["mean_within_tolerance"] is within
    assert verdict["verified"] is (within and modes_ok)
    low, high = overall["mean_ci95"]
    holds = low <= TARGET_N <= high
    assert verdict["interval_holds_target"] is holds
    assert verdict["outcome"] == ("verified" if within and modes_ok
                                  else "consistent but too imprecise" if holds and modes_ok
                                  else "not verified")
    assert (verdict["reasons"] == []) is verdict["verified"]
    if not within:
        assert any(f"{overall['relative_error_percent']:+.3g} %" in r
                   and f"±{tolerance:g} %" in r for r in verdict["reasons"])
    if not modes_ok:
        assert any("intended mode" in r for r in verdict["reasons"])
    if verdict["outcome"] == "consistent but too imprecise":
        needed = verdict["packings_needed"]
        assert needed > overall["n"]
        assert any(f"about {needed} packings" in r for r in verdict["reasons"])
    html = (demo_output / "report.html").read_text(encoding="utf-8")
    assert f'<p id="verdict"><b>{VERDICT_HEADLINES[verdict["outcome"]]}</b>' in html


def test_the_validation_test_runs_in_its_own_rig(outputs, report, database):
    (tension,) = outputs["validation"]
    expected = CAMPAIGN_FILE["study"]["measured"]["validation"][0]
    assert tension["name"] == expected["name"] and tension["rig"]["kind"] == "tension"
    assert len(tension["values"]) == SETTINGS["specimens"]
    assert all(v > 0 for v in tension["values"])
    assert tension["mean"] == pytest.approx(np.mean(tension["values"]), rel=1e-12)
    assert tension["relative_error_percent"] == pytest.approx(
        100 * abs(np.mean(tension["values"]) - expected["measured"]) / expected["measured"])
    designs = campaigns.get_campaign(database, report["campaign"]["id"])["designs"]
    rigs = {studies.get_design(database, d)["parameters"].get("study_overrides", {})
            .get("rig", {}).get("kind") for d in designs["verification"]}
    assert "tension" in rigs
    (row,) = report["tables"]["validation"]
    assert row["rig"] == "tension" and row["mean"] == pytest.approx(tension["mean"])


def test_the_html_report_renders_in_headless_chromium(report, demo_output, tmp_path):
    page = demo_output / "report.html"
    assert 'data-figure="' in page.read_text(encoding="utf-8")
    with chromium(tmp_path / "profile") as driver:
        driver.get(page.as_uri())
        drawn = wait_for_figures(driver)
        anchors = driver.execute_script(
            "return [...document.querySelectorAll('figure')].map(f => f.id)")
        curves = figure_data(driver, "figure-curves")
        errors = console_errors(driver)
        requested = requested_urls(driver)
        overflowing = overflowing_tables(driver)
        shot = screenshot(driver, "demo-campaign-report")
        driver.execute_script("document.getElementById('figure-bbd-contour').scrollIntoView()")
        screenshot(driver, "demo-campaign-report-contour")
    assert {"figure-screening-pareto", "figure-bbd-predicted-actual", "figure-bbd-contour",
            "figure-optimum-overlay", "figure-curves"} <= set(anchors)
    assert drawn == len(anchors)
    # one curve per verification packing, each peaking at the force the run reported
    peaks = {r["seed"]: r["value"] for r in report["outputs"]["verification"]["runs"]}
    drawn_peaks = {int(c["name"].rsplit(" ", 1)[1]): max(c["y"]) for c in curves["data"]
                   if c["name"].startswith("packing seed")}
    assert drawn_peaks.keys() == peaks.keys()
    assert all(drawn_peaks[s] == pytest.approx(peaks[s], rel=1e-6) for s in peaks)
    # self-contained: the page loads nothing but itself and inline data
    assert [u for u in requested if not u.startswith(("data:", page.as_uri()))] == []
    assert errors == [] and overflowing == []
    assert shot.stat().st_size > 10_000
