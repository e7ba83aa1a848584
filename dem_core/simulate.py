"""The one entry point the service calls: a run specification in, a result out.

``run_simulation(spec, progress)`` builds the specimen (cached), forms its bonds, mounts the
rig, loads it at constant speed and returns plain, picklable data: the responses
(``peak_force_n``, ``displacement_at_peak_m``, ``initial_stiffness_n_per_m``,
``work_to_failure_j``), the force–displacement curve, broken bonds by pair type over time,
and diagnostics (time step, steps, wall time (without the warm-up), the kernels' one-off
warm-up (see :func:`warm_up`), bond updates per second, the kinetic-to-work ratio that tells whether
the run was quasi-static, local damping and density scaling).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from dem_core.errors import InvalidSpecError
from dem_core.model import PAIRS, Effects, bond_sets, strength_multipliers
from dem_core.rigs import RigSpec, mount
from dem_core.scene import ContactLaw, Material, Scene
from dem_core.specimen import CORE, SKIN, SpecimenSpec, specimen

ENGINE_VERSION = "dem_core-2"
# The seed paper's densities; its particle moduli are not printed, so 100 MPa is assumed
# (they matter only where spheres physically overlap).
CORE_MATERIAL = Material("core", 1e8, 0.3, 984.69)
SKIN_MATERIAL = Material("skin", 1e8, 0.3, 1147.32)


@dataclass(frozen=True)
class Fidelity:
    """A preset of particle sizes and loading speed (geometry beyond them is the study's)."""

    core_particle_diameter_m: float
    skin_particle_diameter_m: float
    loading_speed_m_s: float
    length_m: float
    span_m: float
    density_scale: float = 1.0


FIDELITIES = {
    "test": Fidelity(0.002, 0.001, 0.2, 0.020, 0.016, density_scale=100.0),
    "fast": Fidelity(0.0014, 0.0007, 0.1, 0.032, 0.026),
    "paper": Fidelity(0.001, 0.0005, 0.05, 0.048, 0.040),
}


@dataclass(frozen=True)
class RunSpec:
    """Everything one simulation needs (plain data, picklable)."""

    rig: RigSpec = field(default_factory=RigSpec)
    specimen: SpecimenSpec = field(default_factory=SpecimenSpec)
    parameters: dict = field(default_factory=dict)
    effects: Effects = field(default_factory=Effects)
    core_material: Material = CORE_MATERIAL
    skin_material: Material = SKIN_MATERIAL
    particle_friction: float = 0.5
    particle_restitution: float = 0.5
    contact_radius_ratio: float = 1.1
    local_damping: float = 0.0
    density_scale: float = 1.0
    bond_moments: bool = True
    time_step_s: float | None = None
    seed: int = 0
    fidelity: str = "custom"
    threads: int | None = None


def spec_for(rig: str = "three-point-bending", fidelity: str = "test", seed: int = 0,
             parameters: dict | None = None, effects: dict | None = None,
             **overrides) -> RunSpec:
    """A RunSpec from a fidelity preset, ``{"pair.field": value}`` and ``{"effect.p": v}``."""
    if fidelity not in FIDELITIES:
        raise InvalidSpecError("fidelity", f"unknown {fidelity!r}; one of {sorted(FIDELITIES)}")
    preset = FIDELITIES[fidelity]
    specimen_spec = SpecimenSpec(length_m=preset.length_m,
                                 core_particle_diameter_m=preset.core_particle_diameter_m,
                                 skin_particle_diameter_m=preset.skin_particle_diameter_m,
                                 seed=seed)
    rig_spec = RigSpec(kind=rig, loading_speed_m_s=preset.loading_speed_m_s,
                       span_m=preset.span_m)
    overrides.setdefault("density_scale", preset.density_scale)
    return RunSpec(rig=rig_spec, specimen=specimen_spec, parameters=dict(parameters or {}),
                   effects=Effects().with_values(effects or {}), seed=seed,
                   fidelity=fidelity, **overrides)


@dataclass
class RunResult:
    """What a simulation returns (plain data)."""

    responses: dict
    bonds_broken: dict
    diagnostics: dict
    curve: dict
    engine_version: str = ENGINE_VERSION

    def to_dict(self) -> dict:
        """JSON-ready form (the ``bondcal simulate --json`` output)."""
        return dataclasses.asdict(self)


def build_scene(spec: RunSpec) -> tuple[Scene, object, dict]:
    """The specimen with its bonds and the rig mounted; returns (scene, probe, info)."""
    packing = specimen(spec.specimen)
    scene = Scene(local_damping=spec.local_damping, bond_moments=spec.bond_moments,
                  density_scale=spec.density_scale)
    core = scene.add_material(spec.core_material)
    skin = scene.add_material(spec.skin_material)
    law = ContactLaw(spec.particle_restitution, spec.particle_friction,
                     spec.effects.rolling["friction"])
    for a, b in ((core, core), (skin, skin), (core, skin)):
        scene.set_contact_law(a, b, law)
    is_core = packing.layer == CORE
    scene.add_particles(packing.positions_m[is_core], packing.radii_m[is_core], core)
    scene.add_particles(packing.positions_m[~is_core], packing.radii_m[~is_core], skin)
    order = np.concatenate([np.flatnonzero(is_core), np.flatnonzero(packing.layer == SKIN)])
    sets = bond_sets(spec.parameters, spec.effects)
    scene.set_bond_parameters(core, core, sets["core_core"])
    scene.set_bond_parameters(skin, skin, sets["skin_skin"])
    scene.set_bond_parameters(core, skin, sets["skin_core"])
    scene.form_bonds(spec.contact_radius_ratio, strength_multipliers(spec.effects, spec.seed))
    probe = mount(scene, spec.rig, packing.positions_m[order], packing.radii_m[order],
                  spec.specimen.length_m)
    info = {"solid_fraction": packing.solid_fraction, "specimen_key": spec.specimen.key()}
    return scene, probe, info


def _broken_by_pair(scene: Scene) -> dict[str, int]:
    kinds = scene.bond_kind[scene.bond_intact == 0]
    return {pair: int(np.sum(kinds == k)) for k, pair in enumerate(PAIRS)}


_warmed_up = False


def warm_up() -> float:
    """Compile the kernels (or load them from numba's cache) once per process, by building
    the test-fidelity bending scene and stepping it twice; returns the seconds that took
    (0 once done). A process's first run would otherwise carry that time, which on a cold
    cache is many times the run itself."""
    global _warmed_up
    if _warmed_up:
        return 0.0
    _warmed_up = True  # tried once: a failure here is the run's own to report
    started = time.perf_counter()
    scene, _, _ = build_scene(spec_for("three-point-bending", "test"))
    scene.prepare()
    scene.run(2)
    return time.perf_counter() - started


def run_simulation(spec: RunSpec, progress: Callable[[float], None] | None = None) -> RunResult:
    """Load the specimen in its rig until failure; ``progress(fraction)`` after each sample.

    Failure is a force below ``failure_drop_fraction`` of the peak with bonds broken (a
    dynamic dip of an unbroken specimen is not one); the run stops ``stop_after_peak_m``
    after the peak once it has failed, or at ``max_displacement_m``.

    Raises SimulationBlowUp if the state stops being finite or the kinetic energy outgrows
    the energy put in (see :meth:`Scene.run`).
    """
    import numba

    if spec.threads is not None:
        numba.set_num_threads(max(1, min(spec.threads, numba.config.NUMBA_NUM_THREADS)))
    compiled_s = warm_up()
    started = time.perf_counter()
    scene, probe, info = build_scene(spec)
    dt = scene.prepare(spec.time_step_s)
    rig = spec.rig
    total_steps = math.ceil(rig.max_displacement_m / rig.loading_speed_m_s / dt)
    chunk = max(1, total_steps // rig.samples)
    curve = {"displacement_m": [], "force_n": [], "kinetic_energy_j": [], "work_j": [],
             **{f"broken_{pair}": [] for pair in PAIRS}}
    peak, peak_at = 0.0, 0.0
    prepared = time.perf_counter()
    chunk_s = []
    while scene.step < total_steps:
        scene.reset_sums()
        chunk_started = time.perf_counter()
        scene.run(min(chunk, total_steps - scene.step))
        if len(chunk_s) < 2:
            chunk_s.append(time.perf_counter() - chunk_started)
        walls, grips = scene.mean_forces()
        force = probe.force_n(walls, grips)
        travel = scene.step * dt * rig.loading_speed_m_s
        kinetic = scene.kinetic_energy_j(free_only=True)
        work = scene.work_j
        curve["displacement_m"].append(travel)
        curve["force_n"].append(force)
        curve["kinetic_energy_j"].append(kinetic)
        curve["work_j"].append(work)
        broken = _broken_by_pair(scene)
        for pair, count in broken.items():
            curve[f"broken_{pair}"].append(count)
        if force > peak:
            peak, peak_at = force, travel
        if progress is not None:
            progress(scene.step / total_steps)
        failed = sum(broken.values()) > 0 and force < rig.failure_drop_fraction * peak
        if failed and travel >= peak_at + rig.stop_after_peak_m:
            break
    wall_s = time.perf_counter() - started
    stepping_s = time.perf_counter() - prepared
    responses = responses_of(curve["displacement_m"], curve["force_n"])
    at_peak = int(np.argmax(curve["force_n"]))
    work_at_peak = curve["work_j"][at_peak]
    diagnostics = {
        "particles": scene.n_particles,
        "bonds": scene.n_bonds,
        "steps": scene.step,
        "time_step_s": dt,
        "time_step_limit_s": scene.time_step_limit_s,
        "time_step_limited_by": scene.time_step_mode,
        "wall_s": wall_s,
        "warmup_s": compiled_s + max(0.0, chunk_s[0] - chunk_s[-1]),
        "bond_updates_per_s": scene.n_bonds * scene.step / max(stepping_s, 1e-9),
        "kinetic_to_work_ratio": (curve["kinetic_energy_j"][at_peak] / work_at_peak
                                  if work_at_peak > 0 else math.nan),
        "local_damping": spec.local_damping,
        "density_scale": spec.density_scale,
        "bond_moments": spec.bond_moments,
        "fidelity": spec.fidelity,
        "seed": spec.seed,
        "effects": spec.effects.active(),
        "pair_list_builds": scene.pair_list_builds,
        **info,
    }
    return RunResult(responses, _broken_by_pair(scene), diagnostics, curve)


def responses_of(displacement_m, force_n) -> dict[str, float]:
    """Peak force, displacement at peak, initial stiffness and work to failure of a curve.

    The initial stiffness is the least-squares slope of the points between 10 % and 50 %
    of the peak force before the peak; the work to failure is the trapezoidal area under
    the curve up to the peak.
    """
    d = np.asarray(displacement_m, float)
    f = np.asarray(force_n, float)
    at = int(np.argmax(f))
    peak = float(f[at])
    rising = slice(0, at + 1)
    window = (f[rising] >= 0.1 * peak) & (f[rising] <= 0.5 * peak)
    if np.count_nonzero(window) >= 3:
        stiffness = float(np.polyfit(d[rising][window], f[rising][window], 1)[0])
    else:
        stiffness = peak / d[at] if d[at] > 0 else math.nan
    work = float(np.trapezoid(np.concatenate([[0.0], f[:at + 1]]),
                              np.concatenate([[0.0], d[:at + 1]])))
    return {"peak_force_n": peak, "displacement_at_peak_m": float(d[at]),
            "initial_stiffness_n_per_m": stiffness, "work_to_failure_j": work}
