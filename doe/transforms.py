"""The Box–Cox plot of a fitted model: which power transform of the response fits best.

For each λ the response is transformed with the geometric-mean scaling of Box and Cox
(1964), y⁽λ⁾ = (y^λ − 1) / (λ ẏ^(λ−1)) and y⁽⁰⁾ = ẏ ln y (ẏ the geometric mean), so that
the residual sums of squares of the same model matrix are comparable across λ. The best λ
minimises SS_E(λ); its approximate 100(1 − α) % interval is where
SS_E(λ) ≤ SS* = SS_E(λ̂)(1 + t²(α/2, ν)/ν), ν the residual degrees of freedom
(Montgomery, Design and Analysis of Experiments, §15.1.1) — the interval Design-Expert's
Box–Cox plot draws. A transform is advised only when λ = 1 lies outside it.
"""

from __future__ import annotations

import numpy as np
from scipy import optimize, stats

LAMBDA_RANGE = (-3.0, 3.0)


def scaled_transform(y: np.ndarray, lam: float) -> np.ndarray:
    """The geometric-mean-scaled Box–Cox transform y⁽λ⁾ of a positive response."""
    geometric_mean = np.exp(np.mean(np.log(y)))
    if abs(lam) < 1e-12:
        return geometric_mean * np.log(y)
    return (y ** lam - 1.0) / (lam * geometric_mean ** (lam - 1.0))


def residual_ss(exog: np.ndarray, y: np.ndarray, lam: float) -> float:
    """SS_E of the least-squares fit of y⁽λ⁾ on the model matrix ``exog``."""
    z = scaled_transform(y, lam)
    coefficients, *_ = np.linalg.lstsq(exog, z, rcond=None)
    return float(np.sum((z - exog @ coefficients) ** 2))


def box_cox_profile(exog: np.ndarray, y: np.ndarray, alpha: float = 0.05,
                    points: int = 121) -> dict:
    """ln SS_E(λ) over λ ∈ [−3, 3], the best λ, its interval (None where it runs past the
    range) and the advice; a note instead when the response is not positive or the model
    leaves no residual degree of freedom."""
    exog, y = np.asarray(exog, dtype=float), np.asarray(y, dtype=float)
    dof = len(y) - np.linalg.matrix_rank(exog)
    if np.any(y <= 0):
        return {"note": "the response has values ≤ 0, so it has no Box–Cox transform"}
    if dof < 1:
        return {"note": "the model leaves no residual degree of freedom"}
    grid = np.linspace(*LAMBDA_RANGE, points)
    ln_ss = np.array([np.log(residual_ss(exog, y, lam)) for lam in grid])

    def curve(lam: float) -> float:
        return float(np.log(residual_ss(exog, y, lam)))

    start = int(np.argmin(ln_ss))
    low, high = grid[max(start - 1, 0)], grid[min(start + 1, points - 1)]
    best = float(optimize.minimize_scalar(curve, bounds=(low, high), method="bounded",
                                          options={"xatol": 1e-6}).x)
    limit = curve(best) + float(np.log1p(stats.t.ppf(1 - alpha / 2, dof) ** 2 / dof))

    def crossing(end: float) -> float | None:
        if curve(end) <= limit:
            return None
        return float(optimize.brentq(lambda lam: curve(lam) - limit, *sorted((best, end))))

    ci_low, ci_high = crossing(LAMBDA_RANGE[0]), crossing(LAMBDA_RANGE[1])
    holds_one = (ci_low is None or ci_low <= 1.0) and (ci_high is None or 1.0 <= ci_high)
    low = f"{ci_low:.3g}" if ci_low is not None else f"below {LAMBDA_RANGE[0]:g}"
    high = f"{ci_high:.3g}" if ci_high is not None else f"above {LAMBDA_RANGE[1]:g}"
    interval = f"{100 * (1 - alpha):g} % interval of λ, {low} to {high}"
    return {"lambda": grid.tolist(), "ln_residual_ss": ln_ss.tolist(), "best_lambda": best,
            "ci_low": ci_low, "ci_high": ci_high, "ln_residual_ss_limit": limit,
            "current_lambda": 1.0, "alpha": alpha, "dof": int(dof),
            "advice": (f"no transform needed: λ = 1 lies inside the {interval}" if holds_one
                       else f"transform the response: λ = 1 lies outside the {interval}, "
                            f"best λ = {best:.3g}")}
