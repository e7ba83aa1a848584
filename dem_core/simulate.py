"""The one entry point the service calls: a run specification in, a result out.

``run_simulation(spec, progress)`` builds the specimen (cached), forms its bonds, mounts the
rig touching it, loads it (at constant speed, or ramped up to it from rest; chosen and
checked by the quasi-static run control of :mod:`dem_core.run_control`, and rerun slower if
needed) until it fails or reaches its travel, and returns plain, picklable data: the
responses (``peak_force_n``, ``displacement_at_peak_m``, ``initial_stiffness_n_per_m``,
``first_peak_force_n``, ``displacement_at_first_peak_m``, ``failed`` and, for a failed
run, ``work_to_failure_j``; see :func:`responses_of`), the failure's mode and place
(:mod:`dem_core.failure`), the force–displacement curve, broken bonds by pair type over
time, and diagnostics (time step and its limit, steps, travel limit, wall time (without
the warm-up), the kernels' one-off warm-up (see :func:`warm_up`), bond updates per second,
the kinetic-to-work ratio, the ramp, T₁ and the run control's verdict, λ per pair, local
damping, density and rotational inertia scaling).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from dem_core import failure, run_control
from dem_core.errors import InvalidSpecError
from dem_core.model import PAIRS, Effects, bond_sets, strength_multipliers
from dem_core.rigs import RigSpec, mount
from dem_core.scene import ContactLaw, Material, Scene
from dem_core.specimen import CORE, SKIN, SpecimenSpec, specimen

ENGINE_VERSION = "dem_core-5"
DROP_FRACTION = 0.2  # a fall by this share of the force so far ends the first rise
# The seed paper's densities; its particle moduli are not printed, so 100 MPa is assumed
# (they matter only where spheres physically overlap).
CORE_MATERIAL = Material("core", 1e8, 0.3, 984.69)
SKIN_MATERIAL = Material("skin", 1e8, 0.3, 1147.32)


@dataclass(frozen=True)
class Fidelity:
    """A resolution preset: the two layers' sphere diameters (the geometry is the study's)."""

    core_particle_diameter_m: float
    skin_particle_diameter_m: float


FIDELITIES = {
    "coarse": Fidelity(0.002, 0.001),
    "fast": Fidelity(0.0014, 0.0007),
    "paper": Fidelity(0.001, 0.0005),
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
    bond_radius_ratio: float = 1.0
    notch_x_m: float | None = None
    notch_depth_m: float = 0.0
    local_damping: float = 0.0
    density_scale: float = 1.0
    inertia_scale: float | None = 1.0
    bond_moments: bool = True
    time_step_s: float | None = None
    seed: int = 0
    fidelity: str = "custom"
    threads: int | None = None


DEFAULT_FIDELITY = "coarse"  # a study's resolution when it names none


def spec_for(rig: str = "three-point-bending", fidelity: str = DEFAULT_FIDELITY, seed: int = 0,
             parameters: dict | None = None, effects: dict | None = None,
             **overrides) -> RunSpec:
    """A RunSpec of the seed's stem at a resolution preset, with ``{"pair.field": value}``
    and ``{"effect.p": v}``; the loading speed and travel are automatic."""
    if fidelity not in FIDELITIES:
        raise InvalidSpecError("fidelity", f"unknown {fidelity!r}; one of {sorted(FIDELITIES)}")
    preset = FIDELITIES[fidelity]
    specimen_spec = SpecimenSpec(core_particle_diameter_m=preset.core_particle_diameter_m,
                                 skin_particle_diameter_m=preset.skin_particle_diameter_m,
                                 seed=seed)
    return RunSpec(rig=RigSpec(kind=rig), specimen=specimen_spec,
                   parameters=dict(parameters or {}),
                   effects=Effects().with_values(effects or {}), seed=seed,
                   fidelity=fidelity, **overrides)


@dataclass
class RunResult:
    """What a simulation returns (plain data)."""

    responses: dict
    bonds_broken: dict
    diagnostics: dict
    curve: dict
    failure: dict = field(default_factory=dict)
    engine_version: str = ENGINE_VERSION

    def to_dict(self) -> dict:
        """JSON-ready form (the ``bondcal simulate --json`` output)."""
        return dataclasses.asdict(self)


def build_scene(spec: RunSpec) -> tuple[Scene, object, dict]:
    """The specimen with its bonds and the rig mounted; returns (scene, probe, info)."""
    packing = specimen(spec.specimen)
    scene = Scene(local_damping=spec.local_damping, bond_moments=spec.bond_moments,
                  density_scale=spec.density_scale, inertia_scale=spec.inertia_scale)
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
    sets = bond_sets(spec.parameters, spec.effects, spec.bond_radius_ratio)
    scene.set_bond_parameters(core, core, sets["core_core"])
    scene.set_bond_parameters(skin, skin, sets["skin_skin"])
    scene.set_bond_parameters(core, skin, sets["skin_core"])
    scene.form_bonds(spec.contact_radius_ratio, strength_multipliers(spec.effects, spec.seed))
    if spec.notch_x_m is not None:
        scene.remove_bonds(_notch(spec))
    probe = mount(scene, spec.rig, packing.positions_m[order], packing.radii_m[order],
                  spec.specimen.length_m, spec.specimen.diameter_m)
    info = {"solid_fraction": packing.solid_fraction, "specimen_key": spec.specimen.key(),
            "bond_radius_ratio": {pair: sets[pair].radius_ratio for pair in PAIRS}}
    return scene, probe, info


def _notch(spec: RunSpec):
    """The bonds a notch cuts: a slot one core sphere wide at ``notch_x_m``, from the
    tension face (z = −R) up to ``notch_depth_m``."""
    if not 0 < spec.notch_depth_m < spec.specimen.diameter_m:
        raise InvalidSpecError("notch_depth_m", "must lie between 0 and the diameter")
    half_width = 0.5 * spec.specimen.core_particle_diameter_m
    bottom = -0.5 * spec.specimen.diameter_m

    def cut(midpoints_m: np.ndarray) -> np.ndarray:
        return ((np.abs(midpoints_m[:, 0] - spec.notch_x_m) < half_width)
                & (midpoints_m[:, 2] < bottom + spec.notch_depth_m))

    return cut


def _broken_by_pair(scene: Scene) -> dict[str, int]:
    kinds = scene.bond_kind[scene.bond_intact == 0]
    return {pair: int(np.sum(kinds == k)) for k, pair in enumerate(PAIRS)}


_warmed_up = False


def warm_up() -> float:
    """Compile the kernels (or load them from numba's cache) once per process, by building
    a small bonded scene and stepping it twice; returns the seconds that took (0 once
    done). A process's first run would otherwise carry that time, which on a cold cache
    is many times the run itself."""
    global _warmed_up
    if _warmed_up:
        return 0.0
    _warmed_up = True  # tried once: a failure here is the run's own to report
    started = time.perf_counter()
    spec = spec_for("three-point-bending", "coarse")
    small = dataclasses.replace(spec.specimen, diameter_m=0.004, length_m=0.02)
    rig = dataclasses.replace(spec.rig, span_m=0.016, max_displacement_m=1e-4,
                              loading_speed_m_s=0.1)
    scene, _, _ = build_scene(dataclasses.replace(spec, specimen=small, rig=rig))
    scene.prepare()
    scene.run(2)
    return time.perf_counter() - started


def run_simulation(spec: RunSpec, progress: Callable[[float], None] | None = None) -> RunResult:
    """Load the specimen in its rig until it fails or reaches its travel; ``progress``
    (fraction) after each sample.

    With an automatic loading speed (``rig.loading_speed_m_s`` None) a run that does not
    meet the quasi-static criterion of :mod:`dem_core.run_control` is run again slower;
    the result reports the criterion, the speed and the attempts. The failure semantics
    (:mod:`dem_core.failure`): a run that did not fail has its peak censored, and no
    ``work_to_failure_j``.

    Raises SimulationBlowUp if the state stops being finite or the kinetic energy outgrows
    the energy put in (see :meth:`Scene.run`).
    """
    import numba

    if spec.threads is not None:
        numba.set_num_threads(max(1, min(spec.threads, numba.config.NUMBA_NUM_THREADS)))
    spec.rig.validate(spec.specimen.length_m, spec.specimen.diameter_m)
    compiled_s = warm_up()
    started = time.perf_counter()
    automatic = spec.rig.loading_speed_m_s is None
    if not automatic:
        speed, ramp_s = spec.rig.loading_speed_m_s, spec.rig.ramp_s
    else:
        speed = spec.rig.first_speed_m_s or run_control.FIRST_SPEED_M_S[spec.rig.kind]
        ramp_s = run_control.ramp_for_s(spec.rig.first_period_s)
    attempts, reported = 0, [0.0]

    def monotone(fraction: float) -> None:
        """A rerun restarts its travel; the progress reported never goes back."""
        if progress is not None and fraction > reported[0]:
            reported[0] = fraction
            progress(fraction)

    while True:
        attempts += 1
        result = _load(spec, speed, ramp_s, monotone)
        diagnostics = result.diagnostics
        outcome = run_control.assess(speed, automatic,
                                     result.responses["displacement_at_peak_m"],
                                     diagnostics["lowest_period_s"],
                                     diagnostics["kinetic_to_work_ratio"], attempts, ramp_s)
        if outcome.met or not automatic or not result.failure["failed"] or attempts == 3:
            break
        speed = run_control.slower_speed_m_s(outcome)
        ramp_s = run_control.ramp_for_s(outcome.lowest_period_s)
    diagnostics["quasi_static"] = outcome.as_dict()
    diagnostics["wall_s"] = time.perf_counter() - started
    diagnostics["warmup_s"] += compiled_s
    return result


def travel_m(spec: RunSpec) -> float:
    """The travel limit: the rig's, or from the geometry (a third of the span in
    bending, a tenth of the length in tension, three tenths in compression, the radius in
    shear)."""
    rig = spec.rig
    if rig.max_displacement_m is not None:
        return rig.max_displacement_m
    return {"three-point-bending": rig.span_m / 3.0, "tension": 0.1 * spec.specimen.length_m,
            "compression": 0.3 * spec.specimen.length_m,
            "shear": 0.5 * spec.specimen.diameter_m}[rig.kind]


def _load(spec: RunSpec, speed_m_s: float, ramp_s: float, progress) -> RunResult:
    """One loading of a fresh scene at ``speed_m_s``, reached by a linear ramp over
    ``ramp_s`` (see :func:`run_simulation`)."""
    rig = dataclasses.replace(spec.rig, loading_speed_m_s=speed_m_s, ramp_s=ramp_s)
    spec = dataclasses.replace(spec, rig=rig)
    scene, probe, info = build_scene(spec)
    dt = scene.prepare(spec.time_step_s)
    travel_limit = travel_m(spec)
    total_steps = math.ceil(run_control.time_to_travel_s(travel_limit, speed_m_s, ramp_s) / dt)
    chunk = max(1, total_steps // rig.samples)
    loading = _Loading(scene, probe, speed_m_s, round(ramp_s / dt))
    curve = {"displacement_m": [], "force_n": [], "kinetic_energy_j": [], "work_j": [],
             **{f"broken_{pair}": [] for pair in PAIRS}}
    peak, peak_at = 0.0, 0.0
    prepared = time.perf_counter()
    chunk_s = []
    has_failed = False
    while scene.step < total_steps:
        scene.reset_sums()
        chunk_started = time.perf_counter()
        loading.run(min(chunk, total_steps - scene.step))
        if len(chunk_s) < 2:
            chunk_s.append(time.perf_counter() - chunk_started)
        walls, grips = scene.mean_forces()
        force = probe.force_n(walls, grips)
        travel = loading.travel_m
        curve["displacement_m"].append(travel)
        curve["force_n"].append(force)
        curve["kinetic_energy_j"].append(scene.kinetic_energy_j(free_only=True))
        curve["work_j"].append(scene.work_j)
        broken = _broken_by_pair(scene)
        for pair, count in broken.items():
            curve[f"broken_{pair}"].append(count)
        if force > peak:
            peak, peak_at = force, travel
        progress(scene.step / total_steps)
        has_failed = failure.failed(curve["force_n"], sum(broken.values()),
                                    rig.failure_drop_fraction)
        if has_failed and travel >= peak_at + rig.stop_after_peak_m:
            break
    stepping_s = time.perf_counter() - prepared
    responses = responses_of(curve["displacement_m"], curve["force_n"])
    if not has_failed:
        del responses["work_to_failure_j"]
    outcome = failure.classify(has_failed, rig.kind, scene.bond_midpoints_m(),
                               scene.bond_broken_step, scene.bond_broken_mode,
                               spec.specimen.length_m, 0.5 * spec.specimen.diameter_m,
                               rig.span_m, rig.indenter_radius_m)
    reference = _before_failure(curve)
    work = curve["work_j"][reference]
    modal_mass = run_control.modal_mass_kg(rig.kind, scene.mass_kg,
                                           scene.start_positions_m[:, 0],
                                           spec.specimen.length_m, rig.span_m)
    diagnostics = {
        "particles": scene.n_particles,
        "bonds": scene.n_bonds,
        "steps": scene.step,
        "time_step_s": dt,
        "time_step_limit_s": scene.time_step_limit_s,
        "time_step_limited_by": scene.time_step_mode,
        "travel_limit_m": travel_limit,
        "ramp_s": ramp_s,
        "warmup_s": max(0.0, chunk_s[0] - chunk_s[-1]),
        "bond_updates_per_s": scene.n_bonds * scene.step / max(stepping_s, 1e-9),
        "kinetic_to_work_ratio": (curve["kinetic_energy_j"][reference] / work
                                  if work > 0 else math.nan),
        "lowest_period_s": run_control.lowest_period_s(
            modal_mass, responses["initial_stiffness_n_per_m"]),
        "local_damping": spec.local_damping,
        "density_scale": spec.density_scale,
        "inertia_scale": scene.inertia_scale,
        "bond_moments": spec.bond_moments,
        "fidelity": spec.fidelity,
        "seed": spec.seed,
        "effects": spec.effects.active(),
        "pair_list_builds": scene.pair_list_builds,
        **info,
    }
    responses["failed"] = 1.0 if has_failed else 0.0
    return RunResult(responses, _broken_by_pair(scene), diagnostics, curve,
                     outcome.as_dict())


class _Loading:
    """The rig's loading: its speed rising from 0 to ``speed_m_s`` over ``ramp_steps``
    steps in RAMP_LEVELS equal stairs (each at the ramp's speed at its middle), then
    constant; ``travel_m`` is the distance moved so far."""

    RAMP_LEVELS = 64

    def __init__(self, scene: Scene, probe, speed_m_s: float, ramp_steps: int):
        self.scene, self.probe, self.speed_m_s = scene, probe, speed_m_s
        self.ramp_steps = ramp_steps
        self.stair_steps = max(1, math.ceil(ramp_steps / self.RAMP_LEVELS))
        self.travel_m = 0.0

    def run(self, n_steps: int) -> None:
        """Advance ``n_steps`` steps, changing the speed at each stair."""
        while n_steps > 0:
            step = self.scene.step
            if step < self.ramp_steps:
                stair = step // self.stair_steps
                steps = min(n_steps, (stair + 1) * self.stair_steps - step)
                speed = self.speed_m_s * min(1.0, (stair + 0.5) * self.stair_steps
                                             / self.ramp_steps)
            else:
                steps, speed = n_steps, self.speed_m_s
            self.probe.set_speed(self.scene, speed)
            self.scene.run(steps)
            self.travel_m += speed * steps * self.scene.time_step_s
            n_steps -= steps


def _before_failure(curve: dict) -> int:
    """The sample at the peak, or the one before it when bonds broke during the peak's."""
    at = int(np.argmax(curve["force_n"]))
    broken = [sum(curve[f"broken_{pair}"][k] for pair in PAIRS) for k in range(at + 1)]
    if at > 0 and broken[at] > broken[at - 1]:
        return at - 1
    return at


def responses_of(displacement_m, force_n) -> dict[str, float]:
    """Peak force, displacement at peak, initial stiffness, work to failure and the first
    peak of a curve.

    The first rise is the curve up to its first drop: a fall by ``DROP_FRACTION`` of the
    force reached so far once that has passed 50 % of the peak (so that the ringing of a
    fast run at low force is no drop). The first peak is the highest point of the first
    rise; on a curve with one peak it is the peak, and on a curve with two (a tension
    specimen whose core fails before its skin) it is the first, however the two compare.
    The initial stiffness is the least-squares slope of the first rise's points between
    10 % and 50 % of the peak force, so that a curve with two peaks does not mix its
    branches. The work to failure is the trapezoidal area under the curve up to the peak.
    """
    d = np.asarray(displacement_m, float)
    f = np.asarray(force_n, float)
    at = int(np.argmax(f))
    peak = float(f[at])
    running = np.maximum.accumulate(f[:at + 1])
    drops = np.flatnonzero((running >= 0.5 * peak) & (f[:at + 1] < (1 - DROP_FRACTION) * running))
    rise = slice(0, int(drops[0]) if drops.size else at + 1)
    first = int(np.argmax(f[rise]))
    window = (f[rise] >= 0.1 * peak) & (f[rise] <= 0.5 * peak)
    if np.count_nonzero(window) >= 3:
        stiffness = float(np.polyfit(d[rise][window], f[rise][window], 1)[0])
    else:
        stiffness = peak / d[at] if d[at] > 0 else math.nan
    work = float(np.trapezoid(np.concatenate([[0.0], f[:at + 1]]),
                              np.concatenate([[0.0], d[:at + 1]])))
    return {"peak_force_n": peak, "displacement_at_peak_m": float(d[at]),
            "initial_stiffness_n_per_m": stiffness, "work_to_failure_j": work,
            "first_peak_force_n": float(f[first]),
            "displacement_at_first_peak_m": float(d[first])}
