"""``bondcal simulate`` and ``bondcal bench dem``: the DEM engine from the command line."""

from __future__ import annotations

import json
import sys

from service.cli.options import EXIT_BAD_INPUT


def _assignments(items: list[str] | None, flag: str) -> dict[str, float]:
    from dem_core import InvalidSpecError

    values = {}
    for item in items or []:
        name, sep, text = item.partition("=")
        try:
            if not sep:
                raise ValueError
            values[name.strip()] = float(text)
        except ValueError:
            raise InvalidSpecError(flag, f"takes NAME=VALUE (a number), not {item!r}") \
                from None
    return values


def cmd_simulate(args) -> int:
    """Run one DEM simulation and print its responses (or everything as JSON)."""
    from dem_core import DemError
    from dem_core.simulate import run_simulation, spec_for

    try:
        spec = spec_for(args.rig, args.fidelity, seed=args.seed,
                        parameters=_assignments(args.param, "--param"),
                        effects=_assignments(args.effect, "--effect"), threads=args.threads,
                        bond_radius_ratio=args.bond_radius_ratio)
        result = run_simulation(spec)
    except DemError as err:
        print(f"error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.json:
        json.dump(result.to_dict(), sys.stdout, indent=2)
        print()
        return 0
    failure = result.failure
    for name, value in result.responses.items():
        if name == "peak_force_n" and not failure["failed"]:
            name = "peak_force_n (censored)"
        print(f"{name:28s} {value:.6g}")
    where = failure["location_m"]
    print(f"failure                      {failure['mode']}"
          + (f" at x = {where[0] * 1e3:.1f} mm, z = {where[2] * 1e3:.1f} mm" if where else ""))
    print("bonds broken                 " + ", ".join(
        f"{pair} {count}" for pair, count in result.bonds_broken.items()))
    d = result.diagnostics
    control = d["quasi_static"]
    print(f"{d['particles']} particles, {d['bonds']} bonds, {d['steps']} steps of "
          f"{d['time_step_s']:.3g} s in {d['wall_s']:.1f} s "
          f"({d['bond_updates_per_s']:.3g} bond-updates/s)")
    print(f"loading {control['loading_speed_m_s']:.3g} m/s "
          f"({'automatic' if control['automatic'] else 'given'}, attempt "
          f"{control['attempts']}"
          + (f", ramped over {control['ramp_periods']:.3g} T1" if control['ramp_s'] else "")
          + f"): peak {control['periods_to_peak']:.3g} periods of "
          f"T1 = {control['lowest_period_s'] * 1e3:.3g} ms in, kinetic/work "
          f"{control['kinetic_to_work_ratio']:.2g}; quasi-static criterion "
          f"{'met' if control['met'] else 'NOT met'} ({control['criterion']})")
    return 0


def cmd_bench(args) -> int:
    """Measure the engine on the benchmark problems (``python -m benchmarks.dem`` adds peers)."""
    from dem_core.bench import print_bench, run_bench

    result = run_bench()
    if args.json:
        json.dump(result, sys.stdout, indent=2)
        print()
    else:
        print_bench(result)
    return 0


def add_commands(sub) -> None:
    """Register ``simulate`` and ``bench`` on the ``bondcal`` parser."""
    from dem_core.rigs import RIGS
    from dem_core.simulate import FIDELITIES

    simulate = sub.add_parser("simulate", help="run one DEM test (bending, tension, ...)")
    simulate.add_argument("--rig", choices=RIGS, default="three-point-bending",
                          help="the test (default three-point-bending)")
    simulate.add_argument("--fidelity", choices=sorted(FIDELITIES), default="coarse",
                          help="sphere sizes of the specimen (default coarse)")
    simulate.add_argument("--param", action="append", metavar="NAME=VALUE",
                          help="a bond parameter, e.g. core_core.normal_stiffness=7.4e11")
    simulate.add_argument("--effect", action="append", metavar="NAME.PARAM=VALUE",
                          help="an optional model effect, e.g. moisture.content_percent=60")
    simulate.add_argument("--bond-radius-ratio", type=float, default=1.0,
                          help="λ in R_B = λ·min(R1, R2), every pair (default 1)")
    simulate.add_argument("--seed", type=int, default=0, help="specimen and scatter seed")
    simulate.add_argument("--threads", type=int, default=None,
                          help="numba threads (default: numba's, one per core)")
    simulate.add_argument("--json", action="store_true", help="print the whole result")
    simulate.set_defaults(handler=cmd_simulate)
    bench = sub.add_parser("bench", help="benchmarks of the engine (bondcal bench dem)")
    what = bench.add_subparsers(dest="what", required=True, help="what to benchmark")
    dem = what.add_parser("dem", help="DEM speed and memory on the peer codes' problems")
    dem.add_argument("--json", action="store_true", help="print the figures as JSON")
    dem.set_defaults(handler=cmd_bench)

