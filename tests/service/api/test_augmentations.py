"""A design augmented through the API in process: the runs done are copied into the new
design with their results, the new runs wait beside them, and the new design is analysed
as a whole."""

import numpy as np
import pytest

from doe.augment import alias_matrix
from tests.service.api.contract import API, external_study

FACTORS = ["A", "B", "C", "H"]


def post_results(api, design_id: int, value) -> list[dict]:
    """Results for the design's waiting runs, ``value(coded)`` each."""
    runs = api.get(f"{API}/designs/{design_id}/runs").json()["items"]
    for run in runs:
        if run["state"] != "succeeded":
            posted = api.post(f"{API}/runs/{run['id']}/result",
                              json={"responses": {"Fb_N": value(run["coded"])}})
            assert posted.status_code == 200, posted.text
    return api.get(f"{API}/designs/{design_id}/runs").json()["items"]


def plane(coded: dict) -> float:
    return 600 + 40 * coded["A"] - 25 * coded["B"] + 10 * coded["A"] * coded["B"]


@pytest.fixture(scope="module")
def screened(api):
    study = external_study(api, "augmented stem")
    design = api.post(f"{API}/studies/{study['id']}/designs",
                      json={"kind": "plackett-burman", "seed": 3}).json()
    return design, post_results(api, design["id"], plane)


def augment(api, design_id: int, **body) -> dict:
    reply = api.post(f"{API}/designs/{design_id}/augmentation", json=body)
    assert reply.status_code == 201, reply.text
    return reply.json()


def test_a_fold_over_copies_the_done_runs_and_queues_their_mirror(api, screened):
    design, done = screened
    folded = augment(api, design["id"], kind="fold-over")
    runs = api.get(f"{API}/designs/{folded['id']}/runs").json()["items"]
    assert folded["kind"] == "plackett-burman" and len(runs) == 2 * len(done)
    copied = [r for r in runs if r["state"] == "succeeded"]
    assert sorted(r["responses"]["Fb_N"] for r in copied) == sorted(
        r["responses"]["Fb_N"] for r in done)
    mirrored = {tuple(-v for v in r["coded"].values()) for r in done}
    assert {tuple(r["coded"].values()) for r in runs if r["state"] != "succeeded"} == mirrored
    coded = np.array([[r["coded"][f] for f in FACTORS] for r in runs])
    assert np.abs(alias_matrix(coded, FACTORS).to_numpy()).max() == pytest.approx(0.0,
                                                                                  abs=1e-12)
    assert api.get(f"{API}/designs/{design['id']}/runs").json()["items"] == done


def test_axial_points_make_a_central_composite_design_analysed_as_one(api, screened):
    design, done = screened
    ccd = augment(api, design["id"], kind="axial", center_points=3)
    runs = api.get(f"{API}/designs/{ccd['id']}/runs").json()["items"]
    assert ccd["kind"] == "central-composite" and len(runs) == len(done) + 8 + 3
    axial = [r for r in runs if sum(v != 0 for v in r["coded"].values()) == 1]
    assert {round(abs(v), 9) for r in axial for v in r["coded"].values() if v} == {
        round(len(done) ** 0.25, 9)}  # the rotatable distance of the 8 two-level runs
    post_results(api, ccd["id"], plane)
    analysis = api.post(f"{API}/designs/{ccd['id']}/analysis",
                        params={"response": "Fb_N", "model": "2fi"})
    assert analysis.status_code == 200, analysis.text
    estimate = {c["term"]: c["estimate"] for c in analysis.json()["coefficients"]["coded"]}
    assert estimate["A"] == pytest.approx(40.0) and estimate["A:B"] == pytest.approx(10.0)


def test_more_packings_run_every_point_on_new_packings(api, screened):
    design, done = screened
    more = augment(api, design["id"], kind="packings", packings=2, seed=9)
    runs = api.get(f"{API}/designs/{more['id']}/runs").json()["items"]
    waiting = [r for r in runs if r["state"] != "succeeded"]
    assert len(waiting) == 2 * len(done)
    assert len({r["seed"] for r in waiting}) == 2
    assert not {r["seed"] for r in waiting} & {r["seed"] for r in done}


def test_an_augmentation_before_any_result_or_of_a_box_behnken_is_refused(api):
    study = external_study(api, "unrun stem")
    waiting = api.post(f"{API}/studies/{study['id']}/designs",
                       json={"kind": "box-behnken", "factors": ["A", "B", "C"]}).json()
    early = api.post(f"{API}/designs/{waiting['id']}/augmentation", json={"kind": "fold-over"})
    assert early.status_code == 409 and "no run with a result" in early.json()["detail"]
    post_results(api, waiting["id"], plane)
    bbd = api.post(f"{API}/designs/{waiting['id']}/augmentation", json={"kind": "fold-over"})
    assert bbd.status_code == 422 and "two-level design" in bbd.text


def test_the_design_page_augments_it_and_names_a_bad_choice(api, screened):
    design, done = screened
    page = api.get(f"/designs/{design['id']}")
    assert 'id="augment"' in page.text
    folded = api.post(f"/designs/{design['id']}/augment",
                      data={"augmentation": "fold-over"}, follow_redirects=False)
    assert folded.status_code == 303
    new_id = int(folded.headers["location"].rsplit("/", 1)[1])
    runs = api.get(f"{API}/designs/{new_id}/runs").json()["items"]
    assert len(runs) == 2 * len(done)
    bad = api.post(f"/designs/{design['id']}/augment",
                   data={"augmentation": "axial", "center_points": "-1"})
    assert bad.status_code == 422
    assert 'id="center_points-error">' in bad.text
    grown = api.post(f"/designs/{design['id']}/augment",
                     data={"augmentation": "d-optimal", "added_runs": "6"}, follow_redirects=False)
    assert grown.status_code == 303
    added = api.get(f"{API}{grown.headers['location']}/runs").json()["items"]
    assert len(added) == len(done) + 6
    none = api.post(f"/designs/{design['id']}/augment",
                    data={"augmentation": "d-optimal", "added_runs": "0"})
    assert none.status_code == 422 and 'id="added_runs-error">' in none.text


def test_d_optimal_runs_added_to_a_screening_fit_its_quadratic(api, screened):
    """Ten runs from the 3⁴ grid added to the 8-run screening, so that a full quadratic in
    its 4 factors (15 coefficients) can be fitted: the analysis of the whole recovers the
    plane's terms (the exchange's optimality is checked in tests/doe/test_augment.py)."""
    design, done = screened
    grown = augment(api, design["id"], kind="d-optimal", runs=10, model="quadratic")
    runs = post_results(api, grown["id"], plane)
    assert grown["kind"] == "d-optimal" and len(runs) == len(done) + 10
    analysis = api.post(f"{API}/designs/{grown['id']}/analysis",
                        params={"response": "Fb_N", "model": "quadratic"})
    assert analysis.status_code == 200, analysis.text
    estimate = {c["term"]: c["estimate"] for c in analysis.json()["coefficients"]["coded"]}
    assert estimate["A"] == pytest.approx(40.0) and estimate["A:B"] == pytest.approx(10.0)
    assert estimate["A^2"] == pytest.approx(0.0, abs=1e-9)
