"""Helpers for tests against a real uvicorn server running the stand-in simulator."""

import os
import socket
import subprocess
import sys
import time

import httpx

STANDIN = "tests.service.standin:simulate"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_server(tmp_path, *extra, env=None, port=None):
    port = port or free_port()
    log_path = tmp_path / f"server-{port}.log"
    log = log_path.open("wb")
    process = subprocess.Popen(
        [sys.executable, "-m", "service.cli", "serve", "--port", str(port), "--database",
         f"sqlite:///{tmp_path / 'api.sqlite3'}", "--workers", "2", "--simulator", STANDIN,
         *extra],
        env={**os.environ, "BONDCAL_STANDIN_DELAY_S": "0.05", **(env or {})},
        stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    base = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            if httpx.get(f"{base}/health", timeout=1).status_code == 200:
                return process, base
        except httpx.HTTPError:
            pass
        if process.poll() is not None:
            raise AssertionError(log_path.read_text())
        time.sleep(0.2)
    process.kill()
    raise AssertionError("server did not become healthy")


STUDY = {"name": "stem", "factors": [
    {"name": "A", "unit": "N/m^3", "low": 5.81e11, "high": 9.81e11},
    {"name": "B", "unit": "N/m^3", "low": 5.71e10, "high": 9.71e10},
    {"name": "C", "unit": "Pa", "low": 1.88e8, "high": 3.10e8},
    {"name": "H", "unit": "Pa", "low": 5.4e5, "high": 2.8e6, "scale": "log10"}]}


def wait_done(base, design_id, timeout_s=60, headers=None):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        design = httpx.get(f"{base}/api/v1/designs/{design_id}", headers=headers).json()
        if design["finished_fraction"] == 1.0:
            return design
        time.sleep(0.2)
    raise AssertionError(f"design {design_id} did not finish: {design}")

