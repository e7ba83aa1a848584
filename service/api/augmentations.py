"""A design augmented into a new one: its runs with results copied in, held fixed, and new
runs queued (or awaiting results) beside them: more packings for every point, the
fold-over of a two-level design, or axial and centre points that make it a central
composite design (:mod:`doe.augment`)."""

from __future__ import annotations

import numpy as np
from fastapi import HTTPException

from doe.augment import (
    axial_points,
    d_optimal_additions,
    fold_over,
    grid_candidates,
    rotatable_alpha,
)
from doe.errors import DataError, DoeError, Problem
from service.api.problems import found
from service.api.schemas import AugmentationIn
from service.workflows.design_factory import make_runs, packing_seeds, study_factor
from storage import studies
from storage.database import Database
from storage.studies import DesignSpec, RunSpec

TWO_LEVEL_KINDS = ("plackett-burman", "user")
KIND_AFTER = {"fold-over": None, "axial": "central-composite", "packings": None,
              "d-optimal": "d-optimal"}
MAX_GRID_FACTORS = 5  # a 3^k candidate grid of at most 243 points


def augment_design(database: Database, design_id: int, body: AugmentationIn) -> dict:
    """The augmented design, stored with the done runs' results copied: 404 without the
    design, 409 before any run is done, DataError naming a bad field."""
    design = found(studies.get_design(database, design_id), "design", design_id)
    study = studies.get_study(database, design["study_id"])
    done = [r for r in studies.run_results(database, design_id)
            if r["state"] == "succeeded" and r["responses"]]
    if not done:
        raise HTTPException(409, f"design {design_id} has no run with a result yet: "
                                 "augment it once some are done")
    factors = {f["name"]: study_factor(f) for f in study["factors"]}
    chosen = [factors[n] for n in design["factors"]]
    held = (design["parameters"] or {}).get("held") or {}
    points = np.array([[r["coded"][n] for n in design["factors"]] for r in done])
    seeds = sorted({r["seed"] for r in done})
    if body.kind == "packings":
        unique = np.unique(np.round(points, 12), axis=0)
        new_seeds = [s for s in packing_seeds(body.seed, body.packings + len(seeds))
                     if s not in seeds][:body.packings]
        runs = make_runs(chosen, unique, held, body.seed, True, new_seeds)
    elif body.kind == "d-optimal":
        if len(chosen) > MAX_GRID_FACTORS:
            raise DataError([Problem(None, "kind", f"a D-optimal augmentation searches the "
                                                  f"3^k grid of at most {MAX_GRID_FACTORS} "
                                                  f"factors; this design has {len(chosen)}")])
        new = d_optimal_additions(points, grid_candidates(len(chosen)), design["factors"],
                                  body.model, body.runs)
        runs = make_runs(chosen, new, held, body.seed, True,
                         point_seeds=[seeds[i % len(seeds)] for i in range(len(new))])
    else:
        if design["kind"] not in TWO_LEVEL_KINDS:
            raise DataError([Problem(None, "kind", f"a {body.kind} augments a two-level "
                                                  f"design, not a {design['kind']}")])
        try:
            new = (fold_over(points) if body.kind == "fold-over" else axial_points(
                len(chosen), body.alpha or rotatable_alpha(len(points)), body.center_points))
        except DoeError as err:
            raise DataError([Problem(None, "kind", str(err).removeprefix("kind: "))]) from err
        point_seeds = [seeds[i % len(seeds)] for i in range(len(new))]
        runs = make_runs(chosen, new, held, body.seed, True, point_seeds=point_seeds)
    copied = [RunSpec(0, 0, r["coded"], r["actual"], r["seed"],
                      {"responses": r["responses"], "curve": r["curve"],
                       "engine_version": r["engine_version"], "run_id": r["id"]})
              for r in done]
    ordered = [RunSpec(i + 1, i + 1, r.coded, r.actual, r.seed, r.copied)
               for i, r in enumerate([*copied, *runs])]
    kind = KIND_AFTER[body.kind] or design["kind"]
    parameters = {**(design["parameters"] or {}), "augmented_from": design_id,
                  "augmentation": body.model_dump()}
    coded = [[r.coded[n] for n in design["factors"]] for r in ordered]
    spec = DesignSpec(kind, list(design["factors"]), coded, ordered, parameters,
                      design["external"])
    return studies.get_design(database, studies.create_design(database, design["study_id"],
                                                              spec))
