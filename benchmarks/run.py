"""``make bench``: medians of the statistics core's main operations, side by side.

Each operation runs ``REPEATS`` times in this process; the median and the
inter-quartile range are printed in milliseconds.  No speed goal is set for the
statistics core yet; the figures are a baseline for later changes.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable

import pandas as pd

from doe.coding import factors_from_levels
from doe.designs import box_behnken
from doe.optimize import Goal, optimize
from doe.regression import backward_elimination, fit_model
from doe.screening import analyze_screening
from doe.surface import ResponseSurface
from service.cli.demo import SEED_DATA

REPEATS = 15


def _timed(function: Callable[[], object], repeats: int) -> list[float]:
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        samples.append(1e3 * (time.perf_counter() - start))
    return samples


def main() -> None:
    """Run every benchmark and print a table."""
    table2 = pd.read_csv(SEED_DATA / "table2_pb_runs_as_printed.csv").set_index("run")
    table4 = pd.read_csv(SEED_DATA / "table4_bbd_runs_as_printed.csv").set_index("run")
    table4.loc[2, "D"] = 0
    levels = factors_from_levels(pd.read_csv(SEED_DATA / "table3_bbd_factor_levels.csv"))
    eq6 = pd.read_csv(SEED_DATA / "eq6_published_coded_model.csv")
    surface = ResponseSurface.from_equation(
        list("ABDE"), dict(zip(eq6["term"], eq6["coefficient"], strict=True)),
        box_behnken(list("ABDE"), 3).matrix(), 1976.40, 12)
    goal = [Goal("Fb_N", "target", 565.2, 690.8, 628)]
    cases = {
        "screening PB-12, 8 factors": (lambda: analyze_screening(
            table2, list("ABCDEFGH"), "Fb_N"), REPEATS),
        "quadratic fit BBD-27, 4 factors": (lambda: fit_model(
            table4, list("ABDE"), "Fb_N", "quadratic", levels), REPEATS),
        "backward elimination BBD-27": (lambda: backward_elimination(
            table4, list("ABDE"), "Fb_N"), REPEATS),
        "desirability optimisation Eq. 6 (32 starts)": (lambda: optimize(
            {"Fb_N": surface}, goal, levels=levels), 5),
    }
    print(f"{'operation':48s} {'median ms':>10s} {'IQR ms':>10s} {'n':>4s}")
    for name, (function, repeats) in cases.items():
        function()
        samples = _timed(function, repeats)
        q = statistics.quantiles(samples, n=4)
        print(f"{name:48s} {statistics.median(samples):10.1f} {q[2] - q[0]:10.1f} "
              f"{repeats:4d}")


if __name__ == "__main__":
    main()
