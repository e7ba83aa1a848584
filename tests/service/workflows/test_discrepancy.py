"""The discrepancy workflow on the closed-form stand-in stem: every stage, the report and
the command line through a real server; the findings that need no report run without the
service (:func:`service.workflows.local.run_locally`, each simulation once); bad
requests refused naming the field, by the app in this process."""

import json
import math

import httpx
import numpy as np
import pytest

from service.cli.main import main
from service.studies.schemas import DiscrepancyIn
from service.workflows.discrepancy import (
    Discrepancy,
    DiscrepancyError,
    DiscrepancySettings,
    discrepancy_settings,
    measured_replicates,
)
from service.workflows.discrepancy.catalogue import EFFECTS, EffectParameter, parameter_candidate
from service.workflows.local import LocalRunner, run_locally
from tests.service.inprocess import app_client
from tests.service.server import start_server
from tests.service.workflows.test_calibration import API, stop, wait_campaign

pytestmark = pytest.mark.slow  # campaigns on a real server

SURFACE = "tests.service.standin:discrepancy_surface"
STUDY = {"name": "stand-in stem", "factors": [{"name": "A", "low": 5e10, "high": 2e11}],
         "specimen": {"fidelity": "coarse"}, "rig": {"kind": "three-point-bending"}}
CONDITIONS = [
    {"name": "bending", "rig": {"kind": "three-point-bending"}},
    {"name": "compression", "rig": {"kind": "compression"}},
    {"name": "tension", "rig": {"kind": "tension"}},
    {"name": "tension-fast", "rig": {"kind": "tension", "loading_speed_m_s": 0.8}},
    {"name": "bending-mc40", "rig": {"kind": "three-point-bending"},
     "effects": {"moisture.content_percent": 40.0}},
    {"name": "bending-mc60", "rig": {"kind": "three-point-bending"},
     "effects": {"moisture.content_percent": 60.0}},
]


def measured(hidden: dict, seed: int = 0, cv: float = 0.02) -> list[dict]:
    """Stand-in 'measurements': the closed form with ``hidden`` effects, plus noise."""
    from service.runner.simulation import SimulationRequest
    from tests.service.standin import discrepancy_surface

    rng = np.random.default_rng(seed)
    out = []
    for condition in CONDITIONS:
        study = {"rig": condition["rig"],
                 "material": {"effects": condition.get("effects", {})}}
        # the population's mean: the stand-in's packings (seed mod 5) average out
        outputs = [discrepancy_surface(SimulationRequest(0, 1, {}, {"A": 1e11, **hidden},
                                                         seed, study), lambda f: None)
                   for seed in range(5)]
        truth = {k: np.mean([o.responses[k] for o in outputs]) for k in outputs[0].responses}
        rows = [{k: v * (1 + cv * rng.standard_normal()) for k, v in truth.items()}
                for _ in range(4)]
        out.append({**condition, "replicates": rows})
    return out


@pytest.fixture(scope="module")
def service(tmp_path_factory):
    """A real server, which the command line needs, and the analyses with a report."""
    process, base = start_server(tmp_path_factory.mktemp("discrepancy"), "--simulator",
                                 SURFACE)
    study = httpx.post(f"{base}/api/v1/studies", json=STUDY).json()
    yield base, study["id"]
    stop(process)


@pytest.fixture(scope="module")
def api(tmp_path_factory):
    """The app without a pool, for the refused requests, and the study as it stores it."""
    with app_client(tmp_path_factory.mktemp("refusals")) as client:
        yield client, client.post(f"{API}/studies", json=STUDY).json()


@pytest.fixture(scope="module")
def runner():
    """One local pool of stand-in runs for the analyses run without the service: a run that
    two analyses share (the model at the same condition and packing) runs once."""
    with LocalRunner(SURFACE, workers=2) as local:
        yield local


def analysed(api, runner, **body) -> dict:
    """The finished campaign of a discrepancy analysis of ``body`` run without the service,
    its settings made as the API makes them."""
    _, study = api
    request = DiscrepancyIn(model={"parameters": {"A": 1e11}}, **body).model_dump()
    settings = discrepancy_settings(request, study, {"A": 1e11})
    return run_locally(Discrepancy(), study, settings, runner)


def finished(base: str, created: httpx.Response) -> dict:
    """The campaign just created, once it ended (each runs some 500 stand-in runs)."""
    assert created.status_code == 201, created.text
    return wait_campaign(base, created.json()["id"], lambda c: c["state"] != "running",
                         timeout_s=600)


def test_a_hidden_moisture_effect_is_named_calibrated_and_the_gap_shrinks(service):
    base, study_id = service
    body = {"model": {"parameters": {"A": 1e11}},
            "measurements": measured({"moisture.softening_per_percent": 0.012})}
    campaign = finished(base, httpx.post(f"{base}/api/v1/studies/{study_id}/discrepancies",
                                         json=body))
    assert campaign["state"] == "succeeded", campaign["error"]
    report = httpx.get(f"{base}/api/v1/campaigns/{campaign['id']}/report").json()
    outputs = report["outputs"]
    assert outputs["discrepancy"]["named"] == "moisture"
    (parameter,) = outputs["calibration"]["parameters"]
    assert parameter["ci95_low"] < 0.012 < parameter["ci95_high"]
    assert outputs["after"]["gap_reduction"] > 0.8
    # one refinement round around the first optimum, at half the width
    assert [r["half_width"] for r in outputs["calibration_rounds"]] == [1.0, 0.5]
    assert {"residuals_before", "candidates", "effect_parameters", "residuals_after",
            "gap"} <= set(report["tables"])
    page = httpx.get(f"{base}/api/v1/campaigns/{campaign['id']}/report",
                     params={"format": "html"}).text
    assert "Where the model disagrees" in page and "The gap before and after" in page
    assert page.count('<figure id="figure-residuals">') == 1
    gap = httpx.get(f"{base}/api/v1/campaigns/{campaign['id']}/report",
                    params={"format": "csv", "table": "gap"}).text
    assert gap.splitlines()[0] == "condition,feature,residual_before,residual_after,residual_se"
    assert len(gap.splitlines()) == 1 + 4 * len(CONDITIONS)
    verification = campaign["designs"]["verification"][0]
    design = httpx.get(f"{base}/designs/{verification}")
    assert design.status_code == 200, design.text
    assert ("(discrepancy: signatures → calibration → <strong>verification</strong>),\n"
            "  stage verification. It is the campaign&#39;s last stage") in design.text
    # the effect parameter is no factor of the study: shown by its name, in coded units
    assert ">moisture.softening_per_percent (coded)</th>" in design.text
    report = httpx.get(f"{base}/api/v1/designs/{verification}/report")
    assert report.status_code == 200 and "moisture.softening_per_percent (coded)" in report.text


def test_measurements_that_agree_with_the_model_are_a_null_finding(api, runner):
    campaign = analysed(api, runner, measurements=measured({}, seed=3))
    assert campaign["state"] == "succeeded" and campaign["stage"] == "done"
    found = campaign["outputs"]["discrepancy"]
    assert found["named"] is None and found["significant"] == 0
    assert found["finding"].startswith("no significant discrepancy: none beyond the "
                                       "detection limits")
    assert "calibration" not in campaign["outputs"]
    # the limits are the residuals' own: the move each test sees with 80 % power
    limits = {(r["condition"], r["feature"]): r["detectable"] for r in found["residuals"]}
    worst = found["detection"]["highest"]
    assert worst["percent"] == pytest.approx(100 * max(limits.values()))
    assert f"{worst['percent']:.0f} % ({worst['feature']} in {worst['condition']})" in \
        found["finding"]
    assert "3 degrees of freedom" in found["finding"]  # 4 model packings, said to be few


def test_an_effect_outside_the_catalogue_is_not_explained_and_nothing_is_named(service):
    """The interface weakens bending and compression only; without it among the
    candidates, the best of them fits part of it. Added and calibrated to test it, it
    leaves points disagreeing and most of the removable gap: the finding says the
    disagreement is not explained, names nothing, and shows where it lies."""
    base, study_id = service
    body = {"model": {"parameters": {"A": 1e11}},
            "measurements": measured({"interface.strength_ratio": 0.5}),
            "candidates": ["moisture", "strength_scatter"]}
    campaign = finished(base, httpx.post(f"{base}/api/v1/studies/{study_id}/discrepancies",
                                         json=body))
    assert campaign["state"] == "succeeded" and campaign["stage"] == "done"
    found = campaign["outputs"]["discrepancy"]
    assert found["named"] is None and found["indistinguishable"] == []
    assert found["explained"] is False and found["partial"] in {"moisture", "strength_scatter"}
    assert found["tested"] == found["partial"] == campaign["outputs"]["calibration"]["effect"]
    assert found["finding"].startswith("not explained: no candidate explains the disagreement")
    assert "partial" in found["finding"]
    assert {t["candidate"] for t in found["tests"]} <= {"moisture", "strength_scatter"}
    assert not any(t["improvement_p"] < 0.05 and t["consistency_p"] > 0.05
                   and not t["at_bound"] for t in found["tests"])
    after = campaign["outputs"]["after"]
    assert after["significant"] > 0 and not after["confirmation"]["confirmed"]
    assert after["noise_floor"] < found["weighted_rms"]
    pattern = found["pattern"]
    assert pattern and {p["rig"] for p in pattern} <= {"three-point-bending", "compression"}
    assert all(p["residual_percent"] < 0 for p in pattern)
    report = httpx.get(f"{base}/api/v1/campaigns/{campaign['id']}/report").json()
    assert report["headline"] == "not explained: no candidate explains the disagreement"
    page = httpx.get(f"{base}/api/v1/campaigns/{campaign['id']}/report",
                     params={"format": "html"}).text
    assert "Not explained: no candidate explains the disagreement." in page
    assert "Where the unexplained disagreement lies" in page
    assert "not confirmed" in page and "Under one error model" in page
    assert "The candidates tested, calibrated in turn" in page


def test_a_mis_calibrated_model_parameter_is_named_with_how_far_it_is_off(api, runner):
    """The measured stem's bond scale A is 8 % above the calibrated one (every rig, every
    feature that scales with it): the model's own parameter A is the candidate named, off
    by about +8 %, not a physical effect."""
    data = measured({}, seed=5)
    for condition in data:
        condition["replicates"] = [{k: v * (1.0 if k == "displacement_at_peak_m" else 1.08)
                                    for k, v in r.items()} for r in condition["replicates"]]
    campaign = analysed(api, runner, measurements=data)
    assert campaign["state"] == "succeeded", campaign["error"]
    found = campaign["outputs"]["discrepancy"]
    assert set(campaign["settings"]["candidates"]) >= {"A", "core_core.radius_ratio",
                                                       "particle_friction", "moisture"}
    assert found["named"] == "A", found["finding"]
    assert found["parameter_change"] == pytest.approx(0.08, abs=0.01)
    assert found["headline"] == ("named: the model's parameter A is off, by about "
                                 f"{100 * found['parameter_change']:+.0f} %, confirmed by "
                                 "re-calibrating it")
    # the evidence of a confirmed name is its calibration, not the signatures' verdict on
    # the other candidates (issue 34: it quoted them calling it inadequate)
    assert "inadequate" not in found["finding"]
    assert "by its linear signature A ranked" in found["finding"]
    # one error model: the residuals after carry the calibrated model's standard errors
    before = {(r["condition"], r["feature"]): r["residual_se"] for r in found["residuals"]}
    after = {(r["condition"], r["feature"]): r["residual_se"]
             for r in campaign["outputs"]["after"]["residuals"]}
    assert after == pytest.approx(before, rel=1e-12)
    (row,) = campaign["outputs"]["calibration"]["parameters"]
    # within three of its 95 % half-widths (one seed; the interval is about ±0.5 %)
    half_width = (row["ci95_high"] - row["ci95_low"]) / 2
    assert abs(row["value"] - 1.08e11) < 3 * half_width < 0.03 * 1.08e11


def test_the_command_line_runs_an_analysis_and_writes_its_reports(service, tmp_path, capsys):
    base, study_id = service
    path = tmp_path / "measurements.json"
    path.write_text(json.dumps({"model": {"parameters": {"A": 1e11}},
                                "measurements": measured({"interface.strength_ratio": 0.5}),
                                "candidates": ["interface", "moisture", "strength_scatter"]}))
    code = main(["discrepancy", str(study_id), str(path), "--url", base,
                 "--output", str(tmp_path / "out")])
    printed = capsys.readouterr().out
    assert code == 0, printed
    assert printed.splitlines()[0] == ("named: interface is the most likely missing effect, "
                                       "confirmed by adding and calibrating it")
    assert "interface.strength_ratio = " in printed
    assert "noise floor" in printed and "confirmed)" in printed
    assert "a move is seen (80 % power)" in printed  # the detection limit
    tested = [line for line in printed.splitlines() if line.startswith("  tested ")]
    assert len(tested) == 1 and tested[0].startswith("  tested interface: gap ")
    assert tested[0].endswith("points still disagree") and "improvement p" in tested[0]
    assert (tmp_path / "out" / "report.html").exists()
    assert (tmp_path / "out" / "gap.csv").exists()


@pytest.mark.parametrize("change, field", [
    ({"candidates": ["gravity"]}, "candidates"),
    ({"candidates": ["A"], "retune": ["A"]}, "candidates"),
    ({"add": "gravity"}, "add"),
    ({"retune": ["B"]}, "retune"),
    ({"model": {"parameters": {"B": 1.0}}}, "model.parameters"),
    ({"measurements": [{"name": "x", "replicates": []}]}, "measurements[0]"),
    ({"measurements": [{"name": "x", "replicates": [{"peak_force": 1.0}]}]},
     "measurements[0].replicates[0].peak_force"),
    ({"measurements": [{"name": "x", "effects": {"moisture.content": 40.0},
                        "replicates": [{"peak_force_n": 1.0}]}]}, "conditions[0].effects"),
    ({"model": {"campaign_id": 999}}, "campaign 999"),
    ({"measurements": [{"name": "x", "rig": {"kind": "tension", "speed": 1.0},
                        "replicates": [{"peak_force_n": 1.0}, {"peak_force_n": 1.1}]}]},
     "conditions[0].rig.speed"),
    ({"measurements": [{"name": "x", "effects": {"interface.strength_ratio": 0.5},
                        "replicates": [{"peak_force_n": 1.0}, {"peak_force_n": 1.1}]}]},
     "conditions[0].effects.interface.strength_ratio"),
    ({"measurements": [{"name": "x", "replicates": [{"peak_force_n": 600.0},
                                                    {"peak_force_n": 600.0}]}]},
     "features: the replicates of peak_force_n do not differ"),
    ({"features": ["work_to_failure_j"],
      "measurements": [{"name": "x", "replicates": [{"peak_force_n": 1.0},
                                                    {"peak_force_n": 1.1}]}]}, "features"),
])
def test_a_bad_analysis_is_refused_naming_the_field_and_nothing_is_written(api, change, field):
    client, study = api
    before = client.get(f"{API}/campaigns").json()["items"]
    body = {"model": {"parameters": {"A": 1e11}}, "measurements": measured({})} | change
    response = client.post(f"{API}/studies/{study['id']}/discrepancies", json=body)
    assert response.status_code in (404, 422), response.text
    assert field in response.json()["detail"]
    assert client.get(f"{API}/campaigns").json()["items"] == before


def test_effect_parameters_code_their_range_with_off_at_minus_one():
    scatter = EFFECTS["strength_scatter"].parameters[0]
    assert scatter.to_actual(-1.0) == 0.0          # m = 0: dem_core's "no scatter"
    assert scatter.to_actual(1.0) == pytest.approx(2.0)
    assert scatter.to_actual(0.0) == pytest.approx(4.0)
    assert scatter.to_coded(5.0) == pytest.approx(-0.2)
    ratio = EffectParameter("interface.strength_ratio", 1.0, 0.1)
    assert ratio.to_actual(0.0) == pytest.approx(0.55)
    assert math.isclose(ratio.to_coded(ratio.to_actual(0.3)), 0.3)
    viscous = EFFECTS["viscous_damping"].parameters[0]
    assert viscous.dem_names == ("viscous_damping.normal_ratio",
                                 "viscous_damping.shear_ratio")


def test_a_model_parameter_is_coded_around_its_calibrated_value():
    radius = parameter_candidate("core_core.radius_ratio", "core_core.radius_ratio", 0.9)
    (coded,) = radius.parameters
    assert (coded.baseline, coded.probe) == (0.0, 0.5)
    assert coded.to_actual(0.0) == pytest.approx(0.9)
    assert coded.to_actual(-1.0) == pytest.approx(0.45)
    assert coded.to_actual(1.0) == pytest.approx(1.35)
    assert coded.to_actual(0.5) == pytest.approx(0.9 * 1.25)     # the probe: 25 % above
    assert coded.beta_bounds == (-2.0, 2.0)
    assert EFFECTS["moisture"].parameters[0].beta_bounds == (0.0, 2.0)


def test_the_model_parameters_tested_are_the_factors_radius_ratios_and_friction():
    from benchmarks.synthetic import MODEL_PARAMETERS
    from benchmarks.synthetic import STUDY as DEM_STUDY
    from service.workflows.discrepancy import model_parameter_candidates

    found = model_parameter_candidates(DEM_STUDY, MODEL_PARAMETERS,
                                       ["skin_skin.shear_stiffness"],
                                       ["skin_core.critical_normal_stress"])
    factors = set(MODEL_PARAMETERS) - {"skin_skin.shear_stiffness"}
    assert set(found) == factors | {"core_core.radius_ratio", "skin_skin.radius_ratio",
                                    "particle_friction", "skin_core.critical_normal_stress"}
    assert found["core_core.normal_stiffness"]["value"] == 7.37e11     # calibrated
    # dem_core's defaults: radius ratio 1, friction 0.5; skin-core as strong as skin-skin
    assert found["core_core.radius_ratio"]["value"] == 1.0
    assert found["particle_friction"]["value"] == 0.5
    assert found["skin_core.critical_normal_stress"]["value"] == 6e7


def two_peak_curve(first_n: float) -> dict:
    """A tension curve whose core fails first: a rise to ``first_n`` at 1 mm, a drop to
    30 %, then a second rise to 1.2 × ``first_n`` at 3 mm."""
    d = np.linspace(0.0, 3e-3, 31)
    f = np.where(d <= 1e-3, first_n * d / 1e-3,
                 0.3 * first_n + (1.2 - 0.3) * first_n * (d - 1.1e-3) / 1.9e-3)
    f[11] = 0.3 * first_n
    return {"displacement_m": d.tolist(), "force_n": f.tolist()}


def test_the_first_peak_of_two_peak_curves_is_a_feature_asked_for_by_name(api):
    _, study = api
    curves = [two_peak_curve(first) for first in (480.0, 500.0, 455.0)]
    (replicate, *_) = measured_replicates({"curves": curves}, "measurements[0]")
    assert replicate["first_peak_force_n"] == pytest.approx(480.0)
    assert replicate["displacement_at_first_peak_m"] == pytest.approx(1e-3)
    assert replicate["peak_force_n"] == pytest.approx(1.2 * 480.0)
    measurements = [{"name": "tension", "rig": {"kind": "tension"}, "curves": curves}]
    plain = DiscrepancyIn(model={"parameters": {"A": 1e11}},
                          measurements=measurements).model_dump()
    assert discrepancy_settings(plain, study, {"A": 1e11}).features == [
        "peak_force_n", "displacement_at_peak_m", "initial_stiffness_n_per_m",
        "work_to_failure_j"]
    asked = DiscrepancyIn(model={"parameters": {"A": 1e11}}, measurements=measurements,
                          features=["first_peak_force_n"]).model_dump()
    settings = discrepancy_settings(asked, study, {"A": 1e11})
    assert settings.features == ["first_peak_force_n"]
    assert [r["first_peak_force_n"] for r in settings.measurements[0].replicates] == (
        pytest.approx([480.0, 500.0, 455.0]))


def test_a_measured_curve_is_read_as_its_features():
    d = [*np.linspace(0, 0.002, 21).tolist(), 0.0021, 0.0022]
    f = [*(5e5 * x for x in d[:21]), 400.0, 100.0]  # linear to 1000 N at 2 mm, then fails
    (features,) = measured_replicates({"curves": [{"displacement_m": d, "force_n": f}]},
                                      "measurements[0]")
    assert features["peak_force_n"] == pytest.approx(1000.0)
    assert features["displacement_at_peak_m"] == pytest.approx(0.002)
    assert features["initial_stiffness_n_per_m"] == pytest.approx(5e5)
    assert features["work_to_failure_j"] == pytest.approx(0.5 * 1000.0 * 0.002)
    assert features["first_peak_force_n"] == features["peak_force_n"]


def test_asked_to_retune_a_bond_parameter_it_calibrates_both_with_intervals(api, runner):
    hidden = {"moisture.softening_per_percent": 0.012}
    data = measured(hidden, seed=1, cv=0.01)
    for condition in data:  # the true bond scale is 5 % above the calibrated one
        condition["replicates"] = [{k: v * (1.05 if k in ("peak_force_n", "work_to_failure_j",
                                                          "initial_stiffness_n_per_m")
                                            else 1.0) for k, v in r.items()}
                                   for r in condition["replicates"]]
    campaign = analysed(api, runner, measurements=data, add="moisture", retune=["A"])
    assert campaign["state"] == "succeeded", campaign["error"]
    rows = {r["parameter"]: r for r in campaign["outputs"]["calibration"]["parameters"]}
    assert rows["A"]["ci95_low"] < 1.05e11 < rows["A"]["ci95_high"]
    assert rows["A"]["value"] == pytest.approx(1.05e11, rel=0.01)
    moisture = rows["moisture.softening_per_percent"]
    assert moisture["ci95_low"] < 0.012 < moisture["ci95_high"]
    assert campaign["outputs"]["after"]["gap_reduction"] > 0.8


def one_point(values, packing_sd: float, packings: int = 4
              ) -> tuple[DiscrepancySettings, dict]:
    """Settings and the model's evaluation for one measured value of the peak force,
    against a model prediction of 100 with ``packing_sd`` between its packings."""
    settings = DiscrepancySettings(
        model={"parameters": {"A": 1e11}}, model_parameters={"A": 1e11},
        measurements=[{"name": "c", "replicates": [{"peak_force_n": v} for v in values]}],
        features=["peak_force_n"], alpha=0.05, detect_percent=10.0, specimens=packings,
        candidates=["moisture"], parameter_candidates={},
        moving=["moisture.softening_per_percent"])
    return settings, {"predictions": {"c": {"peak_force_n": [
        100.0, packing_sd / math.sqrt(packings), packings]}}}


def test_what_would_help_names_the_specimens_that_bring_a_ten_percent_move_into_view():
    from service.workflows.discrepancy.evaluation import detection, residuals

    settings, evaluation = one_point([85.0, 100.0, 115.0], packing_sd=2.0)
    table = residuals(settings, evaluation)
    (advice,) = detection(table, settings, evaluation)["helps"]
    row = table.iloc[0]
    multiplier = math.log1p(row["detectable"]) / row["residual_se"]
    cv_f, cv_p = row["measured_se"] / row["measured_mean"] * math.sqrt(3), 0.02

    def limit(n, packings=4):
        return multiplier * math.sqrt(cv_f**2 / n + cv_p**2 / packings)

    n = advice["specimens"]
    assert limit(n) <= math.log1p(0.10) < limit(n - 1)
    assert advice["specimens_now"] == 3 and advice["packings"] is None  # packings can't


def test_when_the_packings_hide_a_move_neither_more_specimens_nor_packings_would_help():
    from service.workflows.discrepancy.evaluation import detection, residuals

    settings, evaluation = one_point([80.0, 100.0, 120.0], packing_sd=20.0)
    table = residuals(settings, evaluation)
    (advice,) = detection(table, settings, evaluation)["helps"]
    assert advice["specimens"] is None and advice["packings"] is None


def test_specimens_measured_thicker_than_the_model_are_named_in_the_finding(api, runner):
    """Issue 34: stems 12 % thicker than the model's were read as a bond parameter; the
    measurements may state their geometry, and the finding compares it with the model's
    (the study's specimen here is dem_core's 8 mm stem, 48 mm long)."""
    data = measured({}, seed=3)
    data[0]["geometry"] = {"diameter_m": 0.00896, "length_m": 0.048}
    campaign = analysed(api, runner, measurements=data)
    found = campaign["outputs"]["discrepancy"]
    assert found["geometry"] == [{"condition": "bending", "size": "diameter_m",
                                  "measured": 0.00896, "model": 0.008,
                                  "difference": pytest.approx(0.12)}]
    assert ("in bending the specimens' diameter is 8.96 mm against the model's 8 mm "
            "(+12 %)") in found["finding"]


def test_the_analysis_runs_at_the_study_s_resolution_or_a_finer_one(api):
    _, study = api  # at the coarse resolution
    body = DiscrepancyIn(model={"parameters": {"A": 1e11}}, measurements=measured({}),
                         fidelity="paper").model_dump()
    settings = discrepancy_settings(body, study, {"A": 1e11})
    designs = Discrepancy().start("signatures", study, settings.model_dump(mode="json"),
                                  {"outputs": {}})
    assert {d.parameters["study_overrides"]["specimen"]["fidelity"] for d in designs} == {
        "paper"}
    fast = {**study, "specimen": {"fidelity": "fast"}}
    coarser = DiscrepancyIn(model={"parameters": {"A": 1e11}}, measurements=measured({}),
                            fidelity="coarse").model_dump()
    with pytest.raises(DiscrepancyError, match="fidelity: 'coarse' is coarser than the "
                                               "study's 'fast'"):
        discrepancy_settings(coarser, fast, {"A": 1e11})
