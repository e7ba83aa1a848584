"""Random blocks (specimen packings): between-block variance and new-specimen intervals.

Every design point is run once on each of b packings (a balanced randomized
complete block design).  References: direct numpy computations, statsmodels
MixedLM (REML), a seeded coverage simulation, and the published REML fit of
nlme's ergoStool RCBD (Pinheiro & Bates 2000, §1.2; tests/doe/data/SOURCES.md).
"""

import dataclasses
import itertools
import warnings

import numpy as np
import pandas as pd
import pytest
import statsmodels.formula.api as smf
from scipy import stats

from doe.analysis import analyze_table, optimize_table
from doe.designs import box_behnken_blocks
from doe.errors import DoeError
from doe.regression import fit_model
from doe.surface import BlockVariance
from tests.conftest import REFERENCE_DATA, assert_printed

GRID = np.array([(a, b) for a in (-1.0, 0.0, 1.0) for b in (-1.0, 0.0, 1.0)])
NEW_SPECIMEN = "new specimen (between-packing variance included)"


def truth(a, b):
    return 10 + 2 * a - b - 1.5 * a**2 + 0.5 * a * b


def campaign(n_packings: int, sigma_b: float, seed: int, sigma_e: float = 1.0) -> pd.DataFrame:
    """The 3² grid run once on each packing, with a random shift per packing."""
    rng = np.random.default_rng(seed)
    shifts = rng.normal(0.0, sigma_b, n_packings)
    table = pd.DataFrame([(a, b, f"P{j}") for j in range(n_packings) for a, b in GRID],
                         columns=["A", "B", "packing"])
    packing = np.repeat(np.arange(n_packings), len(GRID))
    table["y"] = (truth(table["A"], table["B"]) + shifts[packing]
                  + rng.normal(0.0, sigma_e, len(table)))
    return table


def quadratic_columns(a, b) -> np.ndarray:
    """1, A, B, A·B, A², B² (the order of the surface's coefficients)."""
    return np.column_stack([np.ones_like(a), a, b, a * b, a**2, b**2])


def numpy_mean_squares(table: pd.DataFrame, k: int) -> tuple[float, float, int]:
    """MS_blocks, MS_E and df_E of y ~ packing + quadratic, by hand."""
    y = table["y"].to_numpy()
    n_packings = len(y) // k
    means = y.reshape(n_packings, k).mean(axis=1)
    ms_blocks = k * np.sum((means - y.mean()) ** 2) / (n_packings - 1)
    packing = np.repeat(np.arange(n_packings), k)
    x = np.column_stack([quadratic_columns(table["A"].to_numpy(), table["B"].to_numpy()),
                         (packing[:, None] == np.arange(1, n_packings)).astype(float)])
    residual = y - x @ np.linalg.lstsq(x, y, rcond=None)[0]
    df_error = len(y) - x.shape[1]
    return ms_blocks, float(residual @ residual / df_error), df_error


def test_between_block_variance_matches_a_direct_numpy_computation():
    table = campaign(5, 2.0, seed=1)
    fit = fit_model(table, ["A", "B"], "y", "quadratic", blocks="packing")
    between = fit.surface.between_blocks
    ms_blocks, ms_error, df_error = numpy_mean_squares(table, len(GRID))
    assert (between.n_blocks, between.runs_per_block, between.df_blocks) == (5, 9, 4)
    assert between.df_error == df_error == 45 - 5 - 5
    assert between.ms_blocks == pytest.approx(ms_blocks, rel=1e-12)
    assert between.ms_error == pytest.approx(ms_error, rel=1e-12)
    sigma_b2 = (ms_blocks - ms_error) / 9
    assert between.variance == pytest.approx(sigma_b2, rel=1e-12)
    satterthwaite = (ms_blocks - ms_error) ** 2 / (ms_blocks**2 / 4 + ms_error**2 / df_error)
    assert between.df == pytest.approx(satterthwaite, rel=1e-12)
    out = analyze_table(table, "y", ["A", "B"], blocks="packing", units="coded")
    assert out["between_block_variance"] == pytest.approx(
        {"variance": sigma_b2, "df": satterthwaite, "ms_blocks": ms_blocks, "df_blocks": 4,
         "ms_error": ms_error, "df_error": df_error, "n_blocks": 5, "runs_per_block": 9,
         "note": None})


def test_reml_mixed_model_gives_the_anova_estimates_on_balanced_data():
    table = campaign(6, 1.5, seed=3)
    fit = fit_model(table, ["A", "B"], "y", "quadratic", blocks="packing")
    between = fit.surface.between_blocks
    assert between.variance > 0
    columns = table.assign(AB=table.A * table.B, A2=table.A**2, B2=table.B**2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        reml = smf.mixedlm("y ~ A + B + AB + A2 + B2", columns,
                           groups="packing").fit(reml=True, method=["powell"])
    assert reml.converged
    assert float(reml.cov_re.iloc[0, 0]) == pytest.approx(between.variance, rel=1e-4)
    assert float(reml.scale) == pytest.approx(between.ms_error, rel=1e-4)
    assert reml.fe_params.to_numpy() == pytest.approx(fit.surface.coefficients, rel=1e-4)


def test_new_specimen_interval_widens_the_new_run_interval_by_the_block_term_exactly():
    table = campaign(4, 2.0, seed=5)
    surface = fit_model(table, ["A", "B"], "y", "quadratic", blocks="packing").surface
    between = surface.between_blocks
    points = np.array([[0.0, 0.0], [0.3, -0.7], [1.0, 1.0], [-1.0, 0.5]])
    v_new, df_new = surface.prediction_variance(points, new_block=True)
    v_run, df_run = surface.prediction_variance(points, new_block=False)
    h = surface.variance_factor(points)
    assert v_run == pytest.approx(between.ms_error * (1 + h), rel=1e-12)
    assert v_new - v_run == pytest.approx(np.full(4, between.variance * (1 + 1 / 4)), rel=1e-10)
    c = (1 + 1 / 4) / 9
    error_part, block_part = (1 + h - c) * between.ms_error, c * between.ms_blocks
    assert df_new == pytest.approx(
        (error_part + block_part) ** 2 / (error_part**2 / between.df_error
                                          + block_part**2 / between.df_blocks), rel=1e-12)
    assert df_run.tolist() == [between.df_error] * 4
    new = surface.prediction_interval(points, 0.05, new_block=True)
    run = surface.prediction_interval(points, 0.05, new_block=False)
    assert np.all(new[:, 0] < run[:, 0]) and np.all(new[:, 1] > run[:, 1])
    half_new = (new[:, 1] - new[:, 0]) / 2 / stats.t.ppf(0.975, df_new)
    half_run = (run[:, 1] - run[:, 0]) / 2 / stats.t.ppf(0.975, df_run)
    assert half_new**2 - half_run**2 == pytest.approx(
        np.full(4, between.variance * (1 + 1 / 4)), rel=1e-9)
    assert surface.prediction_interval(points) == pytest.approx(new, rel=1e-14)


def test_a_block_variance_truncated_at_zero_gives_the_new_run_interval():
    table = campaign(4, 0.0, seed=7)
    block_means = table.groupby("packing")["y"].transform("mean")
    table["y"] = table["y"] - block_means + table["y"].mean()  # equal packing means
    surface = fit_model(table, ["A", "B"], "y", "quadratic", blocks="packing").surface
    assert surface.between_blocks.ms_blocks < surface.between_blocks.ms_error
    assert surface.between_blocks.variance == 0.0 and surface.between_blocks.df is None
    points = np.array([[0.2, 0.4], [-1.0, 1.0]])
    assert surface.prediction_interval(points) == pytest.approx(
        surface.prediction_interval(points, new_block=False), rel=1e-14)


def test_new_specimen_intervals_cover_new_specimens_at_the_nominal_rate():
    """2000 seeded campaigns (6 packings, σ_b = 1.5 σ_e); one new specimen each.

    The fits are vectorised with numpy (all draws at once); the first draws are
    checked against fit_model, then each draw's surface is that fit with its own
    coefficients and mean squares.
    """
    n_packings, sigma_b, draws = 6, 1.5, 2000
    rng = np.random.default_rng(20240601)
    a, b = np.tile(GRID[:, 0], n_packings), np.tile(GRID[:, 1], n_packings)
    packing = np.repeat(np.arange(n_packings), len(GRID))
    y = (truth(a, b)[:, None] + rng.normal(0, sigma_b, (n_packings, draws))[packing]
         + rng.normal(0, 1, (len(a), draws)))
    x = quadratic_columns(a, b)
    x_blocks = np.column_stack([x, (packing[:, None] == np.arange(1, n_packings)).astype(float)])
    coefficients = np.linalg.lstsq(x, y, rcond=None)[0]
    residual = y - x_blocks @ np.linalg.lstsq(x_blocks, y, rcond=None)[0]
    df_error = len(a) - x_blocks.shape[1]
    ms_error = np.sum(residual**2, axis=0) / df_error
    means = y.reshape(n_packings, len(GRID), draws).mean(axis=1)
    ms_blocks = len(GRID) * np.sum((means - means.mean(axis=0)) ** 2, axis=0) / (n_packings - 1)
    table = pd.DataFrame({"A": a, "B": b, "packing": packing.astype(str)})
    template = None
    for i in range(3):
        surface = fit_model(table.assign(y=y[:, i]), ["A", "B"], "y", "quadratic",
                            blocks="packing").surface
        assert surface.coefficients == pytest.approx(coefficients[:, i], rel=1e-10)
        assert surface.between_blocks.ms_blocks == pytest.approx(ms_blocks[i], rel=1e-10)
        assert surface.residual_ms == pytest.approx(ms_error[i], rel=1e-10)
        template = surface
    new_points = rng.uniform(-1, 1, (draws, 2))
    y_new = (truth(new_points[:, 0], new_points[:, 1]) + rng.normal(0, sigma_b, draws)
             + rng.normal(0, 1, draws))
    covered = {True: 0, False: 0}
    for i in range(draws):
        surface = dataclasses.replace(
            template, coefficients=coefficients[:, i], residual_ms=float(ms_error[i]),
            between_blocks=BlockVariance(n_packings, len(GRID), float(ms_blocks[i]),
                                         float(ms_error[i]), df_error))
        for new_block in covered:
            low, high = surface.prediction_interval(new_points[i], 0.05, new_block)[0]
            covered[new_block] += bool(low <= y_new[i] <= high)
    assert 0.93 <= covered[True] / draws <= 0.97
    assert covered[False] / draws < 0.8


def test_lack_of_fit_is_tested_against_the_point_by_packing_interaction():
    table = campaign(4, 1.0, seed=11)
    out = analyze_table(table, "y", ["A", "B"], model="2fi", blocks="packing", units="coded")
    rows = {r["source"]: r for r in out["anova"]}
    y = table["y"].to_numpy().reshape(4, 9).T  # y[point, packing]
    point_means, packing_means = y.mean(axis=1), y.mean(axis=0)
    interaction = y - point_means[:, None] - packing_means[None, :] + y.mean()
    ss_pe, df_pe = float(np.sum(interaction**2)), (9 - 1) * (4 - 1)
    m = quadratic_columns(GRID[:, 0], GRID[:, 1])[:, :4]  # 1, A, B, A·B
    fitted = m @ np.linalg.lstsq(m, point_means, rcond=None)[0]
    ss_lof, df_lof = 4 * float(np.sum((point_means - fitted) ** 2)), 9 - 4
    assert rows["Pure Error"]["df"] == df_pe and rows["Lack of Fit"]["df"] == df_lof
    assert rows["Pure Error"]["sum_sq"] == pytest.approx(ss_pe, rel=1e-10)
    assert rows["Lack of Fit"]["sum_sq"] == pytest.approx(ss_lof, rel=1e-10)
    f_lof = (ss_lof / df_lof) / (ss_pe / df_pe)
    assert rows["Lack of Fit"]["f_value"] == pytest.approx(f_lof, rel=1e-10)
    assert rows["Lack of Fit"]["p_value"] == pytest.approx(stats.f.sf(f_lof, df_lof, df_pe),
                                                           rel=1e-8)


def test_optimize_table_gives_the_new_specimen_interval_with_blocks():
    table = campaign(5, 2.0, seed=13)
    out = optimize_table(table, "y", ["A", "B"], "maximize", blocks="packing", units="coded",
                         n_starts=4)
    assert out["prediction_interval_for"] == NEW_SPECIMEN
    surface = fit_model(table, ["A", "B"], "y", "quadratic", blocks="packing").surface
    best = out["solutions"][0]
    point = [best["coded"]["A"], best["coded"]["B"]]
    assert best["prediction_interval"] == pytest.approx(
        surface.prediction_interval(point, new_block=True)[0].tolist(), rel=1e-12)
    plain = optimize_table(table.drop(columns="packing"), "y", ["A", "B"], "maximize",
                           units="coded", n_starts=4)
    assert plain["prediction_interval_for"] == "new run"


def test_non_orthogonal_blocks_fall_back_to_the_new_run_interval_and_say_why():
    axial = 1.0  # √2 would make this central composite design orthogonally blocked
    first = [(-1, -1), (1, -1), (-1, 1), (1, 1), (0, 0), (0, 0)]
    second = [(-axial, 0), (axial, 0), (0, -axial), (0, axial), (0, 0), (0, 0)]
    table = pd.DataFrame([(*p, "B1") for p in first] + [(*p, "B2") for p in second],
                         columns=["A", "B", "block"])
    rng = np.random.default_rng(17)
    table["y"] = truth(table.A, table.B) + 3.0 * (table.block == "B2") + rng.normal(0, 0.5, 12)
    fit = fit_model(table, ["A", "B"], "y", "quadratic", blocks="block")
    assert fit.surface.between_blocks is None
    assert "'B1' and 'B2' are not orthogonal to the model" in fit.between_blocks_note
    with pytest.raises(DoeError, match="no between-block variance"):
        fit.surface.prediction_interval([0.0, 0.0], new_block=True)
    assert fit.surface.prediction_interval([0.2, 0.1]) == pytest.approx(
        fit.surface.prediction_interval([0.2, 0.1], new_block=False), rel=1e-14)
    out = analyze_table(table, "y", ["A", "B"], blocks="block", units="coded")
    assert out["between_block_variance"]["variance"] is None
    assert out["between_block_variance"]["note"] == fit.between_blocks_note
    best = optimize_table(table, "y", ["A", "B"], "maximize", blocks="block", units="coded",
                          n_starts=4)
    assert best["prediction_interval_for"] == "new run"
    assert fit.between_blocks_note in best["notes"]


def test_without_blocks_the_interval_is_the_new_run_one():
    table = campaign(3, 0.0, seed=19).drop(columns="packing")
    surface = fit_model(table, ["A", "B"], "y", "quadratic").surface
    assert surface.between_blocks is None
    point = [0.4, -0.2]
    half = stats.t.ppf(0.975, surface.df_resid) * np.sqrt(
        surface.residual_ms * (1 + surface.variance_factor(point)[0]))
    assert surface.prediction_interval(point)[0] == pytest.approx(
        surface.predict(point)[0] + np.array([-half, half]), rel=1e-14)
    with pytest.raises(DoeError, match="no between-block variance"):
        surface.prediction_interval(point, new_block=True)
    assert "between_block_variance" not in analyze_table(table, "y", ["A", "B"], units="coded")


TYPES = {"T1": (-1.0, -1.0), "T2": (1.0, -1.0), "T3": (-1.0, 1.0), "T4": (1.0, 1.0)}


def test_ergostool_rcbd_reproduces_the_published_reml_variance_components():
    table = pd.read_csv(REFERENCE_DATA / "ergostool_data.csv")
    published = pd.read_csv(REFERENCE_DATA / "ergostool_published.csv", dtype=str)
    value = {(r["term"], r["quantity"]): r["value"] for r in published.to_dict("records")}
    table[["A", "B"]] = [TYPES[t] for t in table["Type"]]
    fit = fit_model(table, ["A", "B"], "effort", "2fi", blocks="Subject")
    between = fit.surface.between_blocks
    assert (between.n_blocks, between.runs_per_block, between.df_error) == (9, 4, 24)
    assert_printed(np.sqrt(between.variance), value[("Subject (Intercept)", "std_dev")])
    assert_printed(np.sqrt(between.ms_error), value[("Residual", "std_dev")])
    model = fit.anova.set_index("source").loc["Model"]
    assert_printed(model["f_value"], value[("Type", "F_value")])
    assert_printed(fit.results.df_resid, value[("Type", "denDF")])
    # Var(y_new − ŷ) = Var(ŷ) + σ²_e + σ²_b: at the centre Var(ŷ) is the grand mean's.
    variance, _ = fit.surface.prediction_variance([0.0, 0.0], new_block=True)
    assert_printed(np.sqrt(variance[0] - between.ms_error - between.variance),
                   value[("(Intercept) (Helmert contrasts)", "std_error")])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_an_orthogonally_blocked_box_behnken_design_matches_mixedlm_reml(seed):
    """Four factors in three orthogonal blocks of 9 runs, one packing per block (no point
    on two packings): the ANOVA estimate of σ²_b equals the REML one, as it does for a
    balanced RCBD, and the surface's intervals cover a new packing."""
    design = box_behnken_blocks(4, 3).coded.reset_index(drop=True)
    rng = np.random.default_rng(seed)
    shifts = rng.normal(0.0, 3.0, 3)
    table = design.assign(packing=design["block"].astype(str))
    table["y"] = (50 + 4 * table.A - 3 * table.B + 2 * table.C * table.D - 2 * table.A**2
                  + shifts[table["block"] - 1] + rng.normal(0.0, 1.0, len(table)))
    fit = fit_model(table, list("ABCD"), "y", "quadratic", blocks="packing")
    between = fit.surface.between_blocks
    assert fit.between_blocks_note is None
    assert (between.n_blocks, between.runs_per_block, between.df_error) == (3, 9, 10)
    terms = " + ".join([*"ABCD", *(f"{a}:{b}" for a, b in itertools.combinations("ABCD", 2)),
                        *(f"I({f}**2)" for f in "ABCD")])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        reml = smf.mixedlm(f"y ~ {terms}", table, groups=table["packing"]).fit(reml=True)
    assert between.variance == pytest.approx(float(reml.cov_re.iloc[0, 0]), rel=1e-4)
    assert between.ms_error == pytest.approx(reml.scale, rel=1e-4)
    assert fit.surface.prediction_interval([0, 0, 0, 0]).ravel().tolist() == pytest.approx(
        fit.surface.prediction_interval([0, 0, 0, 0], new_block=True).ravel().tolist())
