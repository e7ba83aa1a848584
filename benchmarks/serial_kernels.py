"""The serial twins against the parallel kernels on one thread, side by side in one process.

    python -m benchmarks.serial_kernels [--rounds 15]

On each specimen (the 16 mm tension specimen of the engine's thread-count test, the stem
at the coarse resolution in bending and at the paper resolution in bending) one scene is
stepped in alternating chunks by :func:`dem_core.kernels.stepper.advance` (the parallel
build, on one thread) and by its serial twin (:func:`dem_core.kernels.serial.for_threads`),
so that both see the same states and the same machine. Prints the medians of the CPU time
per step and their ratio.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time

import numba

from dem_core.kernels.serial import for_threads
from dem_core.kernels.stepper import REBUILD, advance
from dem_core.simulate import build_scene, spec_for

SPEED_M_S = 0.2
SPECIMENS = {  # name: (rig, fidelity, length_m or None for the stem's, steps per chunk)
    "16 mm tension specimen": ("tension", "coarse", 0.016, 1000),
    "stem, coarse, bending": ("three-point-bending", "coarse", None, 300),
    "stem, paper, bending": ("three-point-bending", "paper", None, 40),
}


def loaded_scene(rig: str, fidelity: str, length_m: float | None):
    """The specimen mounted in its rig at SPEED_M_S, prepared and 200 steps in."""
    spec = spec_for(rig, fidelity, threads=1)
    specimen = spec.specimen if length_m is None else dataclasses.replace(
        spec.specimen, length_m=length_m)
    spec = dataclasses.replace(spec, specimen=specimen, rig=dataclasses.replace(
        spec.rig, loading_speed_m_s=SPEED_M_S))
    scene, _, _ = build_scene(spec)
    scene.prepare(spec.time_step_s)
    scene.run(200)
    return scene


def cpu_s_per_step(scene, kernel, steps: int) -> float:
    """Step ``scene`` by up to ``steps`` with ``kernel``; CPU seconds per step done."""
    started = time.process_time()
    done, status, _ = kernel(*scene.stepping_arguments(steps))
    elapsed = time.process_time() - started
    scene.step += done
    if status == REBUILD:
        scene._rebuild_pairs()
    return elapsed / done


def compare(name: str, rounds: int) -> str:
    """One Markdown row: the medians per step of both builds and their ratio."""
    rig, fidelity, length_m, steps = SPECIMENS[name]
    scene = loaded_scene(rig, fidelity, length_m)
    twin = for_threads(advance)
    times = {advance: [], twin: []}
    for kernel in times:
        cpu_s_per_step(scene, kernel, 10)
    for _ in range(rounds):
        for kernel in times:
            times[kernel].append(cpu_s_per_step(scene, kernel, steps))
    parallel, serial = (statistics.median(times[k]) for k in (advance, twin))
    return (f"| {name} | {scene.n_particles:,} | {scene.n_bonds:,} | {1e6 * parallel:.0f} | "
            f"{1e6 * serial:.0f} | {parallel / serial:.2f} |")


def main() -> None:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=15)
    args = parser.parse_args()
    numba.set_num_threads(1)
    print("| specimen | spheres | bonds | parallel build (µs/step) | serial twin (µs/step) | "
          "ratio |\n| --- | --- | --- | --- | --- | --- |", flush=True)
    for name in SPECIMENS:
        print(compare(name, args.rounds), flush=True)


if __name__ == "__main__":
    main()
