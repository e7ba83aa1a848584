"""Corrections of external results through a real server: replace, withdraw, the history
with who and when, and analyses that record the result versions they used."""

import httpx
import pytest

from tests.service.server import STUDY, box_behnken_with_results, start_server

API = "/api/v1"


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    process, base = start_server(tmp_path_factory.mktemp("corrections"))
    yield base
    process.terminate()
    process.wait(timeout=30)


def test_a_replaced_result_keeps_its_old_version_and_analyses_record_versions(
        server, request):
    design, runs = box_behnken_with_results(server, request.node.name)
    run = runs[0]
    before = httpx.post(f"{server}{API}/designs/{design['id']}/analysis",
                        params={"response": "Fb_N"}).json()
    replaced = httpx.put(f"{server}{API}/runs/{run['id']}/result",
                         json={"responses": {"Fb_N": 777.0}, "changed_by": "lab: J. Doe",
                               "reason": "typo in the force column"})
    assert replaced.status_code == 200, replaced.text
    assert replaced.json()["result"]["responses"] == {"Fb_N": 777.0}
    assert replaced.json()["result"]["version"] == 2
    history = httpx.get(f"{server}{API}/runs/{run['id']}/result/history").json()["items"]
    assert len(history) == 1
    old = history[0]
    assert old["version"] == 1 and old["change"] == "replaced"
    assert old["changed_by"] == "lab: J. Doe" and old["reason"] == "typo in the force column"
    assert old["responses"]["Fb_N"] == pytest.approx(
        500 + 100 * run["coded"]["A"] - 40 * run["coded"]["B"])
    assert old["changed_unix_s"] >= old["stored_unix_s"]
    after = httpx.post(f"{server}{API}/designs/{design['id']}/analysis",
                       params={"response": "Fb_N"}).json()
    stored_before = httpx.get(f"{server}{API}/analyses/{before['id']}").json()
    stored_after = httpx.get(f"{server}{API}/analyses/{after['id']}").json()
    assert stored_before["inputs"]["result_versions"][str(run["id"])] == 1
    assert stored_after["inputs"]["result_versions"][str(run["id"])] == 2
    assert stored_after["anova"] == after["anova"] != stored_before["anova"]
    assert stored_before["stale"] is True and stored_before["changed_runs"] == [run["id"]]
    assert stored_after["stale"] is False and stored_after["changed_runs"] == []


def test_a_withdrawn_result_queues_the_run_and_a_new_one_gets_the_next_version(
        server, request):
    design, runs = box_behnken_with_results(server, request.node.name)
    run = runs[1]
    withdrawn = httpx.delete(f"{server}{API}/runs/{run['id']}/result",
                             params={"changed_by": "lab", "reason": "bad specimen"})
    assert withdrawn.status_code == 200, withdrawn.text
    assert withdrawn.json()["state"] == "queued" and withdrawn.json()["result"] is None
    assert httpx.get(f"{server}{API}/designs/{design['id']}").json()["counts"] == \
        {"succeeded": 14, "queued": 1}
    partial = httpx.post(f"{server}{API}/designs/{design['id']}/analysis",
                         params={"response": "Fb_N"}).json()
    again = httpx.post(f"{server}{API}/runs/{run['id']}/result",
                       json={"responses": {"Fb_N": 555.0}})
    assert again.status_code == 200 and again.json()["result"]["version"] == 2
    # the analysis of the 14 runs then is stale: a run has a result it did not use
    stored = httpx.get(f"{server}{API}/analyses/{partial['id']}").json()
    assert (stored["stale"], stored["added_runs"], stored["changed_runs"]) == (
        True, [run["id"]], [])
    history = httpx.get(f"{server}{API}/runs/{run['id']}/result/history").json()["items"]
    assert [(h["version"], h["change"], h["reason"]) for h in history] == \
        [(1, "withdrawn", "bad specimen")]


def test_only_stored_external_results_can_be_changed(server, request):
    _, runs = box_behnken_with_results(server, request.node.name, external=False)
    refused = httpx.put(f"{server}{API}/runs/{runs[0]['id']}/result",
                        json={"responses": {"Fb_N": 1.0}, "changed_by": "me"})
    assert refused.status_code == 409 and "not external" in refused.json()["detail"]
    study = httpx.post(f"{server}{API}/studies", json={**STUDY, "simulator": "external",
                                                      "name": f"{request.node.name}-2"})
    pending = httpx.post(f"{server}{API}/studies/{study.json()['id']}/designs",
                         json={"kind": "plackett-burman"}).json()
    run = httpx.get(f"{server}{API}/designs/{pending['id']}/runs").json()["items"][0]
    nothing = httpx.delete(f"{server}{API}/runs/{run['id']}/result",
                           params={"changed_by": "me"})
    assert nothing.status_code == 409 and "holds no result" in nothing.json()["detail"]
    anonymous = httpx.put(f"{server}{API}/runs/{run['id']}/result",
                          json={"responses": {"Fb_N": 1.0}})
    assert anonymous.status_code == 422 and "changed_by" in anonymous.text
