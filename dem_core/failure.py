"""Failure semantics of a run: did the specimen fail, how, and where.

A run has failed when bonds have broken and the loading force has fallen below
``failure_drop_fraction`` of its peak (a dynamic dip of an unbroken specimen is not a
failure). Otherwise its peak is censored: a lower bound of the failure force, never a
failure force ("none within travel").

The mode comes from where and how the first bonds broke: the origin is the earliest
quarter of the broken bonds (at least three), not the crack's later path; its location is
the median of their mid-points at formation, its tensile share the fraction that broke
by Eq. 4's σ rather than τ. With R the specimen radius and a contact width the larger of
the indenter radius and R:

* bending: "crushing under the indenter" when the origin lies in the outer third of the
  compression side (z > R/3) within a contact width of the middle; "crushing at a
  support" when it lies on the tension side (z < 0) within a contact width of a support;
  "flexural tension at mid-span" when it lies on the tension side within a quarter span
  of the middle and most of its bonds broke in tension; "shear" otherwise (such as a
  crack from the neutral axis, or bonds broken by τ);
* tension, compression and shear rigs: "tension", "crushing" and "shear".
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from dem_core.kernels.bond import TENSILE

NONE = "none within travel"
FLEXURE = "flexural tension at mid-span"
UNDER_INDENTER = "crushing under the indenter"
AT_SUPPORT = "crushing at a support"
SHEAR = "shear"
RIG_MODES = {"tension": "tension", "compression": "crushing", "shear": "shear"}
MODES = tuple(dict.fromkeys((FLEXURE, UNDER_INDENTER, AT_SUPPORT, SHEAR, *RIG_MODES.values(),
                             NONE)))
ORIGIN_SHARE = 0.25
ORIGIN_MIN = 3


@dataclass(frozen=True)
class Failure:
    """Whether and how a specimen failed; the location is the origin's median (m)."""

    failed: bool
    mode: str
    location_m: tuple[float, float, float] | None
    bonds_broken: int
    tensile_share: float | None

    def as_dict(self) -> dict:
        """Plain data for the run's result."""
        return asdict(self)


def failed(force_n, broken_total, drop_fraction: float) -> bool:
    """Bonds broken and the force fallen below ``drop_fraction`` of the peak."""
    force = np.asarray(force_n, float)
    return bool(broken_total > 0 and force.size and force[-1] < drop_fraction
                * force.max())


def origin(broken_step: np.ndarray) -> np.ndarray:
    """Indices of the earliest broken bonds (ORIGIN_SHARE of them, at least ORIGIN_MIN)."""
    broken = np.flatnonzero(broken_step >= 0)
    count = max(ORIGIN_MIN, int(np.ceil(ORIGIN_SHARE * len(broken))))
    return broken[np.argsort(broken_step[broken], kind="stable")[:count]]


def classify(has_failed: bool, rig_kind: str, midpoints_m: np.ndarray,
             broken_step: np.ndarray, broken_mode: np.ndarray, length_m: float,
             radius_m: float, span_m: float, indenter_radius_m: float) -> Failure:
    """The failure of a run from its broken bonds (see the module docstring).

    ``midpoints_m`` are the bonds' mid-points at formation (the specimen's axis is x, the
    indenter above at mid-length), ``broken_step`` the step each broke (−1 if intact) and
    ``broken_mode`` Eq. 4's criterion that broke it.
    """
    total = int(np.count_nonzero(broken_step >= 0))
    if not has_failed:
        return Failure(False, NONE, None, total, None)
    first = origin(broken_step)
    location = tuple(float(v) for v in np.median(midpoints_m[first], axis=0))
    share = float(np.mean(broken_mode[first] == TENSILE))
    if rig_kind != "three-point-bending":
        return Failure(True, RIG_MODES[rig_kind], location, total, share)
    x, _, z = location
    from_middle = abs(x - 0.5 * length_m)
    contact = max(indenter_radius_m, radius_m)
    if z > radius_m / 3 and from_middle <= contact:
        mode = UNDER_INDENTER
    elif z < 0 and abs(from_middle - 0.5 * span_m) <= contact:
        mode = AT_SUPPORT
    elif z < 0 and share >= 0.5 and from_middle <= 0.25 * span_m:
        mode = FLEXURE
    else:
        mode = SHEAR
    return Failure(True, mode, location, total, share)
