"""Confirmation runs (Design-Expert's "Confirmation"): n new runs at one point of a fitted
surface, their mean against the prediction interval for the mean of n runs there."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from doe.errors import DataError, Problem
from doe.surface import ResponseSurface


def confirmation_table(surface: ResponseSurface, coded: Mapping[str, float],
                       values: Sequence[float], alpha: float = 0.05) -> dict:
    """The predicted mean at ``coded``, the 100(1−α) % prediction interval for the mean of
    the ``len(values)`` runs made there, ŷ ± t_ν·√V with V = MS_E(1/n + x'(X'X)⁻¹x) (with
    the between-packing variance when the surface has one:
    :meth:`ResponseSurface.prediction_variance`), their data mean, and whether it lies
    inside (the point is confirmed)."""
    missing = [f for f in surface.factors if f not in coded]
    if missing:
        raise DataError([Problem(None, f"coded.{f}", "the point needs every factor of the "
                                                    "surface") for f in missing])
    if not values:
        raise DataError([Problem(None, None, "no confirmation run has a result yet")])
    point = np.array([[float(coded[f]) for f in surface.factors]])
    n = len(values)
    variance, df = surface.prediction_variance(point, n=n)
    low, high = surface.prediction_interval(point, alpha, n=n)[0]
    data = np.asarray(values, dtype=float)
    mean = float(data.mean())
    return {"n": n, "alpha": alpha, "predicted_mean": float(surface.predict(point)[0]),
            "se_pred": float(np.sqrt(variance[0])), "df": float(df[0]),
            "pi_low": float(low), "pi_high": float(high), "data_mean": mean,
            "data_sd": float(data.std(ddof=1)) if n > 1 else None,
            "confirmed": bool(low <= mean <= high)}
