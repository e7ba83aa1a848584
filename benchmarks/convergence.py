"""Convergence study: how the peak bending force moves with particle size and loading speed.

    python -m benchmarks.convergence [--fidelities test,fast] [--speed-factors 0.5,1,2]

Runs the three-point-bending rig with the seed paper's bond parameters on the "paper"
specimen geometry (48 mm long, 40 mm span), with the particle sizes of each fidelity
preset and multiples of its loading speed, on one thread, and prints a Markdown table
(peak force, displacement at peak, kinetic-to-work ratio, wall time).
"""

from __future__ import annotations

import argparse
import dataclasses

from dem_core.simulate import run_simulation, spec_for


def study(fidelities: list[str], speed_factors: list[float]) -> list[dict]:
    """One bending run per (fidelity, speed factor)."""
    rows = []
    for fidelity in fidelities:
        base = spec_for("three-point-bending", fidelity, threads=1)
        paper = spec_for("three-point-bending", "paper")
        base = dataclasses.replace(
            base, specimen=dataclasses.replace(base.specimen, length_m=paper.specimen.length_m),
            rig=dataclasses.replace(base.rig, span_m=paper.rig.span_m))
        for factor in speed_factors:
            rig = dataclasses.replace(base.rig,
                                      loading_speed_m_s=base.rig.loading_speed_m_s * factor)
            result = run_simulation(dataclasses.replace(base, rig=rig))
            d = result.diagnostics
            rows.append({"fidelity": fidelity, "particles": d["particles"],
                         "bonds": d["bonds"], "speed_m_s": rig.loading_speed_m_s,
                         **result.responses, "kinetic_to_work": d["kinetic_to_work_ratio"],
                         "broken": sum(result.bonds_broken.values()), "wall_s": d["wall_s"]})
            print(_row(rows[-1]), flush=True)
    return rows


def _row(r: dict) -> str:
    return (f"| {r['fidelity']} | {r['particles']} | {r['bonds']} | {r['speed_m_s']:.3g} | "
            f"{r['peak_force_n']:.1f} | {r['displacement_at_peak_m'] * 1e3:.2f} | "
            f"{r['kinetic_to_work']:.2g} | {r['broken']} | {r['wall_s']:.0f} |")


def main() -> None:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--fidelities", default="test,fast")
    parser.add_argument("--speed-factors", default="0.5,1,2")
    args = parser.parse_args()
    print("| fidelity | particles | bonds | speed (m/s) | peak force (N) | "
          "displacement at peak (mm) | kinetic/work | bonds broken | wall (s) |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    study(args.fidelities.split(","), [float(f) for f in args.speed_factors.split(",")])


if __name__ == "__main__":
    main()
