"""Can a bending run load faster and still measure the quasi-static peak? Faster loading,
with and without local damping, and ramped loading, against the slow undamped reference,
on several packings.

    python -m benchmarks.quasi_static [--fidelity coarse] [--seeds 0,1,2] [--threads 1]

For each packing, the seed's stem in three-point bending with the seed's published bond
parameters:

* the automatic run control (undamped, constant speed, no prior T₁) chooses a speed v;
* the reference is the undamped run at v/4 (``benchmarks.convergence``'s reference);
* each constant-speed variant (local damping α, a multiple of v) runs at that fixed speed;
* each ramped variant ramps up over RAMP_PERIODS of the automatic run's T₁ to the speed
  that puts its peak N periods after the ramp (N = 3, 4);
* the last row is the automatic run control given the automatic run's T₁ and suggested
  speed, as a campaign's runs are given their timing run's: ramped, aimed at 6 periods
  after the ramp.

The first two rows of a packing are the reference and the automatic run.

Prints a Markdown row per run: the ramp, steps, periods to peak and kinetic/work (the run
control's criterion, judged as for any run), and the peak force, the displacement at the
peak and the initial stiffness against the reference's, with both failure modes.
"""

from __future__ import annotations

import dataclasses

from benchmarks.convergence import packing_arguments
from benchmarks.inertia_scaling import difference_percent
from dem_core.run_control import RAMP_PERIODS
from dem_core.simulate import RunResult, run_simulation, spec_for

SLOWDOWN = 4.0
VARIANTS = ((0.0, 2.0), (0.0, 4.0), (0.1, 2.0), (0.1, 4.0), (0.3, 2.0),
            (0.3, 4.0), (0.7, 4.0))  # (local damping α, multiple of the automatic speed)
AFTER_RAMP = (3.0, 4.0)  # periods from the end of a ramp to the peak

HEADER = ("| packing | α | ramp (T₁) | speed (m/s) | steps | periods to peak | kinetic/work | "
          "criterion | peak (N) | peak (%) | displacement at peak (%) | initial stiffness (%) | "
          "failure |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | "
          "--- |")


def _percent(run: RunResult, reference: RunResult, response: str) -> float:
    return difference_percent(run.responses[response], reference.responses[response])


def row(seed: int, alpha: float, run: RunResult, reference: RunResult) -> str:
    """One Markdown row: a run against the reference of its packing."""
    q = run.diagnostics["quasi_static"]
    return (f"| {seed} | {alpha:g} | {q['ramp_periods']:.2f} | {q['loading_speed_m_s']:.3g} | "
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
    control = automatic.diagnostics["quasi_static"]
    speed, period = control["loading_speed_m_s"], control["lowest_period_s"]
    peak_at = automatic.responses["displacement_at_peak_m"]

    def at(speed_m_s: float, alpha: float = 0.0, ramp_s: float = 0.0) -> RunResult:
        rig = dataclasses.replace(spec.rig, loading_speed_m_s=speed_m_s, ramp_s=ramp_s)
        return run_simulation(dataclasses.replace(spec, rig=rig, local_damping=alpha))

    reference = at(speed / SLOWDOWN)
    print(row(seed, 0.0, reference, reference), flush=True)
    print(row(seed, 0.0, automatic, reference), flush=True)
    for alpha, multiple in VARIANTS:
        print(row(seed, alpha, at(speed * multiple, alpha), reference), flush=True)
    for after in AFTER_RAMP:
        ramped = peak_at / ((0.5 * RAMP_PERIODS + after) * period)
        print(row(seed, 0.0, at(ramped, ramp_s=RAMP_PERIODS * period), reference), flush=True)
    piloted = dataclasses.replace(spec.rig, first_speed_m_s=control["suggested_speed_m_s"],
                                  first_period_s=period)
    print(row(seed, 0.0, run_simulation(dataclasses.replace(spec, rig=piloted)), reference),
          flush=True)


def main() -> None:
    """Command-line entry point."""
    args = packing_arguments(__doc__)
    print(HEADER, flush=True)
    for seed in args.seeds:
        study(args.fidelity, seed, args.threads)


if __name__ == "__main__":
    main()
