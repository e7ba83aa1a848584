"""``python -m benchmarks.dem [--json]`` (in ``make bench``): dem_core side by side with the
peer codes.

dem_core's figures are those of ``bondcal bench dem`` (:func:`dem_core.bench.run_bench`);
``peers`` holds each installed peer's figures on the same problems, measured in the same
run (:func:`benchmarks.peers.run_peers`), and the printout gives bondcal's ratio to each.
``corrected_optimum`` is issue 33's goal run: the paper campaign's corrected optimum at
λ = 2.26 (:func:`benchmarks.inertia_scaling.corrected_optimum_spec`) to failure on packing
0, on 1 and 2 threads, plain and with the automatic rotational inertia factor, and then as
a campaign's run: with that factor, given the T₁ and suggested speed of a pilot run on
packing 1 (as a campaign's runs are given its timing run's), so that it ramps its loading
up (:mod:`dem_core.run_control`); one run each. ``granular_rounds`` puts LIGGGHTS' granular
figure and dem_core's one-thread figure side by side in alternating rounds, since this
shared machine's speed drifts within minutes: the ratio is taken round by round, and its
median reported.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics

from benchmarks.inertia_scaling import corrected_optimum_spec
from benchmarks.peers import PeerRunError, run_peer, run_peers
from dem_core.bench import describe_run, paper_run, peer_rate, print_bench, run_bench
from dem_core.simulate import run_simulation

INERTIA = {"plain": 1.0, "automatic inertia factor": None}
ROUNDS = 3


def granular_rounds(rounds: int = ROUNDS) -> dict:
    """LIGGGHTS' granular rate (one process), then dem_core's on one thread, ``rounds``
    times; each round's ratio and their median (empty where LIGGGHTS is not installed)."""
    ours, theirs = [], []
    for _ in range(rounds):
        try:
            peer = run_peer("liggghts", "granular")
        except PeerRunError as error:
            return {"error": str(error)}
        if peer is None:
            return {}
        ours.append(peer_rate("granular", 1)[0])
        theirs.append(peer["particle_steps_per_s"])
    ratios = [a / b for a, b in zip(ours, theirs, strict=True)]
    return {"bondcal_1t": ours, "liggghts": theirs, "ratios": ratios,
            "median_ratio": statistics.median(ratios)}


def corrected_optimum_runs() -> dict:
    """The corrected optimum's paper-resolution run on packing 0, by inertia and threads,
    and ramped after a pilot run on packing 1."""
    runs = {f"{label}, {threads} thread(s)": paper_run(
        threads, corrected_optimum_spec("paper", 0, threads, scale))
        for label, scale in INERTIA.items() for threads in (1, 2)}
    pilot = run_simulation(corrected_optimum_spec("paper", 1, 1, None))
    control = pilot.diagnostics["quasi_static"]
    for threads in (1, 2):
        spec = corrected_optimum_spec("paper", 0, threads, None)
        rig = dataclasses.replace(spec.rig, first_speed_m_s=control["suggested_speed_m_s"],
                                  first_period_s=control["lowest_period_s"])
        runs[f"automatic inertia factor, ramped after a pilot on packing 1, {threads} "
             f"thread(s)"] = paper_run(threads, dataclasses.replace(spec, rig=rig))
    return runs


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
    result = run_bench() | {"peers": run_peers(), "granular_rounds": granular_rounds(),
                            "corrected_optimum": corrected_optimum_runs()}
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print_bench(result)
        print_ratios(result)
        rounds = result["granular_rounds"]
        if rounds.get("ratios"):
            print("granular, bondcal (1 thread) / LIGGGHTS, round by round: "
                  + ", ".join(f"{a:.3g}/{b:.3g} = {r:.2f}×" for a, b, r in
                              zip(rounds["bondcal_1t"], rounds["liggghts"], rounds["ratios"],
                                  strict=True))
                  + f"; median ratio {rounds['median_ratio']:.2f}×")
        for label, run in result["corrected_optimum"].items():
            print(describe_run(f"corrected optimum (λ = 2.26, paper), {label}", run))


if __name__ == "__main__":
    main()
