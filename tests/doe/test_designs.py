"""Designs against the published tables and run counts."""

import numpy as np
import pytest

from doe.designs import (
    PLACKETT_BURMAN_GENERATORS,
    box_behnken,
    box_behnken_blocks,
    central_composite,
    default_factor_names,
    fractional_factorial,
    full_factorial,
    plackett_burman,
    plackett_burman_matrix,
)
from doe.errors import DoeError

# The 12-run Plackett–Burman design as printed (NIST/SEMATECH e-Handbook 5.3.3.5,
# Montgomery Table 8.23): rows of + and -.
PUBLISHED_PB12 = """
++-+++---+-
-++-+++---+
+-++-+++---
-+-++-+++--
--+-++-+++-
---+-++-+++
+---+-++-++
++---+-++-+
+++---+-++-
-+++---+-++
+-+++---+-+
-----------
"""


def test_plackett_burman_12_matches_the_published_table_row_by_row():
    expected = np.array([[1 if c == "+" else -1 for c in row]
                         for row in PUBLISHED_PB12.split()])
    assert np.array_equal(plackett_burman_matrix(12), expected)


@pytest.mark.parametrize("n", sorted(PLACKETT_BURMAN_GENERATORS))
def test_every_plackett_burman_size_is_an_orthogonal_array(n):
    x = plackett_burman_matrix(n)
    assert x.shape == (n, n - 1)
    assert np.array_equal(x.T @ x, n * np.eye(n - 1))
    assert np.all(x[-1] == -1)
    generator = np.array([1 if c == "+" else -1 for c in PLACKETT_BURMAN_GENERATORS[n]])
    assert np.array_equal(x[0], generator)
    assert np.array_equal(x[1], np.roll(generator, 1))


def test_eight_factors_get_twelve_runs_and_three_dummy_columns_as_in_the_seed_paper():
    design = plackett_burman(list("ABCDEFGH"))
    assert design.n_runs == 12
    assert design.dummies == ("dummy1", "dummy2", "dummy3")
    assert list(design.coded.columns) == [*"ABCDEFGH", "dummy1", "dummy2", "dummy3"]


def test_plackett_burman_refuses_sizes_it_does_not_have():
    with pytest.raises(DoeError, match="available for"):
        plackett_burman(5, n_runs=10)
    with pytest.raises(DoeError, match="at most 11 factors"):
        plackett_burman(12, n_runs=12)


@pytest.mark.parametrize(("k", "edges", "nonzero"),
                         [(3, 12, 2), (4, 24, 2), (5, 40, 2), (6, 48, 3), (7, 56, 3)])
def test_box_behnken_run_counts_and_structure(k, edges, nonzero):
    design = box_behnken(k, center_points=3, replicates=2)
    x = design.matrix()
    assert len(x) == 2 * (edges + 3)
    counts = (np.abs(x) > 0).sum(axis=1)
    assert set(counts[counts > 0]) == {nonzero}
    assert (counts == 0).sum() == 6
    assert set(np.unique(x)) == {-1.0, 0.0, 1.0}
    assert np.allclose(x.T @ x, np.diag(np.diag(x.T @ x)))


def test_box_behnken_refuses_two_factors():
    with pytest.raises(DoeError, match="3 to 7"):
        box_behnken(2)


def test_central_composite_rotatable_two_factors():
    x = central_composite(2, center_points=(0, 5)).matrix()
    assert len(x) == 4 + 4 + 5
    assert np.isclose(np.abs(x).max(), np.sqrt(2))


def test_factorials():
    assert full_factorial(3, center_points=2).n_runs == 10
    half = fractional_factorial("a b c abc", names=list("ABCD")).matrix()
    assert half.shape == (8, 4)
    assert np.array_equal(half[:, 3], half[:, 0] * half[:, 1] * half[:, 2])


def test_default_names_skip_i_like_design_expert():
    assert default_factor_names(10) == list("ABCDEFGHJK")


def test_run_sheet_is_randomised_reproducibly_and_carries_actual_values():
    from doe.coding import Factor

    design = box_behnken(["A", "B", "C"], center_points=3)
    factors = [Factor("A", 1.0, 3.0), Factor("B", 10.0, 1000.0, scale="log10"),
               Factor("C", 0.0, 1.0)]
    one = design.run_sheet(factors, seed=7)
    two = design.run_sheet(factors, seed=7)
    assert one.equals(two)
    assert sorted(one["std_order"]) == list(range(1, 16))
    assert not np.array_equal(one["std_order"], np.arange(1, 16))
    assert set(np.round(one["B"], 9)) == {10.0, 100.0, 1000.0}


@pytest.mark.parametrize("k, n_blocks", [(4, 3), (5, 2)])
def test_box_behnken_blocks_are_orthogonal_to_the_quadratic_model(k, n_blocks):
    """Box and Behnken (1960): four factors block orthogonally in three, five in two. Each
    block's indicator, centred, is orthogonal to every column of the quadratic model."""
    design = box_behnken_blocks(k, n_blocks)
    frame = design.coded
    assert design.n_runs == len(box_behnken(k, 0).matrix()) + n_blocks
    assert frame.groupby("block").size().nunique() == 1
    x = design.matrix()
    columns = [x[:, i] for i in range(k)] + [x[:, i] * x[:, j] for i in range(k)
                                              for j in range(i, k)]
    for block in range(1, n_blocks + 1):
        indicator = (frame["block"].to_numpy() == block).astype(float)
        indicator -= indicator.mean()
        assert all(abs(indicator @ c) < 1e-12 for c in columns)


def test_box_behnken_blocks_refuse_a_split_that_is_not_orthogonal():
    with pytest.raises(DoeError, match="no split into 2 orthogonal blocks"):
        box_behnken_blocks(4, 2)
