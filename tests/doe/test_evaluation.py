"""Design evaluation against statsmodels and an independent Monte Carlo: degrees of
freedom, VIF, leverage, power and the FDS curve."""

import numpy as np
import pandas as pd
import pytest
import statsmodels.api as sm
from statsmodels.stats.outliers_influence import variance_inflation_factor
from statsmodels.stats.power import FTestPowerF2

from doe.designs import box_behnken, plackett_burman
from doe.errors import DoeError
from doe.evaluation import design_matrix, evaluate_design, fds_curve, term_power

FACTORS = ["A", "B", "C"]


@pytest.fixture(scope="module")
def bbd():
    return box_behnken(FACTORS, center_points=3).coded


def test_a_box_behnken_s_degrees_of_freedom_as_montgomery_tabulates_them(bbd):
    """15 runs, 10 coefficients of the quadratic: 9 model, 5 residual, of which 2 pure
    error (3 centre points) and 3 lack of fit; on 2 packings every point is replicated."""
    one = evaluate_design(bbd, FACTORS, "quadratic", fds_points=1000)["degrees_of_freedom"]
    assert one == {"model": 9, "residual": 5, "pure_error": 2, "lack_of_fit": 3, "runs": 15}
    two = evaluate_design(bbd, FACTORS, "quadratic", packings=2,
                          fds_points=1000)["degrees_of_freedom"]
    assert two == {"model": 9, "residual": 20, "pure_error": 17, "lack_of_fit": 3,
                   "runs": 30}


def test_vif_and_leverage_match_statsmodels(bbd):
    out = evaluate_design(bbd, FACTORS, "quadratic", fds_points=1000)
    x = design_matrix(bbd, FACTORS, "quadratic")
    expected = {name: variance_inflation_factor(x.to_numpy(), j)
                for j, name in enumerate(x.columns) if name != "Intercept"}
    assert out["vif"] == pytest.approx(expected, rel=1e-9)
    assert out["vif"]["A"] == pytest.approx(1.0) and out["vif"]["A^2"] > 1.0
    fit = sm.OLS(np.random.default_rng(1).normal(size=len(x)), x).fit()
    assert out["leverage"] == pytest.approx(fit.get_influence().hat_matrix_diag, rel=1e-9)
    assert sum(out["leverage"]) == pytest.approx(x.shape[1])


def test_a_terms_power_is_statsmodels_f_test_power():
    """A main effect of a Plackett–Burman 12-run, 8 factors, first order: 9 coefficients,
    3 residual degrees of freedom; an effect of 2σ."""
    design = plackett_burman(list("ABCDEFGH")).coded
    x = design_matrix(design, list("ABCDEFGH"), "linear")
    power = term_power(x, effect=2.0, sigma=1.0)["A"]
    noncentrality = (2.0 / 2) ** 2 / (1.0 / 12)  # c_jj = 1/12 for a ±1 column of 12 runs
    df = 12 - 9
    expected = FTestPowerF2().power(effect_size=noncentrality / (1 + df + 1), df_num=1,
                                    df_denom=df, alpha=0.05)
    assert power == pytest.approx(expected, rel=1e-9)
    assert power == pytest.approx(term_power(x, 2.0, 1.0)["H"])  # an orthogonal design
    doubled = term_power(design_matrix(design, list("ABCDEFGH"), "linear", packings=2),
                         2.0, 1.0)["A"]
    assert doubled > power  # two packings a point


def test_the_fds_curve_matches_an_independent_monte_carlo(bbd):
    """The curve against statsmodels' standard error of the mean prediction at other
    random points, divided by the fit's own σ̂."""
    x = design_matrix(bbd, FACTORS, "quadratic")
    curve = fds_curve(x, FACTORS, "quadratic", points=20_000, seed=3)
    fit = sm.OLS(np.random.default_rng(2).normal(size=len(x)), x).fit()
    rng = np.random.default_rng(99)
    points = pd.DataFrame(rng.uniform(-1, 1, size=(20_000, 3)), columns=FACTORS)
    exog = design_matrix(points, FACTORS, "quadratic")
    se = fit.get_prediction(exog).se_mean / np.sqrt(fit.scale)
    inner = slice(5, 96)  # the extremes of two samples differ more than their quantiles
    reference = np.quantile(se, curve["fraction"][inner])
    assert curve["relative_se"][inner] == pytest.approx(reference, rel=0.02)
    assert curve["relative_se"] == sorted(curve["relative_se"])


def test_packings_shrink_the_prediction_s_error_by_their_square_root(bbd):
    one = evaluate_design(bbd, FACTORS, "quadratic", sigma=30.0, mean=600.0,
                          fds_points=20_000)
    four = evaluate_design(bbd, FACTORS, "quadratic", packings=4, sigma=30.0, mean=600.0,
                           fds_points=20_000)
    assert four["precision"]["se"] == pytest.approx(one["precision"]["se"] / 2, rel=1e-9)
    assert four["precision"]["half_width_percent"] == pytest.approx(
        100 * four["precision"]["half_width_95"] / 600.0)
    assert four["precision"]["half_width_95"] < one["precision"]["half_width_95"] / 2


def test_a_design_that_cannot_estimate_the_model_is_refused():
    design = plackett_burman(list("ABCDEFGH")).coded
    with pytest.raises(DoeError, match="cannot estimate every term"):
        evaluate_design(design, list("ABCDEFGH"), "2fi", fds_points=100)
