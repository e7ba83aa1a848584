"""An external campaign: the seed's whole chain (screening → ascent → Box–Behnken → optimum
→ verification) driven through a real server by a stand-in for the user's DEM code in
another process, which knows the service only through the run sheets and the upload
endpoint; the service is killed and restarted while a stage awaits results."""

import functools
import io
import os
import signal
import subprocess
import sys
import threading
import time

import httpx
import pytest

from service.cli.campaigns import awaiting_message, follow_campaign, print_summary
from service.cli.client import connect
from service.runner.simulation import SimulationRequest
from tests.service.server import start_server
from tests.service.standin import campaign_surface
from tests.service.workflows.test_calibration import CAMPAIGN, STUDY, SURFACE, wait_campaign

API = "/api/v1"
TENSION = {"name": "axial tension", "rig": {"kind": "tension"}, "response": "Fb_N",
           "measured": 150.0}
BODY = {**CAMPAIGN, "validation": [TENSION]}
AT_ONCE = {"BONDCAL_STANDIN_DELAY_S": "0"}  # the service-run campaign's stand-in


def run_standin(base: str, campaign_id: int, *extra: str) -> subprocess.CompletedProcess:
    """The stand-in user's simulator, as a process of its own."""
    return subprocess.run([sys.executable, "-m", "tests.service.external_standin", base,
                           str(campaign_id), *extra], capture_output=True, text=True,
                          timeout=300)


def roles_of(campaign: dict) -> dict[str, int]:
    """The design id of each role the campaign awaits."""
    return {w["role"]: w["design_id"] for w in campaign["awaiting_results"]}


def wait_for_line(log: io.StringIO, text: str, timeout_s: float = 60) -> None:
    deadline = time.monotonic() + timeout_s
    while text not in log.getvalue():
        assert time.monotonic() < deadline, f"{text!r} never printed: {log.getvalue()}"
        time.sleep(0.1)


def create(base: str, study: dict) -> tuple[dict, dict]:
    study = httpx.post(f"{base}{API}/studies", json=study).json()
    created = httpx.post(f"{base}{API}/studies/{study['id']}/campaigns", json=BODY)
    assert created.status_code == 201, created.text
    return study, created.json()


@pytest.mark.slow
def test_an_external_campaign_runs_the_seed_chain_from_uploaded_sheets(tmp_path, capsys):
    process, base = start_server(tmp_path, "--simulator", SURFACE, env=AT_ONCE)
    try:
        external, campaign = create(base, {**STUDY, "name": "external stem",
                                           "simulator": "external"})
        # the same campaign simulated by the service on the same surface, for comparison
        _, inside = create(base, {**STUDY, "name": "service-run stem"})
        assert campaign["stage"] == "screening", "an external campaign has no timing run"
        waiting = wait_campaign(base, campaign["id"],
                                lambda c: c["state"] == "awaiting_results")
        [sheet] = waiting["awaiting_results"]
        assert sheet["runs_waiting"] == 2 * 8 and sheet["responses"] == ["Fb_N", "failed"]
        assert sheet["sheet_url"] == f"{API}/designs/{sheet['design_id']}/runs?format=csv"
        message = awaiting_message(waiting, base)
        assert f"{base}{API}/designs/{sheet['design_id']}/results" in message
        assert "fill Fb_N" in message
        log, followed = io.StringIO(), {}
        follower = threading.Thread(target=lambda: followed.update(follow_campaign(
            connect(base), campaign["id"], interval_s=0.2, file=log)))
        follower.start()
        wait_for_line(log, "stage screening: awaiting your results")
        first = run_standin(base, campaign["id"], "--stop-at", "ascent")
        assert first.returncode == 0 and "stopped at ascent" in first.stdout, first.stderr
        before = httpx.get(f"{base}{API}/campaigns/{campaign['id']}").json()
        assert before["state"] == "awaiting_results" and before["stage"] == "ascent"
    finally:
        os.killpg(process.pid, signal.SIGKILL)
        process.wait(30)
    process, base = start_server(tmp_path, "--simulator", SURFACE, env=AT_ONCE,
                                 port=int(base.rsplit(":", 1)[1]))
    try:
        after = httpx.get(f"{base}{API}/campaigns/{campaign['id']}").json()
        assert (after["state"], after["stage"], after["designs"]) == (
            "awaiting_results", "ascent", before["designs"])
        # the follower of ``bondcal calibrate`` rode out the restart and names the sheet
        wait_for_line(log, "stage ascent: awaiting your results")
        second = run_standin(base, campaign["id"], "--stop-at", "verification")
        assert second.returncode == 0, second.stderr
        verifying = httpx.get(f"{base}{API}/campaigns/{campaign['id']}").json()
        wait_for_line(log, "run it with the rig: {'kind': 'tension'}")
        # while the stage waits, a result can be corrected: a mistyped value, then the
        # right one (what the stand-in would give), which the stand-in keeps
        run = httpx.get(f"{base}{API}/designs/{roles_of(verifying)['verification']}/runs"
                        ).json()["items"][0]
        typo = httpx.post(f"{base}{API}/runs/{run['id']}/result",
                          json={"responses": {"Fb_N": 1.0, "failed": 1.0}})
        assert typo.status_code == 200, typo.text
        right = campaign_surface(SimulationRequest(0, 1, {}, run["actual"], run["seed"]),
                                 lambda fraction: None).responses["Fb_N"]
        fixed = httpx.put(f"{base}{API}/runs/{run['id']}/result", json={
            "responses": {"Fb_N": right, "failed": 1.0}, "changed_by": "lab",
            "reason": "typo", "failure_mode": "flexural tension at mid-span"})
        assert fixed.status_code == 200 and fixed.json()["result"]["version"] == 2, fixed.text
        third = run_standin(base, campaign["id"])
        assert third.returncode == 0 and "succeeded" in third.stdout, third.stderr
        follower.join(60)
        done = httpx.get(f"{base}{API}/campaigns/{campaign['id']}").json()
        service_run = wait_campaign(base, inside["id"], lambda c: c["state"] != "running")
        # a report is built on request, figures and all: seconds on a loaded machine
        report = functools.partial(httpx.get, timeout=60)
        ours = report(f"{base}{API}/campaigns/{campaign['id']}/report").json()
        theirs = report(f"{base}{API}/campaigns/{inside['id']}/report").json()
        html = report(f"{base}{API}/campaigns/{campaign['id']}/report", params={"format": "html"})
        runs = {d: httpx.get(f"{base}{API}/designs/{d}/runs").json()["items"]
                for stage in done["designs"].values() for d in stage}
        external_designs = [httpx.get(f"{base}{API}/designs/{d}").json()["external"]
                            for d in runs]
        results = [httpx.get(f"{base}{API}/runs/{r['id']}").json()["result"]
                   for items in runs.values() for r in items]
        screened = runs[done["designs"]["screening"][0]][0]
        late = httpx.put(f"{base}{API}/runs/{screened['id']}/result",
                         json={"responses": {"Fb_N": 1.0}, "changed_by": "lab"})
    finally:
        os.killpg(process.pid, signal.SIGTERM)
        process.wait(30)
    assert done["state"] == "succeeded", done["error"]
    assert service_run["state"] == "succeeded", service_run["error"]
    assert followed["state"] == "succeeded"
    # the verification waits for the optimum on 4 packings and for the validation test,
    # whose sheet says which rig to run it in
    roles = {w["role"]: w for w in verifying["awaiting_results"]}
    assert roles["verification"]["runs_waiting"] == 4
    assert roles["validation"]["name"] == "axial tension"
    assert roles["validation"]["overrides"] == {"rig": {"kind": "tension"}}
    # a stage analysed and built on is not corrected behind the campaign's back
    assert late.status_code == 409 and "start a new campaign" in late.json()["detail"]
    # every result was uploaded, none simulated by the service, none twice
    assert all(r["source"] == "external" for r in results)
    assert sorted(r["version"] for r in results)[-2:] == [1, 2]
    assert all(external_designs)
    assert all(run["attempt"] == 1 and run["started_unix_s"] == run["finished_unix_s"]
               for items in runs.values() for run in items)
    assert sorted(done["designs"]) == ["ascent", "box-behnken", "screening", "verification"]
    assert {s: len(ids) for s, ids in done["designs"].items()} == {
        s: len(ids) for s, ids in service_run["designs"].items() if s != "timing"}
    # the chain reaches what the service-run campaign on the same surface reaches
    a, b = ours["outputs"], theirs["outputs"]
    assert "timing" not in a
    assert a["screening"]["chosen"] == b["screening"]["chosen"]
    assert a["ascent"]["best_step"] == b["ascent"]["best_step"]
    assert a["ascent"]["next_levels"] == b["ascent"]["next_levels"]
    for name, value in b["optimum"]["parameters"].items():
        assert a["optimum"]["parameters"][name] == pytest.approx(value, rel=1e-6), name
    assert a["verification"]["all"]["mean"] == pytest.approx(
        b["verification"]["all"]["mean"], rel=1e-9)
    assert a["verification"]["verdict"]["verified"] is True
    assert a["validation"][0]["values"] == pytest.approx(b["validation"][0]["values"],
                                                         rel=1e-6)
    assert html.status_code == 200 and "Verified" in html.text
    print_summary(ours)  # no timing stage: the wall time has no expected part
    assert "wall time: real" in capsys.readouterr().out
    assert external["simulator"] == "external"
