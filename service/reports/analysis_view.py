"""What a page or a report shows of one stored analysis: the factor legend, the tables'
columns, the fit statistics with the reason a blank one is blank, the equations and the
figures. The web app's analysis page and every report build it here."""

from __future__ import annotations

from doe.coding import Factor
from doe.designs import default_factor_names
from service.reports.analysis_figures import analysis_figures
from service.reports.equations import equation, term_text
from service.workflows.design_factory import design_levels

STUDY_SECTIONS = ("specimen", "rig", "material", "measured")


def settings_rows(section: dict | None, prefix: str = "") -> list[tuple[str, object]]:
    """A study's specimen, rig, material or measured section as (dotted key, value)
    rows, nested sections flattened, lists of sections numbered."""
    rows: list[tuple[str, object]] = []
    for key, value in (section or {}).items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            rows += settings_rows(value, f"{name}.")
        elif isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            for index, item in enumerate(value, start=1):
                rows += settings_rows(item, f"{name}[{index}].")
        else:
            rows.append((name, value))
    return rows


def factor_legend(study: dict, names: list[str], levels: list[dict] | None = None
                  ) -> list[dict]:
    """The factors ``names`` with their units and levels (``levels``, a design's own
    region, over the study's), each with the Design-Expert letter of its place in the
    study, so that a factor has one letter on every page. A design factor that is not
    the study's (a discrepancy workflow's effect parameter) goes by its name and is
    shown in coded units (``coded_only``)."""
    letters = dict(zip([f["name"] for f in study["factors"]],
                       default_factor_names(len(study["factors"])), strict=True))
    known = {f["name"]: {**f, "coded_only": False} for f in study["factors"]}
    outside = {"unit": None, "low": None, "high": None, "scale": None, "coded_only": True}
    region = {level["name"]: level for level in levels or []}
    return [{**known.get(name, {"name": name, **outside}), **region.get(name, {}),
             "letter": letters.get(name, name)}
            for name in names]


FIT_STATISTICS = (
    ("std_dev", "Std. dev.", None), ("mean", "Mean", None), ("cv_percent", "C.V. %", None),
    ("r2", "R²", None), ("adj_r2", "Adjusted R²", None),
    ("pred_r2", "Predicted R²", "undefined: a run has leverage 1, so the model cannot "
                                "predict it without it (no deleted residual)"),
    ("press", "PRESS", "undefined: a run has leverage 1, so its deleted residual does not "
                       "exist"),
    ("adeq_precision", "Adeq. precision", "undefined without a spread of predictions or "
                                          "an error estimate"))


def fit_rows(fit: dict) -> list[tuple[str, object, str | None]]:
    """The fit statistics as (label, value, why it is blank) rows, Design-Expert's order."""
    return [(label, fit.get(key), None if fit.get(key) is not None else why or "undefined")
            for key, label, why in FIT_STATISTICS if key in fit]


ANOVA_COLUMNS = [("source", "Source"), ("sum_sq", "Sum of squares"), ("df", "df"),
                 ("mean_sq", "Mean square"), ("f_value", "F"), ("p_value", "p")]
EFFECT_COLUMNS = [("term", "Term"), ("effect", "Effect"), ("std_error", "Std. error of coef."),
                  ("t_value", "t"), ("p_value", "p"),
                  ("percent_contribution", "Contribution %")]


def analysis_view(analysis: dict, legend: list[dict], levels: list[Factor],
                  runs: list[dict], target: float | None) -> dict:
    """The view of ``analysis`` (an analysis or optimisation output): ``legend`` its
    factors with letters and units, ``levels`` their coded region, ``runs`` the fitted runs
    in the table's order (each with ``actual`` settings, and ``run_order`` where the runs
    have one), ``target`` the response's target or None."""
    letters = {f["name"]: f["letter"] for f in legend}
    units = {f["name"]: f.get("unit") for f in legend}
    view = {"analysis": analysis, "legend": legend, "letters": letters, "target": target,
            "equations": {}, "fit_rows": fit_rows(analysis.get("fit") or {})}
    if "solutions" in analysis:
        view["fit_rows"] = []
        return {**view, "figures": analysis_figures(analysis, levels, letters, units, [],
                                                    None)}
    if "diagnostics" in analysis:
        if runs and "run_order" in runs[0]:
            numbers = [run["run_order"] for run in runs]
        else:  # a campaign's fitted table: its rows, numbered from 1
            numbers = range(1, len(analysis["diagnostics"]) + 1)
            analysis = {**analysis, "run_axis": "row of the fitted table"}
        analysis = {**analysis, "diagnostics": [
            {**row, "run": number}
            for row, number in zip(analysis["diagnostics"], numbers, strict=True)]}
    response = analysis["response"]
    view |= {"anova_columns": ANOVA_COLUMNS, "effect_columns": EFFECT_COLUMNS,
             "anova": [{**r, "source": term_text(str(r["source"]), letters)}
                       for r in analysis.get("anova", [])],
             "effects": [{**r, "term": term_text(r["term"], letters)}
                         for r in analysis.get("effects", [])],
             "significant": [term_text(t, letters) for t in
                             (analysis.get("significant") or {}).get("p-value") or []]}
    if "coefficients" in analysis and analysis["design"] != "plackett-burman":
        view["equations"]["coded"] = equation(response, analysis["coefficients"]["coded"],
                                              letters)
        view["equations"]["over_blocks"] = any(
            c["term"].startswith("Block[") for c in analysis["coefficients"]["coded"])
        if analysis["coefficients"].get("actual"):
            view["equations"]["actual"] = equation(
                response, analysis["coefficients"]["actual"], letters)
    view["step_columns"] = [("step", "Step"), *[(f["name"], f["letter"]) for f in legend],
                            (response, response),
                            *([("relative_error_percent", "Relative error %")]
                              if target is not None else [])]
    return {**view, "analysis": analysis,
            "figures": analysis_figures(analysis, levels, letters, units, runs, target)}


def stored_view(analysis: dict, design: dict, study: dict, runs: list[dict],
                legend: list[dict]) -> dict:
    """The view of a stored analysis of ``design`` (``runs`` its runs, in run order): over
    the runs it used, at the target it was given."""
    used = set(analysis["inputs"].get("runs") or [])
    return analysis_view(analysis, legend, design_levels(design, study),
                         [r for r in runs if r["id"] in used], analysis["inputs"].get("target"))
