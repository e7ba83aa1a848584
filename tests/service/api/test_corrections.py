"""Corrections of external results through the API in process: replace, withdraw, the
history with who and when, and analyses that record the result versions they used."""

import pytest

from tests.service.api.contract import API, box_behnken_with_results, standin_fb
from tests.service.server import STUDY


def test_a_replaced_result_keeps_its_old_version_and_analyses_record_versions(api, request):
    design, runs = box_behnken_with_results(api, request.node.name)
    run = runs[0]
    before = api.post(f"{API}/designs/{design['id']}/analysis",
                      params={"response": "Fb_N"}).json()
    replaced = api.put(f"{API}/runs/{run['id']}/result",
                       json={"responses": {"Fb_N": 777.0}, "changed_by": "lab: J. Doe",
                             "reason": "typo in the force column"})
    assert replaced.status_code == 200, replaced.text
    assert replaced.json()["result"]["responses"] == {"Fb_N": 777.0}
    assert replaced.json()["result"]["version"] == 2
    history = api.get(f"{API}/runs/{run['id']}/result/history").json()["items"]
    assert len(history) == 1
    old = history[0]
    assert old["version"] == 1 and old["change"] == "replaced"
    assert old["changed_by"] == "lab: J. Doe" and old["reason"] == "typo in the force column"
    assert old["responses"]["Fb_N"] == pytest.approx(standin_fb(run))
    assert old["changed_unix_s"] >= old["stored_unix_s"]
    after = api.post(f"{API}/designs/{design['id']}/analysis",
                     params={"response": "Fb_N"}).json()
    stored_before = api.get(f"{API}/analyses/{before['id']}").json()
    stored_after = api.get(f"{API}/analyses/{after['id']}").json()
    assert stored_before["inputs"]["result_versions"][str(run["id"])] == 1
    assert stored_after["inputs"]["result_versions"][str(run["id"])] == 2
    assert stored_after["anova"] == after["anova"] != stored_before["anova"]
    assert stored_before["stale"] is True and stored_before["changed_runs"] == [run["id"]]
    assert stored_after["stale"] is False and stored_after["changed_runs"] == []


def test_a_withdrawn_result_queues_the_run_and_a_new_one_gets_the_next_version(api, request):
    design, runs = box_behnken_with_results(api, request.node.name)
    run = runs[1]
    withdrawn = api.delete(f"{API}/runs/{run['id']}/result",
                           params={"changed_by": "lab", "reason": "bad specimen"})
    assert withdrawn.status_code == 200, withdrawn.text
    assert withdrawn.json()["state"] == "queued" and withdrawn.json()["result"] is None
    assert api.get(f"{API}/designs/{design['id']}").json()["counts"] == \
        {"succeeded": 14, "queued": 1}
    partial = api.post(f"{API}/designs/{design['id']}/analysis",
                       params={"response": "Fb_N"}).json()
    again = api.post(f"{API}/runs/{run['id']}/result", json={"responses": {"Fb_N": 555.0}})
    assert again.status_code == 200 and again.json()["result"]["version"] == 2
    # the analysis of the 14 runs then is stale: a run has a result it did not use
    stored = api.get(f"{API}/analyses/{partial['id']}").json()
    assert (stored["stale"], stored["added_runs"], stored["changed_runs"]) == (
        True, [run["id"]], [])
    history = api.get(f"{API}/runs/{run['id']}/result/history").json()["items"]
    assert [(h["version"], h["change"], h["reason"]) for h in history] == \
        [(1, "withdrawn", "bad specimen")]


def test_only_stored_external_results_can_be_changed(api, request):
    """A run the service simulates (here still queued: this app has no pool) is refused
    for not being external; an external run without a result, for holding none."""
    simulated = api.post(f"{API}/studies", json={**STUDY, "name": request.node.name}).json()
    design = api.post(f"{API}/studies/{simulated['id']}/designs",
                      json={"kind": "box-behnken", "factors": ["A", "B", "C"]}).json()
    run = api.get(f"{API}/designs/{design['id']}/runs").json()["items"][0]
    refused = api.put(f"{API}/runs/{run['id']}/result",
                      json={"responses": {"Fb_N": 1.0}, "changed_by": "me"})
    assert refused.status_code == 409 and "not external" in refused.json()["detail"]
    study = api.post(f"{API}/studies", json={**STUDY, "simulator": "external",
                                             "name": f"{request.node.name}-2"})
    pending = api.post(f"{API}/studies/{study.json()['id']}/designs",
                       json={"kind": "plackett-burman"}).json()
    run = api.get(f"{API}/designs/{pending['id']}/runs").json()["items"][0]
    nothing = api.delete(f"{API}/runs/{run['id']}/result", params={"changed_by": "me"})
    assert nothing.status_code == 409 and "holds no result" in nothing.json()["detail"]
    anonymous = api.put(f"{API}/runs/{run['id']}/result", json={"responses": {"Fb_N": 1.0}})
    assert anonymous.status_code == 422 and "changed_by" in anonymous.text
