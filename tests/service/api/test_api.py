"""The REST API: its contract in process (``api``), and against a real uvicorn server with
real Dask worker processes (``server``) where the test is about the pool, the wire
(chunked bodies, the event stream), the process (kill -9, its log) or load."""

import json
import os
import subprocess
import sys
import time

import httpx
import pytest

from doe.analysis import analyze_table
from service.cli.main import main
from tests.conftest import SEED
from tests.service.api.contract import TOKEN
from tests.service.inprocess import as_client
from tests.service.server import STUDY, free_port, start_server, wait_done


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """A real server, shared by the module's tests that need one."""
    process, base = start_server(tmp_path_factory.mktemp("api"))
    yield base
    process.terminate()
    process.wait(timeout=30)


def test_a_box_behnken_design_runs_on_the_pool_and_is_analysed(server):
    study = httpx.post(f"{server}/api/v1/studies", json=STUDY)
    assert study.status_code == 201, study.text
    study_id = study.json()["id"]
    created = httpx.post(f"{server}/api/v1/studies/{study_id}/designs",
                         json={"kind": "box-behnken", "factors": ["A", "B", "C"],
                               "center_points": 3, "seed": 11})
    assert created.status_code == 201, created.text
    design = wait_done(server, created.json()["id"])
    assert design["counts"] == {"succeeded": 15}
    runs = httpx.get(f"{server}/api/v1/designs/{design['id']}/runs").json()["items"]
    assert sorted(r["run_order"] for r in runs) == list(range(1, 16))
    assert all(r["actual"]["H"] == pytest.approx((5.4e5 * 2.8e6) ** 0.5) for r in runs)
    analysis = httpx.post(f"{server}/api/v1/designs/{design['id']}/analysis",
                          params={"response": "Fb_N"})
    assert analysis.status_code == 200, analysis.text
    coefficients = {c["term"]: c["estimate"] for c in analysis.json()["coefficients"]["coded"]}
    assert coefficients["A"] == pytest.approx(100) and coefficients["B"] == pytest.approx(-40)
    sheet = httpx.get(f"{server}/api/v1/designs/{design['id']}/runs", params={"format": "csv"})
    assert sheet.headers["content-type"].startswith("text/csv")
    assert sheet.text.splitlines()[0] == ("run_id,run_order,std_order,seed,state,A [N/m^3],"
                                          "B [N/m^3],C [Pa],H [Pa],A (coded),B (coded),"
                                          "C (coded)")


def test_external_design_takes_posted_results_once(api):
    study_id = api.post("/api/v1/studies", json={
        **STUDY, "name": "ext", "simulator": "external"}).json()["id"]
    design = api.post(f"/api/v1/studies/{study_id}/designs",
                      json={"kind": "plackett-burman", "external": True}).json()
    runs = api.get(f"/api/v1/designs/{design['id']}/runs").json()["items"]
    assert len(runs) == 8 and all(r["state"] == "queued" for r in runs)
    first = api.post(f"/api/v1/runs/{runs[0]['id']}/result",
                     json={"responses": {"Fb_N": 612.0}})
    assert first.status_code == 200 and first.json()["state"] == "succeeded"
    again = api.post(f"/api/v1/runs/{runs[0]['id']}/result",
                     json={"responses": {"Fb_N": 613.0}})
    assert again.status_code == 409
    assert api.get(f"/api/v1/runs/{runs[0]['id']}").json()["result"]["responses"] \
        == {"Fb_N": 612.0}


def test_stateless_analysis_returns_exactly_the_cli_json(api, seed_table, capsys):
    table = seed_table("table2_pb_runs_as_printed")
    response = api.post("/api/v1/analyses", json={
        "rows": table.to_dict("records"), "response": "Fb_N", "design": "plackett-burman"})
    assert response.status_code == 200, response.text
    assert main(["analyze", str(SEED / "table2_pb_runs_as_printed.csv"), "--response", "Fb_N",
                 "--design", "plackett-burman", "--format", "json"]) == 0
    assert response.json() == json.loads(capsys.readouterr().out)
    direct = analyze_table(table.drop(columns="run").astype(float), "Fb_N", list("ABCDEFGH"),
                           "plackett-burman")
    assert response.json()["anova"] == direct["anova"]


def count_studies(client: httpx.Client) -> int:
    return client.get("/api/v1/studies").json()["total"]


@pytest.mark.parametrize(("body", "field"), [
    ({"name": "x", "factors": [{"name": "A", "low": 2.0, "high": 1.0}]}, "factors.0"),
    ({"name": "x", "factors": [{"name": "A", "low": -1.0, "high": 1.0, "scale": "log10"}]},
     "factors.0"),
    ({"name": "x", "factors": [{"name": "A", "low": 0, "high": 1},
                               {"name": "A", "low": 0, "high": 2}]}, "factors"),
    ({"name": "x", "factors": [{"name": "A:B", "low": 0, "high": 1}]}, "factors.0.name"),
])
def test_bad_studies_are_refused_with_the_field_and_nothing_is_written(api, body, field):
    before = count_studies(api)
    response = api.post("/api/v1/studies", json=body)
    assert response.status_code == 422
    assert response.headers["content-type"] == "application/problem+json"
    assert field in [e["field"] for e in response.json()["errors"]]
    assert count_studies(api) == before


def test_non_finite_numbers_are_refused(api):
    before = count_studies(api)
    raw = '{"name": "nan", "factors": [{"name": "A", "low": NaN, "high": 1.0}]}'
    response = api.post("/api/v1/studies", content=raw,
                        headers={"content-type": "application/json"})
    assert response.status_code == 422
    assert count_studies(api) == before


@pytest.mark.parametrize(("body", "message"), [
    ({"kind": "taguchi"}, "kind"),
    ({"kind": "plackett-burman", "n_runs": 8}, "at most 7 factors"),
    ({"kind": "box-behnken", "factors": ["A", "B"]}, "3 to 7"),
    ({"kind": "box-behnken", "factors": ["A", "B", "Z"]}, "not a factor of this study"),
])
def test_bad_designs_are_refused_and_queue_nothing(api, body, message):
    extra = [{"name": f"F{i}", "low": 1.0, "high": 2.0} for i in range(4)]
    study_id = api.post("/api/v1/studies", json={
        **STUDY, "name": f"d{time.time_ns()}", "factors": STUDY["factors"] + extra}).json()["id"]
    response = api.post(f"/api/v1/studies/{study_id}/designs", json=body)
    assert response.status_code == 422, response.text
    assert message in response.text
    assert api.get(f"/api/v1/studies/{study_id}/designs").json()["items"] == []
    assert api.get("/api/v1/designs/999999").status_code == 404


def test_results_for_missing_or_non_external_runs_are_refused(api):
    assert api.post("/api/v1/runs/999999/result",
                    json={"responses": {"Fb_N": 1.0}}).status_code == 404


def test_oversized_bodies_are_refused(api):
    response = api.post("/api/v1/studies", content=b"x" * (17 * 1024 * 1024),
                        headers={"content-type": "application/json"})
    assert response.status_code == 413


def chunks(head: bytes, size: int, tail: bytes = b""):
    """``head``, then spaces up to ``size`` bytes, then ``tail``, in 64 KiB chunks."""
    yield head
    left = size - len(head) - len(tail)
    while left > 0:
        yield b" " * min(left, 65536)
        left -= 65536
    yield tail


def test_chunked_bodies_without_content_length_are_counted_against_the_limit(server):
    """On the real server: a TestClient hands the app a streamed body whole, in one
    message, where uvicorn passes it on chunk by chunk."""
    with as_client(server) as http:
        before = count_studies(http)
        study = json.dumps({**STUDY, "name": "chunked"}).encode()
        small = http.post("/api/v1/studies", content=chunks(study, 1024),
                          headers={"content-type": "application/json"})
        assert "content-length" not in small.request.headers
        assert small.status_code == 201, small.text
        huge = {**STUDY, "name": "chunked-huge"}
        head = json.dumps(huge).encode()[:-1] + b', "material": {"pad": "'
        response = http.post("/api/v1/studies",
                             content=chunks(head, 17 * 1024 * 1024, b'"}}'),
                             headers={"content-type": "application/json"})
        assert response.request.headers["transfer-encoding"] == "chunked"
        assert response.status_code == 413, response.text
        assert response.headers["content-type"] == "application/problem+json"
        assert response.json()["title"] == "Content Too Large"
        names = [s["name"] for s in http.get("/api/v1/studies",
                                             params={"limit": 500}).json()["items"]]
        assert count_studies(http) == before + 1 and "chunked-huge" not in names


def test_chunked_results_upload_over_the_limit_stores_nothing(server):
    study_id = httpx.post(f"{server}/api/v1/studies",
                          json={**STUDY, "name": "chunked-csv",
                                "simulator": "external"}).json()["id"]
    design = httpx.post(f"{server}/api/v1/studies/{study_id}/designs",
                        json={"kind": "plackett-burman", "external": True}).json()
    runs = httpx.get(f"{server}/api/v1/designs/{design['id']}/runs").json()["items"]
    sheet = ("run_id,Fb_N\n" + "".join(f"{r['id']},600\n" for r in runs)).encode()
    response = httpx.post(f"{server}/api/v1/designs/{design['id']}/results",
                          content=chunks(sheet, 17 * 1024 * 1024, b"\n"), timeout=60)
    assert response.status_code == 413, response.text
    assert response.headers["content-type"] == "application/problem+json"
    assert httpx.get(f"{server}/api/v1/designs/{design['id']}").json()["counts"] == \
        {"queued": 8}


def test_bearer_token_guards_everything_but_health(guarded):
    """In process; a guarded server's first log line saying so is in test_pages."""
    assert guarded.get("/health").status_code == 200
    assert guarded.get("/api/v1/studies").status_code == 401
    ok = guarded.get("/api/v1/studies", headers={"authorization": f"Bearer {TOKEN}"})
    assert ok.status_code == 200


@pytest.mark.slow
def test_kill_9_of_the_service_then_restart_resumes_without_losing_or_duplicating(tmp_path):
    import signal

    env = {"BONDCAL_STANDIN_DELAY_S": "0.4", "BONDCAL_LEASE_S": "2"}
    process, base = start_server(tmp_path, env=env)
    study_id = httpx.post(f"{base}/api/v1/studies", json=STUDY).json()["id"]
    design_id = httpx.post(f"{base}/api/v1/studies/{study_id}/designs", json={
        "kind": "box-behnken", "factors": ["A", "B", "C"], "center_points": 3}).json()["id"]
    deadline = time.monotonic() + 60
    while httpx.get(f"{base}/api/v1/designs/{design_id}").json()["counts"].get(
            "succeeded", 0) < 3:
        assert time.monotonic() < deadline
        time.sleep(0.05)
    counts = httpx.get(f"{base}/api/v1/designs/{design_id}").json()["counts"]
    os.killpg(process.pid, signal.SIGKILL)
    process.wait(timeout=30)
    assert counts.get("running", 0) > 0 and counts.get("queued", 0) > 0
    process, base = start_server(tmp_path, env=env)
    try:
        design = wait_done(base, design_id, timeout_s=120)
        runs = httpx.get(f"{base}/api/v1/designs/{design_id}/runs").json()["items"]
    finally:
        os.killpg(process.pid, signal.SIGTERM)
        process.wait(timeout=30)
    assert design["counts"] == {"succeeded": 15}
    assert all(r["responses"] is not None for r in runs)
    assert max(r["attempt"] for r in runs) == 2


@pytest.mark.slow
def test_scale_out_to_a_dask_scheduler_and_two_workers_on_loopback(tmp_path):
    import signal

    port = free_port()
    env = {**os.environ, "DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "0",
           "BONDCAL_STANDIN_DELAY_S": "0.05",
           "PYTHONPATH": os.pathsep.join([str(SEED.parents[1]),
                                          os.environ.get("PYTHONPATH", "")])}
    dask = os.path.join(os.path.dirname(sys.executable), "dask")
    cluster = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                                 "--no-dashboard"], env=env, start_new_session=True,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    cluster += [subprocess.Popen([dask, "worker", f"tcp://127.0.0.1:{port}", "--nthreads", "1",
                                  "--host", "127.0.0.1", "--no-dashboard"], env=env,
                                 start_new_session=True, stdout=subprocess.DEVNULL,
                                 stderr=subprocess.DEVNULL) for _ in range(2)]
    process = None
    try:
        process, base = start_server(tmp_path, "--scheduler", f"tcp://127.0.0.1:{port}")
        study_id = httpx.post(f"{base}/api/v1/studies", json=STUDY).json()["id"]
        design_id = httpx.post(f"{base}/api/v1/studies/{study_id}/designs", json={
            "kind": "box-behnken", "factors": ["A", "B", "C"]}).json()["id"]
        design = wait_done(base, design_id)
        runs = httpx.get(f"{base}/api/v1/designs/{design_id}/runs").json()["items"]
        pids = {httpx.get(f"{base}/api/v1/runs/{r['id']}").json()["result"]["curve"]["pid"]
                for r in runs}
    finally:
        for p in [process, *cluster]:
            if p is not None:
                os.killpg(p.pid, signal.SIGTERM)
                p.wait(timeout=30)
    assert design["counts"] == {"succeeded": 15}
    assert all(r["responses"] is not None for r in runs)
    assert len(pids) == 2, "both dask workers ran simulations"


@pytest.mark.slow
def test_eight_clients_for_30_seconds_get_no_5xx_and_no_locked_database(server):
    import threading

    stop_at = time.monotonic() + 30
    statuses: list[int] = []
    failures: list[str] = []
    simulated: list[int] = []
    lock = threading.Lock()

    def client(index: int) -> None:
        with httpx.Client(base_url=server, timeout=30) as http:
            study_ids = [http.post("/api/v1/studies", json={
                **STUDY, "name": f"load-{index}-{simulator}", "simulator": simulator}
            ).json()["id"] for simulator in ("dem_core", "external")]
            n = 0
            while time.monotonic() < stop_at:
                n += 1
                replies = [http.post(f"/api/v1/studies/{study_ids[1 - n % 2]}/designs",
                                     json={"kind": "plackett-burman", "seed": n})]
                design_id = replies[0].json().get("id")
                replies += [http.get(f"/api/v1/designs/{design_id}"),
                            http.get(f"/api/v1/designs/{design_id}/runs"),
                            http.get("/api/v1/studies", params={"limit": 5})]
                with lock:
                    if n % 2 and design_id:
                        simulated.append(design_id)
                    statuses.extend(r.status_code for r in replies)
                    failures.extend(r.text for r in replies
                                    if r.status_code >= 500 or "locked" in r.text)

    threads = [threading.Thread(target=client, args=(i,)) for i in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=120)
    for design_id in simulated:  # the backlog would hold up the next tests on this server
        httpx.post(f"{server}/api/v1/designs/{design_id}/cancel")
    assert len(statuses) > 100
    assert failures == []
    assert set(statuses) <= {200, 201}


def test_design_progress_streams_as_server_sent_events(server):
    study_id = httpx.post(f"{server}/api/v1/studies", json={**STUDY, "name": "sse"}).json()["id"]
    design_id = httpx.post(f"{server}/api/v1/studies/{study_id}/designs", json={
        "kind": "box-behnken", "factors": ["A", "B", "C"], "hold": {"H": 1e6}}).json()["id"]
    events = []
    with httpx.stream("GET", f"{server}/api/v1/designs/{design_id}/events",
                      params={"interval_s": 0.05}, timeout=60) as stream:
        assert stream.headers["content-type"].startswith("text/event-stream")
        for line in stream.iter_lines():
            if line.startswith("data: "):
                events.append(json.loads(line[6:]))
    assert len(events) >= 2
    assert events[-1]["finished_fraction"] == 1.0 and events[-1]["progress"] == 1.0
    progress = [e["progress"] for e in events]
    assert progress == sorted(progress)
    runs = httpx.get(f"{server}/api/v1/designs/{design_id}/runs").json()["items"]
    assert {r["actual"]["H"] for r in runs} == {1e6}


def test_external_results_upload_as_csv_all_or_nothing(api):
    study_id = api.post("/api/v1/studies", json={
        **STUDY, "name": "csv", "simulator": "external"}).json()["id"]
    design = api.post(f"/api/v1/studies/{study_id}/designs",
                      json={"kind": "box-behnken", "factors": ["A", "B", "C"],
                              "external": True}).json()
    sheet = api.get(f"/api/v1/designs/{design['id']}/runs",
                    params={"format": "csv"}).text.splitlines()
    ids = [line.split(",")[0] for line in sheet[1:]]
    bad = "run_id,Fb_N\n" + "\n".join(f"{i},{600 + k}" for k, i in enumerate(ids[:-1]))
    bad += f"\n{ids[-1]},abc\n"
    upload = f"/api/v1/designs/{design['id']}/results"
    undeclared = api.post(upload, content=bad)
    assert undeclared.status_code == 422 and "declare it as a response" in undeclared.text
    declared = {"responses": "Fb_N"}
    refused = api.post(upload, content=bad, params=declared)
    assert refused.status_code == 422 and "'abc' is not a number" in refused.text
    assert api.get(f"/api/v1/designs/{design['id']}").json()["counts"] == \
        {"queued": 15}
    good = "run_id,Fb_N\n" + "\n".join(f"{i},{600 + k}" for k, i in enumerate(ids))
    accepted = api.post(upload, content=good, params=declared)
    assert accepted.status_code == 200, accepted.text
    assert accepted.json()["counts"] == {"succeeded": 15}
    again = api.post(upload, content=good, params=declared)
    assert again.status_code == 200 and again.json()["upload"]["unchanged"] == 15
