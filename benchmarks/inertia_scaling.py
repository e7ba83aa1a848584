"""Does rotational inertia scaling change what a bending run measures? The scaled run
against the plain run loaded four times slower, on several packings.

    python -m benchmarks.inertia_scaling [--fidelity paper] [--seeds 0,1,2] [--threads 1]

Each packing runs the seed's stem (48 mm, 40 mm span) in three-point bending at the paper
campaign's corrected optimum with λ = 2.26 (:func:`corrected_optimum_spec`) twice:

* scaled: the automatic rotational inertia factor
  (:func:`dem_core.network.least_inertia_scale`) under the automatic run control;
* reference: no scaling, at a quarter of the speed the scaled run's control chose.

Prints a Markdown table: the factor, both runs' steps, the differences of the peak force,
the displacement at the peak and the initial stiffness, both failure modes and wall times.
"""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path

from benchmarks.convergence import packing_arguments
from dem_core.simulate import RunSpec, run_simulation, spec_for
from service.runner.dem_simulator import dem_name

TABLE1 = Path(__file__).resolve().parents[1] / "service" / "seed_paper" / \
    "table1_pb_factor_levels.csv"

# The paper campaign's corrected optimum (docs/campaigns.md, "The paper-resolution campaign"); the
# other four factors sit at the midpoints of the seed's Table 1.
CORRECTED_OPTIMUM = {"core_core.critical_normal_stress": 8.31e7,
                     "core_core.shear_stiffness": 5.80e10,
                     "skin_skin.critical_normal_stress": 1.30e7,
                     "skin_skin.shear_stiffness": 2.95e8}
RADIUS_RATIO = 2.26
FIRST_SPEED_M_S = 1.2  # campaign-paper.yaml's first speed


def table1_midpoints() -> dict[str, float]:
    """The midpoint of each of the seed's Table 1 ranges, by dem_core name."""
    with open(TABLE1) as table:
        return {dem_name(row["name"]): 0.5 * (float(row["low"]) + float(row["high"]))
                for row in csv.DictReader(table)}


def corrected_optimum_spec(fidelity: str = "paper", seed: int = 0, threads: int | None = 1,
                           inertia_scale: float | None = None) -> RunSpec:
    """The bending run of the paper campaign's corrected optimum at λ = 2.26."""
    parameters = {**table1_midpoints(), **CORRECTED_OPTIMUM}
    spec = spec_for("three-point-bending", fidelity, seed=seed, threads=threads,
                    parameters=parameters)
    return dataclasses.replace(spec, bond_radius_ratio=RADIUS_RATIO, inertia_scale=inertia_scale,
                               rig=dataclasses.replace(spec.rig,
                                                       first_speed_m_s=FIRST_SPEED_M_S))


def difference_percent(value: float, reference: float) -> float:
    """100 (value − reference) / reference."""
    return 100.0 * (value - reference) / reference


def compare(fidelity: str, seed: int, threads: int, slowdown: float = 4.0) -> dict:
    """The scaled run and the plain one ``slowdown`` times slower, on one packing."""
    scaled = run_simulation(corrected_optimum_spec(fidelity, seed, threads, None))
    speed = scaled.diagnostics["quasi_static"]["loading_speed_m_s"]
    plain = corrected_optimum_spec(fidelity, seed, threads, 1.0)
    reference = run_simulation(dataclasses.replace(
        plain, rig=dataclasses.replace(plain.rig, loading_speed_m_s=speed / slowdown)))
    s, r = scaled.responses, reference.responses
    return {"seed": seed, "particles": scaled.diagnostics["particles"],
            "inertia_scale": scaled.diagnostics["inertia_scale"],
            "time_step_s": scaled.diagnostics["time_step_s"],
            "reference_time_step_s": reference.diagnostics["time_step_s"],
            "steps": scaled.diagnostics["steps"],
            "reference_steps": reference.diagnostics["steps"],
            "peak_force_n": s["peak_force_n"], "reference_peak_force_n": r["peak_force_n"],
            "peak_percent": difference_percent(s["peak_force_n"], r["peak_force_n"]),
            "displacement_percent": difference_percent(s["displacement_at_peak_m"],
                                                        r["displacement_at_peak_m"]),
            "stiffness_percent": difference_percent(s["initial_stiffness_n_per_m"],
                                                     r["initial_stiffness_n_per_m"]),
            "mode": scaled.failure["mode"], "reference_mode": reference.failure["mode"],
            "wall_s": scaled.diagnostics["wall_s"],
            "reference_wall_s": reference.diagnostics["wall_s"]}


HEADER = ("| packing | spheres | factor | step (s) | steps | peak (N) | reference peak (N) | "
          "peak (%) | displacement at peak (%) | initial stiffness (%) | failure | "
          "reference failure | wall (s) | reference steps, wall (s) |\n"
          "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")


def row(r: dict) -> str:
    """One Markdown row of :func:`compare`'s result."""
    return (f"| {r['seed']} | {r['particles']} | {r['inertia_scale']:g} | "
            f"{r['time_step_s']:.3g} (plain {r['reference_time_step_s']:.3g}) | {r['steps']} | "
            f"{r['peak_force_n']:.1f} | {r['reference_peak_force_n']:.1f} | "
            f"{r['peak_percent']:+.2f} | {r['displacement_percent']:+.2f} | "
            f"{r['stiffness_percent']:+.2f} | {r['mode']} | {r['reference_mode']} | "
            f"{r['wall_s']:.0f} | {r['reference_steps']}, {r['reference_wall_s']:.0f} |")


def main() -> None:
    """Command-line entry point."""
    args = packing_arguments(__doc__)
    print(HEADER, flush=True)
    for seed in args.seeds:
        print(row(compare(args.fidelity, seed, args.threads)), flush=True)


if __name__ == "__main__":
    main()
