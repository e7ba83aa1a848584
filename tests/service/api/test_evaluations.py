"""A design evaluated before it runs, through the API in process: nothing is stored, the
figures are doe.evaluation's for the design the same request would create, and the
answers a user needs follow from them."""

import re

import numpy as np
import pytest
from scipy import stats

from doe.designs import box_behnken
from doe.evaluation import evaluate_design
from tests.service.api.contract import API, external_study
from tests.service.server import STUDY

URL = API + "/studies/{}/designs/evaluation"


@pytest.fixture(scope="module")
def study(api):
    created = api.post(f"{API}/studies", json={**STUDY, "name": "evaluated stem",
                                               "measured": {"Fb_N": 600.0}})
    assert created.status_code == 201, created.text
    return created.json()


def test_a_box_behnken_is_evaluated_and_nothing_is_stored(api, study):
    before = api.get(f"{API}/studies/{study['id']}/designs").json()["items"]
    body = {"design": {"kind": "box-behnken", "factors": ["A", "B", "C"], "seed": 4,
                       "packings": 3},
            "response": "Fb_N", "sigma_percent": 5.0, "effect_percent": 10.0}
    reply = api.post(URL.format(study["id"]), json=body)
    assert reply.status_code == 200, reply.text
    out = reply.json()
    assert api.get(f"{API}/studies/{study['id']}/designs").json()["items"] == before
    expected = evaluate_design(box_behnken(["A", "B", "C"], center_points=3).coded,
                               ["A", "B", "C"], "quadratic", packings=3, sigma=30.0,
                               effect=60.0, mean=600.0, seed=4)
    assert out["model"] == "quadratic" and out["sigma"] == pytest.approx(30.0)
    assert out["sigma_source"] == "typed in (sigma_percent of the mean)"
    assert out["degrees_of_freedom"] == expected["degrees_of_freedom"]
    assert out["vif"] == pytest.approx(expected["vif"])
    assert out["power"]["by_term"] == pytest.approx(expected["power"]["by_term"])
    assert out["fds"]["relative_se"] == pytest.approx(sorted(out["fds"]["relative_se"]))
    half = out["precision"]["half_width_percent"]
    assert out["answers"][0] == (f"with 3 packing(s) per point the mean prediction is "
                                 f"within ±{half:.1f} % (95 %) over 80 % of the region")
    # the verification at a CV of 5 %: the least n with t(0.975, n − 1)·5/√n ≤ 3
    n = next(n for n in range(2, 100) if stats.t.ppf(0.975, n - 1) * 5 / n**0.5 <= 3)
    assert out["answers"][1] == f"the verification needs {n} packings for a ±3 % interval " \
                                "of their mean"


def test_without_an_error_the_evaluation_says_what_it_can(api, study):
    reply = api.post(URL.format(study["id"]),
                     json={"design": {"kind": "plackett-burman", "packings": 2}})
    assert reply.status_code == 200, reply.text
    out = reply.json()
    assert out["model"] == "linear" and out["sigma"] is None and out["answers"] == []
    assert "power" not in out and "precision" not in out
    assert set(out["vif"]) == {"A", "B", "C", "H"}


@pytest.mark.parametrize("change, field", [
    ({"design": {"kind": "steepest-ascent", "effects": {"A": 1}}}, "design.kind"),
    ({"sigma_percent": 5.0}, "sigma_percent"),
    ({"design": {"kind": "box-behnken", "factors": ["Z"]}}, "Z"),
    ({"model": "cubic"}, "model"),
    ({"design": {"kind": "box-behnken", "packings": 0}}, "packings"),
])
def test_a_bad_evaluation_is_refused_naming_the_field(api, study, change, field):
    body = {"design": {"kind": "box-behnken", "factors": ["A", "B", "C"]}} | change
    reply = api.post(URL.format(study["id"]), json=body)
    assert reply.status_code == 422, reply.text
    assert field in reply.text


def test_an_evaluation_on_no_study_is_404(api):
    reply = api.post(URL.format(999_999), json={"design": {"kind": "box-behnken"}})
    assert reply.status_code == 404


@pytest.fixture(scope="module")
def pilot(api):
    """An external study's pilot: its centre on 6 new packings, results posted."""
    study = external_study(api, "piloted stem")
    created = api.post(f"{API}/studies/{study['id']}/designs",
                       json={"kind": "pilot", "packings": 6, "seed": 2})
    assert created.status_code == 201, created.text
    design = created.json()
    runs = api.get(f"{API}/designs/{design['id']}/runs").json()["items"]
    rng = np.random.default_rng(5)
    values = 600.0 * (1 + 0.06 * rng.standard_normal(len(runs)))
    for run, value in zip(runs, values, strict=True):
        assert api.post(f"{API}/runs/{run['id']}/result",
                        json={"responses": {"Fb_N": float(value)}}).status_code == 200
    return study, design, runs, values


def test_a_pilot_runs_one_point_on_new_packings(pilot):
    _, design, runs, _ = pilot
    assert design["kind"] == "pilot" and len(runs) == 6
    assert len({r["seed"] for r in runs}) == 6
    assert len({tuple(sorted(r["actual"].items())) for r in runs}) == 1


def test_the_study_s_scatter_is_measured_from_its_pilot(api, pilot):
    study, _, _, values = pilot
    reply = api.get(f"{API}/studies/{study['id']}/scatter")
    assert reply.status_code == 200, reply.text
    (item,) = reply.json()["items"]
    assert (item["response"], item["fidelity"], item["packings"], item["df"]) == (
        "Fb_N", "coarse", 6, 5)
    assert item["sigma"] == pytest.approx(np.std(values, ddof=1))
    assert item["cv"] == pytest.approx(np.std(values / values.mean(), ddof=1))
    low, high = item["cv_ci95"]
    assert low < item["cv"] < high


def test_the_evaluation_takes_the_measured_scatter_and_says_so(api, pilot):
    study, _, _, values = pilot
    reply = api.post(URL.format(study["id"]), json={
        "design": {"kind": "box-behnken", "factors": ["A", "B", "C"], "packings": 2},
        "response": "Fb_N"})
    assert reply.status_code == 200, reply.text
    out = reply.json()
    cv = np.std(values / values.mean(), ddof=1)
    assert out["sigma"] == pytest.approx(cv * 600.0)
    assert out["sigma_source"].startswith(f"measured: CV {100 * cv:.1f} % from 6 packings")
    assert out["packings"] == 2 and out["degrees_of_freedom"]["runs"] == 30


def test_a_pilot_is_not_analysed_as_a_surface(api, pilot):
    _, design, _, _ = pilot
    reply = api.post(f"{API}/designs/{design['id']}/analysis", params={"response": "Fb_N"})
    assert reply.status_code == 409
    assert "scatter" in reply.json()["detail"]


def test_a_design_on_several_packings_runs_each_point_on_the_same_ones(api, study):
    created = api.post(f"{API}/studies/{study['id']}/designs",
                       json={"kind": "box-behnken", "factors": ["A", "B", "C"],
                             "packings": 3, "seed": 1, "external": False})
    assert created.status_code == 201, created.text
    runs = api.get(f"{API}/designs/{created.json()['id']}/runs").json()["items"]
    assert len(runs) == 45
    by_point = {}
    for run in runs:
        by_point.setdefault(tuple(sorted(run["coded"].items())), set()).add(run["seed"])
    seeds = {frozenset(s) for s in by_point.values()}
    assert len(seeds) == 1 and len(next(iter(seeds))) == 3  # common random numbers


def test_the_study_page_shows_the_measured_scatter(api, pilot):
    study, _, _, values = pilot
    page = api.get(f"/studies/{study['id']}")
    assert page.status_code == 200
    row = re.search(r'<table id="scatter">.*?<tbody><tr>(.*?)</tr>', page.text, re.S)[1]
    cells = re.findall(r"<td[^>]*>([^<]*)</td>", row)
    assert cells[:5] == ["Fb_N", "coarse", "1", "6", "5"]
    assert cells[6] == f"{100 * np.std(values / values.mean(), ddof=1):.4g} %"
