"""The walk-through for a user with their own DEM code (docs/external-dem.md), run as it
is written against a real server; and every link of the README and docs/ resolves."""

import json
import os
import re
import subprocess
from pathlib import Path

import pytest

from tests.service.server import start_server

ROOT = Path(__file__).resolve().parents[1]
WALKTHROUGH = ROOT / "docs" / "external-dem.md"


def walkthrough() -> str:
    text = WALKTHROUGH.read_text()
    found = re.search(r"<!-- external-walkthrough -->\n```bash\n(.*?)```", text, re.S)
    assert found, "the walk-through block is missing"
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


LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")
HEADING = re.compile(r"^#{1,6} (.+)$", re.M)
FENCE = re.compile(r"^```.*?^```", re.M | re.S)
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def anchors(page: Path) -> set[str]:
    """GitHub's anchors of a page's headings: lower case, punctuation dropped, spaces as
    hyphens (outside code blocks)."""
    text = FENCE.sub("", page.read_text())
    return {re.sub(r"[^\w\- ]", "", h.strip().lower()).replace(" ", "-")
            for h in HEADING.findall(text)}


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_every_link_of_the_readme_and_the_docs_resolves(page):
    text = FENCE.sub("", page.read_text())
    targets = LINK.findall(text)
    broken = []
    for target in targets:
        if re.match(r"[a-z]+:", target):
            continue  # an absolute URL: not followed without a network
        path, _, anchor = target.partition("#")
        linked = (page.parent / path).resolve() if path else page
        if not linked.exists() or (anchor and anchor not in anchors(linked)):
            broken.append(target)
    assert not broken, broken


def test_the_readme_is_a_short_entry_with_links_to_every_doc():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 250
    linked = {target.partition("#")[0] for target in LINK.findall(FENCE.sub("", text))}
    docs = {f"docs/{p.name}" for p in PAGES[1:]}
    assert docs <= linked, docs - linked
