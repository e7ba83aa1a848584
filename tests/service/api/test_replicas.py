"""Two API replicas on one PostgreSQL database and one Dask cluster (``bondcal scheduler``
and ``bondcal worker`` processes on loopback): every run completes exactly once."""

import os
import signal
import subprocess
import sys
import time

import httpx
import pytest

from storage import studies
from storage.database import Database
from tests.conftest import ROOT
from tests.service.server import STUDY, free_port, start_server, wait_done


def _spawn(*command, env=None):
    return subprocess.Popen(command, cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True,
                            env={**os.environ, "PYTHONPATH": str(ROOT), **(env or {})})


def _stop(process):
    os.killpg(process.pid, signal.SIGTERM)
    try:
        process.wait(30)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)


@pytest.fixture
def cluster():
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    bondcal = [sys.executable, "-m", "service.cli"]
    scheduler = _spawn(*bondcal, "scheduler", "--host", "127.0.0.1", "--port", str(port))
    workers = [_spawn(*bondcal, "worker", address, "--nworkers", "1", "--name", f"w{i}")
               for i in range(2)]
    deadline = time.monotonic() + 60
    from distributed import Client

    while time.monotonic() < deadline:
        try:
            with Client(address, timeout=2) as client:
                if len(client.scheduler_info()["workers"]) == 2:
                    break
        except OSError:
            pass
        time.sleep(0.5)
    else:
        raise AssertionError("the Dask cluster did not come up")
    yield address
    for process in [*workers, scheduler]:
        _stop(process)


@pytest.mark.slow
def test_two_replicas_on_one_database_run_every_run_exactly_once(postgres_database, cluster,
                                                                 tmp_path):
    url = postgres_database.url
    replicas = [start_server(tmp_path, "--database", url, "--scheduler", cluster,
                             env={"BONDCAL_STANDIN_DELAY_S": "0.2"}) for _ in range(2)]
    try:
        first, second = (base for _, base in replicas)
        study = httpx.post(f"{first}/api/v1/studies", json=STUDY).json()
        designs = []
        for base in (first, second):
            for seed in (1, 2):
                body = {"kind": "box-behnken", "factors": ["A", "B", "C"], "seed": seed,
                        "center_points": 3}
                designs.append(httpx.post(f"{base}/api/v1/studies/{study['id']}/designs",
                                          json=body).json()["id"])
        for design_id in designs:
            wait_done(second, design_id, timeout_s=240)
    finally:
        for process, _ in replicas:
            _stop(process)
    db = Database(url)
    owners = set()
    for design_id in designs:
        runs = studies.design_runs(db, design_id)
        assert [r["state"] for r in runs] == ["succeeded"] * 15
        assert [r["attempt"] for r in runs] == [1] * 15
        results = studies.results_of(db, design_id)
        assert sorted(r["run_id"] for r in results) == sorted(r["id"] for r in runs)
        for run in runs:
            attempts = studies.run_attempts(db, run["id"])
            assert len(attempts) == 1
            owners.add(attempts[0]["owner"])
    db.dispose()
    assert len(owners) == 2, f"both replicas should have claimed runs: {owners}"
