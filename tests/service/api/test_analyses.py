"""Analyses and optimisation of a design through the API in process: equations in actual
units, stored analyses read back, multi-response desirability."""

import pytest

from tests.service.api.contract import API, box_behnken_with_results, standin_fb


def test_a_design_analysis_gives_the_actual_equation_and_reads_back(api, request):
    design, _ = box_behnken_with_results(api, request.node.name)
    analysis = api.post(f"{API}/designs/{design['id']}/analysis", params={"response": "Fb_N"})
    assert analysis.status_code == 200, analysis.text
    actual = {c["term"]: c["estimate"] for c in analysis.json()["coefficients"]["actual"]}
    # Fb = 500 + 100·a − 40·b with a, b coded over the study's linear ranges of A and B
    a_half, b_half = (9.81e11 - 5.81e11) / 2, (9.71e10 - 5.71e10) / 2
    assert actual["A"] == pytest.approx(100 / a_half, rel=1e-6)
    assert actual["B"] == pytest.approx(-40 / b_half, rel=1e-6)
    read = api.get(f"{API}/analyses/{analysis.json()['id']}")
    assert read.status_code == 200 and read.json()["design_id"] == design["id"]
    assert api.get(f"{API}/analyses/999999").status_code == 404


def test_the_optimisation_endpoint_meets_two_goals_by_overall_desirability(api, request):
    design, runs = box_behnken_with_results(api, request.node.name)
    for run in runs:  # a second response: displacement at peak, lowest at low B
        responses = {"Fb_N": standin_fb(run), "d_m": 0.004 + 0.001 * run["coded"]["B"]}
        api.put(f"{API}/runs/{run['id']}/result",
                json={"responses": responses, "changed_by": "test"}).raise_for_status()
    body = {"goals": [{"response": "Fb_N", "goal": "target", "target": 560.0},
                      {"response": "d_m", "goal": "minimize", "importance": 5}],
            "model": "2fi", "seed": 3}
    solved = api.post(f"{API}/designs/{design['id']}/optimisation", json=body)
    assert solved.status_code == 200, solved.text
    best = solved.json()["solutions"][0]
    # Fb = 560 with d least: B at its low end, then 500 + 100·A + 40 = 560, A = 0.2
    assert best["coded"]["B"] == pytest.approx(-1.0, abs=1e-3)
    assert best["coded"]["A"] == pytest.approx(0.2, abs=1e-3)
    assert best["predicted"]["Fb_N"] == pytest.approx(560.0, abs=0.1)
    assert best["actual"]["A"] == pytest.approx((9.81e11 + 5.81e11) / 2 + 0.2 * 2e11, rel=1e-4)
    assert set(best["individual_desirability"]) == {"Fb_N", "d_m"}
    stored = api.get(f"{API}/analyses/{solved.json()['id']}").json()
    assert stored["kind"] == "optimisation" and stored["inputs"]["goals"][1]["importance"] == 5
    refused = api.post(f"{API}/designs/{design['id']}/optimisation",
                       json={"goals": [{"response": "Fb_N", "goal": "target"}]})
    assert refused.status_code == 422 and "give its value" in refused.text
    missing = api.post(f"{API}/designs/{design['id']}/optimisation",
                       json={"goals": [{"response": "work_j", "goal": "maximize"}]})
    assert missing.status_code == 409


def test_factor_constraints_keep_the_optimum_inside_their_ranges(api, request):
    """Fb = 500 + 100·a − 40·b, maximised: at a = 1, b = −1 unconstrained (640 N); with A
    at most 8.81e11 (a ≤ 0.5) and B at least 6.71e10 (b ≥ −0.5) at a = 0.5, b = −0.5,
    500 + 50 + 20 = 570 N."""
    design, _ = box_behnken_with_results(api, request.node.name)
    url = f"{API}/designs/{design['id']}/optimisation"
    goal = {"goals": [{"response": "Fb_N", "goal": "maximize"}], "model": "linear"}
    free = api.post(url, json=goal).json()["solutions"][0]
    assert free["predicted"]["Fb_N"] == pytest.approx(640.0, abs=0.1)
    constrained = api.post(url, json={**goal, "factors": {
        "A": {"lower": 5.81e11, "upper": 8.81e11}, "B": {"lower": 6.71e10, "upper": 9.71e10}}})
    assert constrained.status_code == 200, constrained.text
    best = constrained.json()["solutions"][0]
    assert best["coded"]["A"] == pytest.approx(0.5, abs=1e-3)
    assert best["coded"]["B"] == pytest.approx(-0.5, abs=1e-3)
    assert best["predicted"]["Fb_N"] == pytest.approx(570.0, abs=0.1)
    for body, field in (({"Z": {"lower": 0.0, "upper": 1.0}}, "factors.Z"),
                        ({"A": {"lower": 5.81e11, "upper": 1.2e12}}, "factors.A")):
        refused = api.post(url, json={**goal, "factors": body})
        assert refused.status_code == 422, refused.text
        assert field in {e["field"] for e in refused.json()["errors"]}
    reversed_ = api.post(url, json={**goal, "factors": {"A": {"lower": 9e11, "upper": 6e11}}})
    assert reversed_.status_code == 422 and "must lie below upper" in reversed_.text
