"""Where a calibrated model and its measurements disagree, and which effect explains it.

Pure functions on arrays and DataFrames; the service feeds them simulated predictions.

**Residuals.** For each measured data point c (a test condition and a curve feature) with
replicates y_c1…y_cn and the model's prediction ŷ_c (the mean over its N packings, with
relative standard error CV_pack / √N, the between-packing coefficient of variation pooled
per test and feature by :func:`pooled_packing_cv`), the residual is the log ratio

    r_c = ln(ȳ_c / ŷ_c),      se(r_c) = √(CV_f² / n_c + CV_pack² / N)

(the delta method: the variance of the log of a mean is its squared CV over n).  It is
symmetric: a point measured at half the prediction and one at twice it are equally far,
and neither error depends on which of ȳ and ŷ is the larger.  The table also gives the
relative residual e^r − 1 = (ȳ − ŷ)/ŷ for reading.

The measurement error is pooled per feature: the coefficient of variation of a feature is
taken to be the same in every condition, estimated from all its replicates with
ν_f = Σ_c (n_c − 1) degrees of freedom (each condition's specimens are its own).  The
model's packing scatter is pooled per test and feature, but on N − 1 degrees of freedom:
every condition runs on the same N packings, so its conditions are not independent
estimates.  A few replicates
per condition give a poor variance each; pooled, the standardised residuals are close to
N(0, 1) under the null and the tests below hold their level.  Each point gets a two-sided
t test on ν_f degrees of freedom (Welch–Satterthwaite when the model's own error enters);
Holm's step-down procedure corrects for testing all points at once.

**Signatures.** A candidate effect k with parameters j = 1…p_k has a signature s_kj,c: the
log ratio of prediction c with parameter j at its probe value to the prediction with it
"off".  Its
explanation of the residuals is the weighted least-squares fit r ≈ S_k β (weights 1/se²),
with each β_j bounded to the parameter's physical range (β = 1 is the probe value).  Its
evidence is the partial F statistic F = ((RSS₀ − RSS_k)/p_k) against F(p_k, ν), ν the
smallest pooled degrees of freedom, with RSS₀ = Σ w r² the residual sum of the calibrated
model itself; the candidates' p-values are Holm-corrected.  Candidates are ranked by
Akaike's criterion with known variance, AIC_k = RSS_k + 2 p_k (AIC of no effect: RSS₀),
and BIC_k = RSS_k + p_k ln m is reported beside it.  A candidate is named only if it
explains the residuals: it is significant, leaves no significant lack of fit and leaves no
point disagreeing beyond measurement error.  When none does, nothing is named ("not
explained"): the best significant one by AIC is reported as partial, marked inadequate.
Two candidates that both explain the residuals cannot be told apart with these data;
:func:`separating_measurements` then says where their fitted patterns differ most.

**Detection limit.** A point's smallest move that the tests would see with 80 % power is
(t_{1−α/2m}(ν) + t_{0.8}(ν)) · se(r_c) in log units (Holm's first step is Bonferroni's
α/m): :func:`detection_limit`.  A finding of no disagreement states it.

**Confirmation.** A calibrated candidate is confirmed (:func:`confirmation`) under one
error model, the residuals before and after weighted with the same standard errors: the
fit must improve significantly (the extra sum of squares, F on p and m − p degrees of
freedom), what it leaves must be consistent with the error (χ² over the points' error,
F on m − p and ν), and its calibrated value must lie inside its range, not at a bound.

**Hold-out.** :func:`hold_out` calibrates the candidate on every condition but one and
predicts that one, each condition in turn: a candidate that stands in for something else
(a bond radius for a thicker stem) can be tuned to the conditions it is fitted to and
still miss the one left out, although over all of them what it leaves passes as error
(a single missed condition among many is diluted in the χ² over all points).  A condition
is tested where at least two others remain and place the parameters.

**Calibration.** :func:`fit_parameters` fits, per data point, a second-order response
surface of the prediction over a design in the effect's coded parameters (or a region of
it), then minimises
Σ (ln(ȳ_c / ŷ_c(x)) / se(r_c))² within the design region (bounded least squares),
with the Gauss–Newton covariance σ̂² (JᵀWJ)⁻¹, σ̂² = max(1, χ²_min / (m − p)).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import optimize, stats

from doe.errors import DoeError
from doe.surface import ResponseSurface
from doe.terms import model_matrix, model_terms


def holm(p_values, alpha: float) -> tuple[np.ndarray, np.ndarray]:
    """Holm's step-down test: which of ``p_values`` are rejected at family level ``alpha``,
    and their adjusted p-values (the arithmetic of statsmodels' ``multipletests``, which
    runs a full garbage collection on every call)."""
    p = np.asarray(p_values, dtype=float)
    order = np.argsort(p)
    ranked = p[order]
    steps = np.arange(len(p), 0, -1)
    kept = ranked > alpha / steps
    first_kept = np.flatnonzero(kept)[0] if kept.any() else len(p)
    kept[first_kept:] = True
    adjusted = np.minimum(np.maximum.accumulate(ranked * steps), 1.0)
    reject, p_adjusted = np.empty(len(p), dtype=bool), np.empty(len(p))
    reject[order], p_adjusted[order] = ~kept, adjusted
    return reject, p_adjusted


RESIDUAL_COLUMNS = ("condition", "feature", "n", "measured_mean", "measured_se", "predicted",
                    "predicted_se", "log_residual", "residual", "residual_se", "t", "df",
                    "p_value", "detectable", "p_adjusted", "significant")
POWER = 0.8  # of the detection limit


def pooled_cv(replicates: Mapping[tuple[str, str], Sequence[float]]
              ) -> dict[str, tuple[float, int]]:
    """Per feature, the pooled coefficient of variation and its degrees of freedom.

    ``replicates`` maps (condition, feature) to the replicate values.  CV_f² is the
    df-weighted mean of the points' (s/ȳ)²; points with one replicate add nothing.
    """
    sums: dict[str, list[float]] = {}
    for (_, feature), values in replicates.items():
        v = np.asarray(values, float)
        acc = sums.setdefault(feature, [0.0, 0])
        if len(v) > 1 and v.mean() != 0:
            acc[0] += (len(v) - 1) * (v.std(ddof=1) / abs(v.mean())) ** 2
            acc[1] += len(v) - 1
    return {f: (float(np.sqrt(s / df)) if df else float("nan"), int(df))
            for f, (s, df) in sums.items()}


def pooled_packing_cv(spread: Mapping[tuple[str, str], tuple[float, float, int]],
                      groups: Mapping[str, str]) -> dict[tuple[str, str], tuple[float, int]]:
    """The model's between-packing coefficient of variation, pooled per (group, feature).

    ``spread`` maps (condition, feature) to (mean, standard deviation, packings) of the
    model's prediction over its packings, ``groups`` each condition to its group (the
    test it is: a packing's scatter is a property of the test, the same at every speed or
    moisture).  CV² is the mean of the conditions' (s/ŷ)².  Every condition runs on the
    same packings, so the conditions of a group are not independent estimates: the pooled
    CV has the degrees of freedom of one condition, N − 1 (the most packings of any),
    not Σ (N − 1).  Conditions with one packing add nothing.
    """
    sums: dict[tuple[str, str], list[float]] = {}
    for (condition, feature), (mean, sd, n) in spread.items():
        acc = sums.setdefault((groups[condition], feature), [0.0, 0, 0])
        if n > 1 and mean != 0 and np.isfinite(sd):
            acc[0] += (sd / abs(mean)) ** 2
            acc[1] += 1
            acc[2] = max(acc[2], n - 1)
    return {k: (float(np.sqrt(s / count)) if count else 0.0, int(df))
            for k, (s, count, df) in sums.items()}


def detection_limit(se, df, points: int, alpha: float, power: float = POWER):
    """The smallest move of a point, in log units, that its t test at Holm's first step
    (α / points) would see with probability ``power``: (t_{1−α/2m}(ν) + t_power(ν))·se."""
    df = np.asarray(df, float)
    return (stats.t.ppf(1 - alpha / (2 * points), df) + stats.t.ppf(power, df)) * np.asarray(
        se, float)


def residual_table(replicates: Mapping[tuple[str, str], Sequence[float]],
                   predicted: Mapping[tuple[str, str], tuple[float, float, float]],
                   alpha: float = 0.05) -> pd.DataFrame:
    """Relative residuals with their uncertainty, t tests and Holm-adjusted p-values.

    ``predicted`` maps each measured (condition, feature) to (mean, standard error,
    degrees of freedom of that error) of the model's prediction: the error of a mean over
    packings, for a new specimen's population mean (0 and 0 for one packing).  Raises
    DoeError when a feature has no replicate degrees of freedom (its measurement error
    cannot be estimated), or when a mean is not positive (a log ratio needs both).
    """
    cv = pooled_cv(replicates)
    rows = []
    for (condition, feature), values in replicates.items():
        v = np.asarray(values, float)
        if (condition, feature) not in predicted:
            raise DoeError(f"measurement {condition}/{feature}: no prediction to compare with")
        mean_pred, se_pred, df_pred = predicted[(condition, feature)]
        f_cv, f_df = cv[feature]
        if f_df == 0:
            raise DoeError(f"feature {feature}: needs replicates (≥ 2 in some condition) "
                           "to estimate its measurement error")
        if not (mean_pred > 0 and np.isfinite(mean_pred)):
            raise DoeError(f"prediction {condition}/{feature} is {mean_pred}: a log ratio "
                           "needs a positive prediction")
        if not v.mean() > 0:
            raise DoeError(f"measurement {condition}/{feature}: its mean {v.mean()} is not "
                           "positive, so a log ratio is undefined")
        rel_meas, rel_pred = f_cv / np.sqrt(len(v)), se_pred / mean_pred
        se = float(np.hypot(rel_meas, rel_pred))
        df = welch_df(rel_meas, f_df, rel_pred, df_pred)
        log_residual = float(np.log(v.mean() / mean_pred))
        t = log_residual / se if se > 0 else np.inf * np.sign(log_residual)
        rows.append({"condition": condition, "feature": feature, "n": len(v),
                     "measured_mean": float(v.mean()),
                     "measured_se": float(rel_meas * v.mean()),
                     "predicted": float(mean_pred), "predicted_se": float(se_pred),
                     "log_residual": log_residual, "residual": float(np.expm1(log_residual)),
                     "residual_se": se, "t": float(t), "df": float(df),
                     "p_value": float(2 * stats.t.sf(abs(t), df))})
    table = pd.DataFrame(rows, columns=RESIDUAL_COLUMNS[:-2])
    table["detectable"] = np.expm1(detection_limit(table["residual_se"], table["df"],
                                                   max(len(table), 1), alpha))
    reject, adjusted = holm(table["p_value"], alpha)
    table["p_adjusted"] = adjusted
    table["significant"] = reject
    return table


def welch_df(se_a: float, df_a: float, se_b: float, df_b: float) -> float:
    """Welch–Satterthwaite degrees of freedom of a sum of two variances (se_b may be 0)."""
    if se_b == 0 or df_b <= 0:
        return float(df_a)
    return float((se_a**2 + se_b**2) ** 2 / (se_a**4 / df_a + se_b**4 / df_b))


def weighted_rms(residual, se) -> float:
    """The weighted RMS gap √(Σ w r² / Σ w), w = 1/se² (same units as r)."""
    r = np.asarray(residual, float)
    w = 1.0 / np.asarray(se, float) ** 2
    return float(np.sqrt(np.sum(w * r**2) / np.sum(w)))


@dataclass(frozen=True)
class Confirmation:
    """The tests of a calibrated candidate, the residuals before and after weighted with
    the same standard errors."""

    chi2_before: float
    chi2_after: float
    improvement_f: float
    improvement_p: float
    consistency_p: float
    dof: int
    at_bound: bool
    confirmed: bool

    def as_dict(self) -> dict:
        """JSON-ready form."""
        return dict(self.__dict__)


def confirmation(before, after, se, n_parameters: int, df_error: float, alpha: float,
                 at_bound: bool = False) -> Confirmation:
    """Whether a calibrated candidate explains the residuals ``before`` (log units), given
    what it leaves, ``after``, both weighted with the same ``se`` (one error model).

    With χ² = Σ (r / se)² over the m points and p calibrated parameters, it is confirmed
    when the fit improves significantly (F = ((χ²₀ − χ²₁)/p) / (χ²₁/(m − p)) on p and
    m − p degrees of freedom, the extra sum of squares), what is left is consistent with
    the error (χ²₁/(m − p) against F(m − p, ν), ν the error's degrees of freedom, p-value
    above ``alpha``), and the calibrated value is not at the bound of its range (a value
    at a bound may stand in for something the range does not hold).  With no degree of
    freedom left (m ≤ p) nothing can be confirmed.
    """
    w = 1.0 / np.asarray(se, float)
    chi0 = float(np.sum((np.asarray(before, float) * w) ** 2))
    chi1 = float(np.sum((np.asarray(after, float) * w) ** 2))
    dof = len(w) - n_parameters
    if dof < 1:
        return Confirmation(chi0, chi1, math.nan, math.nan, math.nan, dof, at_bound, False)
    gain = chi0 - chi1
    f = (gain / n_parameters) / (chi1 / dof) if chi1 > 0 else (math.inf if gain > 0 else 0.0)
    improvement_p = float(stats.f.sf(f, n_parameters, dof)) if gain > 0 else 1.0
    consistency_p = float(stats.f.sf(chi1 / dof, dof, df_error))
    confirmed = improvement_p < alpha and consistency_p > alpha and not at_bound
    return Confirmation(chi0, chi1, float(f), improvement_p, consistency_p, dof, at_bound,
                        confirmed)


@dataclass(frozen=True)
class SignatureFit:
    """One candidate's weighted least-squares explanation of the residuals."""

    name: str
    parameters: tuple[str, ...]
    beta: tuple[float, ...]
    rss_null: float
    rss: float
    f_statistic: float
    df: tuple[int, float]
    p_value: float
    aic: float
    bic: float
    explained_fraction: float
    fitted: tuple[float, ...]

    def as_dict(self) -> dict:
        """JSON-ready form."""
        return {"name": self.name, "parameters": list(self.parameters),
                "beta": list(self.beta), "rss_null": self.rss_null, "rss": self.rss,
                "f_statistic": self.f_statistic, "df": list(self.df),
                "p_value": self.p_value, "aic": self.aic, "bic": self.bic,
                "explained_fraction": self.explained_fraction}


def fit_signature(name: str, residual, se, signature, bounds, df_error: float,
                  parameters: Sequence[str] | None = None) -> SignatureFit:
    """Bounded WLS of the residuals on a candidate's signature columns, with a partial F.

    ``signature`` is m × p (one column per parameter), ``bounds`` p × 2 limits of β.
    """
    r = np.asarray(residual, float)
    w_sqrt = 1.0 / np.asarray(se, float)
    s = np.asarray(signature, float).reshape(len(r), -1)
    p = s.shape[1]
    lows, highs = np.asarray(bounds, float).reshape(p, 2).T
    rss_null = float(np.sum((w_sqrt * r) ** 2))
    active = np.any(s != 0, axis=0)
    beta = np.zeros(p)
    if active.any():
        solution = optimize.lsq_linear(s[:, active] * w_sqrt[:, None], r * w_sqrt,
                                       bounds=(lows[active], highs[active]))
        beta[active] = solution.x
    fitted = s @ beta
    rss = float(np.sum((w_sqrt * (r - fitted)) ** 2))
    gain = max(rss_null - rss, 0.0)
    f = gain / p
    m = len(r)
    return SignatureFit(name, tuple(parameters or [f"{name}[{j}]" for j in range(p)]),
                        tuple(float(b) for b in beta), rss_null, rss, float(f),
                        (p, float(df_error)), float(stats.f.sf(f, p, df_error)),
                        rss + 2 * p, rss + p * np.log(m),
                        gain / rss_null if rss_null > 0 else 0.0,
                        tuple(float(v) for v in fitted))


@dataclass(frozen=True)
class Ranking:
    """The candidates ranked by AIC, and what the evidence allows one to say: the effect
    named, those that cannot be told apart, or, when no candidate explains the residuals,
    the best partial one (``partial``, none named)."""

    fits: tuple[SignatureFit, ...]
    table: pd.DataFrame
    named: str | None
    indistinguishable: tuple[str, ...]
    verdict: str
    partial: str | None = None


def points_left_significant(residual, se, fitted, point_df, alpha: float) -> int:
    """How many points still disagree (two-sided t, Holm at ``alpha``) once a candidate's
    fitted pattern is taken off the residuals."""
    left = (np.asarray(residual, float) - np.asarray(fitted, float)) / np.asarray(se, float)
    p = 2 * stats.t.sf(np.abs(left), np.asarray(point_df, float))
    return int(holm(p, alpha)[0].sum())


def rank_candidates(residual, se, signatures: Mapping[str, tuple], df_error: float,
                    alpha: float = 0.05, point_df=None,
                    points_disagree: bool = True) -> Ranking:
    """Fit every candidate, Holm-correct their p-values, rank by AIC and decide.

    ``signatures`` maps a candidate to (m × p signature, p × 2 bounds, parameter names);
    ``point_df`` are the points' degrees of freedom (``df_error`` each when not given).
    With ``points_disagree`` false (no point disagrees beyond its error) nothing is named:
    a candidate explains a disagreement, and a joint pattern within the error is too weak
    evidence (when the model's packing error is shared by the points, the F tests read it
    as a pattern).
    A candidate *explains* the residuals when it is significant (Holm), adequate (what it
    leaves, RSS_k, passes the lack-of-fit test F = (RSS_k / (m − p_k)) against
    F(m − p_k, ν) at ``alpha``, one degree of freedom at least) and leaves no point
    significant (:func:`points_left_significant`).  Exactly one such candidate is named;
    two or more cannot be told apart.  When none explains them, nothing is named: the
    best significant candidate by AIC is the ``partial`` one, marked inadequate with its
    explained fraction (with those within ΔAIC < 2 of it in the verdict).
    """
    if not signatures:
        raise DoeError("rank_candidates needs at least one candidate")
    fits = [fit_signature(name, residual, se, sig, bounds, df_error, names)
            for name, (sig, bounds, names) in signatures.items()]
    _, adjusted = holm([f.p_value for f in fits], alpha)
    rss_null = fits[0].rss_null
    table = pd.DataFrame([{**{k: v for k, v in f.as_dict().items()
                              if k not in ("parameters", "beta", "df")},
                           "p_adjusted": a, "n_parameters": len(f.parameters)}
                          for f, a in zip(fits, adjusted, strict=True)])
    table["delta_aic"] = table["aic"] - table["aic"].min()
    akaike = np.exp(-0.5 * (np.append(table["aic"], rss_null) - table["aic"].min()))
    table["akaike_weight"] = (akaike / akaike.sum())[:-1]
    table = table.sort_values(["aic", "n_parameters"], kind="stable").reset_index(drop=True)
    m = len(np.asarray(residual))
    lack = np.maximum(m - table["n_parameters"].to_numpy(), 1)
    table["lack_of_fit_p"] = stats.f.sf(table["rss"] / lack, lack, df_error)
    table["adequate"] = table["lack_of_fit_p"] > alpha
    fits_in_order = tuple({f.name: f for f in fits}[n] for n in table["name"])
    df_points = np.full(m, float(df_error)) if point_df is None else point_df
    table["points_left_significant"] = [
        points_left_significant(residual, se, f.fitted, df_points, alpha)
        for f in fits_in_order]
    significant = table[table["p_adjusted"] < alpha]
    if not points_disagree:
        best = table.iloc[0]
        verdict = (f"no point disagrees beyond its error, so no candidate is named (best by "
                   f"AIC: {best['name']}, Holm-adjusted p = {best['p_adjusted']:.3g})")
        return Ranking(fits_in_order, table, None, (), verdict)
    if significant.empty:
        best = table.iloc[0]
        verdict = (f"no candidate explains the residuals significantly (best: {best['name']}, "
                   f"Holm-adjusted p = {best['p_adjusted']:.3g})")
        return Ranking(fits_in_order, table, None, (), verdict)
    explains = significant["adequate"] & (significant["points_left_significant"] == 0)
    explaining = tuple(significant["name"][explains])
    if len(explaining) >= 2:
        verdict = (f"{' and '.join(explaining)} each explain the residuals within "
                   f"measurement error; these data cannot tell them apart")
        return Ranking(fits_in_order, table, None, explaining, verdict)
    if not explaining:
        best = significant.iloc[0]
        close = list(significant["name"][(significant["aic"] - best["aic"] < 2.0)
                                         & (significant["name"] != best["name"])])
        left = int(best["points_left_significant"])
        verdict = (f"the best partial candidate, {best['name']}, explains "
                   f"{100 * best['explained_fraction']:.0f} % of the weighted residual sum "
                   f"of squares (Holm-adjusted p = {best['p_adjusted']:.3g}) but is "
                   f"inadequate: "
                   + ("its lack of fit is significant"
                      f" (p = {best['lack_of_fit_p']:.2g})" if not best["adequate"] else "")
                   + (" and " if not best["adequate"] and left else "")
                   + (f"{left} point(s) still disagree beyond measurement error" if left
                      else "")
                   + (f"; {' and '.join(close)} within ΔAIC < 2 of it" if close else ""))
        return Ranking(fits_in_order, table, None, (), verdict, partial=str(best["name"]))
    best = significant[significant["name"] == explaining[0]].iloc[0]
    others = table[table["name"] != best["name"]]["aic"]
    gap = float(others.min() - best["aic"]) if len(others) else float("inf")
    verdict = (f"{best['name']} explains {100 * best['explained_fraction']:.0f} % of the "
               f"weighted residual sum of squares (Holm-adjusted p = "
               f"{best['p_adjusted']:.3g}, AIC {gap:+.1f} to the next candidate), and "
               f"leaves no significant lack of fit and no point disagreeing")
    return Ranking(fits_in_order, table, str(best["name"]), (), verdict)


def separating_measurements(labels: Sequence[tuple[str, str]], patterns: Mapping[str, np.ndarray],
                            se) -> pd.DataFrame:
    """Unmeasured data points ranked by how far apart the candidates' predictions lie.

    ``patterns`` maps each indistinguishable candidate to its fitted relative change at
    the ``labels`` points; ``se`` is the relative error a measurement there would have.
    The score is the largest pairwise difference in units of ``se``; points where it is not
    finite (a prediction of 0) are left out.
    """
    names = list(patterns)
    values = np.column_stack([np.asarray(patterns[n], float) for n in names])
    spread = values.max(axis=1) - values.min(axis=1)
    table = pd.DataFrame({"condition": [c for c, _ in labels],
                          "feature": [f for _, f in labels],
                          **{f"change_{n}": values[:, i] for i, n in enumerate(names)},
                          "difference": spread, "separation": spread / np.asarray(se, float)})
    table = table[np.isfinite(table["separation"])]
    return table.sort_values("separation", ascending=False, kind="stable").reset_index(drop=True)


@dataclass(frozen=True)
class ParameterFit:
    """The calibrated coded parameters with their covariance and the surfaces' optimum,
    and each data point's surface error (``surface_se``, log units: how closely the
    quadratic surfaces reproduce the simulations they were fitted to), its log residual
    ln(ȳ/ŷ) at the optimum and its gradient ∂ln ŷ/∂x there (every point's, those left out
    of the fit too), and the rank of the fit's Jacobian (below the parameters' number
    when the points fitted cannot place them all)."""

    coded: np.ndarray
    covariance: np.ndarray
    chi2: float
    dof: int
    scale: float
    at_bound: tuple[bool, ...]
    surface_se: tuple[float, ...]
    residual: np.ndarray
    gradient: np.ndarray
    rank: int

    def interval(self, level: float = 0.95) -> np.ndarray:
        """Coded confidence intervals, one row (low, high) per parameter."""
        half = (stats.t.ppf(0.5 + level / 2, max(self.dof, 1))
                * np.sqrt(np.diag(self.covariance)))
        return np.column_stack([self.coded - half, self.coded + half])


def fit_parameters(coded_points, predictions, measured_mean, se_relative,
                   names: Sequence[str], lower=-1.0, upper=1.0, fitted=None) -> ParameterFit:
    """Calibrate coded parameters so that quadratic surfaces of the predictions hit the data.

    ``coded_points`` is n × k (the design points evaluated), ``predictions`` n × m (each
    point's prediction at the m data points), ``measured_mean`` and ``se_relative`` the
    data (length m), the error in log units.  Each data point's prediction gets a
    second-order surface (least squares on the design's model matrix), whose own error
    at the design points adds to the data's in the fit's weights and covariance (a rough
    surface cannot place the parameters more closely than it follows the simulations);
    the bounded least-squares minimum over [−1, 1]^k is searched from every design point.
    ``fitted`` (a mask of the m points, all by default) leaves points out of the fit; the
    residuals and gradients are still given at every point.
    """
    x = np.asarray(coded_points, float)
    y = np.asarray(predictions, float)
    k = x.shape[1]
    terms = model_terms(tuple(names), "quadratic")
    matrix = model_matrix(pd.DataFrame(x, columns=list(names)), terms).to_numpy()
    if np.linalg.matrix_rank(matrix) < matrix.shape[1]:
        raise DoeError(f"the calibration design ({len(x)} points) cannot estimate a "
                       f"second-order model in {k} parameters")
    coefficients = np.linalg.lstsq(matrix, y, rcond=None)[0]
    # each surface's own error at the design points, in log units (its residual
    # standard deviation on the design's residual degrees of freedom, 0 when saturated)
    spare = len(x) - matrix.shape[1]
    misfit = np.log(np.maximum(matrix @ coefficients, 1e-300) / np.maximum(y, 1e-300))
    surface_se = (np.sqrt(np.sum(misfit**2, axis=0) / spare) if spare > 0
                  else np.zeros(y.shape[1]))
    surfaces = [ResponseSurface(tuple(names), tuple(terms), coefficients[:, c])
                for c in range(y.shape[1])]
    target = np.asarray(measured_mean, float)
    se = np.hypot(np.asarray(se_relative, float), surface_se)  # the data's and the surfaces'
    used = np.ones(len(target), bool) if fitted is None else np.asarray(fitted, bool)

    def predict(point):
        return np.array([s.predict(point.reshape(1, -1))[0] for s in surfaces])

    def log_residual(point):
        # a quadratic surface may dip to 0 far from its data: held just above it
        return np.log(target / np.maximum(predict(point), 1e-9 * target))

    def standardised(point):
        return (log_residual(point) / se)[used]

    best = None
    low = np.broadcast_to(np.asarray(lower, float), (k,))
    high = np.broadcast_to(np.asarray(upper, float), (k,))
    for start in x:
        result = optimize.least_squares(standardised, np.clip(start, low, high),
                                        bounds=(low, high))
        if best is None or result.cost < best.cost:
            best = result
    chi2 = float(2 * best.cost)
    dof = int(used.sum()) - k
    scale = max(1.0, chi2 / dof) if dof > 0 else 1.0
    jac = best.jac
    covariance = scale * np.linalg.pinv(jac.T @ jac)
    at_bound = tuple(bool(v < lo + 1e-6 or v > hi - 1e-6)
                     for v, lo, hi in zip(best.x, low, high, strict=True))
    step = 1e-6 * np.eye(k)
    gradient = np.column_stack([(log_residual(best.x - h) - log_residual(best.x + h)) / 2e-6
                                for h in step])
    return ParameterFit(best.x, covariance, chi2, dof, scale, at_bound,
                        tuple(float(v) for v in surface_se), log_residual(best.x), gradient,
                        int(np.linalg.matrix_rank(jac)))


HOLD_OUT_CONDITIONS = 2  # conditions a hold-out calibrates on, at least


@dataclass(frozen=True)
class HoldOut:
    """Each condition predicted from the candidate calibrated on the others: the conditions
    tested (those whose others place every parameter), each one's p-value, whether it is
    rejected (Holm, or ``outside``: calibrated on the others the parameters leave the
    calibration region), and the conditions that could not be tested."""

    tested: tuple[str, ...]
    p_values: tuple[float, ...]
    rejected: tuple[bool, ...]
    outside: tuple[bool, ...]
    untestable: tuple[str, ...]

    @property
    def passed(self) -> bool:
        """No condition is mispredicted by the calibration on the others (true too when
        none could be tested: then the hold-out has no evidence either way)."""
        return not any(self.rejected)

    def as_dict(self) -> dict:
        """JSON-ready form, with ``passed``."""
        return {**self.__dict__, "passed": self.passed}


def hold_out(coded_points, predictions, measured_mean, se_relative, names: Sequence[str],
             groups: Sequence[str], df_error: float, alpha: float, lower=-1.0,
             upper=1.0) -> HoldOut:
    """Calibrate on every condition (``groups``, one label per data point) but one and
    predict that one, for each condition in turn (a cross-validation of the calibration).

    A candidate that only stands in for something else, fitted where it can compensate,
    misses a condition it was not fitted to. For the held-out points, with r their log
    residuals at the other conditions' optimum, G their gradients and Σ that optimum's
    covariance, V = diag(se²) + G Σ Gᵀ (the data's and surfaces' error and the
    calibration's) and χ² = rᵀ V⁻¹ r; χ²/m on m and ν = ``df_error`` degrees of freedom
    gives the p-value, and Holm's procedure over the conditions at ``alpha`` the
    rejections. A calibration on the others that ends at a bound of the region which is
    not the range's own (a refinement window around the optimum of all conditions, the
    held-out one among them) would be held near that optimum: the condition is rejected
    as ``outside`` instead. A condition is tested only where at least HOLD_OUT_CONDITIONS others
    remain and place every parameter (more points than parameters, a fit of full rank, and
    each parameter's 95 % spread from their errors narrower than the region):
    calibrated on one condition alone, a rig's own surfaces decide, and on the unit
    specimen's rough surfaces the true core bond radius ratio, calibrated on shear, missed
    tension (p = 0.0014).
    """
    labels = np.asarray(groups)
    k = np.asarray(coded_points).shape[1]
    low = np.broadcast_to(np.asarray(lower, float), (k,))
    high = np.broadcast_to(np.asarray(upper, float), (k,))
    tested, p_values, outside, untestable = [], [], [], []
    conditions = list(dict.fromkeys(labels.tolist()))
    for group in conditions:
        out = labels == group
        if len(conditions) - 1 < HOLD_OUT_CONDITIONS or np.count_nonzero(~out) <= k:
            untestable.append(group)
            continue
        fit = fit_parameters(coded_points, predictions, measured_mean, se_relative, names,
                             lower, upper, fitted=~out)
        # the parameters' 95 % spread from the others' errors alone (not scaled by their
        # misfit, nor widened by few degrees of freedom): wider than the region, unplaced
        spread = 2.0 * 1.96 * np.sqrt(np.diag(fit.covariance) / fit.scale)
        if fit.rank < k or np.any(spread > high - low):
            untestable.append(group)
            continue
        pinned = bool(np.any(((fit.coded <= low + 1e-6) & (low > -1.0 + 1e-9))
                             | ((fit.coded >= high - 1e-6) & (high < 1.0 - 1e-9))))
        se = np.hypot(np.asarray(se_relative, float), fit.surface_se)[out]
        g = fit.gradient[out]
        v = np.diag(se**2) + g @ fit.covariance @ g.T
        r = fit.residual[out]
        chi2 = float(r @ np.linalg.solve(v, r))
        m = int(np.count_nonzero(out))
        tested.append(group)
        p_values.append(float(stats.f.sf(chi2 / m, m, df_error)))
        outside.append(pinned)
    rejected = holm(p_values, alpha)[0] if p_values else np.zeros(0, bool)
    return HoldOut(tuple(tested), tuple(p_values),
                   tuple(bool(r or o) for r, o in zip(rejected, outside, strict=True)),
                   tuple(outside), tuple(untestable))
