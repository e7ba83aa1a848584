"""Standard experimental designs in coded units.

* Plackett–Burman (1946): the published cyclic generators for 8–24 runs; each
  row is the previous one shifted one place to the right and a final row of
  all minus signs is added, so a run sheet matches the literature row by row.
  Columns not taken by a factor are dummy factors that estimate error.
* Box–Behnken (1960), central composite, full and fractional two-level
  factorials: built by :mod:`pydoe`.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
import pydoe

from doe.coding import Factor, actual_frame, check_factor_name
from doe.errors import DoeError

# Plackett & Burman (1946), Biometrika 33(4), 305-325: first rows of the cyclic
# designs.  The 12-run row is the one printed in Montgomery and the NIST handbook.
PLACKETT_BURMAN_GENERATORS: dict[int, str] = {
    8: "+++-+--",
    12: "++-+++---+-",
    16: "++++-+-++--+---",
    20: "++--++++-+-+----++-",
    24: "+++++-+-++--++--+-+----",
}

BOX_BEHNKEN_FACTOR_COUNTS = range(3, 8)


def default_factor_names(n: int) -> list[str]:
    """Design-Expert's factor letters: A, B, ... skipping I (A–H, J, K, ...)."""
    letters = [c for c in "ABCDEFGHJKLMNOPQRSTUVWXYZ"]
    if n > len(letters):
        return [f"X{i + 1}" for i in range(n)]
    return letters[:n]


@dataclass(frozen=True)
class Design:
    """A design in coded units, rows in standard order (``std_order`` 1..n).

    ``factors`` are the real factors; ``dummies`` are unused columns of a
    screening design that are kept so that the run sheet matches the literature.
    """

    kind: str
    factors: tuple[str, ...]
    coded: pd.DataFrame
    dummies: tuple[str, ...] = ()
    parameters: dict = field(default_factory=dict)

    @property
    def n_runs(self) -> int:
        """Number of runs."""
        return len(self.coded)

    def matrix(self) -> np.ndarray:
        """The coded matrix of the real factors, rows in standard order."""
        return self.coded[list(self.factors)].to_numpy(dtype=float)

    def run_sheet(self, factors: Sequence[Factor] | None = None,
                  seed: int | None = None) -> pd.DataFrame:
        """Run sheet with ``std_order`` and ``run_order``; actual values when ``factors`` given.

        ``seed`` randomises the run order reproducibly; ``None`` keeps standard order.
        """
        sheet = self.coded[list(self.factors)].copy()
        if factors is not None:
            sheet = actual_frame(sheet, [f for f in factors if f.name in self.factors])
        sheet.insert(0, "std_order", np.arange(1, self.n_runs + 1))
        order = np.arange(self.n_runs)
        if seed is not None:
            order = np.random.default_rng(seed).permutation(self.n_runs)
        sheet = sheet.iloc[order].reset_index(drop=True)
        sheet.insert(0, "run_order", np.arange(1, self.n_runs + 1))
        return sheet


def _names(factors: int | Sequence[str]) -> list[str]:
    names = default_factor_names(factors) if isinstance(factors, int) else list(factors)
    for name in names:
        check_factor_name(name)
    if len(set(names)) != len(names):
        raise DoeError(f"factor names must be unique, got {names}")
    return names


def _frame(matrix: np.ndarray, columns: Sequence[str]) -> pd.DataFrame:
    frame = pd.DataFrame(np.asarray(matrix, dtype=float) + 0.0, columns=list(columns))
    frame.index = pd.RangeIndex(1, len(frame) + 1, name="std_order")
    return frame


def plackett_burman_matrix(n_runs: int) -> np.ndarray:
    """The full published ``n_runs x (n_runs - 1)`` Plackett–Burman matrix of ±1."""
    if n_runs not in PLACKETT_BURMAN_GENERATORS:
        raise DoeError(f"Plackett–Burman designs are available for "
                       f"{sorted(PLACKETT_BURMAN_GENERATORS)} runs, not {n_runs}")
    first = np.array([1.0 if s == "+" else -1.0 for s in PLACKETT_BURMAN_GENERATORS[n_runs]])
    rows = [np.roll(first, shift) for shift in range(n_runs - 1)]
    rows.append(-np.ones(n_runs - 1))
    return np.vstack(rows)


def plackett_burman(factors: int | Sequence[str], n_runs: int | None = None) -> Design:
    """Plackett–Burman screening design in the published form.

    ``n_runs`` defaults to the smallest published size with at least one spare
    column beyond the factors (so that error can be estimated); spare columns
    become dummy factors ``dummy1, dummy2, ...``.
    """
    names = _names(factors)
    k = len(names)
    if n_runs is None:
        sizes = [n for n in sorted(PLACKETT_BURMAN_GENERATORS) if n - 1 > k]
        if not sizes:
            raise DoeError(f"no Plackett–Burman design here screens {k} factors "
                           f"(at most {max(PLACKETT_BURMAN_GENERATORS) - 2})")
        n_runs = sizes[0]
    matrix = plackett_burman_matrix(n_runs)
    if k > n_runs - 1:
        raise DoeError(f"a {n_runs}-run Plackett–Burman design takes at most "
                       f"{n_runs - 1} factors, not {k}")
    dummies = [f"dummy{i + 1}" for i in range(n_runs - 1 - k)]
    return Design("plackett-burman", tuple(names), _frame(matrix, names + dummies),
                  tuple(dummies), {"n_runs": n_runs})


def _replicate(matrix: np.ndarray, replicates: int) -> np.ndarray:
    if replicates < 1:
        raise DoeError(f"replicates must be at least 1, not {replicates}")
    return np.vstack([matrix] * replicates)


def box_behnken(factors: int | Sequence[str], center_points: int = 3,
                replicates: int = 1) -> Design:
    """Box–Behnken design for 3–7 factors (pyDOE), ``center_points`` per replicate.

    Edge points: 12, 24, 40, 48, 56 for 3..7 factors, as published by Box and
    Behnken (1960); ``replicates`` repeats the whole design, centre points included.
    """
    names = _names(factors)
    k = len(names)
    if k not in BOX_BEHNKEN_FACTOR_COUNTS:
        raise DoeError(f"Box–Behnken designs are built for 3 to 7 factors, not {k}")
    if center_points < 0:
        raise DoeError(f"center_points must be >= 0, not {center_points}")
    edges = pydoe.bbdesign(k, center=0)
    matrix = np.vstack([edges, np.zeros((center_points, k))])
    return Design("box-behnken", tuple(names), _frame(_replicate(matrix, replicates), names),
                  parameters={"center_points": center_points, "replicates": replicates})


def box_behnken_blocks(factors: int | Sequence[str], n_blocks: int) -> Design:
    """A Box–Behnken design in ``n_blocks`` orthogonal blocks, one centre point per block.

    The edge points come in groups (the rows that move the same factors); the groups are
    shared out so that every block holds as many runs as the others and moves each factor
    as often, which makes the block effects orthogonal to every term of the quadratic model
    (Box and Behnken 1960, Table 2: four factors in three blocks, five in two). The column
    ``block`` (1..n_blocks) labels the runs; raises DoeError when no such split exists.
    """
    names = _names(factors)
    k = len(names)
    if k not in BOX_BEHNKEN_FACTOR_COUNTS:
        raise DoeError(f"Box–Behnken designs are built for 3 to 7 factors, not {k}")
    edges = pydoe.bbdesign(k, center=0)
    keys = [tuple(np.flatnonzero(row)) for row in edges]
    groups = list(dict.fromkeys(keys))
    sizes = np.array([keys.count(g) for g in groups])
    moves = np.array([[keys.count(g) * (j in g) for j in range(k)] for g in groups])
    for assignment in itertools.product(range(n_blocks), repeat=len(groups)):
        labels = np.array(assignment)
        runs = np.array([sizes[labels == b].sum() for b in range(n_blocks)])
        moved = np.array([moves[labels == b].sum(axis=0) for b in range(n_blocks)])
        if assignment[0] == 0 and np.all(runs == runs[0]) and np.all(moved == moved[0]):
            break
    else:
        raise DoeError(f"a {k}-factor Box–Behnken design has no split into {n_blocks} "
                       "orthogonal blocks")
    block_of_group = dict(zip(groups, labels, strict=True))
    matrix = np.vstack([edges, np.zeros((n_blocks, k))])
    frame = _frame(matrix, names)
    frame["block"] = [int(block_of_group[key]) + 1 for key in keys] + list(range(1, n_blocks + 1))
    return Design("box-behnken", tuple(names), frame,
                  parameters={"center_points": n_blocks, "blocks": n_blocks})


def central_composite(factors: int | Sequence[str], center_points: tuple[int, int] = (4, 4),
                      alpha: str = "rotatable", face: str = "ccc",
                      replicates: int = 1) -> Design:
    """Central composite design (pyDOE ``ccdesign``): ``face`` ccc, cci or ccf."""
    names = _names(factors)
    matrix = pydoe.ccdesign(len(names), center=center_points, alpha=alpha, face=face)
    return Design("central-composite", tuple(names),
                  _frame(_replicate(matrix, replicates), names),
                  parameters={"center_points": list(center_points), "alpha": alpha,
                              "face": face, "replicates": replicates})


def full_factorial(factors: int | Sequence[str], center_points: int = 0,
                   replicates: int = 1) -> Design:
    """Two-level full factorial 2^k in Yates order (pyDOE ``ff2n``) plus centre points."""
    names = _names(factors)
    k = len(names)
    matrix = np.vstack([pydoe.ff2n(k), np.zeros((center_points, k))])
    return Design("full-factorial", tuple(names), _frame(_replicate(matrix, replicates), names),
                  parameters={"center_points": center_points, "replicates": replicates})


def fractional_factorial(generator: str, names: Sequence[str] | None = None,
                         center_points: int = 0) -> Design:
    """Two-level fractional factorial from a generator string such as ``"a b c ab"``."""
    matrix = pydoe.fracfact(generator)
    cols = _names(names if names is not None else matrix.shape[1])
    if len(cols) != matrix.shape[1]:
        raise DoeError(f"generator {generator!r} has {matrix.shape[1]} columns, "
                       f"{len(cols)} names given")
    matrix = np.vstack([matrix, np.zeros((center_points, len(cols)))])
    return Design("fractional-factorial", tuple(cols), _frame(matrix, cols),
                  parameters={"generator": generator, "center_points": center_points})
