"""``python -m benchmarks.dem [--json]`` (in ``make bench``): dem_core side by side with the
peer codes.

dem_core's figures are those of ``bondcal bench dem`` (:func:`dem_core.bench.run_bench`);
``peers`` holds each installed peer's figures on the same problems, measured in the same
run (:func:`benchmarks.peers.run_peers`), and the printout gives bondcal's ratio to each.
"""

from __future__ import annotations

import argparse
import json

from benchmarks.peers import run_peers
from dem_core.bench import print_bench, run_bench


def print_ratios(result: dict) -> None:
    """bondcal's 1-thread rate over each peer's, problem by problem."""
    beam, granular = result["beam"], result["granular"]
    for peer, problems in result["peers"].items():
        for problem, figures in problems.items():
            ours = (beam["bond_updates_per_s_1t"] if problem == "bonded_beam"
                    else granular["particle_steps_per_s_1t"])
            theirs = figures.get("bond_updates_per_s") or figures.get("particle_steps_per_s")
            if theirs:
                print(f"{peer} {problem}: {theirs:.3g}/s; bondcal is {ours / theirs:.2f}× it")


def main(argv: list[str] | None = None) -> None:
    """Measure dem_core and the installed peers; print the figures or their JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = parser.parse_args(argv)
    result = run_bench() | {"peers": run_peers()}
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print_bench(result)
        print_ratios(result)


if __name__ == "__main__":
    main()
