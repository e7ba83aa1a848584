"""Quasi-static run control: is a run slow enough, and how fast may the next one go.

A lab test is quasi-static; an explicit DEM run is only when its loading spans many
periods of the specimen's lowest structural mode T₁ (reference note on quasi-static tests,
sections 1–3). The criterion, checked on every run:

* the time to the peak force spans at least ``MIN_PERIODS`` = 10 periods T₁, and
* the kinetic energy of the free particles is at most 1 % of the external work at the
  last sample before failure began.

T₁ is the specimen's own, from its simulated initial stiffness k and its mass: a
one-degree-of-freedom model with the rig's modal mass, T₁ = 2π √(m_eff / k):

* bending: the first flexural mode of a simply supported beam, f₁ = (π/2L²)√(EI/ρA), with
  EI = k L³/48 (the note's section 3), is T₁ = 2π √(48/π⁴ · m_span / k) (m_span the mass
  between the supports);
* tension, compression and shear: the first axial mode of a bar held at one end and
  loaded at the other, ω₁ = (π/2L)√(EA/ρA) with EA = k L, is T₁ = 2π √(4/π² · m / k).

Since k includes the shear and indentation compliance, T₁ is long, on the safe side.

A run whose loading speed rises linearly from zero over a ramp of at least
``MIN_RAMP_PERIODS`` = 2 periods excites the lowest mode hardly at all (for one degree of
freedom a ramp of a whole number of periods leaves no oscillation behind), so the
criterion's first part becomes

* the peak comes at least ``MIN_PERIODS_AFTER_RAMP`` = 4 periods after the ramp's end.

A ramp shorter than 2 T₁ counts as none, and the run is judged as a constant-speed one.
With an automatic speed (``RigSpec.loading_speed_m_s`` None) and a T₁ known before the
run (``RigSpec.first_period_s``, a previous run's), the loading ramps up over
``RAMP_PERIODS`` = 2.5 of those periods, so that a T₁ up to a quarter longer than the prior
still meets the ramp's floor. A run that fails faster than the criterion allows is run again,
ramped over its own measured T₁, at the speed that puts its peak
``TARGET_PERIODS_AFTER_RAMP`` = 6 periods after the ramp, which, the initial stiffness being
a property of the specimen, it then meets. Without a prior the first run loads at constant
speed, aimed at ``TARGET_PERIODS`` = 14 periods. Density scaling is not used: it lengthens T₁
and the stable step alike, so the steps per period stay the same (note, section 2).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import asdict, dataclass

import numpy as np

MIN_PERIODS = 10.0
TARGET_PERIODS = 14.0
MIN_RAMP_PERIODS = 2.0
RAMP_PERIODS = 2.5
MIN_PERIODS_AFTER_RAMP = 4.0
TARGET_PERIODS_AFTER_RAMP = 6.0
KINETIC_RATIO_LIMIT = 0.01
MAX_SLOWDOWN = 8.0
BENDING_MODAL_MASS = 48.0 / math.pi**4
AXIAL_MODAL_MASS = 4.0 / math.pi**2
# First guesses of an automatic speed, by rig (m/s): the seed's stem at the paper
# resolution peaks 14–17 periods in at 0.5 m/s in bending (docs/engine.md, convergence table).
FIRST_SPEED_M_S = {"three-point-bending": 0.5, "tension": 0.2, "compression": 0.2,
                   "shear": 0.2}


def modal_mass_kg(rig_kind: str, mass_kg: np.ndarray, x_m: np.ndarray, length_m: float,
                  span_m: float) -> float:
    """The rig's modal mass: 48/π⁴ of the mass between the supports in bending, 4/π² of
    the specimen's mass otherwise."""
    if rig_kind == "three-point-bending":
        inside = np.abs(x_m - 0.5 * length_m) <= 0.5 * span_m
        return BENDING_MODAL_MASS * float(np.sum(mass_kg[inside]))
    return AXIAL_MODAL_MASS * float(np.sum(mass_kg))


def lowest_period_s(modal_mass: float, stiffness_n_per_m: float) -> float:
    """T₁ = 2π √(m_eff / k); NaN without a positive stiffness."""
    if not stiffness_n_per_m > 0:
        return math.nan
    return 2.0 * math.pi * math.sqrt(modal_mass / stiffness_n_per_m)


def time_to_travel_s(travel_m: float, speed_m_s: float, ramp_s: float) -> float:
    """When the rig has moved ``travel_m``: √(2 d t_r / v) within the ramp (the speed
    rising linearly to v over t_r), d/v + t_r/2 after it."""
    if ramp_s > 0 and travel_m < 0.5 * speed_m_s * ramp_s:
        return math.sqrt(2.0 * travel_m * ramp_s / speed_m_s)
    return travel_m / speed_m_s + 0.5 * ramp_s


@dataclass(frozen=True)
class QuasiStatic:
    """How quasi-static a run was, and whether it met the criterion."""

    loading_speed_m_s: float
    automatic: bool
    lowest_period_s: float
    periods_to_peak: float
    kinetic_to_work_ratio: float
    met: bool
    attempts: int = 1
    ramp_s: float = 0.0
    displacement_at_peak_m: float = math.nan

    @property
    def ramp_periods(self) -> float:
        """The ramp in periods T₁ (NaN without a T₁)."""
        return self.ramp_s / self.lowest_period_s if self.lowest_period_s > 0 else math.nan

    @property
    def ramped(self) -> bool:
        """Whether the ramp was long enough to be judged as one (≥ MIN_RAMP_PERIODS)."""
        return bool(self.ramp_periods >= MIN_RAMP_PERIODS)

    @property
    def suggested_speed_m_s(self) -> float | None:
        """The speed that would put the peak of a run like this one, ramped over
        RAMP_PERIODS of this run's T₁ (``first_period_s``), TARGET_PERIODS_AFTER_RAMP
        periods after its ramp: the first speed to try for the next."""
        if not (self.displacement_at_peak_m > 0 and self.lowest_period_s > 0):
            return None
        return self.displacement_at_peak_m / (
            (0.5 * RAMP_PERIODS + TARGET_PERIODS_AFTER_RAMP) * self.lowest_period_s)

    def as_dict(self) -> dict:
        """Plain data for the run's diagnostics."""
        criterion = (f"ramp ≥ {MIN_RAMP_PERIODS:g} T₁, time to peak ≥ "
                     f"{MIN_PERIODS_AFTER_RAMP:g} T₁ after it" if self.ramped
                     else f"time to peak ≥ {MIN_PERIODS:g} T₁")
        return {**asdict(self), "ramp_periods": self.ramp_periods, "ramped": self.ramped,
                "suggested_speed_m_s": self.suggested_speed_m_s,
                "criterion": f"{criterion} and kinetic/work ≤ {KINETIC_RATIO_LIMIT:g}"}


def assess(speed_m_s: float, automatic: bool, displacement_at_peak_m: float,
           period_s: float, kinetic_to_work_ratio: float, attempts: int = 1,
           ramp_s: float = 0.0) -> QuasiStatic:
    """The criterion applied to one run (``ramp_s`` its loading's ramp)."""
    known = period_s > 0 and math.isfinite(period_s)
    periods = (time_to_travel_s(displacement_at_peak_m, speed_m_s, ramp_s) / period_s
               if known else math.nan)
    outcome = QuasiStatic(speed_m_s, automatic, period_s, periods, kinetic_to_work_ratio,
                          False, attempts, ramp_s, displacement_at_peak_m)
    timely = (periods - outcome.ramp_periods >= MIN_PERIODS_AFTER_RAMP if outcome.ramped
              else periods >= MIN_PERIODS)
    return dataclasses.replace(outcome, met=bool(timely and kinetic_to_work_ratio
                                                 <= KINETIC_RATIO_LIMIT))


def slower_speed_m_s(outcome: QuasiStatic) -> float:
    """The suggested speed, but at most MAX_SLOWDOWN times and at least 1.5 times slower
    than the run it corrects."""
    speed = outcome.loading_speed_m_s
    suggested = outcome.suggested_speed_m_s or 0.0
    return min(max(suggested, speed / MAX_SLOWDOWN), speed / 1.5)


def ramp_for_s(period_prior_s: float | None) -> float:
    """The ramp of an automatic run with a prior T₁: RAMP_PERIODS of it (none without)."""
    return RAMP_PERIODS * period_prior_s if period_prior_s else 0.0
