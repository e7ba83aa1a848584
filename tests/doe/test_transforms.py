"""The Box–Cox profile against scipy's Box–Cox likelihood and a response with a known
power."""

import numpy as np
import pytest
from scipy import stats

from doe.transforms import box_cox_profile, residual_ss


def test_the_mean_models_profile_is_scipys_box_cox_likelihood():
    """With the intercept alone, −n/2 ln SS_E(λ) of the scaled transform is scipy's Box–Cox
    log-likelihood plus a constant, so the best λ is scipy's maximum-likelihood λ."""
    y = np.random.default_rng(3).lognormal(1.0, 0.6, 40)
    exog = np.ones((len(y), 1))
    profile = box_cox_profile(exog, y)
    lambdas = np.array(profile["lambda"])
    ours = -len(y) / 2 * np.array(profile["ln_residual_ss"])
    theirs = np.array([stats.boxcox_llf(lam, y) for lam in lambdas])
    assert np.ptp(ours - theirs) < 1e-8
    assert profile["best_lambda"] == pytest.approx(stats.boxcox_normmax(y, method="mle"),
                                                   abs=1e-4)


def test_a_squared_linear_response_asks_for_the_square_root():
    """y = (2 + x₁ − 0.5x₂)² with 1 % noise: λ̂ ≈ 0.5, and λ = 1 falls outside the interval."""
    rng = np.random.default_rng(7)
    x = rng.uniform(-1, 1, (30, 2))
    exog = np.column_stack([np.ones(30), x])
    y = (2 + x[:, 0] - 0.5 * x[:, 1]) ** 2 * (1 + 0.01 * rng.standard_normal(30))
    profile = box_cox_profile(exog, y)
    assert profile["best_lambda"] == pytest.approx(0.5, abs=0.05)
    assert profile["ci_low"] < 0.5 < profile["ci_high"] < 1.0
    assert profile["advice"] == (
        f"transform the response: λ = 1 lies outside the 95 % interval of λ, "
        f"{profile['ci_low']:.3g} to {profile['ci_high']:.3g}, "
        f"best λ = {profile['best_lambda']:.3g}")


def test_the_interval_ends_lie_on_montgomerys_limit():
    """Each end of the interval is where ln SS_E(λ) = ln SS_E(λ̂) + ln(1 + t²(α/2, ν)/ν)."""
    rng = np.random.default_rng(11)
    x = rng.uniform(-1, 1, 20)
    exog = np.column_stack([np.ones(20), x])
    y = np.exp(1 + 0.3 * x + 0.05 * rng.standard_normal(20))
    profile = box_cox_profile(exog, y)
    nu = 20 - 2
    expected = np.log(residual_ss(exog, y, profile["best_lambda"])) + np.log(
        1 + stats.t.ppf(0.975, nu) ** 2 / nu)
    for end in (profile["ci_low"], profile["ci_high"]):
        assert np.log(residual_ss(exog, y, end)) == pytest.approx(expected, abs=1e-6)


def test_a_response_that_is_not_positive_has_no_transform():
    assert "≤ 0" in box_cox_profile(np.ones((4, 1)), np.array([1.0, 2.0, 0.0, 3.0]))["note"]
