"""Two-layer cylindrical stem specimens: a core of large spheres inside a skin of small ones.

The specimen's axis is x, from 0 to ``length_m``, centred on y = z = 0. Spheres are placed
at random (seeded) in their layer at the target solid fraction, then relaxed until no two
overlap by more than ``overlap_tolerance`` of their radii sum (so bonds form stress-free and
Hertz–Mindlin carries no preload). Packings are cached by the hash of their specification:
in memory, and as ``.npz`` files under ``$BONDCAL_SPECIMEN_CACHE`` (default
``~/.cache/bondcal/specimens``), so all runs of a study reuse one packing.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dem_core.errors import InvalidSpecError
from dem_core.kernels.neighbors import build_pairs
from dem_core.kernels.packing import confine, push_apart

GENERATOR_VERSION = 2
GROWTH_START = 0.8
MAX_ROUNDS = 20
CORE = 0
SKIN = 1


@dataclass(frozen=True)
class SpecimenSpec:
    """Geometry and particles of a two-layer specimen (SI units; seed paper defaults)."""

    diameter_m: float = 0.008
    length_m: float = 0.048
    skin_thickness_m: float = 0.001
    core_particle_diameter_m: float = 0.001
    skin_particle_diameter_m: float = 0.0005
    particle_size_spread: float = 0.0
    solid_fraction: float = 0.58
    overlap_tolerance: float = 0.002
    seed: int = 0

    def validate(self) -> None:
        """Raise InvalidSpecError naming the first field out of range."""
        for name in ("diameter_m", "length_m", "skin_thickness_m", "core_particle_diameter_m",
                     "skin_particle_diameter_m"):
            if not getattr(self, name) > 0:
                raise InvalidSpecError(f"specimen.{name}",
                                       f"must be > 0, got {getattr(self, name)}")
        if self.skin_thickness_m >= self.diameter_m / 2:
            raise InvalidSpecError("specimen.skin_thickness_m", "must be below the radius")
        if not 0.0 <= self.particle_size_spread < 0.5:
            raise InvalidSpecError("specimen.particle_size_spread", "must lie in [0, 0.5)")
        if not 0.1 <= self.solid_fraction <= 0.62:
            raise InvalidSpecError("specimen.solid_fraction", "must lie in [0.1, 0.62]")
        if self.skin_particle_diameter_m > 2 * self.skin_thickness_m:
            raise InvalidSpecError("specimen.skin_particle_diameter_m",
                                   "must not exceed twice the skin thickness")

    def key(self) -> str:
        """Hash of the specification and generator version (the cache key)."""
        text = json.dumps({**dataclasses.asdict(self), "generator": GENERATOR_VERSION},
                          sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:20]


@dataclass(frozen=True)
class Packing:
    """A generated specimen: sphere centres, radii and layer (CORE or SKIN)."""

    spec: SpecimenSpec
    positions_m: np.ndarray
    radii_m: np.ndarray
    layer: np.ndarray
    solid_fraction: float
    max_overlap_ratio: float

    @property
    def n_particles(self) -> int:
        """Number of spheres."""
        return len(self.radii_m)


_MEMORY: dict[str, Packing] = {}


def cache_dir() -> Path:
    """Where packings are kept between processes."""
    return Path(os.environ.get("BONDCAL_SPECIMEN_CACHE",
                               Path.home() / ".cache" / "bondcal" / "specimens"))


def specimen(spec: SpecimenSpec) -> Packing:
    """The packing of ``spec``: from memory, from the file cache, or generated and cached."""
    spec.validate()
    key = spec.key()
    if key in _MEMORY:
        return _MEMORY[key]
    path = cache_dir() / f"{key}.npz"
    if path.exists():
        data = np.load(path)
        packing = Packing(spec, data["positions_m"], data["radii_m"], data["layer"],
                          float(data["solid_fraction"]), float(data["max_overlap_ratio"]))
    else:
        packing = generate(spec)
        path.parent.mkdir(parents=True, exist_ok=True)
        temporary = path.with_suffix(f".{os.getpid()}.tmp.npz")
        np.savez(temporary, positions_m=packing.positions_m, radii_m=packing.radii_m,
                 layer=packing.layer, solid_fraction=packing.solid_fraction,
                 max_overlap_ratio=packing.max_overlap_ratio)
        os.replace(temporary, path)
    _MEMORY[key] = packing
    return packing


def _layer_spheres(rng, count, diameter, spread, r_low, r_high, length):
    radius = 0.5 * diameter * (1.0 + spread * rng.uniform(-1.0, 1.0, count))
    rho = np.sqrt(rng.uniform(r_low**2, r_high**2, count))
    angle = rng.uniform(0.0, 2.0 * math.pi, count)
    x = rng.uniform(0.0, length, count)
    return np.column_stack([x, rho * np.cos(angle), rho * np.sin(angle)]), radius


def _relax(pos, radius, is_skin, core, outer, length, tolerance, max_sweeps, grow) -> float:
    """Remove overlaps sweep by sweep until below ``tolerance``; returns the worst.

    With ``grow`` the radii grow from GROWTH_START to full size over the first quarter of
    the sweeps, which lets the random packing rearrange before it is dense.
    """
    worst = math.inf
    growth_sweeps = max_sweeps // 4
    start = GROWTH_START if grow else 1.0
    for sweep in range(max_sweeps):
        scale = start + (1.0 - start) * min(1.0, sweep / growth_sweeps)
        grown = radius * scale
        if sweep % 5 == 0 or sweep <= growth_sweeps:
            first, second = build_pairs(pos, grown, 0.3 * float(grown.min()))
        worst = push_apart(pos, grown, first, second)
        confine(pos, grown, is_skin, core, outer, length)
        if sweep >= growth_sweeps and worst < tolerance:
            break
    return worst


def _without_worst_overlaps(pos, radius) -> np.ndarray:
    """Mask that drops the later sphere of the worst-overlapping pairs (at most 1 %)."""
    first, second = build_pairs(pos, radius, 0.0)
    reach = radius[first] + radius[second]
    overlap = (reach - np.linalg.norm(pos[second] - pos[first], axis=1)) / reach
    worst_first = np.argsort(-overlap, kind="stable")[:max(1, len(radius) // 100)]
    worst_first = worst_first[overlap[worst_first] > 0.5 * overlap.max()]
    keep = np.ones(len(radius), bool)
    keep[second[worst_first]] = False
    return keep


def generate(spec: SpecimenSpec, max_sweeps: int = 600) -> Packing:
    """Place and relax the spheres of ``spec`` (deterministic for a given seed).

    Spheres that still overlap after relaxing are removed (the later of each pair) and the
    rest relaxed again, so the packing is as dense as the layers allow near the target;
    the solid fraction reached is reported.
    """
    spec.validate()
    rng = np.random.default_rng(spec.seed)
    outer = spec.diameter_m / 2
    core = outer - spec.skin_thickness_m
    spread = spec.particle_size_spread
    mean_cube = 1.0 + spread**2  # E[(1 + s·U)³] for U uniform on [−1, 1]
    counts = {}
    for layer, (low, high, diameter) in {
            CORE: (0.0, core, spec.core_particle_diameter_m),
            SKIN: (core, outer, spec.skin_particle_diameter_m)}.items():
        layer_volume = math.pi * (high**2 - low**2) * spec.length_m
        counts[layer] = round(spec.solid_fraction * layer_volume
                                   / (math.pi / 6 * diameter**3 * mean_cube))
    core_pos, core_r = _layer_spheres(rng, counts[CORE], spec.core_particle_diameter_m,
                                      spread, 0.0, core, spec.length_m)
    skin_pos, skin_r = _layer_spheres(rng, counts[SKIN], spec.skin_particle_diameter_m,
                                      spread, core, outer, spec.length_m)
    pos = np.ascontiguousarray(np.vstack([core_pos, skin_pos]))
    radius = np.concatenate([core_r, skin_r])
    layer = np.concatenate([np.full(len(core_r), CORE, np.int8),
                            np.full(len(skin_r), SKIN, np.int8)])
    for round_number in range(MAX_ROUNDS):
        worst = _relax(pos, radius, layer == SKIN, core, outer, spec.length_m,
                       spec.overlap_tolerance, max_sweeps, grow=round_number == 0)
        if worst < spec.overlap_tolerance:
            break
        keep = _without_worst_overlaps(pos, radius)
        pos, radius, layer = np.ascontiguousarray(pos[keep]), radius[keep], layer[keep]
    order = spatial_order(pos, 2.0 * float(radius.max()))
    pos, radius, layer = np.ascontiguousarray(pos[order]), radius[order], layer[order]
    solid = float(np.sum(4 / 3 * np.pi * radius**3) / (math.pi * outer**2 * spec.length_m))
    return Packing(spec, pos, radius, layer, solid, float(worst))


def spatial_order(pos: np.ndarray, cell_m: float) -> np.ndarray:
    """An order that keeps neighbours close in memory: by cell along x, then y, then z.

    Bond and contact loops then touch nearby array entries, which the caches reward.
    """
    cells = np.floor((pos - pos.min(axis=0)) / cell_m).astype(np.int64)
    return np.lexsort((pos[:, 0], cells[:, 2], cells[:, 1], cells[:, 0]))
