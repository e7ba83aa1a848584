"""A campaign's HTML report on the stand-in surface, opened in headless Chromium: every
figure drawn with no console error and no request off the host, every table within the
page's width, one step numbering, and the figures checked by their data against the
campaign's own fitted surface. The campaign is ``bondcal calibrate``'s, from a campaign
file: the CLI path file → study → campaign → reports."""

import httpx
import numpy as np
import pytest
import yaml

from doe.coding import Factor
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
from tests.service.cli.test_cli import run
from tests.service.fitted import polynomial
from tests.service.server import start_server
from tests.service.workflows.test_calibration import CAMPAIGN, STUDY, SURFACE, stop

pytestmark = pytest.mark.slow  # campaigns on a real server


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory):
    """``bondcal calibrate`` of a campaign file on a server with the stand-in answering at
    once: the server, the command's outcome and the folder it wrote the reports into."""
    folder = tmp_path_factory.mktemp("report")
    path = folder / "campaign.yaml"
    path.write_text(yaml.safe_dump({"study": STUDY, "campaign": CAMPAIGN}))
    process, base = start_server(folder, "--simulator", SURFACE,
                                 env={"BONDCAL_STANDIN_DELAY_S": "0"})
    try:
        done = run("calibrate", path, "--url", base, "--output", folder / "out",
                   "--interval", "0.2")
        yield base, done, folder / "out"
    finally:
        stop(process)


@pytest.fixture(scope="module")
def finished(calibrated):
    """The campaign run to the end, and its report's JSON."""
    base, _, _ = calibrated
    [campaign] = httpx.get(f"{base}/api/v1/campaigns").json()["items"]
    assert campaign["state"] == "succeeded", campaign["error"]
    content = httpx.get(f"{base}/api/v1/campaigns/{campaign['id']}/report").json()
    return base, campaign, content


def test_bondcal_calibrate_runs_a_campaign_file_end_to_end(calibrated):
    _, done, out = calibrated
    assert done.returncode == 0, done.stderr
    assert "calibration packings: mean" in done.stdout
    written = {p.name for p in out.iterdir()}
    assert {"report.html", "report.json", "verification.csv", "provenance.csv"} <= written


@pytest.fixture(scope="module")
def page(finished, tmp_path_factory):
    """What Chromium saw of the HTML report."""
    base, campaign, _ = finished
    with chromium(tmp_path_factory.mktemp("profile")) as driver:
        driver.get(f"{base}/api/v1/campaigns/{campaign['id']}/report?format=html")
        drawn = wait_for_figures(driver)
        seen = {"drawn": drawn, "errors": console_errors(driver),
                "off_host": on_host(requested_urls(driver), base),
                "overflowing": overflowing_tables(driver),
                "figures": {anchor: figure_data(driver, anchor) for anchor in
                            driver.execute_script("return [...document.querySelectorAll("
                                                  "'figure')].map(f => f.id)")},
                "steps": driver.execute_script(
                    "return [...document.querySelectorAll('#ascent-steps tbody tr')]"
                    ".map(r => r.cells[0].innerText)"),
                "best_step": driver.find_element("id", "ascent-best-step").text,
                "equation": driver.find_element("id", "bbd-equation-actual").text,
                "fit": driver.find_element("id", "bbd-fit").text,
                "provenance": driver.find_element("id", "provenance-summary").text,
                "provenance_open": driver.find_element("id", "provenance")
                .get_attribute("open")}
        assert screenshot(driver, "campaign-report").stat().st_size > 10_000
        driver.execute_script("document.getElementById('figure-bbd-contour').scrollIntoView()")
        assert screenshot(driver, "campaign-report-contour").stat().st_size > 10_000
    return seen


def region(outputs: dict) -> dict[str, Factor]:
    """The Box–Behnken design's levels, by factor name."""
    return {f["name"]: Factor(f["name"], f["low"], f["high"], scale=f["scale"])
            for f in outputs["ascent"]["next_levels"]}


def axes_pair(figure: dict) -> tuple[str, str]:
    """The factors on a figure's axes, by the letters that start their titles."""
    return (figure["layout"]["xaxis"]["title"]["text"][0],
            figure["layout"]["yaxis"]["title"]["text"][0])


def test_the_report_draws_every_figure_offline_with_no_error(page):
    assert page["errors"] == [] and page["off_host"] == []
    assert page["overflowing"] == []
    anchors = set(page["figures"])
    assert {"figure-screening-pareto", "figure-screening-half-normal", "figure-ascent-ascent",
            "figure-bbd-normal-probability", "figure-bbd-box-cox", "figure-bbd-contour",
            "figure-bbd-surface", "figure-optimum-ramp-Fb_N",
            "figure-optimum-overlay"} <= anchors
    assert page["drawn"] == len(anchors)


def test_the_path_is_numbered_from_1_as_its_best_step(page, finished):
    _, _, content = finished
    ascent = content["outputs"]["ascent"]
    assert page["steps"] == [str(i) for i in range(1, len(ascent["steps"]) + 1)]
    assert page["best_step"] == f"Best step: {ascent['best_step']} (steps numbered from 1)."
    path = page["figures"]["figure-ascent-ascent"]["data"][0]
    assert path["x"] == list(range(1, len(ascent["steps"]) + 1))
    table = content["tables"]["ascent_steps"]  # the CSV table numbers them alike
    assert [r["step"] for r in table] == path["x"]
    assert all("step_index" not in r for r in table)


def test_the_contour_in_actual_units_puts_the_aim_where_the_surface_predicts_it(page,
                                                                                finished):
    _, _, content = finished
    outputs = content["outputs"]
    analysis, levels = outputs["box_behnken"]["analysis"], region(outputs)
    contour = page["figures"]["figure-bbd-contour"]
    aim = outputs["optimum"]["aim"]
    line = next(t for t in contour["data"] if t["name"] == f"target {aim:.4g}")
    x, y = np.array([(a, b) for a, b in zip(line["x"], line["y"], strict=True)
                     if a is not None]).T
    assert len(x) > 10
    pair = axes_pair(contour)
    values = {f: 0.0 for f in analysis["factors"]}
    values[pair[0]], values[pair[1]] = levels[pair[0]].to_coded(x), levels[pair[1]].to_coded(y)
    assert np.allclose(polynomial(analysis["coefficients"]["coded"], values), aim,
                       rtol=1e-4)
    # the axes span the Box–Behnken region in actual units, and the design points are drawn
    surface = contour["data"][0]
    assert surface["x"][0] == pytest.approx(levels[pair[0]].low)
    assert surface["x"][-1] == pytest.approx(levels[pair[0]].high)
    points = next(t for t in contour["data"] if t["name"] == "design points")
    assert len(points["x"]) == len(outputs["box_behnken"]["runs"])


def test_the_overlay_shades_the_verifications_band_around_the_aim(page, finished):
    _, _, content = finished
    outputs = content["outputs"]
    analysis, levels = outputs["box_behnken"]["analysis"], region(outputs)
    overlay = page["figures"]["figure-optimum-overlay"]
    shaded = overlay["data"][0]
    pair = axes_pair(overlay)
    best = outputs["optimum"]["coded"]
    a, b = np.meshgrid(levels[pair[0]].to_coded(np.array(shaded["x"])),
                       levels[pair[1]].to_coded(np.array(shaded["y"])))
    values = {**best, pair[0]: a, pair[1]: b}
    predicted = polynomial(analysis["coefficients"]["coded"], values)
    aim = outputs["optimum"]["aim"]
    tolerance = content["campaign"]["settings"]["verification"]["tolerance_percent"] / 100
    inside = (predicted >= aim * (1 - tolerance)) & (predicted <= aim * (1 + tolerance))
    assert 0 < inside.sum() < inside.size
    assert (np.array(shaded["z"]) == inside).mean() > 0.995


def test_the_equations_and_the_fit_are_written_for_a_reader(page):
    assert page["equation"].startswith("Actual factors (SI units of the legend): Fb_N = ")
    assert "e-" not in page["equation"] and "e+" not in page["equation"]
    assert "Predicted R²" in page["fit"]


def test_the_provenance_is_one_line_with_each_run_folded_away(page, finished):
    _, campaign, content = finished
    runs = content["tables"]["provenance"]
    assert page["provenance"].startswith(f"{len(runs)} runs")
    assert f"engine version: {runs[0]['engine_version']}" in page["provenance"]
    assert page["provenance_open"] is None  # folded until asked
    assert len(runs) == campaign["runs"]["total"]
