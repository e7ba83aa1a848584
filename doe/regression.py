"""Least-squares polynomial models (statsmodels OLS) with Design-Expert outputs.

``fit_model`` returns everything a user reads off a Design-Expert analysis:
Type III ANOVA, fit statistics, coded coefficients with standard errors,
confidence intervals and VIFs, the equation in actual units, case diagnostics
and (for second-order models) the canonical analysis.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import pandas as pd
import statsmodels.api as sm
from scipy import stats
from statsmodels.stats.anova import anova_lm
from statsmodels.stats.outliers_influence import OLSInfluence, variance_inflation_factor

from doe.anova import ANOVA_COLUMNS, FitStatistics, anova_table, fit_statistics, lack_of_fit_rows
from doe.coding import Factor
from doe.equation import actual_equation
from doe.errors import DataError, ModelError, Problem
from doe.surface import BlockVariance, ResponseSurface
from doe.terms import INTERCEPT, ModelOrder, Term, model_matrix, model_terms


@dataclass(frozen=True)
class CanonicalAnalysis:
    """Stationary point x_s = −½ B⁻¹ b and the eigen-decomposition of B."""

    stationary_point: dict[str, float]
    predicted_at_stationary: float
    eigenvalues: list[float]
    eigenvectors: list[list[float]]
    nature: str
    inside_design_region: bool
    stationary_point_actual: dict[str, float] | None = None

    def as_dict(self) -> dict:
        """Plain-dict form."""
        return dict(self.__dict__)


@dataclass(frozen=True)
class ModelFit:
    """A fitted polynomial model and its analysis."""

    response: str
    factors: tuple[str, ...]
    terms: tuple[Term, ...]
    results: sm.regression.linear_model.RegressionResultsWrapper
    anova: pd.DataFrame
    statistics: FitStatistics
    coefficients: pd.DataFrame
    diagnostics: pd.DataFrame
    surface: ResponseSurface
    levels: tuple[Factor, ...] | None = None
    actual_coefficients: list[tuple[str, float]] | None = None
    canonical: CanonicalAnalysis | None = None
    eliminated: list[dict] = field(default_factory=list)
    between_blocks_note: str | None = None

    @property
    def term_names(self) -> list[str]:
        """Names of the model terms (intercept excluded)."""
        return [t.name for t in self.terms]


def block_dummies(data: pd.DataFrame, blocks: str) -> pd.DataFrame:
    """Treatment-coded block columns ``Block[level]`` (first sorted level is the base)."""
    labels = data[blocks].astype(str).to_numpy()
    levels = sorted(set(labels))
    if len(levels) < 2:
        raise DataError([Problem(None, blocks, "the block column has a single block")])
    return pd.DataFrame({f"Block[{lvl}]": (labels == lvl).astype(float) for lvl in levels[1:]})


def design_columns(data: pd.DataFrame, factors: Sequence[str], terms: Sequence[Term],
                   blocks: str | None) -> tuple[pd.DataFrame, np.ndarray, list[str]]:
    """Model matrix (Intercept, block columns, terms), coded settings and block names."""
    frame = data[list(factors)].reset_index(drop=True)
    x = model_matrix(frame, terms)
    block_columns: list[str] = []
    if blocks is not None:
        dummies = block_dummies(data.reset_index(drop=True), blocks)
        block_columns = list(dummies.columns)
        x = pd.concat([x.iloc[:, :1], dummies, x.iloc[:, 1:]], axis=1)
    return x, frame.to_numpy(dtype=float), block_columns


def fit_model(data: pd.DataFrame, factors: Sequence[str], response: str,
              terms: Sequence[Term] | ModelOrder, levels: Sequence[Factor] | None = None,
              alpha: float = 0.05, blocks: str | None = None) -> ModelFit:
    """Fit ``response ~ [blocks +] terms`` by OLS on coded factor columns of ``data``.

    ``terms`` is a list of :class:`Term` or ``"linear" | "2fi" | "quadratic"``.
    ``levels`` (factors with actual ranges) adds the equation in actual units.
    ``blocks`` names a column of block labels: blocks enter as treatment-coded
    columns (as R's ``lm`` codes them), their sum of squares is split off as in
    Design-Expert, and the surface predicts for the average block.  When every
    block holds the same design points (a balanced RCBD) the surface also
    carries the between-block variance (:class:`doe.surface.BlockVariance`) and
    its intervals cover a new block, and likewise when the blocks are orthogonal to the
    model (an orthogonally blocked design); otherwise ``between_blocks_note`` says why
    not and the intervals are for a new run in a block already seen.
    """
    factors = tuple(factors)
    if isinstance(terms, str):
        terms = model_terms(factors, terms)
    terms = tuple(terms)
    y = data[response].to_numpy(dtype=float)
    x, points, block_columns = design_columns(data, factors, terms, blocks)
    n, p = x.shape
    if n < p:
        raise ModelError(f"the model has {p} coefficients ({', '.join(x.columns)}) "
                         f"but only {n} runs; it needs at least {p}")
    rank = np.linalg.matrix_rank(x.to_numpy())
    if rank < p:
        raise ModelError(f"the design cannot estimate all {p} coefficients (rank {rank}): "
                         "some terms are aliased; use a smaller model")
    results = sm.OLS(y, x).fit()
    block_ss = 0.0
    if block_columns:
        block_ss = float(sm.OLS(y, x[[INTERCEPT, *block_columns]]).fit().ess)
    anova = anova_table(results, [t.name for t in terms], points,
                        x[block_columns].to_numpy(), block_ss)
    statistics = fit_statistics(results, block_ss, len(block_columns))
    between, note = None, None
    if blocks is not None:
        model_columns = [c for c in x.columns if c != INTERCEPT and c not in block_columns]
        between, note = _between_blocks(data[blocks], x[model_columns], block_ss, results)
    surface = _surface(results, x, factors, terms, block_columns, between)
    level_map = _levels_for(factors, levels)
    actual = (actual_equation(terms, surface.coefficients, level_map)
              if level_map is not None else None)
    return ModelFit(
        response=response, factors=factors, terms=terms, results=results, anova=anova,
        statistics=statistics, coefficients=_coefficient_table(results, x, alpha),
        diagnostics=_diagnostics(results, data.index), surface=surface,
        levels=tuple(level_map) if level_map else None, actual_coefficients=actual,
        canonical=canonical_analysis(surface, level_map), between_blocks_note=note,
    )


def _between_blocks(labels: pd.Series, terms: pd.DataFrame, block_ss: float, results
                    ) -> tuple[BlockVariance | None, str | None]:
    """The between-block variance when the blocks are orthogonal to the model, or why not.

    Orthogonal: every block holds as many runs, and has the same mean of every model term
    column as the others. A balanced randomized complete block design (every block the same
    design points) is, and so is an orthogonally blocked design such as
    :func:`doe.designs.box_behnken_blocks`. Then the block means differ only by block
    effect and error, and the blocks' sum of squares is the same adjusted or not.
    """
    labels = labels.astype(str).to_numpy()
    names = sorted(set(labels))
    sizes = {name: int(np.sum(labels == name)) for name in names}
    means = {name: terms.to_numpy(float)[labels == name].mean(axis=0) for name in names}
    first = names[0]
    scale = np.maximum(np.abs(terms.to_numpy(float)).max(axis=0), 1.0)
    for other in names[1:]:
        if sizes[other] != sizes[first] or np.any(
                np.abs(means[other] - means[first]) > 1e-9 * scale):
            return None, (f"blocks {first!r} and {other!r} are not orthogonal to the model "
                          f"({sizes[first]} and {sizes[other]} runs, or different means of "
                          "its terms): the between-block variance needs a balanced randomized "
                          "complete block design or an orthogonally blocked one, so intervals "
                          "are for a new run in a block already seen")
    df_resid = round(results.df_resid)
    if df_resid <= 0:
        return None, "no residual degrees of freedom: the between-block variance is not estimated"
    return BlockVariance(len(names), sizes[first], block_ss / (len(names) - 1),
                         float(results.ssr / df_resid), df_resid), None


def _surface(results, x: pd.DataFrame, factors, terms, block_columns,
             between: BlockVariance | None) -> ResponseSurface:
    """The fitted surface for the average block: b = L·β, Cov factor L(X'X)⁻¹L'."""
    p = x.shape[1]
    n_blocks = len(block_columns) + 1
    keep = [j for j, name in enumerate(x.columns) if name not in block_columns]
    contrast = np.zeros((len(keep), p))
    for row, j in enumerate(keep):
        contrast[row, j] = 1.0
    for name in block_columns:
        contrast[0, list(x.columns).index(name)] = 1.0 / n_blocks
    xtx_inv = np.linalg.inv(x.to_numpy().T @ x.to_numpy())
    df_resid = round(results.df_resid)
    mse = float(results.ssr / df_resid) if df_resid > 0 else None
    return ResponseSurface(factors, terms, contrast @ results.params.to_numpy(dtype=float),
                           contrast @ xtx_inv @ contrast.T, mse,
                           df_resid if df_resid > 0 else None, between)


def _levels_for(factors: Sequence[str], levels: Sequence[Factor] | None) -> list[Factor] | None:
    if levels is None:
        return None
    by_name = {f.name: f for f in levels}
    missing = [f for f in factors if f not in by_name]
    if missing:
        raise DataError([Problem(None, m, "no levels given for this factor") for m in missing])
    return [by_name[f] for f in factors]


def _coefficient_table(results, x: pd.DataFrame, alpha: float) -> pd.DataFrame:
    df_resid = round(results.df_resid)
    table = pd.DataFrame({"term": list(x.columns),
                          "estimate": results.params.to_numpy(dtype=float)})
    if df_resid > 0:
        ci = np.asarray(results.conf_int(alpha=alpha), dtype=float)
        table["std_error"] = results.bse.to_numpy(dtype=float)
        table["ci_low"] = ci[:, 0]
        table["ci_high"] = ci[:, 1]
        table["t_value"] = results.tvalues.to_numpy(dtype=float)
        table["p_value"] = results.pvalues.to_numpy(dtype=float)
    exog = x.to_numpy(dtype=float)
    table["vif"] = [None if name == INTERCEPT else float(variance_inflation_factor(exog, j))
                    for j, name in enumerate(x.columns)]
    return table


def _diagnostics(results, index) -> pd.DataFrame:
    influence = OLSInfluence(results)
    leverage = influence.hat_matrix_diag
    table = pd.DataFrame({
        "run": np.asarray(index),
        "actual": np.asarray(results.model.endog, dtype=float),
        "predicted": np.asarray(results.fittedvalues, dtype=float),
        "residual": np.asarray(results.resid, dtype=float),
        "leverage": leverage,
    })
    if results.df_resid > 1 and np.all(leverage < 1 - 1e-10):
        table["studentized_internal"] = influence.resid_studentized_internal
        table["studentized_external"] = influence.resid_studentized_external
        table["cooks_distance"] = influence.cooks_distance[0]
        table["dffits"] = influence.dffits[0]
    return table


def canonical_analysis(surface: ResponseSurface,
                       levels: Sequence[Factor] | None = None) -> CanonicalAnalysis | None:
    """Canonical analysis of a second-order surface; ``None`` for first-order models.

    With ŷ = b0 + x'b + x'Bx (B symmetric: B_ii = b_ii, B_ij = b_ij/2) the
    stationary point is x_s = −½B⁻¹b; the signs of B's eigenvalues tell a
    maximum (all negative), a minimum (all positive) or a saddle.
    """
    k = len(surface.factors)
    index = {f: i for i, f in enumerate(surface.factors)}
    b = np.zeros(k)
    big_b = np.zeros((k, k))
    second_order = False
    for term, beta in zip(surface.terms, surface.coefficients[1:], strict=True):
        powers = term.powers
        if term.degree == 1:
            b[index[powers[0][0]]] = beta
        elif term.degree == 2 and len(powers) == 1:
            big_b[index[powers[0][0]], index[powers[0][0]]] = beta
            second_order = True
        elif term.degree == 2:
            i, j = index[powers[0][0]], index[powers[1][0]]
            big_b[i, j] = big_b[j, i] = beta / 2.0
            second_order = True
        else:
            return None
    if not second_order or abs(np.linalg.det(big_b)) < 1e-12 * max(1.0, np.abs(big_b).max())**k:
        return None
    xs = -0.5 * np.linalg.solve(big_b, b)
    eigenvalues, eigenvectors = np.linalg.eigh(big_b)
    if np.all(eigenvalues < 0):
        nature = "maximum"
    elif np.all(eigenvalues > 0):
        nature = "minimum"
    else:
        nature = "saddle point"
    point = dict(zip(surface.factors, map(float, xs), strict=True))
    actual = ({f.name: float(f.to_actual(point[f.name])) for f in levels}
              if levels is not None else None)
    return CanonicalAnalysis(point, float(surface.predict(xs)[0]), list(map(float, eigenvalues)),
                             eigenvectors.T.tolist(), nature, bool(np.all(np.abs(xs) <= 1.0)),
                             actual)


def backward_elimination(data: pd.DataFrame, factors: Sequence[str], response: str,
                         start: Sequence[Term] | ModelOrder = "quadratic",
                         alpha_out: float = 0.1, levels: Sequence[Factor] | None = None,
                         blocks: str | None = None, alpha: float = 0.05) -> ModelFit:
    """Hierarchical backward elimination: drop the least significant removable term.

    A term is removable only when no higher-order term in the model contains it
    (so the model stays hierarchical); elimination stops when every removable
    term has p ≤ ``alpha_out``.  The dropped terms and their p-values are kept
    in ``ModelFit.eliminated``.
    """
    fit = fit_model(data, factors, response, start, levels, alpha, blocks)
    dropped: list[dict] = []
    while len(fit.terms) > 1:
        pvalues = dict(zip(fit.anova["source"], fit.anova["p_value"], strict=True))
        needed = {parent for t in fit.terms for parent in t.parents()}
        candidates = [t for t in fit.terms if t not in needed and pvalues.get(t.name) is not None]
        if not candidates:
            break
        worst = max(candidates, key=lambda t: pvalues[t.name])
        if pvalues[worst.name] <= alpha_out:
            break
        dropped.append({"term": worst.name, "p_value": float(pvalues[worst.name])})
        fit = fit_model(data, factors, response, [t for t in fit.terms if t != worst], levels,
                        alpha, blocks)
    return replace(fit, eliminated=dropped)


SEQUENTIAL_GROUPS = (("Linear", "linear"), ("2FI", "2fi"), ("Quadratic", "quadratic"))


def sequential_anova(data: pd.DataFrame, factors: Sequence[str], response: str,
                     blocks: str | None = None) -> pd.DataFrame:
    """Sequential (Type I) sums of squares of Block, Linear, 2FI and Quadratic groups.

    Each group's F uses the residual mean square of the largest estimable model,
    as R's ``anova`` of an ``rsm`` fit prints it (statsmodels ``anova_lm`` on the
    nested models) — not Design-Expert's "sequential model" table, which tests
    each order against its own residual.  Orders the design cannot estimate
    (aliased) end the table.  Residual, Lack of Fit and Pure Error follow.
    """
    y = data[response].to_numpy(dtype=float)
    base, points, block_columns = design_columns(data, factors, [], blocks)
    names = ["Block"] if block_columns else []
    models = [sm.OLS(y, base[["Intercept"]].to_numpy()).fit()]
    if block_columns:
        models.append(sm.OLS(y, base.to_numpy()).fit())
    for label, order in SEQUENTIAL_GROUPS:
        x, _, _ = design_columns(data, factors, model_terms(list(factors), order), blocks)
        if np.linalg.matrix_rank(x.to_numpy()) < x.shape[1]:
            break
        models.append(sm.OLS(y, x.to_numpy()).fit())
        names.append(label)
    table = anova_lm(*models)
    full = models[-1]
    df_resid = round(full.df_resid)
    rows = []
    for name, (_, row) in zip(names, table.iloc[1:].iterrows(), strict=True):
        rows.append({"source": name, "sum_sq": float(row["ss_diff"]), "df": round(row["df_diff"]),
                     "mean_sq": float(row["ss_diff"] / row["df_diff"]),
                     "f_value": float(row["F"]),
                     "p_value": float(stats.f.sf(row["F"], row["df_diff"], df_resid))})
    rows.append({"source": "Residual", "sum_sq": float(full.ssr), "df": df_resid,
                 "mean_sq": float(full.ssr / df_resid), "f_value": None, "p_value": None})
    rows.extend(lack_of_fit_rows(float(full.ssr), df_resid, points, y,
                                 base[block_columns].to_numpy() if block_columns else None))
    return pd.DataFrame(rows, columns=ANOVA_COLUMNS)
