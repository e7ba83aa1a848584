"""Analyses and optimisation of a design through a real server: equations in actual units,
stored analyses read back, multi-response desirability."""

import httpx
import pytest

from tests.service.server import box_behnken_with_results, start_server

API = "/api/v1"


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    process, base = start_server(tmp_path_factory.mktemp("analyses"))
    yield base
    process.terminate()
    process.wait(timeout=30)


def test_a_design_analysis_gives_the_actual_equation_and_reads_back(server, request):
    design, _ = box_behnken_with_results(server, request.node.name)
    analysis = httpx.post(f"{server}{API}/designs/{design['id']}/analysis",
                          params={"response": "Fb_N"})
    assert analysis.status_code == 200, analysis.text
    actual = {c["term"]: c["estimate"] for c in analysis.json()["coefficients"]["actual"]}
    # Fb = 500 + 100·a − 40·b with a, b coded over the study's linear ranges of A and B
    a_half, b_half = (9.81e11 - 5.81e11) / 2, (9.71e10 - 5.71e10) / 2
    assert actual["A"] == pytest.approx(100 / a_half, rel=1e-6)
    assert actual["B"] == pytest.approx(-40 / b_half, rel=1e-6)
    read = httpx.get(f"{server}{API}/analyses/{analysis.json()['id']}")
    assert read.status_code == 200 and read.json()["design_id"] == design["id"]
    assert httpx.get(f"{server}{API}/analyses/999999").status_code == 404


def test_the_optimisation_endpoint_meets_two_goals_by_overall_desirability(server, request):
    design, runs = box_behnken_with_results(server, request.node.name)
    for run in runs:  # a second response: displacement at peak, lowest at low B
        fb = 500 + 100 * run["coded"]["A"] - 40 * run["coded"]["B"]
        httpx.put(f"{server}{API}/runs/{run['id']}/result",
                  json={"responses": {"Fb_N": fb, "d_m": 0.004 + 0.001 * run["coded"]["B"]},
                        "changed_by": "test"}).raise_for_status()
    body = {"goals": [{"response": "Fb_N", "goal": "target", "target": 560.0},
                      {"response": "d_m", "goal": "minimize", "importance": 5}],
            "model": "2fi", "seed": 3}
    solved = httpx.post(f"{server}{API}/designs/{design['id']}/optimisation", json=body)
    assert solved.status_code == 200, solved.text
    best = solved.json()["solutions"][0]
    # Fb = 560 with d least: B at its low end, then 500 + 100·A + 40 = 560, A = 0.2
    assert best["coded"]["B"] == pytest.approx(-1.0, abs=1e-3)
    assert best["coded"]["A"] == pytest.approx(0.2, abs=1e-3)
    assert best["predicted"]["Fb_N"] == pytest.approx(560.0, abs=0.1)
    assert best["actual"]["A"] == pytest.approx((9.81e11 + 5.81e11) / 2 + 0.2 * 2e11, rel=1e-4)
    assert set(best["individual_desirability"]) == {"Fb_N", "d_m"}
    stored = httpx.get(f"{server}{API}/analyses/{solved.json()['id']}").json()
    assert stored["kind"] == "optimisation" and stored["inputs"]["goals"][1]["importance"] == 5
    refused = httpx.post(f"{server}{API}/designs/{design['id']}/optimisation",
                         json={"goals": [{"response": "Fb_N", "goal": "target"}]})
    assert refused.status_code == 422 and "give its value" in refused.text
    missing = httpx.post(f"{server}{API}/designs/{design['id']}/optimisation",
                         json={"goals": [{"response": "work_j", "goal": "maximize"}]})
    assert missing.status_code == 409
