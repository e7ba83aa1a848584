"""Design-Expert's confirmation interval for the mean of n new runs, against the same
interval computed from statsmodels' own OLS prediction (its standard error of the mean
and residual variance): ŷ ± t(df_E)·√(se_mean² + MS_E/n)."""

import numpy as np
import pandas as pd
import pytest
import statsmodels.formula.api as smf
from scipy import stats

from doe.analysis import fitted_surface
from doe.confirmation import confirmation_table
from doe.designs import box_behnken
from doe.errors import DataError

POINT = {"A": 0.4, "B": -0.7, "C": 0.2}


@pytest.fixture(scope="module")
def table() -> pd.DataFrame:
    """A three-factor Box–Behnken design with a quadratic response and seeded noise."""
    design = box_behnken(["A", "B", "C"], center_points=3).matrix()
    frame = pd.DataFrame(design, columns=["A", "B", "C"])
    noise = np.random.default_rng(11).normal(0.0, 4.0, len(frame))
    frame["y"] = (600 + 40 * frame.A - 25 * frame.B + 8 * frame.C + 6 * frame.A * frame.B
                  - 12 * frame.A**2 + noise)
    return frame


def statsmodels_interval(table: pd.DataFrame, n: int) -> tuple[float, float, float]:
    formula = "y ~ A + B + C + A:B + A:C + B:C + I(A**2) + I(B**2) + I(C**2)"
    fit = smf.ols(formula, table).fit()
    prediction = fit.get_prediction(pd.DataFrame([POINT]))
    yhat, se_mean = float(prediction.predicted_mean[0]), float(prediction.se_mean[0])
    half = stats.t.ppf(0.975, fit.df_resid) * np.sqrt(se_mean**2 + fit.scale / n)
    return yhat, yhat - half, yhat + half


@pytest.mark.parametrize("n", [1, 3, 8])
def test_the_interval_for_the_mean_of_n_runs_matches_statsmodels(table, n):
    surface = fitted_surface(table, "y", ["A", "B", "C"], "box-behnken", "quadratic",
                             units="coded")
    values = [600.0] * n
    out = confirmation_table(surface, POINT, values)
    yhat, low, high = statsmodels_interval(table, n)
    assert out["predicted_mean"] == pytest.approx(yhat, rel=1e-10)
    assert (out["pi_low"], out["pi_high"]) == (pytest.approx(low, rel=1e-10),
                                               pytest.approx(high, rel=1e-10))
    assert out["n"] == n and out["df"] == 5.0  # 15 runs, 10 coefficients
    if n == 1:  # one run: statsmodels' interval for a new observation
        frame = smf.ols("y ~ A + B + C + A:B + A:C + B:C + I(A**2) + I(B**2) + I(C**2)",
                        table).fit().get_prediction(pd.DataFrame([POINT])).summary_frame()
        assert out["pi_low"] == pytest.approx(float(frame["obs_ci_lower"][0]), rel=1e-10)


def test_a_mean_inside_the_interval_confirms_and_one_outside_does_not(table):
    surface = fitted_surface(table, "y", ["A", "B", "C"], "box-behnken", "quadratic",
                             units="coded")
    _, low, high = statsmodels_interval(table, 4)
    middle = (low + high) / 2
    inside = confirmation_table(surface, POINT, [middle - 1, middle + 1, middle, middle])
    assert inside["confirmed"] and inside["data_mean"] == pytest.approx(middle)
    outside = confirmation_table(surface, POINT, [high + 1.0] * 4)
    assert not outside["confirmed"] and outside["data_sd"] == 0.0


def test_a_point_without_every_factor_or_runs_without_results_is_refused(table):
    surface = fitted_surface(table, "y", ["A", "B", "C"], "box-behnken", "quadratic",
                             units="coded")
    with pytest.raises(DataError, match=r"coded\.C"):
        confirmation_table(surface, {"A": 0.0, "B": 0.0}, [600.0])
    with pytest.raises(DataError, match="no confirmation run"):
        confirmation_table(surface, POINT, [])
