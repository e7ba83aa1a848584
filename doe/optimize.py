"""Multi-response optimisation by Derringer–Suich desirability.

Individual desirabilities (Derringer & Suich 1980, J. Quality Technology 12:214):

* maximise:  d = ((y − L)/(U − L))^w, 0 below L, 1 above U
* minimise:  d = ((U − y)/(U − L))^w, 1 below L, 0 above U
* target T:  d = ((y − L)/(T − L))^s for L ≤ y ≤ T, ((U − y)/(U − T))^t for T ≤ y ≤ U, else 0
* in range:  d = 1 for L ≤ y ≤ U, else 0

Overall D = (Π d_i^{r_i})^{1/Σ r_i} with importances r_i.  The search is a
seeded multistart (Sobol starts, bounded Nelder–Mead on −D plus a small
penalty outside the limits so that no start is stuck on a flat zero), then a
projection onto ŷ = T for target goals (SLSQP).  When many settings reach
D = 1, the solution with the smallest prediction variance x'(X'X)⁻¹x is
found (SLSQP under the same goals) and offered first.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from scipy import optimize as sciopt
from scipy.stats import qmc

from doe.coding import Factor
from doe.errors import DoeError
from doe.surface import ResponseSurface

GoalKind = Literal["target", "maximize", "minimize", "in-range"]
EXACT = 1e-9


@dataclass(frozen=True)
class Goal:
    """What one response should do; ``lower``/``upper`` are the limits L and U."""

    response: str
    kind: GoalKind
    lower: float
    upper: float
    target: float | None = None
    weight_lower: float = 1.0
    weight_upper: float = 1.0
    importance: float = 3.0

    def __post_init__(self) -> None:
        if self.kind not in ("target", "maximize", "minimize", "in-range"):
            raise DoeError(f"goal for {self.response!r}: kind must be target, maximize, "
                           f"minimize or in-range, not {self.kind!r}")
        if not self.upper > self.lower:
            raise DoeError(f"goal for {self.response!r}: upper limit {self.upper:g} must "
                           f"exceed lower limit {self.lower:g}")
        if self.kind == "target" and (self.target is None
                                      or not self.lower <= self.target <= self.upper):
            raise DoeError(f"goal for {self.response!r}: the target must lie within "
                           f"[{self.lower:g}, {self.upper:g}]")
        if min(self.weight_lower, self.weight_upper, self.importance) <= 0:
            raise DoeError(f"goal for {self.response!r}: weights and importance must be > 0")

    def desirability(self, y) -> np.ndarray:
        """Derringer–Suich individual desirability of predicted value(s) ``y``."""
        y = np.asarray(y, dtype=float)
        lo, hi = self.lower, self.upper
        if self.kind == "maximize":
            d = np.clip((y - lo) / (hi - lo), 0, 1) ** self.weight_lower
        elif self.kind == "minimize":
            d = np.clip((hi - y) / (hi - lo), 0, 1) ** self.weight_upper
        elif self.kind == "in-range":
            d = ((y >= lo) & (y <= hi)).astype(float)
        else:
            t = self.target
            below = np.clip((y - lo) / (t - lo), 0, 1) ** self.weight_lower if t > lo else \
                (y >= lo).astype(float)
            above = np.clip((hi - y) / (hi - t), 0, 1) ** self.weight_upper if hi > t else \
                (y <= hi).astype(float)
            d = np.where(y <= t, below, above)
        return np.asarray(d, dtype=float)

    def outside(self, y: float) -> float:
        """How far ``y`` lies outside [L, U], relative to U − L (0 inside)."""
        return max(self.lower - y, y - self.upper, 0.0) / (self.upper - self.lower)


@dataclass(frozen=True)
class Solution:
    """One optimum: coded and actual settings, predictions and desirability."""

    coded: dict[str, float]
    actual: dict[str, float] | None
    predicted: dict[str, float]
    prediction_interval: dict[str, list[float]] | None
    desirability: float
    individual_desirability: dict[str, float]
    variance_factor: float | None
    robust: bool = False

    def as_dict(self) -> dict:
        """Plain-dict form."""
        return dict(self.__dict__)


@dataclass(frozen=True)
class OptimizationResult:
    """Ranked solutions (best first) and notes about the solution set."""

    solutions: list[Solution]
    many_exact: bool
    notes: list[str] = field(default_factory=list)


class _Problem:
    def __init__(self, surfaces: Mapping[str, ResponseSurface], goals: Sequence[Goal],
                 factors: Sequence[str]):
        self.goals = list(goals)
        self.factors = list(factors)
        self.surfaces = {}
        for goal in self.goals:
            if goal.response not in surfaces:
                raise DoeError(f"no model for response {goal.response!r}")
            surface = surfaces[goal.response]
            unknown = [f for f in surface.factors if f not in self.factors]
            if unknown:
                raise DoeError(f"the model of {goal.response!r} uses factors {unknown} that "
                               "are not optimised")
            self.surfaces[goal.response] = surface
        total = sum(g.importance for g in self.goals)
        self.exponents = [g.importance / total for g in self.goals]

    def _point_for(self, surface: ResponseSurface, x: np.ndarray) -> np.ndarray:
        point = np.zeros(len(surface.factors))
        for value, name in zip(x, self.factors, strict=True):
            if name in surface.factors:
                point[surface.factors.index(name)] = value
        return point

    def predictions(self, x: np.ndarray) -> dict[str, float]:
        return {g.response: float(self.surfaces[g.response].predict(
            self._point_for(self.surfaces[g.response], x))[0]) for g in self.goals}

    def individual(self, x: np.ndarray) -> dict[str, float]:
        y = self.predictions(x)
        return {g.response: float(g.desirability(y[g.response])) for g in self.goals}

    def overall(self, x: np.ndarray) -> float:
        d = self.individual(x)
        return float(np.prod([d[g.response] ** e for g, e in zip(self.goals, self.exponents,
                                                                strict=True)]))

    def search_objective(self, x: np.ndarray) -> float:
        y = self.predictions(x)
        penalty = sum(g.outside(y[g.response]) for g in self.goals)
        return -self.overall(x) + 1e-3 * penalty

    def variance(self, x: np.ndarray) -> float | None:
        values = []
        for surface in self.surfaces.values():
            if surface.xtx_inv is None:
                return None
            values.append(float(surface.variance_factor(self._point_for(surface, x))[0]))
        return max(values)

    def _gradient(self, surface: ResponseSurface, x: np.ndarray) -> np.ndarray:
        full = surface.gradient(self._point_for(surface, x))
        return np.array([full[surface.factors.index(f)] if f in surface.factors else 0.0
                         for f in self.factors])

    def target_constraints(self) -> list[dict]:
        out = []
        for g in self.goals:
            if g.kind == "target":
                surface = self.surfaces[g.response]
                out.append({"type": "eq",
                            "fun": lambda x, s=surface, t=g.target:
                            float(s.predict(self._point_for(s, x))[0]) - t,
                            "jac": lambda x, s=surface: self._gradient(s, x)})
        return out


def optimize(surfaces: Mapping[str, ResponseSurface], goals: Sequence[Goal],
             factors: Sequence[str] | None = None,
             bounds: Mapping[str, tuple[float, float]] | None = None,
             levels: Sequence[Factor] | None = None, n_starts: int = 32, seed: int = 0,
             alpha: float = 0.05, max_solutions: int = 10,
             near: Mapping[str, float] | None = None) -> OptimizationResult:
    """Maximise overall desirability over the coded box; return ranked solutions.

    ``bounds`` default to the design region [−1, +1] for every factor.
    ``levels`` adds actual-unit settings.  Deterministic for a given ``seed``.
    ``near`` (coded): one solution instead, the point meeting the target goals that lies
    nearest it (a correction that should move the settings as little as possible); a
    search from it when the target cannot be met exactly.
    """
    if not goals:
        raise DoeError("optimisation needs at least one goal")
    if factors is None:
        factors = list(dict.fromkeys(f for g in goals if g.response in surfaces
                                     for f in surfaces[g.response].factors))
    problem = _Problem(surfaces, goals, list(factors))
    box = np.array([(bounds or {}).get(f, (-1.0, 1.0)) for f in factors], dtype=float)
    if np.any(box[:, 1] <= box[:, 0]):
        raise DoeError("each factor bound needs low < high")
    if near is not None:
        start = np.clip(np.array([near[f] for f in factors], float), box[:, 0], box[:, 1])
        x = _polish(problem, start, box)
        if problem.overall(x) < 1 - EXACT:
            x = _polish(problem, _search(problem, x, box), box)
        note = ("the solution nearest the given settings that meets the goals"
                if problem.overall(x) >= 1 - EXACT else
                "the goals cannot all be met: the best solution found from the given settings")
        return OptimizationResult([_solution(problem, x, levels, alpha, robust=False)], False,
                                  [note])
    starts = qmc.scale(qmc.Sobol(len(factors), scramble=True, seed=seed).random(n_starts),
                       box[:, 0], box[:, 1])
    starts = np.vstack([box.mean(axis=1), starts])
    found = [_polish(problem, _search(problem, s, box), box) for s in starts]
    candidates = _distinct(found, problem)
    exact = [x for x in candidates if problem.overall(x) >= 1 - EXACT]
    notes: list[str] = []
    many_exact = len(exact) > 1
    robust_point = None
    if many_exact:
        notes.append(f"{len(exact)} of {len(starts)} starts reached desirability 1 at "
                     "different settings: the goals are met on a whole surface of settings, "
                     "not at one point")
        robust_point = _most_robust(problem, exact, box)
        if robust_point is not None:
            notes.append("the first solution is the one with the smallest prediction variance "
                         "x'(X'X)^-1 x among those meeting every goal")
        else:
            notes.append("no design information: solutions are not ranked by robustness")
    ranked = sorted(candidates, key=lambda x: (-round(problem.overall(x), 9),
                                               problem.variance(x) or 0.0))
    if robust_point is not None:
        ranked = [robust_point, *[x for x in ranked
                                  if np.linalg.norm(x - robust_point) > 1e-3]]
    solutions = [_solution(problem, x, levels, alpha, robust=(robust_point is not None
                                                              and i == 0))
                 for i, x in enumerate(ranked[:max_solutions])]
    return OptimizationResult(solutions, many_exact, notes)


def _search(problem: _Problem, start: np.ndarray, box: np.ndarray) -> np.ndarray:
    result = sciopt.minimize(problem.search_objective, start, method="Nelder-Mead",
                             bounds=box, options={"xatol": 1e-6, "fatol": 1e-10,
                                                  "maxiter": 2000})
    return np.clip(result.x, box[:, 0], box[:, 1])


def _polish(problem: _Problem, x: np.ndarray, box: np.ndarray) -> np.ndarray:
    """Project onto ŷ = T for target goals, staying as close to ``x`` as possible."""
    constraints = problem.target_constraints()
    if not constraints:
        return x
    result = sciopt.minimize(lambda z: float(np.sum((z - x) ** 2)), x, method="SLSQP",
                             jac=lambda z: 2.0 * (z - x), bounds=box, constraints=constraints,
                             options={"ftol": 1e-12, "maxiter": 200})
    if result.success and problem.overall(result.x) >= problem.overall(x):
        return np.clip(result.x, box[:, 0], box[:, 1])
    return x


def _most_robust(problem: _Problem, exact: list[np.ndarray], box: np.ndarray
                 ) -> np.ndarray | None:
    if problem.variance(exact[0]) is None:
        return None
    constraints = problem.target_constraints() + [
        {"type": "ineq", "fun": lambda z, g=g: problem.individual(z)[g.response] - (1 - EXACT)}
        for g in problem.goals if g.kind != "target"]
    exact = sorted(exact, key=problem.variance)
    best = exact[0]
    for start in exact[:8]:
        result = sciopt.minimize(problem.variance, start, method="SLSQP", bounds=box,
                                 constraints=constraints, options={"ftol": 1e-12,
                                                                   "maxiter": 500})
        z = np.clip(result.x, box[:, 0], box[:, 1])
        if problem.overall(z) >= 1 - EXACT and problem.variance(z) < problem.variance(best):
            best = z
    return best


def _distinct(points: list[np.ndarray], problem: _Problem, radius: float = 0.05
              ) -> list[np.ndarray]:
    ordered = sorted(points, key=lambda x: -problem.overall(x))
    kept: list[np.ndarray] = []
    for x in ordered:
        if all(np.linalg.norm(x - k) > radius for k in kept):
            kept.append(x)
    return kept


def _solution(problem: _Problem, x: np.ndarray, levels: Sequence[Factor] | None,
              alpha: float, robust: bool) -> Solution:
    coded = {f: float(v) for f, v in zip(problem.factors, x, strict=True)}
    actual = None
    if levels is not None:
        by_name = {f.name: f for f in levels}
        actual = {f: float(by_name[f].to_actual(v)) for f, v in coded.items() if f in by_name}
    intervals = {}
    for g in problem.goals:
        surface = problem.surfaces[g.response]
        if surface.has_intervals:
            lo, hi = surface.prediction_interval(problem._point_for(surface, x), alpha)[0]
            intervals[g.response] = [float(lo), float(hi)]
    return Solution(coded, actual, problem.predictions(x), intervals or None,
                    problem.overall(x), problem.individual(x), problem.variance(x), robust)
