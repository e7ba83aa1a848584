"""Can a bending run load faster and still measure the quasi-static peak? Faster loading,
with and without local damping, against the slow undamped reference, on several packings.

    python -m benchmarks.quasi_static [--fidelity coarse] [--seeds 0,1,2] [--threads 1]

For each packing, the seed's stem in three-point bending with the seed's published bond
parameters:

* the automatic run control (undamped) chooses a speed v;
* the reference is the undamped run at v/4 (``benchmarks.convergence``'s reference);
* each variant (local damping α, a multiple of v) runs at that fixed speed.

The first two rows of a packing are the reference and the automatic run.

Prints a Markdown row per run: steps, periods to peak and kinetic/work (the run control's
criterion, judged as for any run), and the peak force, the displacement at the peak and
the initial stiffness against the reference's, with both failure modes.
"""

from __future__ import annotations

import dataclasses

from benchmarks.convergence import packing_arguments
from benchmarks.inertia_scaling import difference_percent
from dem_core.simulate import RunResult, run_simulation, spec_for

SLOWDOWN = 4.0
VARIANTS = ((0.0, 2.0), (0.0, 4.0), (0.1, 2.0), (0.1, 4.0), (0.3, 2.0),
            (0.3, 4.0), (0.7, 4.0))  # (local damping α, multiple of the automatic speed)

HEADER = ("| packing | α | speed (m/s) | steps | periods to peak | kinetic/work | criterion | "
          "peak (N) | peak (%) | displacement at peak (%) | initial stiffness (%) | "
          "failure |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")


def _percent(run: RunResult, reference: RunResult, response: str) -> float:
    return difference_percent(run.responses[response], reference.responses[response])


def row(seed: int, alpha: float, run: RunResult, reference: RunResult) -> str:
    """One Markdown row: a run against the reference of its packing."""
    q = run.diagnostics["quasi_static"]
    return (f"| {seed} | {alpha:g} | {q['loading_speed_m_s']:.3g} | "
            f"{run.diagnostics['steps']:,} | {q['periods_to_peak']:.1f} | "
            f"{q['kinetic_to_work_ratio']:.2g} | {'met' if q['met'] else 'not met'} | "
            f"{run.responses['peak_force_n']:.1f} | "
            f"{_percent(run, reference, 'peak_force_n'):+.2f} | "
            f"{_percent(run, reference, 'displacement_at_peak_m'):+.2f} | "
            f"{_percent(run, reference, 'initial_stiffness_n_per_m'):+.2f} | "
            f"{run.failure['mode']} |")


def study(fidelity: str, seed: int, threads: int) -> None:
    """The reference and every variant on one packing, printed as they finish."""
    spec = spec_for("three-point-bending", fidelity, seed=seed, threads=threads)
    automatic = run_simulation(spec)
    speed = automatic.diagnostics["quasi_static"]["loading_speed_m_s"]

    def at(multiple: float, alpha: float) -> RunResult:
        rig = dataclasses.replace(spec.rig, loading_speed_m_s=speed * multiple)
        return run_simulation(dataclasses.replace(spec, rig=rig, local_damping=alpha))

    reference = at(1.0 / SLOWDOWN, 0.0)
    print(row(seed, 0.0, reference, reference), flush=True)
    print(row(seed, 0.0, automatic, reference), flush=True)
    for alpha, multiple in VARIANTS:
        print(row(seed, alpha, at(multiple, alpha), reference), flush=True)


def main() -> None:
    """Command-line entry point."""
    args = packing_arguments(__doc__)
    print(HEADER, flush=True)
    for seed in args.seeds:
        study(args.fidelity, seed, args.threads)


if __name__ == "__main__":
    main()
