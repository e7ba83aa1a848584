"""The discrepancy workflow's full matrix: hidden effects × strengths × noise seeds.

For each hidden effect and strength, synthetic measurements (the calibrated model of
:mod:`benchmarks.synthetic` with the effect on, 3 % noise, 5 replicates, 8 conditions) are
analysed once per noise seed; a *hit* is the workflow naming that effect, and the gap
reduction is measured after adding it.  Null data (no hidden effect) give the rate of
false namings.  All analyses share one memoising runner, so the model's runs are
simulated once.  Usage::

    python -m benchmarks.discrepancy [--seeds 3] [--null-seeds 20] [--workers 2] [--json F]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

from benchmarks.synthetic import HIDDEN, analyse_synthetic
from service.workflows.driver import LocalRunner

SIMULATOR = "service.runner.dem_simulator:simulate"
# A second, weaker strength of each effect (about half the first one's movement).
WEAKER = {
    "interface": {"interface.stiffness_ratio": 0.75, "interface.strength_ratio": 0.7},
    "viscous_damping": {"viscous_damping.normal_ratio": 1.2,
                        "viscous_damping.shear_ratio": 1.2},
    "strength_scatter": {"strength_scatter.weibull_modulus": 8.0},
    "moisture": {"moisture.softening_per_percent": 0.008},
    "rolling": {"rolling.friction": 0.5},
}


def analyse(runner: LocalRunner, hidden: dict, seed: int) -> dict:
    """One analysis of synthetic data with ``hidden`` effects and noise seed ``seed``;
    a failed one stops the benchmark with its reason."""
    campaign, _ = analyse_synthetic(runner, hidden, seed)
    if campaign["state"] != "succeeded":
        raise SystemExit(f"analysis failed: {campaign['error']}")
    return campaign


def largest_move(outputs: dict) -> float:
    """The largest |measured / predicted − 1| over the measured values."""
    return max(abs(r["measured_mean"] / r["predicted"] - 1)
               for r in outputs["discrepancy"]["residuals"])


def main(argv: list[str] | None = None) -> int:
    """Run the matrix and print hit rates and gap reductions."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--null-seeds", type=int, default=20)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--effects", nargs="*", default=list(HIDDEN))
    parser.add_argument("--json", help="write every analysis's summary here")
    args = parser.parse_args(argv)
    rows, started = [], time.perf_counter()
    cases = [(effect, label, strengths[effect]) for effect in args.effects
             for label, strengths in (("strong", HIDDEN), ("weak", WEAKER))]
    with LocalRunner(SIMULATOR, args.workers) as runner:
        for effect, label, hidden in cases:
            for seed in range(args.seeds):
                campaign = analyse(runner, hidden, seed)
                rows.append(summary(campaign, effect, label, hidden, seed))
                print(json.dumps(rows[-1]), file=sys.stderr, flush=True)
        for seed in range(args.null_seeds):
            campaign = analyse(runner, {}, 1000 + seed)
            rows.append(summary(campaign, None, "null", {}, 1000 + seed))
            print(json.dumps(rows[-1]), file=sys.stderr, flush=True)
    print(f"{'hidden effect':18s} {'strength':8s} {'largest move':>12s} {'named':>7s} "
          f"{'gap reduction (median, min)':>28s}")
    for effect, label, _ in cases:
        group = [r for r in rows if r["effect"] == effect and r["strength"] == label]
        hits = sum(r["named"] == effect for r in group)
        reductions = [r["gap_reduction"] for r in group if r["gap_reduction"] is not None
                      and r["named"] == effect]
        move = statistics.median(r["largest_move"] for r in group)
        text = (f"{statistics.median(reductions):.2f}, {min(reductions):.2f}"
                if reductions else "-")
        print(f"{effect:18s} {label:8s} {100 * move:11.1f}% {hits:>3d}/{len(group):<3d} "
              f"{text:>28s}")
    null = [r for r in rows if r["strength"] == "null"]
    clean = sum(r["named"] is None and not r["indistinguishable"] for r in null)
    print(f"{'none (null)':18s} {'-':8s} {'':>12s} no effect named in {clean}/{len(null)}")
    print(f"wall time {time.perf_counter() - started:.0f} s, {len(runner.cache)} DEM runs")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as handle:
            json.dump(rows, handle, indent=1)
    return 0


def summary(campaign: dict, effect: str | None, label: str, hidden: dict, seed: int) -> dict:
    """The figures of one analysis."""
    outputs = campaign["outputs"]
    found = outputs["discrepancy"]
    after = outputs.get("after") or {}
    return {"effect": effect, "strength": label, "hidden": hidden, "seed": seed,
            "named": found["named"], "indistinguishable": found["indistinguishable"],
            "partial": found.get("partial"), "removable_share": after.get("removable_share"),
            "significant": found["significant"], "largest_move": largest_move(outputs),
            "gap_before": found["weighted_rms"], "gap_after": after.get("weighted_rms"),
            "gap_reduction": after.get("gap_reduction"),
            "parameters": (outputs.get("calibration") or {}).get("parameters")}


if __name__ == "__main__":
    sys.exit(main())
