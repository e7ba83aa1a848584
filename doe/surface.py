"""A polynomial response surface in coded units: prediction, its variance and intervals.

Built from a least-squares fit (:func:`doe.regression.fit_model`) or from a
published equation (:meth:`ResponseSurface.from_equation`), so that the
optimiser treats both alike.  A surface fitted on a balanced randomized
complete block design (every block holds the same design points, e.g. every
point run once per specimen packing) also carries the between-block variance
(:class:`BlockVariance`), so that its prediction interval covers a new block.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import pandas as pd
from scipy import stats

from doe.errors import DoeError
from doe.terms import INTERCEPT, Term, model_matrix, parse_term


@dataclass(frozen=True)
class BlockVariance:
    """Between-block variance of a balanced RCBD (or of blocks orthogonal to the model) by
    the ANOVA method of moments.

    With b blocks of k runs, E[MS_blocks] = σ²_e + k·σ²_b and E[MS_E] = σ²_e, so
    σ²_b = max(0, (MS_blocks − MS_E)/k), MS_blocks = SS_blocks/(b − 1)
    (Montgomery, Design and Analysis of Experiments, 8th ed., 2013, ch. 4,
    RCBD with random blocks).  ``df`` is Satterthwaite's df of σ²_b,
    (MS_blocks − MS_E)² / (MS_blocks²/(b − 1) + MS_E²/df_E); ``None`` when
    σ²_b is truncated at 0.
    """

    n_blocks: int
    runs_per_block: int
    ms_blocks: float
    ms_error: float
    df_error: int

    @property
    def df_blocks(self) -> int:
        """b − 1."""
        return self.n_blocks - 1

    @property
    def variance(self) -> float:
        """σ²_b = max(0, (MS_blocks − MS_E)/k)."""
        return max(0.0, (self.ms_blocks - self.ms_error) / self.runs_per_block)

    @property
    def df(self) -> float | None:
        """Satterthwaite degrees of freedom of σ²_b (``None`` when σ²_b = 0)."""
        if self.variance <= 0:
            return None
        return float((self.ms_blocks - self.ms_error) ** 2
                     / (self.ms_blocks**2 / self.df_blocks + self.ms_error**2 / self.df_error))

    def as_dict(self) -> dict:
        """Plain-dict form (the ``between_block_variance`` of the analysis)."""
        return {"variance": self.variance, "df": self.df, "ms_blocks": self.ms_blocks,
                "df_blocks": self.df_blocks, "ms_error": self.ms_error,
                "df_error": self.df_error, "n_blocks": self.n_blocks,
                "runs_per_block": self.runs_per_block}


@dataclass(frozen=True)
class ResponseSurface:
    """ŷ(x) = b0 + Σ b_t·t(x) over the model terms, x in coded units.

    ``xtx_inv`` is (X'X)⁻¹ of the design that estimated the coefficients;
    ``residual_ms`` and ``df_resid`` give σ² and its degrees of freedom.  Without
    them the surface predicts but gives no intervals.  ``between_blocks`` is
    set for a surface fitted on a balanced block design; the surface then
    predicts for the average block.
    """

    factors: tuple[str, ...]
    terms: tuple[Term, ...]
    coefficients: np.ndarray
    xtx_inv: np.ndarray | None = None
    residual_ms: float | None = None
    df_resid: int | None = None
    between_blocks: BlockVariance | None = None

    @classmethod
    def from_equation(cls, factors: Sequence[str], coefficients: Mapping[str, float],
                      design: np.ndarray | None = None, residual_ms: float | None = None,
                      df_resid: int | None = None) -> ResponseSurface:
        """Surface from published coefficients ``{"Intercept": b0, "A": ..., "A:B": ...}``.

        ``design`` (coded runs that estimated it) supplies (X'X)⁻¹ for the
        prediction variance; term names may be compact (``AB``, ``A2``).
        """
        factors = tuple(factors)
        intercept = None
        terms, betas = [], []
        for name, value in coefficients.items():
            if name.strip() in (INTERCEPT, "intercept", "b0"):
                intercept = float(value)
                continue
            terms.append(parse_term(name, factors))
            betas.append(float(value))
        if intercept is None:
            raise DoeError("a published equation needs an 'Intercept' coefficient")
        xtx_inv = None
        if design is not None:
            x = model_matrix(pd.DataFrame(design, columns=list(factors)), terms).to_numpy()
            xtx_inv = np.linalg.inv(x.T @ x)
        return cls(factors, tuple(terms), np.array([intercept, *betas]), xtx_inv,
                   residual_ms, df_resid)

    @cached_property
    def _exponents(self) -> np.ndarray:
        """Exponent matrix (1 + terms) x factors; row 0 is the intercept."""
        index = {f: i for i, f in enumerate(self.factors)}
        table = np.zeros((len(self.terms) + 1, len(self.factors)))
        for row, term in enumerate(self.terms, start=1):
            for factor, power in term.powers:
                table[row, index[factor]] = power
        return table

    def _rows(self, coded) -> np.ndarray:
        points = np.atleast_2d(np.asarray(coded, dtype=float))
        if points.shape[1] != len(self.factors):
            raise DoeError(f"expected {len(self.factors)} coded values per point "
                           f"({', '.join(self.factors)}), got {points.shape[1]}")
        return np.prod(points[:, None, :] ** self._exponents[None, :, :], axis=2)

    def predict(self, coded) -> np.ndarray:
        """ŷ at coded points (array ``n x k`` or one point of length ``k``)."""
        return self._rows(coded) @ self.coefficients

    def variance_factor(self, coded) -> np.ndarray:
        """Unscaled prediction variance x'(X'X)⁻¹x (multiply by σ² for Var ŷ)."""
        if self.xtx_inv is None:
            raise DoeError("this surface has no design information for its variance")
        rows = self._rows(coded)
        return np.einsum("ij,jk,ik->i", rows, self.xtx_inv, rows)

    @property
    def has_intervals(self) -> bool:
        """True when prediction intervals can be computed."""
        return (self.xtx_inv is not None and self.residual_ms is not None
                and self.df_resid is not None and self.df_resid > 0)

    def prediction_variance(self, coded, new_block: bool | None = None, n: int = 1
                            ) -> tuple[np.ndarray, np.ndarray]:
        """Estimated Var(ȳ_new − ŷ) at coded points, ȳ_new the mean of ``n`` new runs
        there (Design-Expert's confirmation; one run by default), and its degrees of
        freedom.

        New runs (in one of the blocks seen, or no blocks): MS_E·(1/n + h) on df_E,
        h = x'(X'X)⁻¹x of the average-block surface.  New blocks (each run on a new
        specimen packing): σ²_e(1/n + h) + σ²_b(1/n + 1/b), estimated from the mean
        squares as V = (1/n + h − c)·MS_E + c·MS_blocks with c = (1/n + 1/b)/k, on
        Satterthwaite's
        df ν = V² / [((1 + h − c)·MS_E)²/df_E + (c·MS_blocks)²/(b − 1)]
        (Satterthwaite 1946, Biometrics Bulletin 2:110; Montgomery, Design and
        Analysis of Experiments, 8th ed., ch. 13, approximate tests and
        intervals from linear combinations of mean squares).  When σ²_b is
        truncated at 0 the new-block variance is the new-run one.  With few
        blocks and σ²_b dominant the approximation is slightly liberal (95 %
        intervals cover about 93–94 % with 3–4 blocks, by simulation).

        ``new_block=None`` means a new block whenever the surface has a
        between-block variance; ``True`` without one raises :class:`DoeError`.
        """
        if not self.has_intervals:
            raise DoeError("this surface has no residual variance for intervals")
        if new_block and self.between_blocks is None:
            raise DoeError("this surface has no between-block variance: it was fitted "
                           "without blocks, or on blocks that do not all hold the same "
                           "design points")
        if n < 1:
            raise DoeError(f"a prediction is for the mean of n ≥ 1 new runs, not {n}")
        h = self.variance_factor(coded)
        blocks = self.between_blocks if new_block is not False else None
        if blocks is None or blocks.variance <= 0:
            return self.residual_ms * (1.0 / n + h), np.full(h.shape, float(self.df_resid))
        c = (1.0 / n + 1.0 / blocks.n_blocks) / blocks.runs_per_block
        error_part = (1.0 / n + h - c) * blocks.ms_error
        block_part = c * blocks.ms_blocks
        variance = error_part + block_part
        df = variance**2 / (error_part**2 / blocks.df_error + block_part**2 / blocks.df_blocks)
        return variance, df

    def prediction_interval(self, coded, alpha: float = 0.05,
                            new_block: bool | None = None, n: int = 1) -> np.ndarray:
        """Two-sided 100(1−α) % interval for the mean of ``n`` new observations (one by
        default): ŷ ± t_ν·√V.

        V and ν from :meth:`prediction_variance`: for new runs ŷ ±
        t·√(MS_E(1/n + x'(X'X)⁻¹x)); by default, for a surface with a
        between-block variance, for runs on new blocks.
        """
        variance, df = self.prediction_variance(coded, new_block, n)
        half = stats.t.ppf(1 - alpha / 2, df) * np.sqrt(variance)
        yhat = self.predict(coded)
        return np.column_stack([yhat - half, yhat + half])

    def gradient(self, coded) -> np.ndarray:
        """∂ŷ/∂x at one coded point (analytic, term by term)."""
        point = dict(zip(self.factors, np.asarray(coded, dtype=float), strict=True))
        grad = np.zeros(len(self.factors))
        for term, beta in zip(self.terms, self.coefficients[1:], strict=True):
            for i, factor in enumerate(self.factors):
                powers = dict(term.powers)
                if factor not in powers:
                    continue
                value = beta * powers[factor] * point[factor] ** (powers[factor] - 1)
                for other, p in term.powers:
                    if other != factor:
                        value *= point[other] ** p
                grad[i] += value
        return grad
