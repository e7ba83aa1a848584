"""``bondcal bench dem``: the engine's speed and memory on the peer codes' problems.

Problems (the peer inputs under ``benchmarks/peer_inputs/`` build the same scenes;
``benchmarks/peer_inputs/problems.json``):

* ``bonded``: the standard bonded three-point-bending specimen at "paper" fidelity (the
  seed's 1 mm / 0.5 mm spheres), full time steps (bonds, contacts, walls, integration);
* ``beam``: the peers' bonded lattice beam (100 × 10 × 10 spheres, 27,900 bonds);
* ``granular``: 10,000 Hertz–Mindlin spheres settling in a box (20 × 20 × 25 lattice);
* ``paper_run``: the wall time of one whole bending run of the seed's stem at the paper
  resolution, to failure, under the automatic run control, on 1 and 2 threads (one run
  each, not a median: a run takes minutes).

Each rate is the median of three timed repeats, measured in one process on 1 and 2
threads (the peer problems' on fresh scenes, over their own warm-up and timed steps);
``warm_start_s`` is a fresh process importing dem_core and stepping a scene with the JIT
cache warm.  ``python -m benchmarks.dem`` adds the installed peers' figures.
"""

from __future__ import annotations

import dataclasses
import statistics
import subprocess
import sys
import time

import numba
import numpy as np

from dem_core import run_control
from dem_core.scene import BondParameters, ContactLaw, Material, Scene
from dem_core.simulate import build_scene, run_simulation, spec_for

REPEATS = 3
# The peer problems' warm-up and timed steps (benchmarks/peer_inputs/problems.json), so that
# dem_core is timed over the same stretch of the same run as the peers are.
PEER_STEPS = {"granular": (1000, 5000), "bonded_beam": (200, 2000)}


def lattice(counts, spacing, first):
    """Simple-cubic lattice sites, x index fastest."""
    nx, ny, nz = counts
    k, j, i = np.meshgrid(range(nz), range(ny), range(nx), indexing="ij")
    return np.column_stack([i.ravel(), j.ravel(), k.ravel()]) * spacing + np.asarray(first)


def granular_scene() -> Scene:
    """The ``granular`` peer problem."""
    scene = Scene(gravity_m_s2=(0, 0, -9.81), skin_m=1e-4)
    m = scene.add_material(Material("grain", 1e7, 0.3, 2500))
    law = ContactLaw(0.5, 0.5)
    scene.set_contact_law(m, m, law)
    scene.add_particles(lattice((20, 20, 25), 1e-3, (0.5e-3,) * 3), 0.5e-3, m)
    for point, normal in (([0, 0, 0], [1, 0, 0]), ([20e-3, 0, 0], [-1, 0, 0]),
                          ([0, 0, 0], [0, 1, 0]), ([0, 20e-3, 0], [0, -1, 0]),
                          ([0, 0, 0], [0, 0, 1])):
        scene.add_plane(point, normal, material=Material("wall", 1e7, 0.3, 2500), law=law)
    scene.prepare(time_step_s=2e-6)
    return scene


def beam_scene() -> Scene:
    """The ``bonded_beam`` peer problem."""
    scene = Scene(skin_m=1e-4)
    m = scene.add_material(Material("beam", 1e8, 0.3, 1000))
    sites = lattice((100, 10, 10), 1e-3, (0.5e-3,) * 3)
    scene.add_particles(sites, 0.5e-3, m)
    scene.set_bond_parameters(m, m, BondParameters(1e10, 4e9, 1e7, 1e7))
    scene.form_bonds(contact_radius_ratio=1.0 + 1e-6)
    index = np.rint((sites - 0.5e-3) / 1e-3).astype(int)
    fixed = (index[:, 2] == 0) & np.isin(index[:, 0], (0, 99))
    loaded = (index[:, 2] == 9) & np.isin(index[:, 0], (49, 50))
    scene.prescribe(np.flatnonzero(fixed), [0, 0, 0])
    scene.prescribe(np.flatnonzero(loaded), [0, 0, -0.01])
    scene.prepare(time_step_s=5e-7)
    return scene


# Each peer problem's scene and what its figure counts per step.
PEER_SCENES = {"granular": (granular_scene, lambda scene: scene.n_particles),
               "bonded_beam": (beam_scene, lambda scene: int(scene.bond_intact.sum()))}


def bending_scene() -> Scene:
    """The standard bonded bending specimen at "paper" fidelity, ready to step."""
    spec = spec_for("three-point-bending", "paper")
    rig = dataclasses.replace(spec.rig, loading_speed_m_s=run_control.FIRST_SPEED_M_S[
        "three-point-bending"])
    scene, _, _ = build_scene(dataclasses.replace(spec, rig=rig))
    scene.prepare()
    return scene


def paper_run(threads: int, spec=None) -> dict:
    """One paper-resolution bending run to failure (the seed's optimum unless ``spec`` is
    given), under the automatic run control, on ``threads`` threads (packing cached,
    kernels warm)."""
    spec = spec or spec_for("three-point-bending", "paper", threads=threads)
    result = run_simulation(spec)
    d = result.diagnostics
    return {"wall_s": d["wall_s"], "steps": d["steps"], "time_step_s": d["time_step_s"],
            "inertia_scale": d["inertia_scale"],
            "failed": result.failure["failed"], "mode": result.failure["mode"],
            "peak_force_n": result.responses["peak_force_n"],
            "quasi_static": d["quasi_static"]["met"],
            "attempts": d["quasi_static"]["attempts"],
            "ramp_periods": d["quasi_static"]["ramp_periods"]}


def describe_run(label: str, run: dict) -> str:
    """One line on a :func:`paper_run` record."""
    return (f"{label}: {run['wall_s']:.1f} s, {run['steps']} steps of "
            f"{run['time_step_s']:.3g} s (rotational inertia × {run['inertia_scale']:g})"
            + (f", ramped over {run['ramp_periods']:.2f} T1" if run["ramp_periods"] else "")
            + f", peak {run['peak_force_n']:.1f} N, {run['mode']}, quasi-static "
            f"{'met' if run['quasi_static'] else 'NOT met'} in {run['attempts']} attempt(s)")


def peer_rate(problem: str, threads: int) -> tuple[float, int]:
    """The peers' figure of ``problem`` for dem_core on ``threads`` threads, and the items it
    counts (particles, or intact bonds after the timed steps): the median over REPEATS fresh
    scenes of the timed steps after the warm-up, as the peers are timed."""
    numba.set_num_threads(threads)
    warmup, timed = PEER_STEPS[problem]
    make_scene, count = PEER_SCENES[problem]
    rates = []
    for _ in range(REPEATS):
        scene = make_scene()
        scene.run(warmup)
        start = time.perf_counter()
        scene.run(timed)
        elapsed = time.perf_counter() - start
        items = count(scene)
        rates.append(items * timed / elapsed)
    return statistics.median(rates), items


def _rate(scene: Scene, steps: int, items: int, threads: int) -> float:
    numba.set_num_threads(threads)
    scene.run(max(1, steps // 10))
    times = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        scene.run(steps)
        times.append(time.perf_counter() - start)
    return items * steps / statistics.median(times)


def warm_start_s() -> float:
    """Seconds for a fresh process to import dem_core, build, prepare and step a scene."""
    code = ("import time; t = time.perf_counter(); "
            "from dem_core.bench import beam_scene; s = beam_scene(); s.run(10); "
            "print(time.perf_counter() - t)")
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True,
                         text=True)
    return float(out.stdout.strip().splitlines()[-1])


def run_bench() -> dict:
    """All figures of ``bondcal bench dem`` (see the module docstring)."""
    threads = numba.config.NUMBA_NUM_THREADS
    result: dict = {"threads_available": threads}
    bending = bending_scene()
    result["bonded"] = {
        "particles": bending.n_particles, "bonds": bending.n_bonds,
        "time_step_s": bending.time_step_s,
        "bond_updates_per_s_1t": _rate(bending, 200, bending.n_bonds, 1),
        "bond_updates_per_s_2t": _rate(bending, 200, bending.n_bonds, min(2, threads)),
    }
    result["memory_bytes_per_particle"] = bending.memory_bytes() / bending.n_particles
    beam_rate, bonds = peer_rate("bonded_beam", 1)
    result["beam"] = {"bonds": bonds, "bond_updates_per_s_1t": beam_rate}
    granular_rate, particles = peer_rate("granular", 1)
    result["granular"] = {"particles": particles, "particle_steps_per_s_1t": granular_rate,
                          "particle_steps_per_s_2t": peer_rate("granular", min(2, threads))[0]}
    numba.set_num_threads(threads)
    result["warm_start_s"] = warm_start_s()
    result["paper_run"] = {f"{n}t": paper_run(n) for n in sorted({1, min(2, threads)})}
    numba.set_num_threads(threads)
    return result


def print_bench(result: dict) -> None:
    """Human-readable figures of :func:`run_bench`."""
    b, g, beam = result["bonded"], result["granular"], result["beam"]
    print(f"bonded bending specimen ({b['particles']} spheres, {b['bonds']} bonds): "
          f"{b['bond_updates_per_s_1t']:.3g} bond-updates/s on 1 thread, "
          f"{b['bond_updates_per_s_2t']:.3g} on 2 "
          f"({b['bond_updates_per_s_2t'] / b['bond_updates_per_s_1t']:.2f}×)")
    print(f"bonded lattice beam ({beam['bonds']} bonds): "
          f"{beam['bond_updates_per_s_1t']:.3g} bond-updates/s on 1 thread")
    print(f"granular packing ({g['particles']} spheres): "
          f"{g['particle_steps_per_s_1t']:.3g} particle-steps/s on 1 thread, "
          f"{g['particle_steps_per_s_2t']:.3g} on 2")
    print(f"memory: {result['memory_bytes_per_particle']:.0f} bytes per particle; "
          f"warm start {result['warm_start_s']:.2f} s")
    for label, run in result["paper_run"].items():
        print(describe_run(f"paper-resolution bending run to failure on {label[:-1]} "
                           f"thread(s)", run))
