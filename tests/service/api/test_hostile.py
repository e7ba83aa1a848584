"""The service's promises to careless and hostile clients, one test per case, each through
the API in process (and, for the lock, a real second process holding the SQLite file; for
a database read-only from the start, a real server).

Read top to bottom, this is the promise list: the status and problem body each case gets.
"""

import concurrent.futures
import socket
import subprocess
import sys

import httpx
import pytest

from service.cli.main import main
from service.runner.executor import is_loopback
from tests.service.api.contract import API, AUTH, TOKEN, box_behnken_with_results
from tests.service.inprocess import app_client
from tests.service.server import STUDY, free_port, start_server

PROBLEM = "application/problem+json"


def assert_problem(reply: httpx.Response, status: int, *words: str) -> dict:
    assert reply.status_code == status, reply.text
    assert reply.headers["content-type"].startswith(PROBLEM), reply.headers
    body = reply.json()
    assert body["status"] == status
    text = (body["detail"] + " " + " ".join(str(e) for e in body.get("errors", []))).lower()
    assert all(w.lower() in text for w in words), body
    return body


def new_study(client: httpx.Client, name: str, **fields) -> dict:
    reply = client.post(f"{API}/studies", json={**STUDY, "name": name, **fields})
    assert reply.status_code == 201, reply.text
    return reply.json()


# ---- 1. a bad row never reaches the queue --------------------------------------------

@pytest.mark.parametrize("run, field, words", [
    ({"A": 7e11}, "runs[2].B", ["missing"]),
    ({"A": 7e11, "B": 7e10, "C": 2e8, "H": -1.0}, "runs[2].H", ["log10"]),
    ({"A": 7e11, "B": 7e10, "C": 2e8, "H": 1e6, "Z": 1.0}, "runs[2].Z", ["not a factor"]),
])
def test_a_user_design_with_a_bad_row_is_refused_whole(api, request, run, field, words):
    study = new_study(api, request.node.name)
    good = {"A": 7e11, "B": 7e10, "C": 2e8, "H": 1e6}
    reply = api.post(f"{API}/studies/{study['id']}/designs",
                     json={"kind": "user", "runs": [good, run]})
    body = assert_problem(reply, 422, *words)
    assert field in [e["field"] for e in body["errors"]]
    designs = api.get(f"{API}/studies/{study['id']}/designs").json()["items"]
    assert designs == []


def test_a_held_value_at_or_below_zero_on_a_log10_factor_is_refused(api, request):
    study = new_study(api, request.node.name)
    reply = api.post(f"{API}/studies/{study['id']}/designs",
                     json={"kind": "box-behnken", "factors": ["A", "B", "C"],
                           "hold": {"H": -1.0}})
    body = assert_problem(reply, 422, "log10")
    assert [e["field"] for e in body["errors"]] == ["hold.H"]


@pytest.mark.parametrize("target", ["nan", "inf", "-inf"])
def test_a_non_finite_analysis_target_is_refused(api, request, target):
    design, _ = box_behnken_with_results(api, request.node.name)
    reply = api.post(f"{API}/designs/{design['id']}/analysis",
                     params={"response": "Fb_N", "target": target})
    assert_problem(reply, 422, "target")


# ---- 2. a busy database answers 503 with Retry-After, and nothing is half-written ----

LOCK_HOLDER = """
import sqlite3, sys
connection = sqlite3.connect(sys.argv[1], isolation_level=None)
connection.execute("BEGIN EXCLUSIVE")
print("locked", flush=True)
sys.stdin.readline()
connection.execute("ROLLBACK")
"""


def test_a_database_locked_by_another_process_answers_503_and_writes_nothing(tmp_path):
    """The lock is held until the refused write has been answered."""
    with app_client(tmp_path) as client:
        holder = subprocess.Popen([sys.executable, "-c", LOCK_HOLDER,
                                   str(tmp_path / "api.sqlite3")],
                                  stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        try:
            assert holder.stdout.readline().strip() == "locked"
            reply = client.post(f"{API}/studies", json={**STUDY, "name": "while locked"})
        finally:
            holder.communicate("\n", timeout=30)
        body = assert_problem(reply, 503, "locked", "nothing was written")
        assert int(reply.headers["retry-after"]) > 0 and body["title"] == "Service Unavailable"
        names = [s["name"] for s in client.get(f"{API}/studies").json()["items"]]
        assert "while locked" not in names
        retried = client.post(f"{API}/studies", json={**STUDY, "name": "while locked"})
        assert retried.status_code == 201


def test_a_read_only_database_answers_503_and_reads_still_work(tmp_path):
    """A real server started on a database it may only read."""
    with app_client(tmp_path) as client:
        assert client.post(f"{API}/studies",
                           json={**STUDY, "name": "before"}).status_code == 201
    read_only = f"sqlite:///file:{tmp_path / 'api.sqlite3'}?mode=ro&uri=true"
    process, base = start_server(tmp_path, "--database", read_only)
    try:
        reply = httpx.post(f"{base}{API}/studies", json={**STUDY, "name": "after"}, timeout=30)
        assert_problem(reply, 503, "read-only", "nothing was written")
        assert "retry-after" in reply.headers
        names = [s["name"] for s in httpx.get(f"{base}{API}/studies").json()["items"]]
        assert names == ["before"]
    finally:
        process.terminate()
        process.wait(timeout=30)


# ---- 3. one result per external run, and each client told the truth ----------------

def test_concurrent_results_for_one_run_store_one_and_tell_the_others_409(api, request):
    study = new_study(api, request.node.name, simulator="external")
    design = api.post(f"{API}/studies/{study['id']}/designs",
                      json={"kind": "box-behnken", "factors": ["A", "B", "C"]}).json()
    run = api.get(f"{API}/designs/{design['id']}/runs").json()["items"][0]

    def post(value):
        reply = api.post(f"{API}/runs/{run['id']}/result",
                         json={"responses": {"Fb_N": value}})
        return reply.status_code, value

    with concurrent.futures.ThreadPoolExecutor(8) as pool:
        outcomes = list(pool.map(post, [100.0 + i for i in range(8)]))
    accepted = [value for status, value in outcomes if status == 200]
    assert len(accepted) == 1 and sorted(s for s, _ in outcomes).count(409) == 7
    stored = api.get(f"{API}/runs/{run['id']}").json()
    assert stored["result"]["responses"] == {"Fb_N": accepted[0]}


# ---- 4. auth ---------------------------------------------------------------------------

@pytest.mark.parametrize("path", [f"{API}/studies", "/openapi.json", "/docs"])
def test_without_the_token_every_page_is_401_with_www_authenticate(guarded, path):
    reply = guarded.get(path)
    assert_problem(reply, 401, "bearer token")
    assert reply.headers["www-authenticate"].startswith("Bearer")
    wrong = guarded.get(path, headers={"Authorization": "Bearer s3creT"})
    assert wrong.status_code == 401


@pytest.mark.parametrize("scheme", ["Bearer", "bearer", "BEARER"])
def test_the_token_scheme_is_case_insensitive(guarded, scheme):
    reply = guarded.get(f"{API}/studies", headers={"Authorization": f"{scheme} {TOKEN}"})
    assert reply.status_code == 200


def test_the_openapi_spec_declares_the_bearer_scheme(guarded):
    spec = guarded.get("/openapi.json", headers=AUTH).json()
    schemes = spec["components"]["securitySchemes"]
    assert any(s["type"] == "http" and s["scheme"] == "bearer" for s in schemes.values())
    docs = guarded.get("/docs", headers=AUTH)
    assert docs.status_code == 200 and "swagger" in docs.text.lower()


# ---- 5. loopback is an address, never a name that resolves to one -------------------

@pytest.mark.parametrize("host, loopback", [
    ("127.0.0.1", True), ("127.3.4.5", True), ("::1", True), ("[::1]", True),
    ("localhost", True), ("LocalHost.", True), ("127.0.0.1.nip.io", False),
    ("localhost.attacker.invalid", False), ("127.attacker.invalid", False),
    ("10.0.0.1", False), ("0.0.0.0", False), ("::", False),
])
def test_loopback_means_a_loopback_address_or_the_name_localhost(host, loopback):
    assert is_loopback(host) is loopback


def test_a_name_that_resolves_to_loopback_is_not_loopback_and_is_not_resolved(monkeypatch,
                                                                               capsys):
    """DNS rebinding: a name answering 127.0.0.1 at the check may answer another address
    at the connection, so the check never asks."""
    asked = []

    def resolver(host, *args, **kwargs):
        asked.append(host)
        return [(socket.AF_INET, socket.SOCK_STREAM, 6, "", ("127.0.0.1", 0))]

    monkeypatch.setattr(socket, "getaddrinfo", resolver)
    assert not is_loopback("127.0.0.1.nip.io")
    assert main(["serve", "--host", "127.0.0.1.nip.io", "--database", "sqlite://"]) == 2
    assert "beyond loopback" in capsys.readouterr().err
    assert main(["serve", "--scheduler", "tcp://127.0.0.1.nip.io:8786",
                 "--database", "sqlite://"]) == 2
    assert "only tls://" in capsys.readouterr().err
    assert asked == []


def test_localhost_resolving_beyond_loopback_is_refused(monkeypatch, capsys):
    monkeypatch.setattr(socket, "getaddrinfo", lambda host, *a, **k: [
        (socket.AF_INET, socket.SOCK_STREAM, 6, "", ("192.0.2.1", 0))])
    assert main(["serve", "--host", "localhost", "--database", "sqlite://"]) == 2
    assert "localhost resolves to 192.0.2.1, beyond loopback" in capsys.readouterr().err


def test_serving_on_localhost_binds_the_address_it_resolved_to(tmp_path):
    process, base = start_server(tmp_path, "--host", "localhost")
    try:
        log = (tmp_path / f"server-{base.rsplit(':', 1)[1]}.log").read_text()
        assert f"bondcal serving on {base} (no auth: loopback only" in log
        assert httpx.get(f"{base}/health", timeout=5).status_code == 200
    finally:
        process.terminate()
        process.wait(30)


# ---- 6. CSV downloads are spreadsheet-safe and say they are files ----------------------

def test_the_run_sheet_quotes_formula_cells_and_is_an_attachment(api, request):
    study = new_study(api, request.node.name, simulator="external", factors=[
        {"name": "=cmd|x", "low": 1.0, "high": 2.0}, {"name": "B", "low": -3.0, "high": -1.0}])
    design = api.post(f"{API}/studies/{study['id']}/designs",
                      json={"kind": "user", "external": True,
                            "runs": [{"=cmd|x": 1.5, "B": -2.0}]}).json()
    sheet = api.get(f"{API}/designs/{design['id']}/runs", params={"format": "csv"})
    assert sheet.status_code == 200
    assert sheet.headers["content-disposition"] == \
        f'attachment; filename="design-{design["id"]}-runs.csv"'
    header, row = sheet.text.splitlines()[:2]
    assert header.split(",")[5] == "'=cmd|x" and header.split(",")[7] == "'=cmd|x (coded)"
    assert row.split(",")[6] == "-2.0"  # a negative number stays a number


# ---- 7. smaller contract gaps ----------------------------------------------------------

def test_cancelling_a_finished_run_is_409(api, request):
    _, runs = box_behnken_with_results(api, request.node.name)
    assert_problem(api.post(f"{API}/runs/{runs[0]['id']}/cancel"), 409, "succeeded")


def test_status_events_carry_ids_and_resume_after_last_event_id(api, request):
    design, _ = box_behnken_with_results(api, request.node.name)
    url = f"{API}/designs/{design['id']}/events"
    first = api.get(url).text
    resumed = api.get(url, headers={"Last-Event-ID": "41"}).text
    assert first.startswith("id: 1\nevent: status\n")
    assert resumed.startswith("id: 42\nevent: status\n")


@pytest.mark.parametrize("content_type", ["application/octet-stream",
                                          "application/python-pickle", "text/plain"])
def test_a_body_that_is_not_json_is_415(api, content_type):
    reply = api.post(f"{API}/studies", content=b"\x80\x04K\x01.",
                     headers={"Content-Type": content_type})
    assert_problem(reply, 415, "application/json")


@pytest.mark.parametrize("method, path, status", [
    ("GET", "/no/such/page", 404), ("DELETE", f"{API}/studies", 405),
])
def test_route_errors_are_problem_bodies(api, method, path, status):
    assert_problem(api.request(method, path), status)


def test_deeply_nested_json_is_a_problem_body_not_a_crash(api):
    body = "[" * 100_000 + "]" * 100_000
    reply = api.post(f"{API}/studies", content=body,
                     headers={"Content-Type": "application/json"})
    assert 400 <= reply.status_code < 500
    assert reply.headers["content-type"].startswith(PROBLEM)


@pytest.mark.parametrize("factors, words", [
    ([{"name": "A", "low": 1, "high": 2}, {"name": "a", "low": 1, "high": 2}], ["duplicate"]),
    ([{"name": "\u00c5", "low": 1, "high": 2}, {"name": "A\u030a", "low": 1, "high": 2}],
     ["duplicate"]),
    ([{"name": "A", "low": "1.5", "high": 2}], ["factors.0.low", "number"]),
    ([{"name": "A", "low": True, "high": 2}], ["factors.0.low", "number"]),
    ([{"name": "A", "low": 1.0, "high": 1.0 + 2e-15}], ["units in the last place"]),
])
def test_a_study_with_ambiguous_or_loose_factors_is_422(api, factors, words):
    reply = api.post(f"{API}/studies", json={"name": "loose", "factors": factors})
    body = assert_problem(reply, 422, *words)
    assert body["errors"]


@pytest.mark.parametrize("body, field", [
    ({"kind": "box-behnken", "factors": ["A", "A", "B"]}, "factors"),
    ({"kind": "box-behnken", "factors": ["A", "B", "C"], "seed": 2**64}, "seed"),
])
def test_a_design_with_repeated_factors_or_a_huge_seed_is_422_with_errors(api, request,
                                                                           body, field):
    study = new_study(api, request.node.name)
    reply = api.post(f"{API}/studies/{study['id']}/designs", json=body)
    problem = assert_problem(reply, 422, field)
    assert [e["field"] for e in problem["errors"]] == [field]


SEED_BODIES = {
    "design": lambda study, seed: (f"{API}/studies/{study}/designs",
                                   {"kind": "box-behnken", "factors": ["A", "B", "C"],
                                    "seed": seed}),
    "campaign": lambda study, seed: (f"{API}/studies/{study}/campaigns",
                                     {"target": 628.0, "seed": seed}),
    "discrepancy": lambda study, seed: (f"{API}/studies/{study}/discrepancies",
                                        {"measurements": [], "seed": seed}),
}


@pytest.mark.parametrize("kind", [*SEED_BODIES, "optimisation"])
def test_every_seed_takes_the_same_bound_and_a_larger_one_is_422_naming_it(api, request,
                                                                           kind):
    """One rule for seeds, as docs/api.md's error table says: [0, 2⁶³ − 1]."""
    if kind == "optimisation":
        design, _ = box_behnken_with_results(api, request.node.name)
    else:
        study = new_study(api, request.node.name)["id"]
    for seed, refused in ((2**63 - 1, False), (2**63, True), (-1, True)):
        if kind == "optimisation":
            url, body = (f"{API}/designs/{design['id']}/optimisation",
                         {"goals": [{"response": "Fb_N", "goal": "target", "target": 470.0}],
                          "seed": seed})
        else:
            url, body = SEED_BODIES[kind](study, seed)
        reply = api.post(url, json=body)
        fields = [e["field"] for e in reply.json().get("errors", [])]
        assert ("seed" in fields) is refused, (seed, reply.text)
        if refused:
            assert_problem(reply, 422, "seed")


def test_valid_clients_see_no_change(api, request):
    """Created and queued whole (this app has no pool; test_api runs the same design to
    success on a real server's)."""
    study = new_study(api, request.node.name)
    design = api.post(f"{API}/studies/{study['id']}/designs",
                      json={"kind": "box-behnken", "factors": ["A", "B", "C"]})
    assert design.status_code == 201
    assert api.get(f"{API}/designs/{design.json()['id']}").json()["counts"] == {"queued": 15}


# ---- 8. the report command fails in one line -------------------------------------------

@pytest.mark.parametrize("blocker", ["file", "under-a-file"])
def test_report_into_a_folder_it_cannot_write_is_one_line_and_exit_2(tmp_path, blocker,
                                                                     capsys):
    """No service is needed (none listens at the URL): the folder is refused before any
    request."""
    (tmp_path / "taken").write_text("a file, not a folder")
    output = tmp_path / "taken" if blocker == "file" else tmp_path / "taken" / "report"
    url = f"http://127.0.0.1:{free_port()}"
    assert main(["report", "1", "--output", str(output), "--url", url]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("bondcal report: cannot write into --output")
