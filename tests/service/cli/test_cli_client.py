"""``bondcal watch`` / ``bondcal submit`` against a real server with the stand-in simulator,
guarded by a bearer token: through the console script's ``main`` in this process, and the
token from the environment through the console script itself."""

import json
import os
import subprocess
import time

import httpx
import pytest

from service.cli.campaigns import study_id_for
from service.cli.client import ClientError, connect, watch_design
from tests.service.cli.test_cli import BONDCAL, run
from tests.service.server import STUDY, free_port, start_server

TOKEN = "s3cret"
AUTH = {"authorization": f"Bearer {TOKEN}"}
UNIT = {"name": "unit", "factors": [{"name": "A", "low": -1.0, "high": 1.0},
                                    {"name": "B", "low": -1.0, "high": 1.0}]}


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    process, base = start_server(tmp_path_factory.mktemp("cli-client"),
                                 env={"BONDCAL_API_TOKEN": TOKEN})
    yield base
    process.terminate()
    process.wait(timeout=30)


def bondcal(base, *args):
    """``bondcal args --url base`` with the token, in this process."""
    return run(*args, "--url", base, "--interval", "0.1", "--token", TOKEN)


def new_study(base, study, name):
    response = httpx.post(f"{base}/api/v1/studies", json={**study, "name": name}, headers=AUTH)
    assert response.status_code == 201, response.text
    return response.json()["id"]


def test_watch_follows_a_design_to_completion_with_a_progress_bar(server):
    slow = {**STUDY, "factors": [*STUDY["factors"], {"name": "delay_s", "low": 0, "high": 1}]}
    study_id = new_study(server, slow, "watch")
    design_id = httpx.post(f"{server}/api/v1/studies/{study_id}/designs", json={
        "kind": "box-behnken", "factors": ["A", "B", "C"], "hold": {"delay_s": 0.5}},
        headers=AUTH).json()["id"]
    result = bondcal(server, "watch", design_id, "--json")
    assert result.returncode == 0, result.stderr
    lines = result.stderr.replace("\r", "\n").strip().splitlines()
    assert len({line.split("|")[0] for line in lines}) > 2, "the bar moved in steps"
    final_line = lines[-1]
    assert "100%" in final_line and "15.00/15 runs" in final_line
    assert "succeeded=15, failed=0, running=0, queued=0" in final_line
    status = json.loads(result.stdout)
    assert status["id"] == design_id and status["counts"] == {"succeeded": 15}
    assert status["finished_fraction"] == 1.0 and status["progress"] == 1.0


def test_submit_with_options_and_wait(server):
    study_id = new_study(server, STUDY, "submit")
    result = bondcal(server, "submit", study_id, "--kind", "box-behnken", "--factors",
                     "A,B,C", "--center-points", 1, "--seed", 7, "--hold", "H=1e6",
                     "--wait", "--json")
    assert result.returncode == 0, result.stderr
    status = json.loads(result.stdout)
    assert status["counts"] == {"succeeded": 13}
    assert status["parameters"]["center_points"] == 1
    assert status["parameters"]["seed"] == 7 and status["parameters"]["held"] == {"H": 1e6}
    assert "succeeded=13" in result.stderr


def test_submit_without_wait_prints_the_created_design(server):
    study_id = new_study(server, {**STUDY, "simulator": "external"}, "nowait")
    result = bondcal(server, "submit", study_id, "--kind", "plackett-burman", "--external",
                     "--json")
    assert result.returncode == 0, result.stderr
    design = json.loads(result.stdout)
    assert design["external"] is True and design["counts"] == {"queued": 8}
    assert result.stderr == ""


def test_a_design_with_a_failing_run_exits_1(server, tmp_path):
    study_id = new_study(server, UNIT, "failing")
    body = tmp_path / "design.json"
    body.write_text(json.dumps({"kind": "user", "runs": [
        {"A": a, "B": 0.0} for a in (-1.0, 0.0, 0.5, 1.0)]}))
    result = bondcal(server, "submit", study_id, "--body", body, "--wait", "--json")
    assert result.returncode == 1, result.stderr
    assert json.loads(result.stdout)["counts"] == {"failed": 1, "succeeded": 3}
    assert "succeeded=3, failed=1" in result.stderr
    assert "not every run succeeded" in result.stderr.splitlines()[-1]


def test_http_errors_exit_2_with_one_line(server):
    result = bondcal(server, "watch", 987654)
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        "error: GET /api/v1/designs/987654: HTTP 404: design 987654 does not exist"]
    refused = bondcal(server, "submit", 987654, "--kind", "plackett-burman")
    assert refused.returncode == 2 and "study 987654 does not exist" in refused.stderr
    study_id = new_study(server, STUDY, "refused")
    invalid = bondcal(server, "submit", study_id, "--kind", "box-behnken", "--factors", "A,B")
    assert invalid.returncode == 2 and "HTTP 422" in invalid.stderr and "3 to 7" in invalid.stderr
    assert "Traceback" not in result.stderr + refused.stderr + invalid.stderr


def test_an_unreachable_service_exits_2():
    result = bondcal(f"http://127.0.0.1:{free_port()}", "watch", 1)
    assert result.returncode == 2
    assert len(result.stderr.strip().splitlines()) == 1
    assert result.stderr.startswith("error: cannot talk to the service at http://127.0.0.1:")


def test_watch_polls_the_status_when_the_event_stream_drops():
    def status(done, progress=None):
        body = {"id": 5, "runs": 4, "counts": {"succeeded": done, "queued": 4 - done},
                "finished_fraction": done / 4}
        return body if progress is None else {**body, "progress": progress}

    polled = iter([status(0), status(2), status(3), status(4)])

    def dropped_stream():
        yield f"event: status\ndata: {json.dumps(status(1, 0.3))}\n\n".encode()
        raise httpx.ReadError("connection reset")

    def handler(request):
        if request.url.path.endswith("/events"):
            return httpx.Response(200, headers={"content-type": "text/event-stream"},
                                  content=dropped_stream())
        return httpx.Response(200, json=next(polled))

    seen = []
    with httpx.Client(base_url="http://service", transport=httpx.MockTransport(handler)) as c:
        final = watch_design(c, 5, seen.append, interval_s=0.01, sleep=lambda _s: None)
    assert final == status(4)
    assert [s["finished_fraction"] for s in seen] == [0, 0.25, 0.5, 0.75, 1.0]
    assert seen[1]["progress"] == 0.3


@pytest.mark.slow
def test_the_token_comes_from_the_flag_or_the_environment(server, monkeypatch):
    study_id = new_study(server, STUDY, "token")
    monkeypatch.delenv("BONDCAL_API_TOKEN", raising=False)
    submit = ["submit", study_id, "--kind", "box-behnken", "--factors", "A,B,C", "--url", server]
    refused = run(*submit)
    assert refused.returncode == 2 and "HTTP 401" in refused.stderr
    created = run(*submit, "--token", TOKEN, "--json")
    assert created.returncode == 0, created.stderr
    watched = subprocess.run([*BONDCAL, "watch", str(json.loads(created.stdout)["id"]),
                              "--url", server], env={**os.environ, "BONDCAL_API_TOKEN": TOKEN},
                             capture_output=True, text=True, timeout=120)
    assert watched.returncode == 0, watched.stderr
    assert "succeeded=15" in watched.stderr


def test_the_progress_bar_of_an_external_design_says_it_awaits_uploads():
    import io

    from service.cli.client import ProgressBar

    out = io.StringIO()
    bar = ProgressBar(5, file=out)
    bar({"runs": 8, "counts": {"succeeded": 3, "queued": 5}, "finished_fraction": 0.375,
         "external": True})
    bar.close()
    assert "awaiting uploaded results=5" in out.getvalue()
    assert "running=" not in out.getvalue()


def test_patiently_retries_a_service_that_does_not_answer_then_gives_up():
    from service.cli.client import ServiceUnreachable, patiently

    answers = [ServiceUnreachable("down"), ServiceUnreachable("503"), {"state": "running"}]
    waits = []

    def fetch():
        answer = answers.pop(0)
        if isinstance(answer, Exception):
            raise answer
        return answer

    assert patiently(fetch, 0.0, sleep=waits.append) == {"state": "running"}
    assert waits == [0.0, 0.0]

    def never():
        raise ServiceUnreachable("down")

    with pytest.raises(ServiceUnreachable):
        patiently(never, 0.0, reconnect_s=0.05, sleep=lambda s: time.sleep(0.01))


def test_a_campaign_file_reuses_its_study_only_with_the_same_factors_and_simulator(
        server, request):
    study = {**STUDY, "name": request.node.name}
    client = connect(server, TOKEN)
    first = study_id_for(client, study)
    assert study_id_for(client, study) == first
    with pytest.raises(ClientError, match="simulated by dem_core, not external"):
        study_id_for(client, {**study, "simulator": "external"})
    moved = {**study, "factors": [{**STUDY["factors"][0], "high": 9.9e11},
                                  *STUDY["factors"][1:]]}
    with pytest.raises(ClientError, match="other factors"):
        study_id_for(client, moved)
