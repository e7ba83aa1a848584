"""The request body of a discrepancy analysis: the calibrated model, the measured
conditions and the analysis's options."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import Field, model_validator

from dem_core.simulate import FIDELITIES
from service.workflows.fields import Seed, Strict

# The features a condition's curve gives (dem_core.simulate.responses_of). Unless a request
# names its own, the first four are read: on a curve with one peak the first peak repeats
# the peak, so it is asked for where a curve has two (a core failing before its skin).
FEATURES = ("peak_force_n", "displacement_at_peak_m", "initial_stiffness_n_per_m",
            "work_to_failure_j", "first_peak_force_n", "displacement_at_first_peak_m")
DEFAULT_FEATURES = FEATURES[:4]
Feature = Literal[FEATURES]  # type: ignore[valid-type]


class ConditionIn(Strict):
    """A test condition: the study's rig, specimen and effects with these keys replaced.

    ``effects`` are condition variables of the model, such as
    ``{"moisture.content_percent": 40}``; ``rig`` e.g. ``{"kind": "tension",
    "loading_speed_m_s": 0.8}``.
    """

    name: str = Field(min_length=1, max_length=100, pattern=r"^[^,]+$")
    rig: dict[str, Any] = Field(default_factory=dict)
    specimen: dict[str, Any] = Field(default_factory=dict)
    effects: dict[str, float] = Field(default_factory=dict)


class CurveIn(Strict):
    """A measured force–displacement curve (SI units)."""

    displacement_m: list[float] = Field(min_length=3, max_length=100_000)
    force_n: list[float] = Field(min_length=3, max_length=100_000)


class GeometryIn(Strict):
    """The measured specimens' mean geometry (SI units), to compare with the model's."""

    diameter_m: float | None = Field(default=None, gt=0, le=1.0)
    length_m: float | None = Field(default=None, gt=0, le=10.0)


class MeasurementIn(ConditionIn):
    """A measured condition: replicate feature values and/or whole curves, and the
    specimens' measured ``geometry`` (the model keeps its own unless ``specimen`` sets
    it; the finding compares the two)."""

    replicates: list[dict[str, float]] = Field(default_factory=list, max_length=1000)
    curves: list[CurveIn] = Field(default_factory=list, max_length=1000)
    geometry: GeometryIn | None = None


class ModelIn(Strict):
    """The calibrated model: a finished campaign's optimum, or the factor values."""

    campaign_id: int | None = Field(default=None, ge=1, le=2**63 - 1)
    parameters: dict[str, float] = Field(default_factory=dict)

    @model_validator(mode="after")
    def _one(self) -> ModelIn:
        if self.campaign_id is None and not self.parameters:
            raise ValueError("give campaign_id or parameters")
        return self


class DiscrepancyIn(Strict):
    """A discrepancy analysis: residuals, candidate effects, the named effect added."""

    model: ModelIn
    measurements: list[MeasurementIn] = Field(min_length=1, max_length=200)
    extra_conditions: list[ConditionIn] = Field(default_factory=list, max_length=50)
    features: list[Feature] | None = None
    candidates: list[str] | None = Field(default=None, min_length=1)
    add: str = "auto"
    retune: list[str] = Field(default_factory=list, max_length=4)
    retune_fraction: float = Field(default=0.2, gt=0, lt=1)
    refinements: int = Field(default=1, ge=0, le=3)
    max_tested: int = Field(default=3, ge=1, le=6)
    # model packings per condition: 4 keeps null data on fresh packings quiet in ≥ 19 of
    # 20 (benchmarks.discrepancy_false_alarms); 1 only when the data are the model's own
    specimens: int = Field(default=4, ge=1, le=20)
    seed: Seed = 0
    alpha: float = Field(default=0.05, gt=0, lt=0.5)
    # the resolution of every condition (the study's when unset; never a coarser one)
    fidelity: Literal[tuple(FIDELITIES)] | None = None  # type: ignore[valid-type]
    # the move (per cent) that the finding's "what would help" asks to bring into view
    detect_percent: float = Field(default=10.0, gt=0, le=100)
    max_attempts: int = Field(default=3, ge=1, le=20)
