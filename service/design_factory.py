"""Turn a design request into run specifications with the doe/ generators."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from doe.coding import Factor
from doe.designs import box_behnken, plackett_burman
from doe.errors import DataError, DoeError, Problem
from doe.steepest import equal_step_path
from service.schemas import DesignIn
from storage.studies import DesignSpec, RunSpec


def study_factor(row: dict) -> Factor:
    """A study's factor row as a :class:`doe.coding.Factor`."""
    return Factor(row["name"], row["low"], row["high"], scale=row["scale"], unit=row["unit"])


def make_runs(chosen: Sequence[Factor], coded, held: dict[str, float], seed: int,
              randomize: bool = True, specimen_seeds: Sequence[int] | None = None
              ) -> list[RunSpec]:
    """Run specifications of the coded points ``coded`` of the factors ``chosen``.

    Factors held fixed get their ``held`` actual value; see :func:`runs_of_points`.
    """
    coded = np.asarray(coded, dtype=float).reshape(-1, len(chosen))
    names = [f.name for f in chosen]
    points = []
    for row in coded:
        point = {n: float(v) for n, v in zip(names, row, strict=True)}
        actual = {f.name: float(f.to_actual(point[f.name])) for f in chosen} | held
        points.append((point, actual))
    return runs_of_points(points, seed, randomize, specimen_seeds)


def runs_of_points(points: Sequence[tuple[dict, dict]], seed: int, randomize: bool = True,
                   specimen_seeds: Sequence[int] | None = None) -> list[RunSpec]:
    """Run specifications of design points given as (coded, actual) dictionaries.

    Without ``specimen_seeds`` every run gets its own seed drawn from ``seed``; with them,
    every point is run once per seed (the same specimens at every point: common random
    numbers), and its replicates have consecutive standard orders.  The run order is
    randomised with ``seed`` unless ``randomize`` is false.
    """
    if specimen_seeds:
        expanded = [(point, actual, int(s)) for point, actual in points for s in specimen_seeds]
    else:
        seeds = np.random.SeedSequence(seed).generate_state(len(points))
        expanded = [(point, actual, int(s)) for (point, actual), s in zip(points, seeds,
                                                                          strict=True)]
    order = (np.random.default_rng(seed).permutation(len(expanded)) if randomize
             else np.arange(len(expanded)))
    position = np.argsort(order)
    return [RunSpec(i + 1, int(position[i]) + 1, point, actual, run_seed)
            for i, (point, actual, run_seed) in enumerate(expanded)]


def build_design(request: DesignIn, study_factors: Sequence[dict]) -> DesignSpec:
    """The design requested, with its coded matrix, runs and parameters.

    Factors of the study not in the design are held at ``request.hold`` (actual
    units) or at their mid-point.  Run order is randomised with ``request.seed``
    and every run gets its own seed drawn from it.
    """
    factors = {f["name"]: study_factor(f) for f in study_factors}
    names = request.factors or list(factors)
    unknown = [n for n in [*names, *request.hold] if n not in factors]
    if unknown:
        raise DataError([Problem(None, n, "not a factor of this study") for n in unknown])
    chosen = [factors[n] for n in names]
    parameters: dict = {}
    if request.kind == "plackett-burman":
        design = plackett_burman(names, n_runs=request.n_runs)
        coded = design.matrix()
        parameters = {"n_runs": design.n_runs, "dummies": list(design.dummies)}
    elif request.kind == "box-behnken":
        coded = box_behnken(names, request.center_points, request.replicates).matrix()
        parameters = {"center_points": request.center_points, "replicates": request.replicates}
    elif request.kind == "steepest-ascent":
        missing = [n for n in names if n not in request.effects]
        if missing:
            raise DataError([Problem(None, f"effects.{n}", "an effect sign is needed for "
                                                            "every factor of the path")
                             for n in missing])
        path = equal_step_path(chosen, request.effects, request.n_steps)
        coded = np.column_stack([f.to_coded(path[f.name].to_numpy()) for f in chosen])
        parameters = {"effects": request.effects, "n_steps": request.n_steps}
    else:
        if not request.runs:
            raise DoeError("a 'user' design needs its runs")
        table = pd.DataFrame(request.runs)
        absent = [n for n in names if n not in table.columns]
        if absent:
            raise DataError([Problem(None, f"runs.{n}", "column missing from the runs")
                             for n in absent])
        coded = np.column_stack([f.to_coded(table[f.name].to_numpy(dtype=float))
                                 for f in chosen])
    held = {n: float(request.hold.get(n, f.midpoint)) for n, f in factors.items()
            if n not in names}
    runs = make_runs(chosen, coded, held, request.seed, request.randomize)
    parameters |= {"seed": request.seed, "held": held}
    return DesignSpec(request.kind, names, np.asarray(coded, dtype=float).tolist(), runs,
                      parameters, request.external, request.max_attempts)
