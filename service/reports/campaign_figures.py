"""The figures of a campaign report that are not an analysis's: the verification runs'
force–displacement curves and the discrepancy workflow's residuals, as Plotly figures."""

from __future__ import annotations

import numpy as np
import plotly.graph_objects as go

from service.reports.analysis_figures import Figure, listed, plot


def curves_figure(curves: list[dict], target: float) -> Figure:
    """Force–displacement curves of the verification runs against the measured peak."""
    traces = [go.Scatter(x=listed(np.asarray(c["displacement_m"]) * 1e3), y=c["force_n"],
                         mode="lines", name=f"packing seed {c['seed']}") for c in curves]
    ends = [0.0, max(max(c["displacement_m"]) for c in curves) * 1e3]
    traces.append(go.Scatter(x=ends, y=[target, target], mode="lines",
                             name=f"measured peak {target:.4g} N",
                             line={"dash": "dash", "color": "black"}))
    return plot("curves", "Force–displacement curves of the verification runs", traces,
                "displacement (mm)", "force (N)")


def residuals_figure(before: list[dict], after: list[dict] | None) -> Figure:
    """Relative residuals (%) per condition and feature with ±2 se, before and after."""
    labels = [f"{r['condition']} · {r['feature']}" for r in before]
    series = [("model as calibrated", before, "#c0392b")]
    if after:
        series.append(("with the added effect", after, "#2471a3"))
    traces = [go.Scatter(x=[100 * r["residual"] for r in rows], y=labels, mode="markers",
                         name=name, marker={"color": colour},
                         error_x={"type": "data", "array": [200 * r["residual_se"]
                                                            for r in rows]})
              for name, rows, colour in series]
    return plot("residuals", "Relative residuals per condition and feature, before and after",
                traces, "(measured − simulated) / simulated (%), bars ±2 se", "",
                height=max(300, 22 * len(labels) + 140),
                yaxis={"autorange": "reversed", "type": "category"})
