"""The figure of a design's evaluation: Design-Expert's fraction of design space plot."""

from __future__ import annotations

import plotly.graph_objects as go

from service.reports.analysis_figures import Figure, plot


def fds_figure(evaluation: dict) -> Figure:
    """The standard error of the mean prediction (in response units when σ is known, else
    relative to σ) against the fraction of the coded region where it is at most that."""
    sigma = evaluation["sigma"]
    scale = sigma if sigma is not None else 1.0
    se = [scale * v for v in evaluation["fds"]["relative_se"]]
    trace = go.Scatter(x=evaluation["fds"]["fraction"], y=se, mode="lines",
                       name="standard error of the mean prediction")
    unit = "response units" if sigma is not None else "multiples of σ"
    return plot("fds", f"Fraction of design space, {evaluation['packings']} packing(s) per "
                       "point", [trace], "fraction of the coded region",
                f"standard error of the mean ({unit})")
