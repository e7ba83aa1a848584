"""A complete campaign on dem_core (the demo's study: the seed's stem at the coarse
resolution) through the real HTTP API, its reports through the CLI, and the HTML report
rendered in headless Chromium."""

import json
import os
import signal
import time

import httpx
import pandas as pd
import pytest
import yaml

from service.cli.demo import SEED_DATA
from service.cli.main import main
from tests.service.browser import (
    chromium,
    console_errors,
    figure_data,
    on_host,
    overflowing_tables,
    requested_urls,
    screenshot,
    wait_for_figures,
)
from tests.service.server import start_server

pytestmark = pytest.mark.slow  # DEM campaigns: minutes

TARGET_N = 628.0


def seed_study() -> dict:
    """The demo's study (the seed's stem at the coarse resolution), with a validation test
    and a travel of half the span: on this campaign's one packing the Box–Behnken region
    reaches soft corners that fail beyond the default third of the span (which stops the
    campaign, naming them)."""
    study = yaml.safe_load((SEED_DATA / "campaign.yaml").read_text())["study"]
    return {**study, "name": "two-layer stem, coarse resolution",
            "rig": {**study["rig"], "max_displacement_m": 0.02},
            "measured": {"peak_force_n": TARGET_N,
                         "validation": [{"name": "axial tension", "rig": {"kind": "tension"},
                                         "response": "peak_force_n", "measured": 150.0}]}}


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    folder = tmp_path_factory.mktemp("dem-campaign")
    process, base = start_server(folder, "--simulator", "service.runner.dem_simulator:simulate")
    try:
        study = httpx.post(f"{base}/api/v1/studies", json=seed_study()).json()
        created = httpx.post(f"{base}/api/v1/studies/{study['id']}/campaigns",
                             json={"specimens": 1, "seed": 0,
                                   "verification": {"extra_specimens": 1}}).json()
        # a guard against a hung campaign, not a speed goal: on a loaded 2-core machine
        # the campaign has taken 442–911 s
        deadline = time.monotonic() + 1800
        while time.monotonic() < deadline:
            status = httpx.get(f"{base}/api/v1/campaigns/{created['id']}").json()
            if status["state"] != "running":
                break
            time.sleep(1)
        yield base, status, folder
    finally:
        os.killpg(process.pid, signal.SIGTERM)
        process.wait(60)


def test_the_campaign_runs_every_stage_and_verifies_within_5_percent(campaign):
    base, status, _ = campaign
    assert status["state"] == "succeeded", status["error"]
    report = httpx.get(f"{base}/api/v1/campaigns/{status['id']}/report", timeout=60).json()
    outputs = report["outputs"]
    assert len(outputs["screening"]["table"]) == 12
    assert len(outputs["screening"]["chosen"]) >= 3
    assert outputs["ascent"]["best_step"] >= 1
    assert len(outputs["box_behnken"]["table"]) == 13
    assert outputs["box_behnken"]["analysis"]["anova"]
    assert outputs["optimum"]["predicted"] == pytest.approx(TARGET_N, rel=0.01)
    calibration = outputs["verification"]["calibration_packings"]
    assert calibration["relative_error_percent"] < 5.0
    assert outputs["verification"]["new_packings"]["n"] == 1
    failure = outputs["verification"]["failure"]
    assert failure["n"] == 2 and failure["intended_mode"] == "flexural tension at mid-span"
    assert sum(failure["modes"].values()) == 2
    assert all(r["failed"] for r in outputs["verification"]["runs"])
    assert all(t["first_speed_m_s"] > 0 for t in outputs["timing"]["by_fidelity"].values())
    tension = outputs["validation"][0]
    assert tension["name"] == "axial tension" and tension["mean"] > 0
    provenance = report["tables"]["provenance"]
    assert all(p["engine_version"].startswith("dem_core") and p["fidelity"] == "coarse"
               and p["time_step_s"] > 0 for p in provenance)
    assert len({p["run_id"] for p in provenance}) == status["runs"]["total"]


def test_the_cli_writes_the_report_as_html_json_and_csv(campaign, tmp_path, capsys):
    base, status, _ = campaign
    for fmt in ("html", "json", "csv"):
        assert main(["report", str(status["id"]), "--format", fmt, "--url", base,
                     "--output", str(tmp_path)]) == 0
    content = json.loads((tmp_path / "report.json").read_text())
    anova = pd.read_csv(tmp_path / "box_behnken_anova.csv")
    assert list(anova["source"]) == [r["source"] for r in
                                     content["outputs"]["box_behnken"]["analysis"]["anova"]]
    assert 'data-figure="' in (tmp_path / "report.html").read_text()


def test_the_html_report_renders_in_headless_chromium(campaign, tmp_path):
    base, status, _ = campaign
    with chromium(tmp_path / "profile") as driver:
        driver.get(f"{base}/api/v1/campaigns/{status['id']}/report?format=html")
        drawn = wait_for_figures(driver)
        anchors = driver.execute_script(
            "return [...document.querySelectorAll('figure')].map(f => f.id)")
        curves = figure_data(driver, "figure-curves")
        errors = console_errors(driver)
        off_host = on_host(requested_urls(driver), base)
        overflowing = overflowing_tables(driver)
        shot = screenshot(driver, "campaign-report-dem")
        driver.execute_script("document.getElementById('figure-bbd-contour').scrollIntoView()")
        screenshot(driver, "campaign-report-dem-contour")
    assert {"figure-screening-pareto", "figure-bbd-predicted-actual", "figure-bbd-contour",
            "figure-optimum-overlay", "figure-curves"} <= set(anchors)
    assert drawn == len(anchors)
    # one curve per verification packing, each peaking at the force the run reported
    report = httpx.get(f"{base}/api/v1/campaigns/{status['id']}/report", timeout=60).json()
    peaks = {r["seed"]: r["value"] for r in report["outputs"]["verification"]["runs"]}
    drawn_peaks = {int(c["name"].rsplit(" ", 1)[1]): max(c["y"]) for c in curves["data"]
                   if c["name"].startswith("packing seed")}
    assert drawn_peaks.keys() == peaks.keys()
    assert all(drawn_peaks[s] == pytest.approx(peaks[s], rel=1e-6) for s in peaks)
    assert errors == [] and off_host == [] and overflowing == []
    assert shot.stat().st_size > 10_000

