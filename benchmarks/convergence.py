"""Is the automatic run control quasi-static? The peak bending force under it, and loaded
four times slower, on several packings.

    python -m benchmarks.convergence [--fidelity paper] [--seeds 0,1,2] [--threads 1]

For each packing: one three-point-bending run of the seed's stem (48 mm, 40 mm span) with
the seed paper's published bond parameters under the automatic run control
(:mod:`dem_core.run_control`), then the same run at a quarter of the speed the control
chose. Prints a Markdown table (speed, periods to peak, kinetic/work, both peaks and their
difference, wall times).
"""

from __future__ import annotations

import argparse
import dataclasses

from dem_core.simulate import run_simulation, spec_for


def study(fidelity: str, seeds: list[int], threads: int, slowdown: float = 4.0,
          **overrides) -> list[dict]:
    """One automatic and one ``slowdown`` times slower run per packing seed."""
    rows = []
    for seed in seeds:
        spec = spec_for("three-point-bending", fidelity, seed=seed, threads=threads,
                        **overrides)
        auto = run_simulation(spec)
        control = auto.diagnostics["quasi_static"]
        slow_rig = dataclasses.replace(spec.rig,
                                       loading_speed_m_s=control["loading_speed_m_s"] / slowdown)
        slow = run_simulation(dataclasses.replace(spec, rig=slow_rig))
        peak, slow_peak = auto.responses["peak_force_n"], slow.responses["peak_force_n"]
        rows.append({"seed": seed, "particles": auto.diagnostics["particles"],
                     "speed_m_s": control["loading_speed_m_s"],
                     "attempts": control["attempts"],
                     "periods_to_peak": control["periods_to_peak"],
                     "kinetic_to_work": control["kinetic_to_work_ratio"],
                     "failed": auto.failure["failed"], "mode": auto.failure["mode"],
                     "slow_failed": slow.failure["failed"],
                     "peak_force_n": peak, "slow_peak_force_n": slow_peak,
                     "difference_percent": 100 * (peak - slow_peak) / slow_peak,
                     "wall_s": auto.diagnostics["wall_s"],
                     "slow_wall_s": slow.diagnostics["wall_s"]})
        print(_row(rows[-1]), flush=True)
    return rows


def _row(r: dict) -> str:
    return (f"| {r['seed']} | {r['particles']} | {r['speed_m_s']:.3g} ({r['attempts']}) | "
            f"{r['periods_to_peak']:.1f} | {r['kinetic_to_work']:.2g} | {r['mode']} | "
            f"{r['peak_force_n']:.1f} | {r['slow_peak_force_n']:.1f} | "
            f"{r['difference_percent']:+.2f} | {r['wall_s']:.0f} | {r['slow_wall_s']:.0f} |")


def packing_arguments(description: str) -> argparse.Namespace:
    """--fidelity (default paper), --seeds (packings, default 0,1,2, a list of ints) and
    --threads (default 1): the options of a benchmark over packings."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--fidelity", default="paper")
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    args.seeds = [int(s) for s in args.seeds.split(",")]
    return args


def main() -> None:
    """Command-line entry point."""
    args = packing_arguments(__doc__)
    print("| packing | spheres | speed (m/s) (attempts) | periods to peak | kinetic/work | "
          "failure | peak (N) | peak at ¼ speed (N) | difference (%) | wall (s) | "
          "wall at ¼ speed (s) |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    study(args.fidelity, args.seeds, args.threads)


if __name__ == "__main__":
    main()
