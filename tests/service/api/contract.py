"""Helpers of the API's contract tests in process: clients on the same app, and designs
whose runs hold the stand-in's results, posted as an external client posts them."""

from fastapi.testclient import TestClient

from tests.service.inprocess import BASE_URL
from tests.service.server import STUDY
from tests.service.standin import fb_n

API = "/api/v1"
TOKEN = "s3cret"
AUTH = {"Authorization": f"Bearer {TOKEN}"}


def fresh_client(client: TestClient, **kwargs) -> TestClient:
    """Another client on ``client``'s running app, with a cookie jar of its own, not
    following redirects (as ``httpx.get`` does)."""
    return TestClient(client.app, base_url=BASE_URL, follow_redirects=False,
                      raise_server_exceptions=False, **kwargs)


def standin_fb(run: dict) -> float:
    """The stand-in simulator's Fb for ``run`` (:func:`tests.service.standin.fb_n`)."""
    return fb_n(run["coded"])


def post_standin_results(client: TestClient, design_id: int, **request) -> list[dict]:
    """Post the stand-in's Fb as every run's result, one by one; the runs as they were."""
    runs = client.get(f"{API}/designs/{design_id}/runs", **request).json()["items"]
    for run in runs:
        posted = client.post(f"{API}/runs/{run['id']}/result",
                             json={"responses": {"Fb_N": standin_fb(run)}}, **request)
        assert posted.status_code == 200, posted.text
    return runs


def box_behnken_with_results(client: TestClient, name: str) -> tuple[dict, list[dict]]:
    """A 15-run Box–Behnken design over A, B, C on a new external study named ``name``,
    with the stand-in's results posted."""
    study = client.post(f"{API}/studies", json={**STUDY, "name": name,
                                                "simulator": "external"})
    assert study.status_code == 201, study.text
    design = client.post(f"{API}/studies/{study.json()['id']}/designs",
                         json={"kind": "box-behnken", "factors": ["A", "B", "C"],
                               "seed": 4}).json()
    return design, post_standin_results(client, design["id"])


def external_study(client: TestClient, name: str) -> dict:
    """A new study of the stand-in stem's factors, simulated elsewhere, measuring
    Fb_N = 600 N."""
    created = client.post(f"{API}/studies", json={**STUDY, "name": name,
                                                  "simulator": "external",
                                                  "measured": {"Fb_N": 600.0}})
    assert created.status_code == 201, created.text
    return created.json()
