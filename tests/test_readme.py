"""The README's walk-through for a user with their own DEM code, run as it is written
against a real server."""

import json
import os
import re
import subprocess
from pathlib import Path

import pytest

from tests.service.server import start_server

README = Path(__file__).resolve().parents[1] / "README.md"


def walkthrough() -> str:
    text = README.read_text()
    found = re.search(r"<!-- external-walkthrough -->\n```bash\n(.*?)```", text, re.S)
    assert found, "the README's walk-through block is missing"
    return found.group(1)


@pytest.fixture
def server(tmp_path):
    process, base = start_server(tmp_path)
    yield base
    process.terminate()
    process.wait(timeout=30)


def test_the_external_walkthrough_runs_start_to_finish(server, tmp_path):
    script = "set -euo pipefail\n" + walkthrough()
    done = subprocess.run(["bash", "-c", script], cwd=tmp_path, capture_output=True,
                          text=True, timeout=120, env={**os.environ, "BONDCAL_URL": server})
    assert done.returncode == 0, done.stderr + done.stdout
    history = json.loads((tmp_path / "history.json").read_text())["items"]
    assert history[0]["change"] == "replaced" and history[0]["changed_by"] == "me"
    analysis = json.loads((tmp_path / "analysis.json").read_text())
    actual = {c["term"] for c in analysis["coefficients"]["actual"]}
    assert "core_core_critical_normal_stress" in actual
    optimum = json.loads((tmp_path / "optimum.json").read_text())["solutions"][0]
    assert optimum["predicted"]["peak_force_n"] == pytest.approx(628.0, abs=0.5)
    assert 5.5e7 <= optimum["actual"]["core_core_critical_normal_stress"] <= 1.3e8
    assert str(optimum["predicted"]["peak_force_n"])[:5] in done.stdout
