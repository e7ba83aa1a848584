"""The figures of one analysed design, as Plotly figures (JSON for plotly.js): Design-Expert's
diagnostic set for a fitted surface (Box–Cox included), the Pareto chart and half-normal
plot of a screening, the path of a steepest ascent, the desirability ramps and overlay plot
of an optimisation.

Every figure is data, so a test can check it by its numbers (the target contour's points
lie where the model predicts the target) rather than by its pixels.
"""

from __future__ import annotations

from dataclasses import dataclass

import contourpy
import numpy as np
import plotly.graph_objects as go
import plotly.io
from scipy import stats

from doe.coding import Factor
from doe.optimize import Goal
from doe.surface import ResponseSurface
from service.reports.equations import averaged_over_blocks, significant
from service.workflows.calibration import DEFAULT_TOLERANCE_PERCENT

GRID_POINTS = 41
RUN_ORDER = "run (in run order)"
NORMAL_TICKS_PERCENT = (1, 5, 10, 20, 30, 50, 70, 80, 90, 95, 99)


@dataclass(frozen=True)
class Figure:
    """One figure: its anchor name, its title (also the alternative text) and the
    Plotly JSON."""

    name: str
    title: str
    json: str


def listed(values) -> list:
    """An array as a nested list of floats: the figure's JSON keeps plain numbers (Plotly
    would write a NumPy array as base64)."""
    return np.asarray(values, dtype=float).tolist()


def plot(name: str, title: str, traces: list, x_title: str, y_title: str,
         **layout) -> Figure:
    """A 2-D figure in the reports' style: ``traces`` with the axis titles, powers of ten
    written as such."""
    figure = go.Figure(traces)
    figure.update_layout({"title": title, "xaxis_title": x_title, "yaxis_title": y_title,
                          "template": "simple_white", "height": 380,
                          "margin": {"t": 50, "r": 20},
                          "legend": {"font": {"size": 10}, "orientation": "h", "y": -0.25},
                          **layout})
    figure.update_xaxes(exponentformat="power")
    figure.update_yaxes(exponentformat="power")
    return Figure(name, title, plotly.io.to_json(figure))


def coded_surface(output: dict) -> ResponseSurface:
    """The fitted surface in coded units, for the average block when the fit has blocks."""
    coefficients = {c["term"]: c["estimate"]
                    for c in averaged_over_blocks(output["coefficients"]["coded"])}
    return ResponseSurface.from_equation(output["factors"], coefficients)


def parameter_count(output: dict) -> int:
    """p: the model's coefficients, the intercept (and any block terms) included."""
    return len(output["coefficients"]["coded"])


def residual_kind(output: dict) -> tuple[str, str]:
    """The residuals the diagnostic plots show: the externally studentized ones, or the
    raw residuals where those are undefined (a run with leverage 1, or under two residual
    degrees of freedom), with the axis label that says so."""
    if all("studentized_external" in r for r in output["diagnostics"]):
        return "studentized_external", "externally studentized residual"
    return "residual", ("residual (studentized residuals undefined: a run has leverage 1 "
                        "or the fit has under 2 residual df)")


def normal_probability_figure(output: dict) -> Figure:
    """Normal probability plot of the externally studentized residuals (Blom's plotting
    positions), with the line through their quartiles; of the raw residuals where the
    studentized ones are undefined."""
    key, label = residual_kind(output)
    rows = sorted(output["diagnostics"], key=lambda r: r[key])
    residual = np.array([r[key] for r in rows])
    n = len(rows)
    quantile = stats.norm.ppf((np.arange(1, n + 1) - 0.375) / (n + 0.25))
    q1, q3 = np.percentile(residual, [25, 75])
    z1, z3 = stats.norm.ppf([0.25, 0.75])
    slope = (z3 - z1) / (q3 - q1) if q3 > q1 else 1.0
    ends = np.array([residual.min(), residual.max()])
    return plot(
        "normal-probability", "Normal probability of the "
        + ("studentized residuals" if key != "residual" else "residuals"),
        [go.Scatter(x=listed(residual), y=listed(quantile), mode="markers", name="runs",
                    text=[f"run {r['run']}" for r in rows]),
         go.Scatter(x=listed(ends), y=listed(z1 + slope * (ends - q1)), mode="lines",
                    name="quartile line",
                    line={"dash": "dash", "color": "black"})],
        label, "normal % probability",
        yaxis={"tickvals": stats.norm.ppf(np.array(NORMAL_TICKS_PERCENT) / 100).tolist(),
               "ticktext": [str(p) for p in NORMAL_TICKS_PERCENT]})


def outlier_limit(output: dict, alpha: float = 0.05) -> float | None:
    """The Bonferroni limit of an externally studentized residual: t(1 − α/2n; n − p − 1)."""
    n, p = len(output["diagnostics"]), parameter_count(output)
    if n - p - 1 < 1:
        return None
    return float(stats.t.ppf(1 - alpha / (2 * n), n - p - 1))


def _limit_lines(limit: float | None, x: list) -> list:
    if limit is None:
        return []
    ends = [min(x), max(x)]
    return [go.Scatter(x=ends, y=[sign * limit] * 2, mode="lines", showlegend=sign > 0,
                       name=f"outlier limit ±{limit:.3g}", line={"dash": "dot", "color": "red"})
            for sign in (1, -1)]


def residual_figures(output: dict) -> list[Figure]:
    """Studentized residuals against the predicted values and against the run order, with
    the Bonferroni outlier limit; raw residuals, without a limit, where the studentized
    ones are undefined."""
    rows = output["diagnostics"]
    key, label = residual_kind(output)
    residual = [r[key] for r in rows]
    limit = outlier_limit(output) if key != "residual" else None
    figures = []
    for name, title, x, x_label in (
            ("residuals-predicted", "Residuals against predicted",
             [r["predicted"] for r in rows], f"predicted {output['response']}"),
            ("residuals-run", "Residuals against run order", [r["run"] for r in rows],
             output.get("run_axis", RUN_ORDER))):
        figures.append(plot(name, title, [
            go.Scatter(x=x, y=residual, mode="markers", name="runs",
                       text=[f"run {r['run']}" for r in rows]), *_limit_lines(limit, x)],
            x_label, label))
    return figures


def predicted_actual_figure(output: dict) -> Figure:
    """Predicted against actual with the line of equality."""
    rows = output["diagnostics"]
    actual = [r["actual"] for r in rows]
    predicted = [r["predicted"] for r in rows]
    ends = [min(actual + predicted), max(actual + predicted)]
    return plot("predicted-actual", "Predicted against actual", [
        go.Scatter(x=actual, y=predicted, mode="markers", name="runs",
                   text=[f"run {r['run']}" for r in rows]),
        go.Scatter(x=ends, y=ends, mode="lines", name="predicted = actual",
                   line={"dash": "dash", "color": "black"})],
        f"actual {output['response']}", f"predicted {output['response']}")


def influence_figures(output: dict) -> list[Figure]:
    """Cook's distance with the median of F(p, n − p), and leverage with 2p/n, by run;
    no Cook's distance where a run's leverage is 1 (it is undefined)."""
    rows = output["diagnostics"]
    n, p = len(rows), parameter_count(output)
    runs = [r["run"] for r in rows]
    figures = []
    for name, title, key, limit, label in (
            ("cooks-distance", "Cook's distance", "cooks_distance",
             float(stats.f.ppf(0.5, p, n - p)) if n > p else None, "median of F(p, n − p)"),
            ("leverage", "Leverage", "leverage", 2 * p / n, "2p/n")):
        if not all(key in r for r in rows):  # Cook's distance of a run with leverage 1
            continue
        traces = [go.Bar(x=runs, y=[r[key] for r in rows], name=title)]
        if limit is not None:
            traces.append(go.Scatter(x=[min(runs), max(runs)], y=[limit, limit], mode="lines",
                                     name=f"{label} = {limit:.3g}",
                                     line={"dash": "dot", "color": "red"}))
        figures.append(plot(name, title, traces, output.get("run_axis", RUN_ORDER), title))
    return figures


def perturbation_figure(output: dict, letters: dict[str, str]) -> Figure:
    """Each factor swept from −1 to +1 (coded) with the others at the reference point, the
    design's centre."""
    surface = coded_surface(output)
    factors = output["factors"]
    sweep = np.linspace(-1, 1, GRID_POINTS)
    traces = []
    for i, name in enumerate(factors):
        points = np.zeros((len(sweep), len(factors)))
        points[:, i] = sweep
        traces.append(go.Scatter(x=listed(sweep), y=listed(surface.predict(points)),
                                 mode="lines",
                                 name=letters.get(name, name)))
    return plot("perturbation", "Perturbation (others at the design's centre)", traces,
                   "deviation from the reference point (coded)", output["response"])


def leading_pair(output: dict) -> tuple[str, str]:
    """The two factors with the largest main-effect F values in the ANOVA."""
    f_value = {r["source"]: r.get("f_value") or 0.0 for r in output["anova"]}
    ranked = sorted(output["factors"], key=lambda f: -f_value.get(f, 0.0))
    return ranked[0], ranked[1]


def _grid(output: dict, levels: dict[str, Factor], pair: tuple[str, str]):
    """Coded and actual axes of the pair, and ŷ over the grid (others at the centre)."""
    factors = output["factors"]
    coded = np.linspace(-1, 1, GRID_POINTS)
    xa, xb = np.meshgrid(coded, coded)
    points = np.zeros((xa.size, len(factors)))
    points[:, factors.index(pair[0])] = xa.ravel()
    points[:, factors.index(pair[1])] = xb.ravel()
    z = coded_surface(output).predict(points).reshape(xa.shape)
    return (levels[pair[0]].to_actual(coded), levels[pair[1]].to_actual(coded), z)


def target_line(x: np.ndarray, y: np.ndarray, z: np.ndarray, target: float
                ) -> tuple[list, list]:
    """The contour ŷ = target on the grid (actual units), pieces separated by None."""
    xs, ys = [], []
    for piece in contourpy.contour_generator(x, y, z).lines(target):
        xs += [*piece[:, 0].tolist(), None]
        ys += [*piece[:, 1].tolist(), None]
    return xs, ys


def contour_figure(output: dict, levels: dict[str, Factor], letters: dict[str, str],
                   units: dict[str, str], runs: list[dict], target: float | None) -> Figure:
    """Contours of ŷ over the leading pair in actual units, the other factors at the centre,
    with the design points and the target's contour line."""
    pair = leading_pair(output)
    x, y, z = _grid(output, levels, pair)
    traces = [go.Contour(x=listed(x), y=listed(y), z=listed(z), colorscale="Viridis",
                         name=output["response"],
                         contours={"showlabels": True}, colorbar={"title": output["response"]}),
              go.Scatter(x=[r["actual"][pair[0]] for r in runs],
                         y=[r["actual"][pair[1]] for r in runs], mode="markers",
                         name="design points", marker={"color": "white", "size": 8,
                                                       "line": {"color": "black", "width": 1}})]
    if target is not None:
        xs, ys = target_line(x, y, z, target)
        traces.append(go.Scatter(x=xs, y=ys, mode="lines", name=f"target {target:.4g}",
                                 line={"color": "red", "width": 3}))
    return plot("contour", f"Contours of {output['response']}: "
                   f"{letters[pair[0]]} and {letters[pair[1]]}, others at the centre", traces,
                   _axis(pair[0], letters, units), _axis(pair[1], letters, units),
                   height=500)


def _axis(name: str, letters: dict[str, str], units: dict[str, str]) -> str:
    unit = units.get(name)
    return f"{letters[name]}: {name}" + (f" [{unit}]" if unit else "")


def surface_figure(output: dict, levels: dict[str, Factor], letters: dict[str, str],
                   units: dict[str, str]) -> Figure:
    """The 3-D response surface over the leading pair in actual units. Its axes carry the
    factors' letters and units, short enough for the 3-D scene to show whole at any camera
    angle; the title names the factors in full."""
    pair = leading_pair(output)
    x, y, z = _grid(output, levels, pair)
    figure = go.Figure([go.Surface(x=listed(x), y=listed(y), z=listed(z), colorscale="Viridis",
                                   colorbar={"title": output["response"]})])
    title = (f"Response surface of {output['response']}: {letters[pair[0]]} and "
             f"{letters[pair[1]]}, others at the centre")
    named = "; ".join(_axis(name, letters, units) for name in pair)
    short = {name: letters[name] + (f" [{units[name]}]" if units.get(name) else "")
             for name in pair}
    figure.update_layout(title=f"{title}<br><sub>{named}</sub>", height=560,
                         margin={"t": 80, "l": 10, "r": 10, "b": 10},
                         scene={"xaxis": {"title": short[pair[0]], "exponentformat": "power"},
                                "yaxis": {"title": short[pair[1]], "exponentformat": "power"},
                                "zaxis": {"title": output["response"]},
                                "camera": {"eye": {"x": 1.7, "y": 1.7, "z": 1.1}}})
    return Figure("surface", title, plotly.io.to_json(figure))


def pareto_figure(output: dict, letters: dict[str, str]) -> Figure:
    """|t| of each effect, largest on top, with the t and Bonferroni limits."""
    effects = sorted((e for e in output["effects"] if e.get("t_value") is not None),
                     key=lambda e: abs(e["t_value"]))
    names = [letters.get(e["term"], e["term"]) for e in effects]
    traces = [go.Bar(x=[abs(e["t_value"]) for e in effects], y=names, orientation="h",
                     marker={"color": ["#c0392b" if e["effect"] > 0 else "#2471a3"
                                       for e in effects]}, name="|t| (red +, blue −)")]
    for key, label, dash in (("t_limit", "t limit", "dash"),
                             ("bonferroni_limit", "Bonferroni limit", "dot")):
        value = output["pareto"].get(key)
        if value is not None:
            traces.append(go.Scatter(x=[value, value], y=[names[0], names[-1]], mode="lines",
                                     name=f"{label} {value:.3g}",
                                     line={"dash": dash, "color": "black"}))
    return plot("pareto", "Pareto chart of |t| with the t and Bonferroni limits", traces,
                   "|t| of the effect", "effect")


def half_normal_figure(output: dict, letters: dict[str, str]) -> Figure:
    """Half-normal plot of |effect| with the line that effects of pure error follow,
    |effect| = σ·quantile through the origin: σ the standard error of an effect (twice a
    coefficient's), or Lenth's pseudo standard error of a saturated design."""
    rows = sorted(output["half_normal"], key=lambda r: r["abs_effect"])
    magnitude = np.array([r["abs_effect"] for r in rows])
    lenth = output.get("lenth")
    pse = lenth["pse"] if lenth else 2 * output["effects"][0]["std_error"]
    top = max(r["half_normal_quantile"] for r in rows)
    chosen = set(output["significant"].get("p-value") or [])
    return plot("half-normal", "Half-normal plot of the effects", [
        go.Scatter(x=listed(magnitude), y=[r["half_normal_quantile"] for r in rows],
                   mode="markers+text", name="effects",
                   text=[letters.get(r["term"], r["term"]) if r["term"] in chosen else ""
                         for r in rows], textposition="middle right",
                   hovertext=[r["term"] for r in rows],
                   marker={"color": ["grey" if r["is_dummy"] else "#c0392b" for r in rows]}),
        go.Scatter(x=[0, pse * top], y=[0, top], mode="lines",
                   name=f"pure error (σ of an effect {pse:.3g})",
                   line={"dash": "dash", "color": "black"})],
        "|effect|", "half-normal quantile")


def ascent_figure(output: dict, target: float | None = None) -> Figure:
    """The response along the steepest-ascent path, steps numbered from 1, with the
    target when there is one."""
    steps = output["steps"]
    response = output["response"]
    x = [s["step"] for s in steps]
    traces = [go.Scatter(x=x, y=[s[response] for s in steps], mode="lines+markers",
                         name=response)]
    if target is not None:
        traces.append(go.Scatter(x=[min(x), max(x)], y=[target, target], mode="lines",
                                 name=f"target {target:.4g}",
                                 line={"dash": "dash", "color": "black"}))
    return plot("ascent", "Response along the path", traces, "step of the path",
                   response)


def box_cox_figure(output: dict) -> Figure | None:
    """Design-Expert's Box–Cox plot: ln SS_E against λ, the limit of the best λ's interval,
    the best λ and the current λ = 1 (:mod:`doe.transforms`); None without the profile."""
    profile = output.get("box_cox") or {}
    if "lambda" not in profile:
        return None
    lambdas, ln_ss = profile["lambda"], profile["ln_residual_ss"]
    low, high = min(ln_ss), max(ln_ss)
    traces = [go.Scatter(x=lambdas, y=ln_ss, mode="lines", name="ln SS_E(λ)"),
              go.Scatter(x=[lambdas[0], lambdas[-1]], y=[profile["ln_residual_ss_limit"]] * 2,
                         mode="lines", name=f"{100 * (1 - profile['alpha']):g} % limit",
                         line={"dash": "dot", "color": "red"})]
    for value, label, colour in ((profile["best_lambda"], "best λ", "green"),
                                 (profile["current_lambda"], "current λ", "blue"),
                                 (profile["ci_low"], "interval", "red"),
                                 (profile["ci_high"], "interval", "red")):
        if value is not None:
            traces.append(go.Scatter(x=[value, value], y=[low, high], mode="lines",
                                     name=f"{label} {value:.3g}",
                                     line={"color": colour, "width": 1}))
    return plot("box-cox", f"Box–Cox plot: {profile['advice']}", traces, "λ",
                   "ln(residual SS)")


def influential_pair(output: dict) -> tuple[str, str]:
    """The two factors with the largest linear coded coefficient over the responses."""
    size = {f: max((abs(row["estimate"]) for rows in output["surfaces"].values()
                    for row in rows if row["term"] == f), default=0.0)
            for f in output["factors"]}
    ranked = sorted(output["factors"], key=lambda f: -size[f])
    return ranked[0], ranked[1]


def overlay_figure(output: dict, levels: dict[str, Factor], letters: dict[str, str],
                   units: dict[str, str],
                   bands: dict[str, tuple[float, float]] | None = None) -> Figure | None:
    """Design-Expert's overlay plot: over the two most influential factors, the other
    factors at the best solution, the region where every response's ŷ lies inside its band
    (its goal's limits unless ``bands`` are given) shaded, each band's edges as lines and
    the best solution flagged; None for one factor or without the surfaces."""
    factors = output.get("factors") or []
    if len(factors) < 2 or not output.get("surfaces") or not output["solutions"]:
        return None
    surfaces = {r: coded_surface({"factors": factors, "coefficients": {"coded": rows}})
                for r, rows in output["surfaces"].items()}
    bands = bands or {g["response"]: (g["lower"], g["upper"]) for g in output["goals"]}
    best = output["solutions"][0]
    pair = influential_pair(output)
    coded = np.linspace(-1, 1, GRID_POINTS)
    xa, xb = np.meshgrid(coded, coded)
    points = np.tile([best["coded"][f] for f in factors], (xa.size, 1))
    points[:, factors.index(pair[0])] = xa.ravel()
    points[:, factors.index(pair[1])] = xb.ravel()
    x, y = levels[pair[0]].to_actual(coded), levels[pair[1]].to_actual(coded)
    inside = np.ones(xa.shape, dtype=bool)
    lines = []
    for response, (lower, upper) in bands.items():
        z = surfaces[response].predict(points).reshape(xa.shape)
        inside &= (z >= lower) & (z <= upper)
        for value, label in ((lower, "lower"), (upper, "upper")):
            xs, ys = target_line(x, y, z, value)
            lines.append(go.Scatter(x=xs, y=ys, mode="lines",
                                    name=f"{response} {label} {value:.4g}",
                                    line={"width": 2}))
    traces = [go.Heatmap(x=listed(x), y=listed(y), z=inside.astype(int).tolist(), zmin=0,
                         zmax=1, showscale=False, name="every band met",
                         colorscale=[[0, "#d9d9d9"], [1, "#ffe45c"]]),
              *lines,
              go.Scatter(x=[best["actual"][pair[0]]], y=[best["actual"][pair[1]]],
                         mode="markers", name="solution 1",
                         marker={"symbol": "star", "size": 14, "color": "red"})]
    others = ", ".join(f"{letters[f]} = {significant(best['actual'][f])}" for f in factors
                       if f not in pair)
    return plot("overlay", f"Overlay: where every response meets its band (yellow); "
                   f"{others or 'no other factor'}", traces, _axis(pair[0], letters, units),
                   _axis(pair[1], letters, units), height=500)


def ramp_figures(output: dict) -> list[Figure]:
    """Each goal's desirability ramp (Derringer–Suich) over its limits, with the best
    solution's predicted value marked."""
    figures = []
    best = output["solutions"][0] if output["solutions"] else None
    for g in output["goals"]:
        goal = Goal(g["response"], g["goal"], g["lower"], g["upper"], g.get("target"),
                    g.get("weight_lower", 1.0), g.get("weight_upper", 1.0),
                    g.get("importance", 3.0))
        margin = 0.1 * (goal.upper - goal.lower)
        y = np.linspace(goal.lower - margin, goal.upper + margin, 201)
        traces = [go.Scatter(x=listed(y), y=listed(goal.desirability(y)), mode="lines",
                             name="desirability")]
        if best is not None:
            value = best["predicted"][goal.response]
            traces.append(go.Scatter(x=[value], y=listed(goal.desirability([value])),
                                     mode="markers",
                                     name=f"solution 1: {value:.4g}",
                                     marker={"size": 11, "color": "red"}))
        figures.append(plot(f"ramp-{goal.response}", f"Desirability ramp of "
                               f"{goal.response} ({goal.kind})", traces, goal.response,
                               "desirability", height=300))
    return figures


def tolerance_band(target: float, tolerance_percent: float) -> tuple[float, float]:
    """The target ± ``tolerance_percent`` of it, low end first."""
    half = abs(target) * tolerance_percent / 100
    return target - half, target + half


def overlay_bands(output: dict) -> dict[str, tuple[float, float]]:
    """Each goal's band on the overlay plot: its limits, or, for a target given without
    limits (which then default to the observed range, shading almost everything), the
    target ± the verification's default tolerance."""
    given = {g["response"]: g for g in (output.get("inputs") or {}).get("goals") or []}
    bands = {}
    for goal in output["goals"]:
        asked = given.get(goal["response"], {})
        if goal["goal"] == "target" and asked and asked.get("lower") is None \
                and asked.get("upper") is None:
            bands[goal["response"]] = tolerance_band(goal["target"], DEFAULT_TOLERANCE_PERCENT)
        else:
            bands[goal["response"]] = (goal["lower"], goal["upper"])
    return bands


def analysis_figures(output: dict, levels: list[Factor], letters: dict[str, str],
                     units: dict[str, str], runs: list[dict],
                     target: float | None) -> list[Figure]:
    """Every figure the analysis supports, in the order a report shows them."""
    by_name = {f.name: f for f in levels}
    if "solutions" in output:
        overlay = overlay_figure(output, by_name, letters, units, overlay_bands(output))
        return [*ramp_figures(output), *([overlay] if overlay else [])]
    if output["design"] == "steepest-ascent":
        return [ascent_figure(output, target)]
    if output["design"] == "plackett-burman":
        return [pareto_figure(output, letters), half_normal_figure(output, letters)]
    box_cox = box_cox_figure(output)
    figures = [normal_probability_figure(output), *residual_figures(output),
               predicted_actual_figure(output), *influence_figures(output),
               *([box_cox] if box_cox else []), perturbation_figure(output, letters)]
    if len(output["factors"]) >= 2:
        figures += [contour_figure(output, by_name, letters, units, runs, target),
                    surface_figure(output, by_name, letters, units)]
    return figures
