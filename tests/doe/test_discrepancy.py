"""The discrepancy statistics: residuals, Holm, the signature fit, ranking and calibration."""

import numpy as np
import pytest
import statsmodels.api as sm
from scipy import stats

from doe.discrepancy import (
    confirmation,
    detection_limit,
    fit_parameters,
    fit_signature,
    hold_out,
    holm,
    pooled_cv,
    pooled_packing_cv,
    rank_candidates,
    residual_table,
    separating_measurements,
    weighted_rms,
)
from doe.errors import DoeError


def test_the_pooled_cv_weights_each_point_by_its_degrees_of_freedom():
    replicates = {("a", "f"): [9.0, 10.0, 11.0], ("b", "f"): [18.0, 22.0],
                  ("c", "f"): [5.0], ("a", "g"): [1.0, 1.0]}
    cv = pooled_cv(replicates)
    expected = np.sqrt((2 * 0.1**2 + 1 * (np.std([18, 22], ddof=1) / 20) ** 2) / 3)
    assert cv["f"] == (pytest.approx(expected), 3)
    assert cv["g"] == (0.0, 1)


@pytest.mark.parametrize("seed", range(20))
def test_holm_decides_and_adjusts_as_statsmodels_does(seed):
    from statsmodels.stats.multitest import multipletests

    rng = np.random.default_rng(seed)
    p = rng.uniform(0, 0.3, size=rng.integers(1, 12))
    p[rng.random(p.size) < 0.3] = p[0]  # ties
    p[rng.random(p.size) < 0.1] = rng.choice([0.0, 1.0])
    for alpha in (0.01, 0.05, 0.2):
        reject, adjusted = holm(p, alpha)
        expected_reject, expected_adjusted, _, _ = multipletests(p, alpha=alpha, method="holm")
        assert np.array_equal(reject, expected_reject)
        assert np.array_equal(adjusted, expected_adjusted)


def test_residuals_have_t_tests_and_holm_adjusted_p_values():
    replicates = {("c1", "f"): [100.0, 104.0, 96.0, 102.0, 98.0],
                  ("c2", "f"): [110.0, 114.0, 106.0, 112.0, 108.0],
                  ("c3", "f"): [95.0, 99.0, 91.0, 97.0, 93.0]}
    predicted = {key: (100.0, 0.0, 0) for key in replicates}
    table = residual_table(replicates, predicted)
    cv, df = pooled_cv(replicates)["f"]
    row = table.set_index("condition").loc["c2"]
    assert row["residual"] == pytest.approx(0.10)
    assert row["log_residual"] == pytest.approx(np.log(1.10))
    assert row["residual_se"] == pytest.approx(cv / np.sqrt(5))
    assert row["df"] == df == 12
    assert row["p_value"] == pytest.approx(2 * stats.t.sf(abs(row["t"]), 12))
    # Holm by hand: sorted p times (m − rank + 1), running maximum, capped at 1
    p = table["p_value"].to_numpy()
    order = np.argsort(p)
    holm = np.minimum(1, np.maximum.accumulate(p[order] * (len(p) - np.arange(len(p)))))
    assert table["p_adjusted"].to_numpy()[order] == pytest.approx(holm)
    assert list(table["significant"]) == list(table["p_adjusted"] < 0.05)
    assert list(table["significant"]) == [False, True, True]


def test_a_model_error_enters_with_welch_degrees_of_freedom():
    replicates = {("c", "f"): [10.0, 11.0, 9.0]}
    table = residual_table(replicates, {("c", "f"): (10.0, 0.5, 3)})
    se_meas = 0.1 * 10 / np.sqrt(3)
    assert table["residual_se"][0] == pytest.approx(np.hypot(se_meas, 0.5) / 10)
    welch = (se_meas**2 + 0.25) ** 2 / (se_meas**4 / 2 + 0.5**4 / 3)
    assert table["df"][0] == pytest.approx(welch)


def test_the_packing_scatter_is_pooled_per_test_and_feature():
    """Two tension conditions on the same 4 packings pool their CV, but on the 3 degrees
    of freedom of 4 packings: they are not independent estimates (issue 34: tension and
    wet tension, bit-identical, got 9 from 4 packings); bending (1 packing) adds nothing."""
    spread = {("tension", "f"): (100.0, 10.0, 4), ("tension-fast", "f"): (200.0, 40.0, 4),
              ("bending", "f"): (50.0, 0.0, 1)}
    groups = {"tension": "tension", "tension-fast": "tension", "bending": "bending"}
    pooled = pooled_packing_cv(spread, groups)
    assert pooled[("tension", "f")] == (pytest.approx(np.sqrt((0.1**2 + 0.2**2) / 2)), 3)
    assert pooled[("bending", "f")] == (0.0, 0)
    identical = pooled_packing_cv({("tension", "f"): (100.0, 10.0, 4),
                                   ("tension-wet", "f"): (100.0, 10.0, 4)},
                                  {"tension": "tension", "tension-wet": "tension"})
    assert identical[("tension", "f")] == (pytest.approx(0.1), 3)


def test_a_point_measured_at_half_the_model_is_as_far_as_one_at_twice_it():
    """Issue 34: the measurement's error scaled with the measured mean but was divided by
    the prediction, so a point measured low got the smaller relative error."""
    replicates = {("low", "f"): [45.0, 50.0, 55.0], ("high", "f"): [180.0, 200.0, 220.0]}
    table = residual_table(replicates, {k: (100.0, 5.0, 3) for k in replicates})
    low, high = (table.set_index("condition").loc[c] for c in ("low", "high"))
    assert low["residual_se"] == pytest.approx(high["residual_se"])
    assert low["t"] == pytest.approx(-high["t"])
    assert (low["residual"], high["residual"]) == (pytest.approx(-0.5), pytest.approx(1.0))


def test_the_detection_limit_is_the_move_seen_with_80_percent_power():
    """The limit (t_{1−α/2m} + t_0.8)·se: a move of that size is found with probability
    about 0.8 by the two-sided t test at α/m, checked on the noncentral t distribution."""
    se, df, m, alpha = 0.05, 10.0, 4, 0.05
    limit = detection_limit(se, df, m, alpha)
    critical = stats.t.ppf(1 - alpha / (2 * m), df)
    power = stats.nct.sf(critical, df, limit / se) + stats.nct.cdf(-critical, df, limit / se)
    assert power == pytest.approx(0.8, abs=0.02)
    replicates = {(c, "f"): [95.0, 100.0, 105.0] for c in ("a", "b")}
    table = residual_table(replicates, {k: (100.0, 0.0, 0) for k in replicates}, alpha)
    expected = detection_limit(table["residual_se"], table["df"], 2, alpha)
    assert table["detectable"].to_numpy() == pytest.approx(np.expm1(expected))


def test_a_fit_that_halves_a_gap_the_error_cannot_hold_is_not_confirmed():
    rng = np.random.default_rng(2)
    se = np.full(12, 0.02)
    before = 0.10 + se * rng.standard_normal(12)
    halved = confirmation(before, before / 2, se, 1, df_error=20, alpha=0.05)
    assert halved.improvement_p < 0.05 and halved.consistency_p < 0.05
    assert not halved.confirmed
    explained = confirmation(before, se * rng.standard_normal(12), se, 1, 20, 0.05)
    assert explained.confirmed
    assert not confirmation(before, se * rng.standard_normal(12), se, 1, 20, 0.05,
                            at_bound=True).confirmed


def test_a_gap_that_grew_is_never_confirmed_even_with_no_point_significant():
    """Issue 34: ``confirms()`` took "no point significant" as enough, even where the gap
    grew."""
    se = np.full(6, 0.2)
    before = np.array([0.05, -0.04, 0.06, 0.02, -0.03, 0.04])
    grown = confirmation(before, 1.5 * before, se, 1, 20, 0.05)
    assert grown.improvement_p == 1.0 and not grown.confirmed


def test_the_improvement_test_does_not_loosen_with_the_noise():
    """The same residuals weighted with 3 times the error: the extra-sum-of-squares F is
    the same (issue 34: the share of the gap above the noise floor grew with the floor)."""
    rng = np.random.default_rng(5)
    before, after = 0.1 + 0.02 * rng.standard_normal(12), 0.05 * rng.standard_normal(12)
    quiet = confirmation(before, after, np.full(12, 0.02), 1, 20, 0.05)
    noisy = confirmation(before, after, np.full(12, 0.06), 1, 20, 0.05)
    assert noisy.improvement_f == pytest.approx(quiet.improvement_f)
    assert noisy.improvement_p == pytest.approx(quiet.improvement_p)


def test_a_feature_without_replicates_is_refused_naming_it():
    with pytest.raises(DoeError, match="feature f: needs replicates"):
        residual_table({("c", "f"): [1.0]}, {("c", "f"): (1.0, 0.0, 0)})


def test_the_unbounded_signature_fit_is_weighted_least_squares():
    rng = np.random.default_rng(4)
    s = rng.normal(size=(12, 2))
    se = rng.uniform(0.01, 0.03, 12)
    r = s @ [0.4, -0.2] + se * rng.normal(size=12)
    fit = fit_signature("x", r, se, s, [[-10, 10], [-10, 10]], df_error=30)
    reference = sm.WLS(r, s, weights=1 / se**2).fit()
    assert fit.beta == pytest.approx(reference.params, rel=1e-6)
    assert fit.rss == pytest.approx(reference.ssr, rel=1e-6)
    assert fit.rss_null == pytest.approx(np.sum((r / se) ** 2))
    gain = fit.rss_null - fit.rss
    assert fit.p_value == pytest.approx(stats.f.sf(gain / 2, 2, 30))
    assert fit.aic == pytest.approx(fit.rss + 4)


def test_a_signature_pointing_the_wrong_way_explains_nothing():
    r = np.array([0.1, 0.12, 0.09])
    fit = fit_signature("x", r, np.full(3, 0.01), -np.ones((3, 1)), [[0, 2]], df_error=10)
    assert fit.beta[0] == pytest.approx(0.0, abs=1e-12)
    assert fit.explained_fraction == pytest.approx(0.0, abs=1e-12)
    assert fit.p_value == pytest.approx(1.0)


def _null_data(rng, n_conditions=8, replicates=5, cv=0.03):
    truth = rng.uniform(100, 1000, size=(n_conditions, 4))
    data = {(f"c{i}", f"f{j}"): truth[i, j] * (1 + cv * rng.standard_normal(replicates))
            for i in range(n_conditions) for j in range(4)}
    predicted = {(f"c{i}", f"f{j}"): (truth[i, j], 0.0, 0)
                 for i in range(n_conditions) for j in range(4)}
    return data, predicted


@pytest.mark.slow
def test_under_the_null_the_tests_hold_their_level():
    rng = np.random.default_rng(11)
    candidates = {f"k{k}": (rng.normal(0, 0.1, size=(32, 1 + k % 2)), [[0, 2]] * (1 + k % 2),
                            None) for k in range(5)}
    trials, named, flagged = 400, 0, 0
    for _ in range(trials):
        data, predicted = _null_data(rng)
        table = residual_table(data, predicted)
        flagged += bool(table["significant"].any())
        ranking = rank_candidates(table["residual"], table["residual_se"], candidates,
                                  df_error=32)
        named += ranking.named is not None or bool(ranking.indistinguishable)
    # nominal 5 %; three binomial standard errors above it is ~8.3 %
    assert flagged / trials < 0.083
    assert named / trials < 0.083


def test_a_hidden_pattern_is_named_and_a_copy_of_it_is_indistinguishable():
    rng = np.random.default_rng(5)
    s_a = rng.normal(0, 0.1, size=(32, 1))
    s_b = rng.normal(0, 0.1, size=(32, 1))
    data, predicted = _null_data(rng)
    shifted = {k: v * (1 + 0.8 * s_a[i, 0]) for i, (k, v) in enumerate(data.items())}
    table = residual_table(shifted, predicted)
    candidates = {"a": (s_a, [[0, 2]], None), "b": (s_b, [[0, 2]], None)}
    ranking = rank_candidates(table["residual"], table["residual_se"], candidates, 32)
    assert ranking.named == "a"
    assert ranking.fits[0].beta[0] == pytest.approx(0.8, abs=0.1)
    # with no point disagreeing on its own, a joint pattern names nothing
    gated = rank_candidates(table["residual"], table["residual_se"], candidates, 32,
                            points_disagree=False)
    assert gated.named is None and gated.partial is None and not gated.indistinguishable
    assert gated.verdict.startswith("no point disagrees beyond its error")
    candidates["a_again"] = (1.5 * s_a, [[0, 2]], None)
    ranking = rank_candidates(table["residual"], table["residual_se"], candidates, 32)
    assert ranking.named is None
    assert set(ranking.indistinguishable) == {"a", "a_again"}


def test_separating_measurements_rank_points_by_the_candidates_difference():
    labels = [("x", "f"), ("y", "f"), ("z", "g")]
    table = separating_measurements(labels, {"a": np.array([0.1, 0.0, -0.2]),
                                             "b": np.array([0.1, 0.05, 0.2])},
                                    se=np.array([0.01, 0.01, 0.1]))
    assert list(table["condition"]) == ["y", "z", "x"]
    assert table["separation"][0] == pytest.approx(5.0)


def test_the_parameter_fit_recovers_a_quadratic_truth_with_an_interval():
    x = np.array([[-1.0], [-0.5], [0.0], [0.5], [1.0]])
    a = np.array([100.0, 200.0, 50.0])
    b = np.array([-20.0, 30.0, 5.0])
    c = np.array([4.0, -6.0, 1.0])

    def model(t):
        return a + b * t + c * t**2

    predictions = np.vstack([model(t) for t in x[:, 0]])
    truth = model(0.3)
    fit = fit_parameters(x, predictions, truth, np.full(3, 0.01), ["A"])
    assert fit.coded[0] == pytest.approx(0.3, abs=1e-6)
    assert fit.chi2 == pytest.approx(0.0, abs=1e-9)
    low, high = fit.interval()[0]
    assert low < 0.3 < high
    beyond = fit_parameters(x, predictions, model(1.4), np.full(3, 0.01), ["A"])
    assert beyond.at_bound == (True,)


def test_weighted_rms_weights_by_inverse_variance():
    assert weighted_rms([0.1, 0.0], [0.01, 0.01]) == pytest.approx(np.sqrt(0.005))
    assert weighted_rms([0.1, 0.0], [1.0, 0.01]) == pytest.approx(
        np.sqrt(0.01 / (1 + 1e4)))


def test_the_named_candidate_is_chosen_among_the_significant_ones():
    """The AIC-best candidate may miss significance (two parameters, Holm) while a
    one-parameter candidate is significant and adequate: that one is named."""
    r = np.array([np.sqrt(21.5), np.sqrt(5.5), 0.3])
    se = np.ones(3)
    candidates = {"A": (np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]]), [[-9, 9]] * 2, None),
                  "B": (np.array([[1.0], [0.0], [0.0]]), [[-9, 9]], None),
                  **{f"zero{k}": (np.zeros((3, 1)), [[0, 2]], None) for k in range(3)}}
    ranking = rank_candidates(r, se, candidates, df_error=4)
    table = ranking.table.set_index("name")
    assert table["aic"].idxmin() == "A"
    assert table.loc["A", "p_adjusted"] >= 0.05 > table.loc["B", "p_adjusted"]
    assert ranking.named == "B"


HOLD_OUT_DESIGN = np.array([[-1.0], [-0.5], [0.0], [0.5], [1.0]])


def hold_out_case(sensitivities, moves, se=0.03):
    """A one-parameter candidate that moves condition c's prediction by q(s_c·x), and data
    moved by q(m_c), with q(u) = 1 + u + u²/2 ≈ e^u (quadratic in x, so the surfaces are
    exact)."""
    def q(u):
        return 1.0 + u + 0.5 * u**2
    s = np.asarray(sensitivities, float)
    predictions = np.vstack([100.0 * q(s * t) for t in HOLD_OUT_DESIGN[:, 0]])
    return predictions, 100.0 * q(np.asarray(moves, float)), np.full(len(s), se)


def test_a_candidate_that_misses_one_condition_fails_the_hold_out_but_not_the_fit():
    """Six conditions moved alike; the candidate moves five of them and not the sixth. On
    all six it improves the fit and what it leaves passes as error (χ²/5 = 2.2 on 5 and 30
    degrees of freedom, p ≈ 0.08): the rule before the hold-out confirmed it. Calibrated on
    the other five it misses the sixth (p ≈ 0.002, inside Holm's 0.05/6)."""
    predictions, measured, se = hold_out_case([0.2] * 5 + [0.0], [0.1] * 6)
    names = [f"c{j}" for j in range(6)]
    fit = fit_parameters(HOLD_OUT_DESIGN, predictions, measured, se, ["A"])
    before = np.log(measured / predictions[2])
    check = confirmation(before, fit.residual, se, 1, 30, 0.05)
    assert check.improvement_p < 0.05 and check.consistency_p > 0.05 and check.confirmed
    held = hold_out(HOLD_OUT_DESIGN, predictions, measured, se, ["A"], names, 30, 0.05)
    assert held.tested == tuple(names) and held.untestable == ()
    assert held.rejected == (False,) * 5 + (True,)
    assert held.p_values[5] < 0.05 / 6 < min(held.p_values[:5])
    assert not held.passed


def test_a_candidate_that_explains_every_condition_passes_the_hold_out():
    rng = np.random.default_rng(11)
    sensitivities = np.array([0.2, 0.15, 0.3, 0.1, 0.25, 0.2])
    predictions, measured, se = hold_out_case(sensitivities, 0.5 * sensitivities)  # x = 0.5
    measured *= np.exp(0.01 * rng.standard_normal(6))
    held = hold_out(HOLD_OUT_DESIGN, predictions, measured, se, ["A"],
                    [f"c{j}" for j in range(6)], 30, 0.05)
    assert held.passed and len(held.tested) == 6 and min(held.p_values) > 0.05


def test_a_condition_whose_others_cannot_place_the_parameter_is_not_tested():
    """Only the first condition moves with the candidate: without it the others give the
    parameter no gradient, so the first cannot be predicted from them. With two conditions
    neither is tested: one condition alone is no calibration to cross-validate."""
    predictions, measured, se = hold_out_case([0.2, 0.0, 0.0], [0.1, 0.0, 0.0])
    held = hold_out(HOLD_OUT_DESIGN, predictions, measured, se, ["A"], ["a", "b", "c"],
                    30, 0.05)
    assert held.untestable == ("a",) and held.tested == ("b", "c") and held.passed
    predictions, measured, se = hold_out_case([0.2, 0.0], [0.1, 0.1])
    pair = hold_out(HOLD_OUT_DESIGN, predictions, measured, se, ["A"], ["a", "b"], 30, 0.05)
    assert pair.tested == () and pair.untestable == ("a", "b") and pair.passed
    # others that barely move with it (a 95 % spread wider than the range) place nothing
    predictions, measured, se = hold_out_case([0.2, 0.002, 0.002], [0.1, 0.0, 0.0])
    barely = hold_out(HOLD_OUT_DESIGN, predictions, measured, se, ["A"], ["a", "b", "c"],
                      30, 0.05)
    assert "a" in barely.untestable and "a" not in barely.tested


def test_a_hold_out_calibration_that_leaves_the_refinement_window_is_rejected():
    """In a window of [−0.2, 0.8] (a refinement round's, inside the range), three
    conditions alone want x = 0.9 and the fourth pulls the joint optimum into the window:
    calibrated without the fourth the parameter ends at the window's edge, so the fourth
    is rejected as outside rather than tested near the joint optimum."""
    predictions, measured, se = hold_out_case([0.2, 0.2, 0.2, 0.5], [0.18, 0.18, 0.18, 0.1])
    held = hold_out(HOLD_OUT_DESIGN, predictions, measured, se, ["A"], list("abcd"), 30,
                    0.05, lower=-0.2, upper=0.8)
    assert held.tested == tuple("abcd")
    assert held.outside[3] and held.rejected[3] and not held.passed
    inside = hold_out(HOLD_OUT_DESIGN, predictions, measured, se, ["A"], list("abcd"), 30,
                      0.05)  # the whole range: no window to leave
    assert not any(inside.outside)
