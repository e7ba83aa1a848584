"""The analysis figures, checked by their data: a Box–Behnken fit of a known noise-free
quadratic (so the fitted surface is the known one), a Plackett–Burman screening, an
optimisation's ramps."""

import json

import numpy as np
import pytest
from scipy import stats

from doe.analysis import analyze_table, optimize_responses
from doe.coding import Factor
from doe.designs import box_behnken, plackett_burman
from service.reports.analysis_figures import analysis_figures

LEVELS = [Factor("A", 1e11, 3e11), Factor("B", 10.0, 20.0), Factor("C", 0.1, 0.5)]
LETTERS = {"A": "A", "B": "B", "C": "C"}
UNITS = {"A": "N/m^3", "B": "Pa", "C": "m"}


def known(a, b, c):
    return 500 + 60 * a - 25 * b + 4 * c + 9 * a * b - 15 * a**2 + 6 * b**2


@pytest.fixture(scope="module")
def fitted():
    design = box_behnken(["A", "B", "C"], center_points=3)
    table = design.coded.copy()
    rng = np.random.default_rng(3)
    table["y"] = known(table.A, table.B, table.C) + 1e-3 * rng.standard_normal(len(table))
    output = analyze_table(table, "y", ["A", "B", "C"], "box-behnken", None, LEVELS,
                           units="coded", target=520.0)
    runs = [{"actual": {f.name: float(f.to_actual(row[f.name])) for f in LEVELS}}
            for _, row in table.iterrows()]
    figures = analysis_figures(output, LEVELS, LETTERS, UNITS, runs, 520.0)
    return output, {f.name: json.loads(f.json) for f in figures}


def coded(factor: Factor, actual):
    return factor.to_coded(np.asarray(actual, dtype=float))


def test_a_fitted_surface_has_the_design_expert_diagnostic_set(fitted):
    _, figures = fitted
    assert list(figures) == ["normal-probability", "residuals-predicted", "residuals-run",
                             "predicted-actual", "cooks-distance", "leverage", "box-cox",
                             "perturbation", "contour", "surface"]


def test_the_box_cox_plot_keeps_a_response_that_is_quadratic_in_the_factors(fitted):
    """The known surface is a quadratic of y itself, so λ = 1 is best and inside the
    interval; the plot draws the profile and marks both λs."""
    output, figures = fitted
    profile = output["box_cox"]
    assert profile["best_lambda"] == pytest.approx(1.0, abs=0.02)
    assert profile["advice"].startswith("no transform needed: λ = 1 lies inside the 95 % "
                                        "interval of λ, ")
    curve = figures["box-cox"]["data"][0]
    assert curve["x"] == profile["lambda"] and curve["y"] == profile["ln_residual_ss"]
    marked = {t["name"].split()[0] + " " + t["name"].split()[1]: t["x"][0]
              for t in figures["box-cox"]["data"][2:]}
    assert marked["best λ"] == pytest.approx(profile["best_lambda"])
    assert marked["current λ"] == 1.0


def test_the_target_contour_lies_where_the_known_surface_gives_the_target(fitted):
    _, figures = fitted
    line = next(t for t in figures["contour"]["data"] if t["name"] == "target 520")
    points = np.array([(x, y) for x, y in zip(line["x"], line["y"], strict=True)
                       if x is not None])
    assert len(points) > 20
    a, b = coded(LEVELS[0], points[:, 0]), coded(LEVELS[1], points[:, 1])
    assert np.allclose(known(a, b, 0.0), 520.0, atol=0.05)
    # the axes are in actual units, and the design points are drawn
    contour = figures["contour"]["data"][0]
    assert contour["x"][0] == pytest.approx(1e11) and contour["x"][-1] == pytest.approx(3e11)
    assert figures["contour"]["layout"]["xaxis"]["title"]["text"] == "A: A [N/m^3]"
    design = next(t for t in figures["contour"]["data"] if t["name"] == "design points")
    assert len(design["x"]) == 15


def test_the_surface_and_the_perturbation_curves_follow_the_known_surface(fitted):
    _, figures = fitted
    surface = figures["surface"]["data"][0]
    a = coded(LEVELS[0], surface["x"])
    b = coded(LEVELS[1], surface["y"])
    grid_a, grid_b = np.meshgrid(a, b)
    assert np.allclose(surface["z"], known(grid_a, grid_b, 0.0), atol=0.01)
    for trace, along in zip(figures["perturbation"]["data"], ("A", "B", "C"), strict=True):
        x = np.array(trace["x"])
        point = {name: (x if name == along else 0.0) for name in ("A", "B", "C")}
        assert np.allclose(trace["y"], known(point["A"], point["B"], point["C"]), atol=0.01)


def test_the_3d_surface_s_axes_are_letters_with_units_and_its_title_names_them(fitted):
    """Full names on a 3-D scene's axes are clipped at most camera angles (issue 35)."""
    _, figures = fitted
    scene = figures["surface"]["layout"]["scene"]
    assert scene["xaxis"]["title"]["text"] == "A [N/m^3]"
    assert scene["yaxis"]["title"]["text"] == "B [Pa]"
    assert "A: A [N/m^3]; B: B [Pa]" in figures["surface"]["layout"]["title"]["text"]


def test_residual_and_influence_figures_carry_the_fit_and_their_limits(fitted):
    output, figures = fitted
    n, p = 15, 10
    residuals = sorted(r["studentized_external"] for r in output["diagnostics"])
    assert figures["normal-probability"]["data"][0]["x"] == pytest.approx(residuals)
    limit = stats.t.ppf(1 - 0.05 / (2 * n), n - p - 1)
    assert figures["residuals-run"]["data"][1]["y"] == pytest.approx([limit, limit])
    assert figures["leverage"]["data"][1]["y"] == pytest.approx([2 * p / n] * 2)
    assert figures["cooks-distance"]["data"][1]["y"] == pytest.approx(
        [stats.f.ppf(0.5, p, n - p)] * 2)


def test_a_screening_has_a_pareto_chart_and_a_half_normal_line_of_pure_error():
    names = list("ABCDEF")  # five columns of the 12 runs left for error
    design = plackett_burman(names, n_runs=12)
    table = design.coded.copy()
    table["y"] = 100 + 10 * table.A - 6 * table.C \
        + np.random.default_rng(1).normal(0, 1.0, 12)
    output = analyze_table(table, "y", names, "plackett-burman")
    pareto, half = analysis_figures(output, [], dict(zip(names, names, strict=True)), {},
                                    [], None)
    pareto, half = json.loads(pareto.json), json.loads(half.json)
    limits = {t["name"].split(" ")[0]: t["x"][0] for t in pareto["data"][1:]}
    assert limits == {"t": pytest.approx(output["pareto"]["t_limit"]),
                      "Bonferroni": pytest.approx(output["pareto"]["bonferroni_limit"])}
    line = half["data"][1]
    sigma_effect = 2 * output["effects"][0]["std_error"]
    assert line["x"][0] == 0 and line["y"][0] == 0
    assert line["x"][1] / line["y"][1] == pytest.approx(sigma_effect)
    labelled = {t for t in half["data"][0]["text"] if t}
    assert labelled == set(output["significant"]["p-value"]) == {"A", "C"}


def test_an_optimisation_has_a_ramp_per_goal_peaking_at_its_target():
    design = box_behnken(["A", "B", "C"], center_points=3)
    table = design.coded.copy()
    table["y"] = known(table.A, table.B, table.C)
    output = optimize_responses(table, [{"response": "y", "goal": "target", "target": 520.0,
                                         "lower": 480.0, "upper": 560.0}], ["A", "B", "C"],
                                "box-behnken", None, LEVELS, 16, 0, 5, units="coded")
    ramp, _ = analysis_figures(output, LEVELS, LETTERS, UNITS, [], None)
    curve, marker = json.loads(ramp.json)["data"]
    y, d = np.array(curve["x"]), np.array(curve["y"])
    assert np.interp([480.0, 520.0, 560.0], y, d) == pytest.approx([0.0, 1.0, 0.0], abs=0.01)
    assert marker["x"][0] == pytest.approx(output["solutions"][0]["predicted"]["y"])


@pytest.mark.slow
def test_the_overlay_shades_where_every_response_meets_its_limits():
    """Two known responses with in-range goals: a grid point is shaded exactly when both
    known surfaces lie inside their limits there (the other factor at solution 1), and
    each limit's line lies on the known surface's value."""
    design = box_behnken(["A", "B", "C"], center_points=3)
    table = design.coded.copy()
    table["y"] = known(table.A, table.B, table.C)
    table["w"] = 40 + 8 * table.B - 5 * table.C + 3 * table.B * table.C
    goals = [{"response": "y", "goal": "in-range", "lower": 470.0, "upper": 560.0},
             {"response": "w", "goal": "in-range", "lower": 36.0, "upper": 46.0}]
    output = optimize_responses(table, goals, ["A", "B", "C"], "box-behnken", None, LEVELS,
                                16, 0, 5, units="coded")
    figures = {f.name: json.loads(f.json) for f in
               analysis_figures(output, LEVELS, LETTERS, UNITS, [], None)}
    assert list(figures) == ["ramp-y", "ramp-w", "overlay"]
    shaded, *lines, star = figures["overlay"]["data"]
    assert figures["overlay"]["layout"]["xaxis"]["title"]["text"].startswith("A:")
    assert figures["overlay"]["layout"]["yaxis"]["title"]["text"].startswith("B:")
    a = coded(LEVELS[0], shaded["x"])
    b = coded(LEVELS[1], shaded["y"])
    c = output["solutions"][0]["coded"]["C"]
    aa, bb = np.meshgrid(a, b)
    y = known(aa, bb, c)
    w = 40 + 8 * bb - 5 * c + 3 * bb * c
    expected = (y >= 470) & (y <= 560) & (w >= 36) & (w <= 46)
    assert 0 < expected.sum() < expected.size
    assert (np.array(shaded["z"]) == expected).mean() > 0.995
    upper_y = next(t for t in lines if t["name"] == "y upper 560")
    points = np.array([(x_, y_) for x_, y_ in zip(upper_y["x"], upper_y["y"], strict=True)
                       if x_ is not None])
    assert np.allclose(known(coded(LEVELS[0], points[:, 0]), coded(LEVELS[1], points[:, 1]),
                             c), 560.0, atol=0.5)
    best = output["solutions"][0]["actual"]
    assert (star["x"][0], star["y"][0]) == (best["A"], best["B"])


def test_with_a_run_of_leverage_1_the_plots_show_raw_residuals_and_no_cooks_distance():
    """A 3-factor Box–Behnken design with one centre point: the quadratic model gives the
    centre leverage 1, so the studentized residuals and Cook's distance are undefined; the
    residual plots show the raw residuals, with no outlier limit, and say why."""
    design = box_behnken(["A", "B", "C"], center_points=1)
    table = design.coded.copy()
    rng = np.random.default_rng(5)
    table["y"] = known(table.A, table.B, table.C) + rng.standard_normal(len(table))
    output = analyze_table(table, "y", ["A", "B", "C"], "box-behnken", None, LEVELS,
                           units="coded")
    assert max(r["leverage"] for r in output["diagnostics"]) == pytest.approx(1.0)
    runs = [{"actual": {f.name: float(f.to_actual(row[f.name])) for f in LEVELS}}
            for _, row in table.iterrows()]
    figures = {f.name: json.loads(f.json)
               for f in analysis_figures(output, LEVELS, LETTERS, UNITS, runs, None)}
    assert "cooks-distance" not in figures and "leverage" in figures
    for name in ("residuals-predicted", "residuals-run"):
        (points,) = figures[name]["data"]  # no outlier-limit lines
        assert points["y"] == [r["residual"] for r in output["diagnostics"]]
        assert "undefined" in figures[name]["layout"]["yaxis"]["title"]["text"]
    normal = figures["normal-probability"]["data"][0]
    assert sorted(normal["x"]) == sorted(r["residual"] for r in output["diagnostics"])


def test_a_target_without_limits_is_shaded_within_the_verifications_tolerance():
    """A target of 520 given without limits: its limits default to the observed range,
    but the overlay shades where ŷ lies within 520 ± 3 % (the verification's default
    tolerance); a target with limits keeps them."""
    design = box_behnken(["A", "B", "C"], center_points=3)
    table = design.coded.copy()
    table["y"] = known(table.A, table.B, table.C)
    asked = [{"response": "y", "goal": "target", "target": 520.0}]
    output = optimize_responses(table, asked, ["A", "B", "C"], "box-behnken", None, LEVELS,
                                16, 0, 5, units="coded")
    assert output["goals"][0]["lower"] == pytest.approx(table.y.min())
    stored = {**output, "inputs": {"goals": asked}}
    figure = next(json.loads(f.json) for f in
                  analysis_figures(stored, LEVELS, LETTERS, UNITS, [], None)
                  if f.name == "overlay")
    names = {t["name"] for t in figure["data"]}
    assert {"y lower 504.4", "y upper 535.6"} <= names
    limited = [{**asked[0], "lower": 500.0, "upper": 540.0}]
    output = optimize_responses(table, limited, ["A", "B", "C"], "box-behnken", None, LEVELS,
                                16, 0, 5, units="coded")
    figure = next(json.loads(f.json) for f in
                  analysis_figures({**output, "inputs": {"goals": limited}}, LEVELS, LETTERS,
                                   UNITS, [], None) if f.name == "overlay")
    assert {"y lower 500", "y upper 540"} <= {t["name"] for t in figure["data"]}
