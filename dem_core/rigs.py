"""The four laboratory rigs, built around a specimen whose axis is x.

* three-point bending: two fixed cylindrical supports below (axes along y, ``span_m``
  apart) and a cylindrical indenter above the middle, moving down (−z);
* axial tension: both end zones (``grip_length_m``) gripped, the far one pulled along +x;
* axial compression: two rigid platens on the end faces, the far one pushed along −x;
* shear: direct single-plane shear. The halves either side of a ``shear_gap_m`` slot at
  mid-length are gripped; the far half moves along +z (a guillotine shear box).

Each rig reports the loading force (the reaction on the moving wall or grip, along its
motion) against its travel since first touching the specimen.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dem_core.errors import InvalidSpecError
from dem_core.scene import ContactLaw, Scene

RIGS = ("three-point-bending", "tension", "compression", "shear")
MIN_SPAN_TO_DEPTH = 4.0


@dataclass(frozen=True)
class RigSpec:
    """A rig and its loading (SI units).

    ``loading_speed_m_s`` None is automatic (:mod:`dem_core.run_control`): the first try
    at ``first_speed_m_s``, ramped up from rest over 2.5 × ``first_period_s`` where a prior
    T₁ is given. A given speed is reached by a linear ramp over ``ramp_s`` (0: at once).
    """

    kind: str = "three-point-bending"
    loading_speed_m_s: float | None = None
    first_speed_m_s: float | None = None
    first_period_s: float | None = None
    ramp_s: float = 0.0
    max_displacement_m: float | None = None
    stop_after_peak_m: float = 0.0005
    failure_drop_fraction: float = 0.5
    span_m: float = 0.04
    support_radius_m: float = 0.005
    indenter_radius_m: float = 0.005
    grip_length_m: float = 0.005
    shear_gap_m: float = 0.0005
    samples: int = 400
    wall_friction: float = 0.3
    wall_restitution: float = 0.5

    def validate(self, length_m: float, depth_m: float) -> None:
        """Raise InvalidSpecError naming the first field out of range (a bending span
        below MIN_SPAN_TO_DEPTH specimen depths is a crushing test, not a bending one)."""
        if self.kind not in RIGS:
            raise InvalidSpecError("rig.kind", f"unknown rig {self.kind!r}; one of {RIGS}")
        for name in ("loading_speed_m_s", "first_speed_m_s", "first_period_s",
                     "max_displacement_m"):
            value = getattr(self, name)
            if value is not None and not value > 0:
                raise InvalidSpecError(f"rig.{name}", f"must be > 0 (or automatic), got {value}")
        for name in ("span_m", "support_radius_m", "indenter_radius_m", "grip_length_m",
                     "shear_gap_m"):
            if not getattr(self, name) > 0:
                raise InvalidSpecError(f"rig.{name}", f"must be > 0, got {getattr(self, name)}")
        if not self.ramp_s >= 0:
            raise InvalidSpecError("rig.ramp_s", f"must be ≥ 0, got {self.ramp_s}")
        if self.stop_after_peak_m < 0:
            raise InvalidSpecError("rig.stop_after_peak_m", "must be ≥ 0")
        if not 0 < self.failure_drop_fraction < 1:
            raise InvalidSpecError("rig.failure_drop_fraction", "must lie in (0, 1)")
        if self.samples < 10:
            raise InvalidSpecError("rig.samples", "must be ≥ 10")
        if self.kind == "three-point-bending" and self.span_m >= length_m:
            raise InvalidSpecError("rig.span_m", f"must be shorter than the specimen "
                                   f"({length_m} m)")
        if self.kind == "three-point-bending" and self.span_m < MIN_SPAN_TO_DEPTH * depth_m:
            raise InvalidSpecError("rig.span_m", f"span/depth is {self.span_m / depth_m:.2g}; "
                                   f"a bending test needs ≥ {MIN_SPAN_TO_DEPTH:g} (below it "
                                   f"the indenter crushes the specimen before it bends)")
        if self.kind in ("tension", "shear") and 2 * self.grip_length_m >= length_m:
            raise InvalidSpecError("rig.grip_length_m", "two grips must fit on the specimen")


@dataclass
class Probe:
    """Where a rig's force is read: a wall or a grip, along a unit direction of motion."""

    source: str
    index: int
    direction: np.ndarray

    def force_n(self, wall_forces: np.ndarray, grip_forces: np.ndarray) -> float:
        """The loading force: the specimen's push against the moving wall or grip."""
        if self.source == "wall":
            return float(wall_forces[self.index] @ -self.direction)
        return float(grip_forces[self.index] @ -self.direction)

    def set_speed(self, scene: Scene, speed_m_s: float) -> None:
        """Move the rig's loading wall or grip at ``speed_m_s`` along its direction."""
        if self.source == "wall":
            scene.set_wall_velocity(self.index, speed_m_s * self.direction)
        else:
            scene.set_grip_motion(self.index, speed_m_s * self.direction)


def mount(scene: Scene, rig: RigSpec, positions_m: np.ndarray, radii_m: np.ndarray,
          length_m: float, depth_m: float) -> Probe:
    """Add the rig's walls and grips to ``scene``, touching the specimen; returns its
    force probe. The loading speed must be set."""
    rig.validate(length_m, depth_m)
    if rig.loading_speed_m_s is None:
        raise InvalidSpecError("rig.loading_speed_m_s", "mount() needs a speed")
    law = ContactLaw(rig.wall_restitution, rig.wall_friction)
    v = rig.loading_speed_m_s
    x = positions_m[:, 0]
    middle = 0.5 * length_m
    if rig.kind == "three-point-bending":
        for side in (-1, 1):
            at = middle + side * rig.span_m / 2
            height = _cylinder_clearance(positions_m, radii_m, at, rig.support_radius_m, -1)
            scene.add_cylinder([at, 0, height], [0, 1, 0], rig.support_radius_m, law=law)
        height = _cylinder_clearance(positions_m, radii_m, middle, rig.indenter_radius_m, 1)
        wall = scene.add_cylinder([middle, 0, height], [0, 1, 0], rig.indenter_radius_m,
                                  velocity_m_s=[0, 0, -v], law=law)
        return Probe("wall", wall, np.array([0.0, 0.0, -1.0]))
    if rig.kind == "compression":
        x_low = float(np.min(x - radii_m))
        x_high = float(np.max(x + radii_m))
        scene.add_plane([x_low, 0, 0], [1, 0, 0], law=law)
        wall = scene.add_plane([x_high, 0, 0], [-1, 0, 0], velocity_m_s=[-v, 0, 0], law=law)
        return Probe("wall", wall, np.array([-1.0, 0.0, 0.0]))
    if rig.kind == "tension":
        scene.prescribe(np.flatnonzero(x < rig.grip_length_m), [0, 0, 0])
        grip = scene.prescribe(np.flatnonzero(x > length_m - rig.grip_length_m), [v, 0, 0])
        return Probe("grip", grip, np.array([1.0, 0.0, 0.0]))
    scene.prescribe(np.flatnonzero(x < middle - rig.shear_gap_m / 2), [0, 0, 0])
    grip = scene.prescribe(np.flatnonzero(x > middle + rig.shear_gap_m / 2), [0, 0, v])
    return Probe("grip", grip, np.array([0.0, 0.0, 1.0]))


def _cylinder_clearance(positions_m, radii_m, x_axis, cylinder_radius, side) -> float:
    """Axis height of a y-axis cylinder at ``x_axis`` that just touches the spheres from
    above (``side`` = 1) or below (−1)."""
    dx = positions_m[:, 0] - x_axis
    reach = cylinder_radius + radii_m
    inside = np.abs(dx) < reach
    heights = positions_m[inside, 2] + side * np.sqrt(reach[inside] ** 2 - dx[inside] ** 2)
    return float(np.max(heights)) if side > 0 else float(np.min(heights))
