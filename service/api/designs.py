"""Turn a design request of the API into run specifications with the doe/ generators."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from doe.designs import box_behnken, plackett_burman
from doe.errors import DataError, DoeError, Problem
from doe.steepest import equal_step_path
from service.api.schemas import DesignIn
from service.workflows.design_factory import make_runs, study_factor
from storage.studies import DesignSpec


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
