"""Campaign reports: one content dict, rendered as JSON, CSV tables or self-contained HTML.

:func:`campaign_report` gathers the study, every stage's output, the verification
curves and the provenance of every run; :func:`html_report` renders it with inline
SVG figures (matplotlib) so the page needs no network access; :func:`csv_table`
writes one of its tables.
"""

from __future__ import annotations

import base64
import io
from importlib import resources

import matplotlib

matplotlib.use("Agg")

import jinja2
import matplotlib.pyplot as plt
import numpy as np

from doe.analysis import jsonable
from doe.surface import ResponseSurface
from service.reports.analysis_figures import coded_surface
from service.reports.spreadsheet import csv_text
from service.workflows.calibration import campaign_status, reported_failure, stage_table
from storage import campaigns, studies
from storage.database import Database

TEMPLATES = resources.files("service.reports") / "templates"


def _provenance(run: dict, stage: str) -> dict:
    diagnostics = (run.get("curve") or {}).get("diagnostics") or {}
    broken = run.get("bond_breaks") or {}
    return {"run_id": run["id"], "stage": stage, "design_id": run["design_id"],
            "state": run["state"], "attempts": run["attempt"], "seed": run["seed"],
            "engine_version": run["engine_version"],
            "fidelity": diagnostics.get("fidelity"),
            "time_step_s": diagnostics.get("time_step_s"),
            "particles": diagnostics.get("particles"), "bonds": diagnostics.get("bonds"),
            "bonds_broken": sum(broken.values()) if broken else None,
            "failed": reported_failure(run),
            "failure_mode": (diagnostics.get("failure") or {}).get("mode"),
            "quasi_static": (diagnostics.get("quasi_static") or {}).get("met"),
            "kinetic_to_work_ratio": diagnostics.get("kinetic_to_work_ratio"),
            "wall_s": (run["finished_unix_s"] - run["started_unix_s"]
                       if run["finished_unix_s"] and run["started_unix_s"] else None)}


def campaign_report(db: Database, campaign_id: int) -> dict:
    """Everything the report shows, as JSON-ready data (``tables`` hold the CSV tables)."""
    campaign = campaign_status(db, campaigns.get_campaign(db, campaign_id))
    study = studies.get_study(db, campaign["study_id"])
    outputs = campaign["outputs"]
    provenance, curves = [], []
    for stage, design_ids in campaign["designs"].items():
        for design_id in design_ids:
            design = studies.get_design(db, design_id)
            for run in studies.run_results(db, design_id):
                provenance.append(_provenance(run, stage))
                role = design["parameters"].get("role")
                curve = run.get("curve") or {}
                if role == "verification" and "force_n" in curve:
                    curves.append({"run_id": run["id"], "seed": run["seed"],
                                   "displacement_m": curve["displacement_m"],
                                   "force_n": curve["force_n"]})
    tables: dict[str, list[dict]] = {"provenance": provenance}
    if not campaign["settings"].get("workflow"):
        tables["stage_resolution"] = stage_table(study, campaign["settings"])
    screening = outputs.get("screening")
    if screening:
        tables["screening_runs"] = screening["table"]
        tables["screening_effects"] = screening["analysis"]["effects"]
        tables["screening_anova"] = screening["analysis"]["anova"]
    if "steps" in (outputs.get("ascent") or {}):
        tables["ascent_steps"] = outputs["ascent"]["steps"]
    bbd = outputs.get("box_behnken")
    if bbd:
        analysis = bbd["analysis"]
        tables["box_behnken_runs"] = bbd["table"]
        tables["box_behnken_anova"] = analysis["anova"]
        tables["box_behnken_fit"] = [analysis["fit"]]
        tables["box_behnken_coefficients_coded"] = analysis["coefficients"]["coded"]
        tables["box_behnken_equation_actual"] = analysis["coefficients"].get("actual", [])
        tables["box_behnken_diagnostics"] = analysis["diagnostics"]
    if outputs.get("optimum"):
        tables["optimum_solutions"] = [
            {**{f"{k}_coded": v for k, v in s["coded"].items()},
             **{k: v for k, v in (s.get("actual") or {}).items()},
             "predicted": s["predicted"], "desirability": s["desirability"],
             "variance_factor": s["variance_factor"], "robust": s["robust"]}
            for s in outputs["optimum"]["solutions"]]
    if outputs.get("verification"):
        tables["verification"] = outputs["verification"]["runs"]
        tables["validation"] = [{k: v for k, v in t.items() if k not in ("values", "rig")}
                                | {"rig": t["rig"].get("kind")}
                                for t in outputs.get("validation", [])]
    tables |= discrepancy_tables(outputs)
    headline = (outputs.get("discrepancy") or {}).get("headline")
    return jsonable({**({"headline": headline} if headline else {}),
                     "campaign": {k: v for k, v in campaign.items() if k != "outputs"},
                     "study": study, "outputs": outputs, "curves": curves,
                     "tables": tables})


def discrepancy_tables(outputs: dict) -> dict[str, list[dict]]:
    """The discrepancy workflow's tables: residuals before and after, candidates, fit."""
    found = outputs.get("discrepancy")
    if not found:
        return {}
    tables = {"residuals_before": found["residuals"], "candidates": found["ranking"],
              "separating_measurements": found["separating"]}
    if found.get("pattern"):
        tables["unexplained_pattern"] = found["pattern"]
    if found.get("tests"):
        tables["tested_candidates"] = found["tests"]
    if outputs.get("calibration"):
        tables["effect_parameters"] = outputs["calibration"]["parameters"]
    if outputs.get("after"):
        after = {(r["condition"], r["feature"]): r for r in outputs["after"]["residuals"]}
        tables["residuals_after"] = outputs["after"]["residuals"]
        tables["gap"] = [{"condition": r["condition"], "feature": r["feature"],
                          "residual_before": r["residual"],
                          "residual_after": after[(r["condition"], r["feature"])]["residual"],
                          "residual_se": r["residual_se"]} for r in found["residuals"]]
    return tables


def csv_table(rows: list[dict]) -> str:
    """One report table as CSV (columns in first-seen order; nested values as text;
    spreadsheet-safe, see :mod:`service.reports.spreadsheet`)."""
    columns = list(dict.fromkeys(k for row in rows for k in row))
    return csv_text([columns, *([_cell(row.get(k, "")) for k in columns] for row in rows)])


def _cell(value) -> object:
    return repr(value) if isinstance(value, dict | list) else value


def _svg(figure) -> str:
    buffer = io.BytesIO()
    figure.savefig(buffer, format="svg", bbox_inches="tight")
    plt.close(figure)
    return "data:image/svg+xml;base64," + base64.b64encode(buffer.getvalue()).decode()


def pareto_figure(screening: dict) -> str:
    """Pareto chart of |t| with the t and Bonferroni limits (seed paper Fig. 8 style)."""
    effects = [e for e in screening["analysis"]["effects"] if e.get("t_value") is not None]
    effects.sort(key=lambda e: abs(e["t_value"]))
    pareto = screening["analysis"]["pareto"]
    figure, axes = plt.subplots(figsize=(6, 3.6))
    axes.barh([e["term"] for e in effects], [abs(e["t_value"]) for e in effects],
              color=["#c0392b" if e["effect"] > 0 else "#2471a3" for e in effects])
    for value, label, style in ((pareto["t_limit"], "t limit", "--"),
                                (pareto["bonferroni_limit"], "Bonferroni limit", ":")):
        if value is not None:
            axes.axvline(value, color="k", linestyle=style, label=f"{label} {value:.3f}")
    axes.set_xlabel("|t| of the effect (red: positive, blue: negative)")
    axes.legend(loc="lower right", fontsize=8)
    return _svg(figure)


def half_normal_figure(screening: dict) -> str:
    """Half-normal plot of the absolute effects; dummies in grey."""
    rows = screening["analysis"]["half_normal"]
    figure, axes = plt.subplots(figsize=(5, 3.6))
    for row in rows:
        colour = "0.6" if row["is_dummy"] else "#c0392b"
        axes.scatter(row["abs_effect"], row["half_normal_quantile"], color=colour)
        axes.annotate(row["term"], (row["abs_effect"], row["half_normal_quantile"]),
                      fontsize=7, xytext=(3, 2), textcoords="offset points")
    axes.set_xlabel("|effect|")
    axes.set_ylabel("half-normal quantile")
    return _svg(figure)


def ascent_figure(ascent: dict, response: str, target: float) -> str:
    """Response and relative error (Eq. 5) along the path."""
    steps = ascent["steps"]
    x = [s["step_index"] + 1 for s in steps]
    figure, axes = plt.subplots(figsize=(5.5, 3.4))
    axes.plot(x, [s[response] for s in steps], "o-", label=response)
    axes.axhline(target, color="k", linestyle="--", label=f"target {target:g}")
    axes.set_xlabel("step of the path")
    axes.set_ylabel(response)
    other = axes.twinx()
    other.plot(x, [s["relative_error_percent"] for s in steps], "s:", color="#c0392b")
    other.set_ylabel("relative error (%)", color="#c0392b")
    axes.legend(loc="upper left", fontsize=8)
    return _svg(figure)


def surface_of(bbd: dict) -> ResponseSurface:
    """The fitted second-order surface (coded units) of a Box–Behnken stage, for the
    average block when the fit has blocks."""
    return coded_surface(bbd["analysis"])


def contour_figures(bbd: dict, optimum: dict, alpha: float = 0.05) -> list[tuple[str, str]]:
    """Contours for each significant two-factor interaction (the largest one if none is)."""
    analysis = bbd["analysis"]
    factors = analysis["factors"]
    interactions = [r for r in analysis["anova"] if ":" in str(r["source"])
                    and r.get("p_value") is not None]
    chosen = [r["source"] for r in interactions if r["p_value"] < alpha]
    if not chosen and interactions:
        chosen = [max(interactions, key=lambda r: r["sum_sq"])["source"]]
    surface = surface_of(bbd)
    grid = np.linspace(-1, 1, 41)
    figures = []
    for name in chosen:
        a, b = name.split(":")
        xa, xb = np.meshgrid(grid, grid)
        points = np.tile([optimum["coded"][f] for f in factors], (xa.size, 1))
        points[:, factors.index(a)] = xa.ravel()
        points[:, factors.index(b)] = xb.ravel()
        z = surface.predict(points).reshape(xa.shape)
        figure, axes = plt.subplots(figsize=(4.6, 3.8))
        shown = axes.contourf(xa, xb, z, levels=14, cmap="viridis")
        axes.contour(xa, xb, z, levels=14, colors="k", linewidths=0.3)
        figure.colorbar(shown, ax=axes, label=analysis["response"])
        axes.plot(optimum["coded"][a], optimum["coded"][b], "r*", markersize=12)
        axes.set_xlabel(f"{a} (coded)")
        axes.set_ylabel(f"{b} (coded)")
        axes.set_title(f"{name}, others at the optimum", fontsize=9)
        figures.append((name, _svg(figure)))
    return figures


def fit_figures(bbd: dict) -> tuple[str, str]:
    """Predicted against actual, and residuals against predicted."""
    rows = bbd["analysis"]["diagnostics"]
    actual = [r["actual"] for r in rows]
    predicted = [r["predicted"] for r in rows]
    figure, axes = plt.subplots(figsize=(4.2, 3.8))
    axes.scatter(actual, predicted)
    low, high = min(actual + predicted), max(actual + predicted)
    axes.plot([low, high], [low, high], "k--", linewidth=0.8)
    axes.set_xlabel("actual")
    axes.set_ylabel("predicted")
    first = _svg(figure)
    figure, axes = plt.subplots(figsize=(4.2, 3.8))
    residual = [r.get("studentized_internal", r["residual"]) for r in rows]
    axes.scatter(predicted, residual)
    axes.axhline(0, color="k", linewidth=0.8)
    axes.set_xlabel("predicted")
    axes.set_ylabel("studentized residual" if "studentized_internal" in rows[0]
                    else "residual")
    return first, _svg(figure)


def curves_figure(curves: list[dict], target: float) -> str:
    """Force–displacement curves of the verification runs against the measured peak."""
    figure, axes = plt.subplots(figsize=(6, 3.8))
    for curve in curves:
        axes.plot(np.asarray(curve["displacement_m"]) * 1e3, curve["force_n"],
                  label=f"packing seed {curve['seed']}", linewidth=1)
    axes.axhline(target, color="k", linestyle="--", label=f"measured peak {target:g} N")
    axes.set_xlabel("displacement (mm)")
    axes.set_ylabel("force (N)")
    axes.legend(fontsize=7)
    return _svg(figure)


def residuals_figure(before: list[dict], after: list[dict] | None) -> str:
    """Relative residuals (%) per condition and feature with ±2 se, before and after."""
    labels = [f"{r['condition']} · {r['feature']}" for r in before]
    y = np.arange(len(labels))
    figure, axes = plt.subplots(figsize=(7, 0.22 * len(labels) + 1.2))
    series = [("model as calibrated", before, -0.15, "#c0392b")]
    if after:
        series.append(("with the added effect", after, 0.15, "#2471a3"))
    for label, rows, shift, colour in series:
        axes.errorbar([100 * r["residual"] for r in rows], y + shift,
                      xerr=[200 * r["residual_se"] for r in rows], fmt="o", color=colour,
                      markersize=3, linewidth=0.8, label=label)
    axes.axvline(0, color="k", linewidth=0.8)
    axes.set_yticks(y, labels, fontsize=7)
    axes.invert_yaxis()
    axes.set_xlabel("(measured − simulated) / simulated (%), bars ±2 se")
    axes.legend(fontsize=7, loc="lower right")
    return _svg(figure)


def figures_of(content: dict) -> dict:
    """Every figure the campaign's stages support, as data URIs."""
    outputs = content["outputs"]
    settings = content["campaign"]["settings"]
    figures: dict = {}
    if outputs.get("discrepancy"):
        figures["residuals"] = residuals_figure(
            outputs["discrepancy"]["residuals"], (outputs.get("after") or {}).get("residuals"))
        return figures
    if outputs.get("screening"):
        figures["pareto"] = pareto_figure(outputs["screening"])
        figures["half_normal"] = half_normal_figure(outputs["screening"])
    if "steps" in (outputs.get("ascent") or {}):
        figures["ascent"] = ascent_figure(outputs["ascent"], settings["response"],
                                          settings["target"])
    if outputs.get("box_behnken") and outputs.get("optimum"):
        figures["contours"] = contour_figures(outputs["box_behnken"], outputs["optimum"])
        figures["predicted"], figures["residuals"] = fit_figures(outputs["box_behnken"])
    if content["curves"]:
        figures["curves"] = curves_figure(content["curves"], settings["target"])
    return figures


def html_report(content: dict) -> str:
    """The report as one self-contained HTML page (figures inline, no scripts)."""
    environment = jinja2.Environment(
        loader=jinja2.FunctionLoader(
            lambda name: TEMPLATES.joinpath(name).read_text()),
        autoescape=True)
    environment.filters["num"] = lambda v: ("" if v is None else f"{v:.4g}"
                                            if isinstance(v, float) else str(v))
    template = ("discrepancy.html.j2" if content["campaign"]["settings"].get("workflow")
                == "discrepancy" else "report.html.j2")
    return environment.get_template(template).render(
        c=content, figures=figures_of(content), outputs=content["outputs"],
        settings=content["campaign"]["settings"])
