"""Confirmation runs through the API in process: a fitted Box–Behnken analysis, a design of
n runs at one point on n new packings, and Design-Expert's confirmation table once their
results are posted, its interval checked against statsmodels' OLS prediction."""

import numpy as np
import pandas as pd
import pytest
import statsmodels.formula.api as smf
from scipy import stats

from tests.service.api.contract import API, external_study
from tests.service.fitted import polynomial
from tests.service.server import STUDY

POINT = {"A": 0.3, "B": -0.6, "C": 0.1}
FORMULA = "Fb_N ~ A + B + C + A:B + A:C + B:C + I(A**2) + I(B**2) + I(C**2)"


def noisy_plane(coded: dict, rng: np.random.Generator) -> float:
    return 600 + 50 * coded["A"] - 20 * coded["B"] + 5 * coded["C"] + rng.normal(0, 3.0)


@pytest.fixture(scope="module")
def fitted(api):
    """An external Box–Behnken design with noisy results posted, and its quadratic fit."""
    study = external_study(api, "confirmed stem")
    design = api.post(f"{API}/studies/{study['id']}/designs",
                      json={"kind": "box-behnken", "factors": ["A", "B", "C"]}).json()
    runs = api.get(f"{API}/designs/{design['id']}/runs").json()["items"]
    rng = np.random.default_rng(3)
    for run in runs:
        posted = api.post(f"{API}/runs/{run['id']}/result",
                          json={"responses": {"Fb_N": noisy_plane(run["coded"], rng)}})
        assert posted.status_code == 200, posted.text
    analysis = api.post(f"{API}/designs/{design['id']}/analysis",
                        params={"response": "Fb_N", "model": "quadratic"})
    assert analysis.status_code == 200, analysis.text
    runs = api.get(f"{API}/designs/{design['id']}/runs").json()["items"]
    return study, design, runs, analysis.json()


def test_confirmation_runs_sit_at_the_point_each_on_a_new_packing(api, fitted):
    _, _, fit_runs, analysis = fitted
    created = api.post(f"{API}/analyses/{analysis['id']}/confirmations",
                       json={"coded": POINT, "runs": 4, "seed": 9})
    assert created.status_code == 201, created.text
    confirmation = created.json()
    assert confirmation["external"] and confirmation["runs"] == 4
    runs = api.get(f"{API}/designs/{confirmation['id']}/runs").json()["items"]
    assert all(r["coded"] == pytest.approx(POINT) for r in runs)
    assert len({r["seed"] for r in runs}) == 4
    assert len({r["seed"] for r in runs} & {r["seed"] for r in fit_runs}) == 0
    # the actual values are the analysed design's at the point; H held where it was held
    a = next(f for f in STUDY["factors"] if f["name"] == "A")
    assert runs[0]["actual"]["A"] == pytest.approx(
        (a["low"] + a["high"]) / 2 + POINT["A"] * (a["high"] - a["low"]) / 2)
    assert runs[0]["actual"]["H"] == fit_runs[0]["actual"]["H"]
    waiting = api.get(f"{API}/designs/{confirmation['id']}/confirmation")
    assert waiting.status_code == 409 and "no confirmation run has a result" in waiting.text


def test_the_confirmation_table_is_design_experts_for_the_mean_of_n_runs(api, fitted):
    _, _, fit_runs, analysis = fitted
    confirmation = api.post(f"{API}/analyses/{analysis['id']}/confirmations",
                            json={"coded": POINT, "runs": 3, "seed": 10}).json()
    runs = api.get(f"{API}/designs/{confirmation['id']}/runs").json()["items"]
    rng = np.random.default_rng(4)
    values = [noisy_plane(POINT, rng) for _ in runs]
    for run, value in zip(runs, values, strict=True):
        assert api.post(f"{API}/runs/{run['id']}/result",
                        json={"responses": {"Fb_N": value}}).status_code == 200
    table = api.get(f"{API}/designs/{confirmation['id']}/confirmation").json()
    frame = pd.DataFrame([{**r["coded"], "Fb_N": r["responses"]["Fb_N"]} for r in fit_runs])
    ols = smf.ols(FORMULA, frame).fit()
    prediction = ols.get_prediction(pd.DataFrame([POINT]))
    half = stats.t.ppf(0.975, ols.df_resid) * np.sqrt(
        float(prediction.se_mean[0]) ** 2 + ols.scale / 3)
    yhat = float(prediction.predicted_mean[0])
    assert table["predicted_mean"] == pytest.approx(
        polynomial(analysis["coefficients"]["coded"], POINT), rel=1e-9)
    assert table["predicted_mean"] == pytest.approx(yhat, rel=1e-9)
    assert (table["pi_low"], table["pi_high"]) == (pytest.approx(yhat - half, rel=1e-9),
                                                   pytest.approx(yhat + half, rel=1e-9))
    assert table["n"] == 3 and table["data_mean"] == pytest.approx(np.mean(values))
    assert table["confirmed"] is bool(yhat - half <= np.mean(values) <= yhat + half)


@pytest.mark.parametrize(("coded", "field"), [
    ({"A": 0.1, "B": 0.0}, "coded.C"),
    ({**POINT, "D": 0.0}, "coded.D"),
    ({**POINT, "A": 2.5}, "coded.A"),
])
def test_a_bad_point_is_refused_naming_the_factor_and_nothing_is_created(api, fitted, coded,
                                                                        field):
    study, _, _, analysis = fitted
    before = len(api.get(f"{API}/studies/{study['id']}/designs").json()["items"])
    refused = api.post(f"{API}/analyses/{analysis['id']}/confirmations",
                       json={"coded": coded, "runs": 2})
    assert refused.status_code == 422, refused.text
    assert field in {e["field"] for e in refused.json()["errors"]}
    assert len(api.get(f"{API}/studies/{study['id']}/designs").json()["items"]) == before


def test_an_optimisations_solution_is_confirmed_of_its_goal(api, fitted):
    _, design, _, _ = fitted
    optimisation = api.post(f"{API}/designs/{design['id']}/optimisation", json={
        "goals": [{"response": "Fb_N", "goal": "target", "target": 610.0}],
        "model": "quadratic"})
    assert optimisation.status_code == 200, optimisation.text
    best = optimisation.json()["solutions"][0]
    created = api.post(f"{API}/analyses/{optimisation.json()['id']}/confirmations",
                       json={"solution": 1, "runs": 2})
    assert created.status_code == 201, created.text
    runs = api.get(f"{API}/designs/{created.json()['id']}/runs").json()["items"]
    assert all(r["coded"] == pytest.approx(best["coded"]) for r in runs)
    for run in runs:
        api.post(f"{API}/runs/{run['id']}/result", json={"responses": {"Fb_N": 610.0}})
    table = api.get(f"{API}/designs/{created.json()['id']}/confirmation").json()
    assert table["predicted_mean"] == pytest.approx(best["predicted"]["Fb_N"], rel=1e-9)
    assert table["response"] == "Fb_N" and table["n"] == 2


@pytest.mark.parametrize(("body", "field"), [
    ({"solution": 1}, "solution"),
    ({"coded": POINT, "solution": 1}, "coded"),
    ({}, "coded"),
    ({"coded": POINT, "response": "d_m"}, "response"),
])
def test_a_confirmation_asks_for_one_point_of_its_own_fit(api, fitted, body, field):
    _, design, _, analysis = fitted
    refused = api.post(f"{API}/analyses/{analysis['id']}/confirmations", json=body)
    assert refused.status_code == 422, refused.text
    assert any(e["field"].startswith(field) or f"{field}:" in e["message"]
               for e in refused.json()["errors"]), refused.json()
    assert api.get(f"{API}/designs/{design['id']}/confirmation").status_code == 404


def test_the_web_app_runs_confirmation_runs_from_an_optimisations_page(api, fitted):
    """From the optimisation's page, "Run confirmation runs here" makes the design; its
    page shows the confirmation table once the runs have results."""
    _, design, _, _ = fitted
    optimisation = api.post(f"{API}/designs/{design['id']}/optimisation", json={
        "goals": [{"response": "Fb_N", "goal": "target", "target": 605.0}]}).json()
    page = api.get(f"/analyses/{optimisation['id']}").text
    assert 'action="/analyses/{}/confirm"'.format(optimisation["id"]) in page
    refused = api.post(f"/analyses/{optimisation['id']}/confirm",
                       data={"solution": "1", "runs": "0"}, follow_redirects=False)
    assert refused.status_code == 422 and 'id="runs-error"' in refused.text
    made = api.post(f"/analyses/{optimisation['id']}/confirm",
                    data={"solution": "1", "runs": "2"}, follow_redirects=False)
    assert made.status_code == 303, made.text
    new = made.headers["location"]
    waiting = api.get(new).text
    assert f'<a href="/analyses/{optimisation["id"]}">analysis {optimisation["id"]}</a>' \
        in waiting and "follows once a run has a result" in waiting
    runs = api.get(f"{API}{new}/runs").json()["items"]
    assert len(runs) == 2
    for run in runs:
        api.post(f"{API}/runs/{run['id']}/result", json={"responses": {"Fb_N": 605.0}})
    table = api.get(f"{API}{new}/confirmation").json()
    shown = api.get(new).text
    assert 'id="confirmation-table"' in shown
    assert f"<td>{'yes' if table['confirmed'] else 'no'}</td>" in shown
