"""The documented Python API of dem_core: build a scene, step it, read it back.

A scene holds spheres (with materials), walls with prescribed motion (planes and cylinders),
grips (groups of particles moved at a set velocity), bonds and gravity::

    scene = Scene()
    steel = scene.add_material(Material("steel", 2e11, 0.3, 7800))
    scene.add_particles([[0, 0, 0.011]], [0.01], steel, velocities_m_s=[[0, 0, -1]])
    scene.add_plane([0, 0, 0], [0, 0, 1])
    scene.prepare()              # automatic time step, pair list, initial forces
    scene.run(1000)
    scene.kinetic_energy_j(), scene.positions_m, scene.wall_force_n(0)

Every array is SI and lives in the scene (structure of arrays); the numba kernels in
:mod:`dem_core.kernels` step it. ``run`` raises :class:`SimulationBlowUp` instead of returning
a non-finite state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dem_core.errors import InvalidSpecError, SimulationBlowUp, UnstableTimeStepError
from dem_core.kernels import bond as bond_kernel
from dem_core.kernels.contact import (
    ESTAR,
    FRICTION,
    GSTAR,
    LAW_COLUMNS,
    NORMAL_DAMPING,
    ROLLING,
    SHEAR_DAMPING,
)
from dem_core.kernels.neighbors import (
    build_pairs,
    build_wall_pairs,
    carry_history,
    slab_schedule,
)
from dem_core.kernels.serial import for_threads
from dem_core.kernels.stepper import (
    BLOCKS,
    BOND_MOMENTS,
    GRAVITY_X,
    LOCAL_DAMPING,
    NON_FINITE,
    SKIN,
    STEPS_SUMMED,
    WORK,
    advance,
    compute_forces,
    scratch_arrays,
)
from dem_core.network import (
    highest_frequency_rad_s,
    least_inertia_scale,
    mass_diagonal,
    stiffness_matrix,
)
from dem_core.timestep import (
    NETWORK_FRACTION,
    RAYLEIGH_FRACTION,
    damping_factor,
    local_damping_factor,
    rayleigh_time_step_s,
)


@dataclass(frozen=True)
class Material:
    """A particle material."""

    name: str
    youngs_modulus_pa: float
    poisson_ratio: float
    density_kg_m3: float


@dataclass(frozen=True)
class ContactLaw:
    """Hertz–Mindlin contact parameters between two materials (or a material and a wall)."""

    restitution: float = 0.5
    friction: float = 0.5
    rolling_friction: float = 0.0


@dataclass(frozen=True)
class BondParameters:
    """Parallel-bond parameters of one pair of materials (seed paper Table 1), SI units.

    ``normal_stiffness`` and ``shear_stiffness`` are per unit bond area (N/m³), the critical
    stresses in Pa; ``radius_ratio`` is λ in R_B = λ·min(R₁, R₂); the damping ratios are
    the optional viscous-bond effect (0 = off).
    """

    normal_stiffness: float
    shear_stiffness: float
    critical_normal_stress: float
    critical_shear_stress: float
    radius_ratio: float = 1.0
    normal_damping_ratio: float = 0.0
    shear_damping_ratio: float = 0.0

    def table_row(self) -> list[float]:
        """The row of the kernel's bond table (see :mod:`dem_core.kernels.bond`)."""
        return [self.normal_stiffness, self.shear_stiffness, self.critical_normal_stress,
                self.critical_shear_stress, self.normal_damping_ratio,
                self.shear_damping_ratio]


@dataclass
class _Wall:
    kind: int
    point: np.ndarray
    direction: np.ndarray
    radius: float
    velocity: np.ndarray
    material: Material | None
    law: ContactLaw


def _beta_factor(restitution: float) -> float:
    """2√(5/6)|β| with β = ln e/√(ln²e + π²) (EDEM's damping)."""
    if not 0.0 < restitution <= 1.0:
        raise InvalidSpecError("restitution", f"must lie in (0, 1], got {restitution}")
    log_e = math.log(restitution)
    return 2.0 * math.sqrt(5.0 / 6.0) * abs(log_e) / math.sqrt(log_e**2 + math.pi**2)


def _estar(a: Material, b: Material | None) -> float:
    inverse = (1 - a.poisson_ratio**2) / a.youngs_modulus_pa
    if b is not None:
        inverse += (1 - b.poisson_ratio**2) / b.youngs_modulus_pa
    return 1.0 / inverse


def _gstar(a: Material, b: Material | None) -> float:
    def term(m: Material) -> float:
        shear = m.youngs_modulus_pa / (2 * (1 + m.poisson_ratio))
        return (2 - m.poisson_ratio) / shear
    return 1.0 / (term(a) + (term(b) if b is not None else 0.0))


def _law_row(a: Material, b: Material | None, law: ContactLaw) -> np.ndarray:
    """The kernels' contact-law row (see :mod:`dem_core.kernels.contact`) of material ``a``
    against ``b`` (a rigid wall's own material, or none)."""
    estar, gstar, beta = _estar(a, b), _gstar(a, b), _beta_factor(law.restitution)
    row = np.zeros(LAW_COLUMNS)
    row[[ESTAR, GSTAR, FRICTION, ROLLING]] = estar, gstar, law.friction, law.rolling_friction
    row[NORMAL_DAMPING] = beta * math.sqrt(2.0 * estar)
    row[SHEAR_DAMPING] = beta * math.sqrt(8.0 * gstar)
    return row


# The Verlet skin of the pair list, in smallest sphere diameters. The list is rebuilt when a
# particle has moved 0.45 skin, and a loaded bonded specimen has a few particles ringing at
# metres per second, so a thin skin rebuilds every few steps: at 0.1 diameters the unit
# bending specimen of the discrepancy tests rebuilt 1,642 times in 7,614 steps. At 0.5 it
# rebuilds 348 times, its run is 2× faster (the stem at the coarse resolution 1.5×, at the
# paper resolution 1.2×), and the forces are those of the same contacts.
DEFAULT_SKIN_DIAMETERS = 0.5


class Scene:
    """Spheres, walls, grips and bonds, stepped by velocity Verlet."""

    def __init__(self, gravity_m_s2=(0.0, 0.0, 0.0), local_damping: float = 0.0,
                 bond_moments: bool = True, density_scale: float = 1.0,
                 skin_m: float | None = None, inertia_scale: float | None = 1.0):
        """``inertia_scale`` multiplies every particle's rotational inertia (≥ 1; None: the
        least power of two at which rotations no longer limit the bond network's stable
        step, see :func:`dem_core.network.least_inertia_scale`), for quasi-static runs."""
        if not 0.0 <= local_damping < 1.0:
            raise InvalidSpecError("local_damping", f"must lie in [0, 1), got {local_damping}")
        if density_scale < 1.0:
            raise InvalidSpecError("density_scale", f"must be ≥ 1, got {density_scale}")
        if inertia_scale is not None and not inertia_scale >= 1.0:
            raise InvalidSpecError("inertia_scale", f"must be ≥ 1 or None, got {inertia_scale}")
        self.inertia_scale = inertia_scale
        self._network_frequency_rad_s: float | None = None
        self.gravity_m_s2 = np.asarray(gravity_m_s2, float)
        self.local_damping = float(local_damping)
        self.bond_moments = bool(bond_moments)
        self.density_scale = float(density_scale)
        self.skin_m = skin_m
        self.materials: list[Material] = []
        self._laws: dict[tuple[int, int], ContactLaw] = {}
        self._pos: list[np.ndarray] = []
        self._vel: list[np.ndarray] = []
        self._omega: list[np.ndarray] = []
        self._radius: list[np.ndarray] = []
        self._material: list[np.ndarray] = []
        self._walls: list[_Wall] = []
        self._group_of: dict[int, int] = {}
        self.group_velocity_m_s = np.zeros((0, 3))
        self.group_angular_velocity_rad_s = np.zeros((0, 3))
        self._external: dict[int, np.ndarray] = {}
        self._bond_sets: list[BondParameters] = []
        self._bond_kind_of: dict[tuple[int, int], int] = {}
        self._bonds = None
        self.time_step_s = math.nan
        self.time_step_limit_s = math.nan
        self.time_step_mode = ""
        self.step = 0
        self.pair_list_builds = 0
        self._totals = np.zeros(2)
        self._work_before_j = 0.0
        self._prepared = False

    # ----------------------------------------------------------------- building
    def add_material(self, material: Material) -> int:
        """Register a particle material; returns its index."""
        for name, value in (("youngs_modulus_pa", material.youngs_modulus_pa),
                            ("density_kg_m3", material.density_kg_m3)):
            if not value > 0:
                raise InvalidSpecError(f"{material.name}.{name}", f"must be > 0, got {value}")
        if not -1.0 < material.poisson_ratio < 0.5:
            raise InvalidSpecError(f"{material.name}.poisson_ratio",
                                   f"must lie in (−1, 0.5), got {material.poisson_ratio}")
        self.materials.append(material)
        return len(self.materials) - 1

    def set_contact_law(self, a: int, b: int, law: ContactLaw) -> None:
        """Contact law between materials a and b (default: ContactLaw())."""
        _beta_factor(law.restitution)
        self._laws[(min(a, b), max(a, b))] = law

    def add_particles(self, positions_m, radii_m, material: int, velocities_m_s=None,
                      angular_velocities_rad_s=None) -> np.ndarray:
        """Add spheres of one material; returns their indices."""
        self._check_building()
        pos = np.atleast_2d(np.asarray(positions_m, float))
        radius = np.broadcast_to(np.asarray(radii_m, float), (len(pos),)).copy()
        if np.any(radius <= 0):
            raise InvalidSpecError("radii_m", "every radius must be > 0")
        if not 0 <= material < len(self.materials):
            raise InvalidSpecError("material", f"unknown material index {material}")
        start = self.n_particles
        self._pos.append(pos)
        self._radius.append(radius)
        self._material.append(np.full(len(pos), material, np.int32))
        zeros = np.zeros_like(pos)
        self._vel.append(zeros.copy() if velocities_m_s is None
                         else np.broadcast_to(np.asarray(velocities_m_s, float), pos.shape).copy())
        self._omega.append(zeros.copy() if angular_velocities_rad_s is None
                           else np.broadcast_to(np.asarray(angular_velocities_rad_s, float),
                                                pos.shape).copy())
        return np.arange(start, start + len(pos))

    @property
    def n_particles(self) -> int:
        """Number of spheres."""
        if self._prepared:
            return len(self.radius_m)
        return sum(len(r) for r in self._radius)

    def add_plane(self, point_m, normal, velocity_m_s=(0, 0, 0), material: Material | None = None,
                  law: ContactLaw | None = None) -> int:
        """A plane through ``point_m`` whose unit ``normal`` points into the domain.

        ``material=None`` is a rigid wall. Returns the wall index.
        """
        return self._add_wall(0, point_m, normal, 0.0, velocity_m_s, material, law)

    def add_cylinder(self, point_m, axis, radius_m: float, velocity_m_s=(0, 0, 0),
                     material: Material | None = None, law: ContactLaw | None = None) -> int:
        """An infinite cylinder (support or indenter) touched from outside; returns its index."""
        if radius_m <= 0:
            raise InvalidSpecError("radius_m", f"must be > 0, got {radius_m}")
        return self._add_wall(1, point_m, axis, radius_m, velocity_m_s, material, law)

    def _add_wall(self, kind, point, direction, radius, velocity, material, law) -> int:
        self._check_building()
        direction = np.asarray(direction, float)
        length = np.linalg.norm(direction)
        if not length > 0:
            raise InvalidSpecError("normal" if kind == 0 else "axis", "must be a non-zero vector")
        self._walls.append(_Wall(kind, np.asarray(point, float).copy(), direction / length,
                                 float(radius), np.asarray(velocity, float).copy(), material,
                                 law or ContactLaw()))
        return len(self._walls) - 1

    def prescribe(self, indices, velocity_m_s, angular_velocity_rad_s=(0.0, 0.0, 0.0)) -> int:
        """Grip particles: each moves at ``velocity_m_s`` and spins about its own centre at
        ``angular_velocity_rad_s``; returns the group (see :meth:`set_grip_motion`)."""
        self._check_building()
        group = len(self.group_velocity_m_s)
        for index in np.asarray(indices, int):
            if int(index) in self._group_of:
                raise InvalidSpecError("indices", f"particle {index} is already gripped")
            self._group_of[int(index)] = group
        self.group_velocity_m_s = np.vstack([self.group_velocity_m_s,
                                             np.asarray(velocity_m_s, float)])
        self.group_angular_velocity_rad_s = np.vstack([self.group_angular_velocity_rad_s,
                                                       np.asarray(angular_velocity_rad_s,
                                                                  float)])
        return group

    def set_grip_motion(self, group: int, velocity_m_s, angular_velocity_rad_s=(0, 0, 0)):
        """Change a grip's velocity and spin (for prescribed paths, set between steps)."""
        self.group_velocity_m_s[group] = velocity_m_s
        self.group_angular_velocity_rad_s[group] = angular_velocity_rad_s

    def set_wall_velocity(self, wall: int, velocity_m_s) -> None:
        """Change a wall's velocity (for prescribed paths, set between steps)."""
        if self._prepared:
            self.wall_velocity_m_s[wall] = velocity_m_s
        else:
            self._walls[wall].velocity = np.asarray(velocity_m_s, float).copy()

    def apply_force(self, indices, force_n) -> None:
        """A constant external force on each of the given (free) particles."""
        for index in np.asarray(indices, int).reshape(-1):
            self._external[int(index)] = np.asarray(force_n, float)
        if self._prepared:
            self._fill_external()

    def _fill_external(self) -> None:
        self.external_force_n[:] = 0.0
        for index, force in self._external.items():
            self.external_force_n[index] = force

    def set_bond_parameters(self, a: int, b: int, parameters: BondParameters) -> None:
        """Bond parameters for bonds between materials a and b."""
        for name in ("normal_stiffness", "shear_stiffness", "critical_normal_stress",
                     "critical_shear_stress", "radius_ratio"):
            value = getattr(parameters, name)
            if not value > 0:
                raise InvalidSpecError(name, f"must be > 0, got {value}")
        key = (min(a, b), max(a, b))
        if key not in self._bond_kind_of:
            self._bond_kind_of[key] = len(self._bond_sets)
            self._bond_sets.append(parameters)
        else:
            self._bond_sets[self._bond_kind_of[key]] = parameters

    def form_bonds(self, contact_radius_ratio: float = 1.0, strength_multipliers=None,
                   pairs=None) -> int:
        """Bond every pair whose contact radii (ratio × radius) overlap, stress-free, once.

        Only material pairs with bond parameters are bonded. ``pairs`` (k × 2) bonds those
        pairs instead; ``strength_multipliers`` scales each bond's critical stresses (the
        strength-scatter effect). Returns the number of bonds.
        """
        self._check_building()
        if self._bonds is not None:
            raise InvalidSpecError("form_bonds", "bonds form once per scene")
        if contact_radius_ratio < 1.0:
            raise InvalidSpecError("contact_radius_ratio",
                                   f"must be ≥ 1, got {contact_radius_ratio}")
        pos = np.concatenate(self._pos)
        radius = np.concatenate(self._radius)
        material = np.concatenate(self._material)
        if pairs is None:
            first, second = build_pairs(pos, radius * contact_radius_ratio, 0.0)
        else:
            pairs = np.asarray(pairs, np.int64).reshape(-1, 2)
            first, second = pairs.min(axis=1).astype(np.int32), pairs.max(axis=1).astype(np.int32)
        kinds = np.array([self._bond_kind_of.get((min(a, b), max(a, b)), -1)
                          for a, b in zip(material[first], material[second], strict=True)],
                         np.int32)
        keep = kinds >= 0
        first, second, kinds = first[keep], second[keep], kinds[keep]
        if strength_multipliers is None:
            strength = np.ones(len(first))
        else:
            strength = np.asarray(strength_multipliers(len(first)), float)
        self._bonds = (first, second, kinds, strength)
        return len(first)

    def remove_bonds(self, where) -> int:
        """Unform the bonds whose mid-points ``where(midpoints_m)`` marks (a notch, a
        crack); returns how many were removed."""
        self._check_building()
        if self._bonds is None:
            raise InvalidSpecError("remove_bonds", "form the bonds first")
        first, second, kinds, strength = self._bonds
        pos = np.concatenate(self._pos)
        drop = np.asarray(where(0.5 * (pos[first] + pos[second])), bool)
        self._bonds = (first[~drop], second[~drop], kinds[~drop], strength[~drop])
        return int(np.count_nonzero(drop))

    @property
    def start_positions_m(self) -> np.ndarray:
        """The particles' positions at prepare()."""
        return self._start_positions

    def bond_midpoints_m(self) -> np.ndarray:
        """Each bond's mid-point at formation."""
        return 0.5 * (self._start_positions[self.bond_i] + self._start_positions[self.bond_j])

    def _check_building(self) -> None:
        if self._prepared:
            raise InvalidSpecError("scene", "the scene is prepared; build before prepare()")

    # -------------------------------------------------------------- preparing
    def prepare(self, time_step_s: float | None = None) -> float:
        """Freeze the scene, choose or check the time step, build lists; returns the step."""
        self._check_building()
        if not self._pos:
            raise InvalidSpecError("particles", "a scene needs at least one particle")
        self.positions_m = np.ascontiguousarray(np.concatenate(self._pos))
        self.velocities_m_s = np.ascontiguousarray(np.concatenate(self._vel))
        self.angular_velocities_rad_s = np.ascontiguousarray(np.concatenate(self._omega))
        self.radius_m = np.concatenate(self._radius)
        self.material = np.concatenate(self._material)
        n = len(self.radius_m)
        density = np.array([m.density_kg_m3 for m in self.materials])[self.material]
        self.mass_kg = density * self.density_scale * 4.0 / 3.0 * np.pi * self.radius_m**3
        self.inertia_kg_m2 = 0.4 * self.mass_kg * self.radius_m**2
        self._inv_mass = 1.0 / self.mass_kg
        self._inv_inertia = 1.0 / self.inertia_kg_m2
        self.forces_n = np.zeros((n, 3))
        self.torques_n_m = np.zeros((n, 3))
        self.external_force_n = np.zeros((n, 3))
        self._fill_external()
        self.group = np.full(n, -1, np.int32)
        for index, g in self._group_of.items():
            self.group[index] = g
        self._reference = self.positions_m.copy()
        self._build_tables()
        self._build_bond_arrays()
        self._scale_inertia()
        if self.skin_m is None:
            self.skin_m = DEFAULT_SKIN_DIAMETERS * 2.0 * float(self.radius_m.min())
        self._options = np.zeros(6)
        self._options[GRAVITY_X:GRAVITY_X + 3] = self.gravity_m_s2
        self._options[LOCAL_DAMPING] = self.local_damping
        self._options[BOND_MOMENTS] = 1.0 if self.bond_moments else 0.0
        self._options[SKIN] = self.skin_m
        self.time_step_s = self._choose_time_step(time_step_s)
        self._pair_i = np.zeros(0, np.int32)
        self._pair_j = np.zeros(0, np.int32)
        self._pair_xi = np.zeros((0, 3))
        self._rebuild_pairs()
        self._prepared = True
        self._wall_step = np.zeros((len(self._walls), 3))
        self._group_step = np.zeros((max(len(self.group_velocity_m_s), 1), 3))
        self._scratch = scratch_arrays(len(self._walls), len(self.group_velocity_m_s))
        self.group_velocity_m_s = np.ascontiguousarray(self.group_velocity_m_s)
        self.group_angular_velocity_rad_s = np.ascontiguousarray(
            self.group_angular_velocity_rad_s)
        for_threads(compute_forces)(self.step, self.time_step_s, self._particles(),
                                    self._pairs(), self._bond_tuple(), self._wall_tuple(),
                                    self._options, self._wall_step, self._group_step,
                                    self._scratch)
        self.reset_sums()
        self._start_positions = self.positions_m.copy()
        self._energy_reference_j = (self.kinetic_energy_j() + self.bond_energy_j()
                                    + self.contact_energy_j())
        return self.time_step_s

    def _law(self, a: int, b: int) -> ContactLaw:
        return self._laws.get((min(a, b), max(a, b)), ContactLaw())

    def _build_tables(self) -> None:
        k = len(self.materials)
        self._law_table = np.zeros((k, k, LAW_COLUMNS))
        for a in range(k):
            for b in range(k):
                self._law_table[a, b] = _law_row(self.materials[a], self.materials[b],
                                                 self._law(a, b))
        self._wall_law_table = np.zeros((k, max(len(self._walls), 1), LAW_COLUMNS))
        for a in range(k):
            for index, wall in enumerate(self._walls):
                self._wall_law_table[a, index] = _law_row(self.materials[a], wall.material,
                                                          wall.law)
        self.wall_kind = np.array([wl.kind for wl in self._walls], np.int64)
        self.wall_point_m = np.array([wl.point for wl in self._walls], float).reshape(-1, 3)
        self.wall_direction = np.array([wl.direction for wl in self._walls], float).reshape(-1, 3)
        self.wall_radius_m = np.array([wl.radius for wl in self._walls], float)
        self.wall_velocity_m_s = np.array([wl.velocity for wl in self._walls],
                                          float).reshape(-1, 3)
        self._wall_xi = np.zeros((len(self.radius_m) * len(self._walls), 3))

    def _build_bond_arrays(self) -> None:
        if self._bonds is None:
            first = second = kinds = np.zeros(0, np.int32)
            strength = np.zeros(0)
        else:
            first, second, kinds, strength = self._bonds
        order, self._bond_tasks, self._bond_phases = slab_schedule(first, second,
                                                                   self.positions_m)
        self.bond_i = np.ascontiguousarray(first[order])
        self.bond_j = np.ascontiguousarray(second[order])
        self.bond_kind = np.ascontiguousarray(kinds[order])
        self.bond_strength = np.ascontiguousarray(strength[order])
        pos = self.positions_m
        d = pos[self.bond_j] - pos[self.bond_i]
        dist = np.linalg.norm(d, axis=1)
        nb = len(self.bond_i)
        self.bond_length_m = dist
        self.bond_normal = d / dist[:, None] if nb else np.zeros((0, 3))
        ratio = np.array([s.radius_ratio for s in self._bond_sets])[self.bond_kind] if nb \
            else np.zeros(0)
        self.bond_radius_m = ratio * np.minimum(self.radius_m[self.bond_i],
                                                self.radius_m[self.bond_j])
        self.bond_intact = np.ones(nb, np.uint8)
        self.bond_broken_step = np.full(nb, -1, np.int64)
        self.bond_broken_mode = np.zeros(nb, np.int8)
        self.bond_shear_force_n = np.zeros((nb, 3))
        self.bond_bending_moment_n_m = np.zeros((nb, 3))
        self.bond_twisting_moment_n_m = np.zeros(nb)
        rows = [s.table_row() for s in self._bond_sets] or [[1.0] * bond_kernel.TABLE_COLUMNS]
        self.bond_table = np.array(rows, float)

    def _choose_time_step(self, requested: float | None) -> float:
        rayleigh = min(
            rayleigh_time_step_s(float(self.radius_m[self.material == m].min()),
                                 self.materials[m].density_kg_m3 * self.density_scale,
                                 self.materials[m].youngs_modulus_pa,
                                 self.materials[m].poisson_ratio)
            for m in np.unique(self.material))
        limit, mode, auto = rayleigh, "Rayleigh time step", RAYLEIGH_FRACTION * rayleigh
        if len(self.bond_i):
            frequency = self._network_frequency_rad_s or self.highest_bond_frequency_rad_s()
            zeta = self.highest_bond_damping_rate_s() / (2.0 * frequency)
            bonds = (2.0 * float(damping_factor(zeta)) / frequency
                     * local_damping_factor(self.local_damping))
            if bonds < limit:
                limit, mode = bonds, "highest mode of the bond network"
            auto = min(auto, NETWORK_FRACTION * bonds)
        self.time_step_limit_s = limit
        self.time_step_mode = mode
        if requested is None:
            return auto
        if not requested > 0:
            raise InvalidSpecError("time_step_s", f"must be > 0, got {requested}")
        if requested > limit:
            raise UnstableTimeStepError(requested, limit, mode)
        return float(requested)

    def _scale_inertia(self) -> None:
        """Multiply the rotational inertia by the given factor, or by the least one at which
        rotations no longer limit the stable step (1 without bonds)."""
        if self.inertia_scale is None:
            if len(self.bond_i):
                self.inertia_scale, self._network_frequency_rad_s = least_inertia_scale(
                    self.bond_stiffness_matrix(), self.mass_kg, self.inertia_kg_m2)
            else:
                self.inertia_scale = 1.0
        self.inertia_kg_m2 = self.inertia_kg_m2 * self.inertia_scale
        self._inv_inertia = 1.0 / self.inertia_kg_m2

    def bond_stiffness_matrix(self, dashpots: bool = False):
        """The intact bonds' linear stiffness matrix K, or with ``dashpots`` their viscous
        damping matrix C (c = 2ζ√(m* k) on the contact point's normal and tangential
        velocity; see :mod:`dem_core.network`)."""
        intact = self.bond_intact == 1
        i, j = self.bond_i[intact], self.bond_j[intact]
        r = self.bond_radius_m[intact]
        area = np.pi * r**2
        second = 0.25 * area * r**2
        table = self.bond_table[self.bond_kind[intact]]
        normal, shear = table[:, 0] * area, table[:, 1] * area
        bending, twisting = table[:, 0] * second, table[:, 1] * 2.0 * second
        if dashpots:
            reduced = self.mass_kg[i] * self.mass_kg[j] / (self.mass_kg[i] + self.mass_kg[j])
            normal = 2.0 * table[:, 4] * np.sqrt(reduced * normal)
            shear = 2.0 * table[:, 5] * np.sqrt(reduced * shear)
            bending = twisting = np.zeros_like(normal)
        half_gap = 0.5 * (self.bond_length_m[intact] - self.radius_m[i] - self.radius_m[j])
        return stiffness_matrix(self.n_particles, i, j, self.bond_normal[intact],
                                self.radius_m[i] + half_gap, self.radius_m[j] + half_gap,
                                normal, shear, bending, twisting)

    def highest_bond_frequency_rad_s(self) -> float:
        """ω_max of the bond network (free particles; see :mod:`dem_core.network`)."""
        return highest_frequency_rad_s(self.bond_stiffness_matrix(),
                                       mass_diagonal(self.mass_kg, self.inertia_kg_m2))

    def highest_bond_damping_rate_s(self) -> float:
        """γ_max, the largest eigenvalue of M^-½ C M^-½ of the bond dashpots (0 without):
        no mode is damped at a higher rate c = 2ζω."""
        if not np.any(self.bond_table[:, 4:6] > 0):
            return 0.0
        return highest_frequency_rad_s(self.bond_stiffness_matrix(dashpots=True),
                                       mass_diagonal(self.mass_kg, self.inertia_kg_m2))**2

    def _rebuild_pairs(self) -> None:
        first, second = for_threads(build_pairs)(self.positions_m, self.radius_m, self.skin_m)
        history = for_threads(carry_history)(self._pair_i, self._pair_j, self._pair_xi,
                                             first, second, len(self.radius_m))
        order, self._pair_tasks, self._pair_phases = slab_schedule(first, second,
                                                                   self.positions_m)
        self._pair_i = np.ascontiguousarray(first[order])
        self._pair_j = np.ascontiguousarray(second[order])
        self._pair_xi = np.ascontiguousarray(history[order])
        self._wall_p, self._wall_w, self._wall_start = build_wall_pairs(
            self.positions_m, self.radius_m, self.wall_kind, self.wall_point_m,
            self.wall_direction, self.wall_radius_m, self.skin_m, BLOCKS)
        self._reference[:] = self.positions_m
        self._wall_reference = self.wall_point_m.copy()
        self.pair_list_builds += 1

    def _particles(self):
        return (self.positions_m, self.velocities_m_s, self.angular_velocities_rad_s,
                self.forces_n, self.torques_n_m, self.radius_m, self.mass_kg,
                self._inv_mass, self._inv_inertia, self.material, self.group,
                self._reference, self.external_force_n)

    def _pairs(self):
        return (self._pair_i, self._pair_j, self._pair_xi, self._pair_tasks, self._pair_phases,
                self._law_table)

    def _bond_tuple(self):
        return (self.bond_i, self.bond_j, self.bond_kind, self.bond_intact,
                self.bond_broken_step, self.bond_broken_mode, self.bond_length_m,
                self.bond_radius_m, self.bond_strength, self.bond_normal,
                self.bond_shear_force_n, self.bond_bending_moment_n_m,
                self.bond_twisting_moment_n_m, self.bond_table, self._bond_tasks,
                self._bond_phases)

    def _wall_tuple(self):
        return (self.wall_kind, self.wall_point_m, self.wall_direction, self.wall_radius_m,
                self.wall_velocity_m_s, self._wall_law_table, self._wall_xi, self._wall_p,
                self._wall_w, self._wall_start, self._wall_reference)

    # ----------------------------------------------------------------- running
    def run(self, n_steps: int) -> None:
        """Advance ``n_steps`` time steps (rebuilding the pair list when needed)."""
        if not self._prepared:
            self.prepare()
        step = for_threads(advance)
        left = int(n_steps)
        while left > 0:
            done, status, particle = step(*self.stepping_arguments(left))
            self.step += done
            left -= done
            if status == NON_FINITE:
                raise SimulationBlowUp(self.step, int(particle), "non-finite velocity")
            self._check_energy()
            if status != 0:
                self._rebuild_pairs()

    def stepping_arguments(self, n_steps: int) -> tuple:
        """The arguments of :func:`~dem_core.kernels.stepper.advance` (or its serial twin)
        for ``n_steps`` steps from the current state."""
        return (n_steps, self.step, self.time_step_s, self._particles(), self._pairs(),
                self._bond_tuple(), self._wall_tuple(), self.group_velocity_m_s,
                self.group_angular_velocity_rad_s, self._options, self._wall_step,
                self._group_step, self._wall_sum, self._group_sum, self._totals,
                self._scratch)

    def energy_input_j(self) -> float:
        """Energy put into the scene since prepare(): the initial kinetic, bond and contact
        energy, the work of walls and grips, and that of gravity and external forces."""
        body = self.external_force_n + self.mass_kg[:, None] * self.gravity_m_s2
        free = self.group < 0
        moved = self.positions_m[free] - self._start_positions[free]
        return self._energy_reference_j + self.work_j + float(np.sum(body[free] * moved))

    def _check_energy(self) -> None:
        """Energy cannot appear from nowhere: kinetic energy beyond ten times the energy
        put in is a numerical blow-up (it names the fastest particle)."""
        kinetic = self.kinetic_energy_j(free_only=True)
        budget = self.energy_input_j()
        if kinetic > 10.0 * max(budget, 0.0) + 1e-30:
            speed = np.sum(self.velocities_m_s**2, axis=1) * (self.group < 0)
            raise SimulationBlowUp(self.step, int(np.argmax(speed)),
                                   f"kinetic energy {kinetic:.3g} J exceeds ten times the "
                                   f"energy put in ({budget:.3g} J)")

    @property
    def time_s(self) -> float:
        """Simulated time since prepare()."""
        return self.step * self.time_step_s

    def reset_sums(self) -> None:
        """Start new sums of wall and grip forces and of the work done on the scene."""
        self._work_before_j = self.work_j
        self._wall_sum = np.zeros((len(self._walls), 3))
        self._group_sum = np.zeros((max(len(self.group_velocity_m_s), 1), 3))
        self._totals = np.zeros(2)

    def mean_forces(self) -> tuple[np.ndarray, np.ndarray]:
        """Mean force on each wall and on each grip since reset_sums (N)."""
        steps = max(self._totals[STEPS_SUMMED], 1.0)
        return self._wall_sum / steps, self._group_sum / steps

    @property
    def work_j(self) -> float:
        """Work done on the scene by walls and grips since prepare()."""
        return self._work_before_j + float(self._totals[WORK])

    # ---------------------------------------------------------------- readouts
    def wall_force_n(self, wall: int) -> np.ndarray:
        """Force the particles exert on a wall at the last step."""
        return self._wall_step[wall].copy()

    def grip_force_n(self, group: int) -> np.ndarray:
        """Force the rest of the scene exerts on a grip at the last step."""
        return self._group_step[group].copy()

    def kinetic_energy_j(self, free_only: bool = False) -> float:
        """Translational plus rotational kinetic energy (of the ungripped particles only
        with ``free_only``)."""
        free = self.group < 0 if free_only else slice(None)
        return float(
            0.5 * np.sum(self.mass_kg[free] * np.sum(self.velocities_m_s[free]**2, axis=1))
            + 0.5 * np.sum(self.inertia_kg_m2[free]
                           * np.sum(self.angular_velocities_rad_s[free]**2, axis=1)))

    def bond_energy_j(self) -> float:
        """Elastic energy stored in the intact bonds."""
        return float(bond_kernel.bond_energy(
            self.bond_i, self.bond_j, self.bond_kind, self.bond_intact, self.bond_length_m,
            self.bond_radius_m, self.bond_shear_force_n, self.bond_bending_moment_n_m,
            self.bond_twisting_moment_n_m, self.bond_table, self.positions_m))

    def _overlaps(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The listed pairs whose physical radii overlap now, and their overlaps."""
        i, j = self._pair_i, self._pair_j
        overlap = self.radius_m[i] + self.radius_m[j] - np.linalg.norm(
            self.positions_m[j] - self.positions_m[i], axis=1)
        touching = overlap > 0
        return i[touching], j[touching], overlap[touching]

    def contact_energy_j(self) -> float:
        """Elastic energy of the overlapping particle pairs, Σ 8/15 E* √R* δ^{5/2}."""
        i, j, overlap = self._overlaps()
        rstar = self.radius_m[i] * self.radius_m[j] / (self.radius_m[i] + self.radius_m[j])
        estar = self._law_table[self.material[i], self.material[j], ESTAR]
        return float(np.sum(8.0 / 15.0 * estar * np.sqrt(rstar) * overlap**2.5))

    def bond_normal_force_n(self) -> np.ndarray:
        """Scalar normal force of each bond, compression positive (0 once broken)."""
        d = np.linalg.norm(self.positions_m[self.bond_j] - self.positions_m[self.bond_i], axis=1)
        kn = self.bond_table[self.bond_kind, 0] * np.pi * self.bond_radius_m**2
        return kn * (self.bond_length_m - d) * self.bond_intact

    @property
    def n_bonds(self) -> int:
        """Number of bonds formed."""
        return len(self.bond_i)

    def contacts(self) -> int:
        """Number of particle pairs whose physical radii overlap now."""
        return len(self._overlaps()[0])

    def memory_bytes(self) -> int:
        """Bytes held by the scene's state arrays (particles, pairs, bonds, walls)."""
        arrays = [v for v in vars(self).values() if isinstance(v, np.ndarray)]
        return int(sum(a.nbytes for a in arrays))

