"""Derringer–Suich desirability and the multistart optimiser."""

import numpy as np
import pytest

from doe.errors import DoeError
from doe.optimize import Goal, optimize
from doe.steepest import equal_step_path
from doe.surface import ResponseSurface


def test_individual_desirabilities_follow_derringer_suich():
    target = Goal("y", "target", 10, 30, 20, weight_lower=2, weight_upper=0.5)
    assert target.desirability([5, 10, 15, 20, 25, 35]).tolist() == pytest.approx(
        [0, 0, 0.25, 1, np.sqrt(0.5), 0])
    up = Goal("y", "maximize", 0, 10)
    assert up.desirability([-1, 5, 12]).tolist() == [0, 0.5, 1]
    down = Goal("y", "minimize", 0, 10, weight_upper=2)
    assert down.desirability([5]).tolist() == [0.25]
    band = Goal("y", "in-range", 0, 10)
    assert band.desirability([-1, 5]).tolist() == [0, 1]


def test_bad_goals_are_refused_with_the_response_named():
    with pytest.raises(DoeError, match=r"'y'.*target must lie"):
        Goal("y", "target", 0, 10, 20)
    with pytest.raises(DoeError, match=r"'y'.*upper limit"):
        Goal("y", "maximize", 5, 5)


def test_maximum_of_a_concave_surface_is_found_at_its_peak():
    surface = ResponseSurface.from_equation(["A", "B"], {"Intercept": 10, "A": 1, "B": -0.6,
                                                          "A^2": -2, "B^2": -1})
    result = optimize({"y": surface}, [Goal("y", "maximize", 0, 11)], n_starts=8)
    best = result.solutions[0]
    assert best.coded["A"] == pytest.approx(0.25, abs=1e-4)
    assert best.coded["B"] == pytest.approx(-0.3, abs=1e-4)
    assert not result.many_exact


def test_bounded_search_stays_in_the_box_when_the_peak_is_outside():
    surface = ResponseSurface.from_equation(["A"], {"Intercept": 0, "A": 1})
    best = optimize({"y": surface}, [Goal("y", "maximize", -1, 1)], n_starts=4).solutions[0]
    assert best.coded["A"] == pytest.approx(1.0, abs=1e-6)


def test_two_responses_trade_off_by_importance():
    up = ResponseSurface.from_equation(["A"], {"Intercept": 0, "A": 1})
    down = ResponseSurface.from_equation(["A"], {"Intercept": 0, "A": -1})
    equal = optimize({"u": up, "d": down}, [Goal("u", "maximize", -1, 1),
                                            Goal("d", "maximize", -1, 1)], n_starts=8)
    assert equal.solutions[0].coded["A"] == pytest.approx(0.0, abs=1e-3)
    favour = optimize({"u": up, "d": down}, [Goal("u", "maximize", -1, 1, importance=5),
                                             Goal("d", "maximize", -1, 1, importance=1)],
                      n_starts=8)
    assert favour.solutions[0].coded["A"] > 0.3


def test_log_scaled_path_steps_are_equal_in_log10():
    from doe.coding import Factor

    path = equal_step_path([Factor("K", 1e8, 1e12, scale="log10")], {"K": -1.0}, n_steps=5)
    assert np.allclose(np.log10(path["K"]), [12, 11, 10, 9, 8])


def test_near_gives_the_nearest_point_on_the_target_and_a_search_when_out_of_reach():
    plane = ResponseSurface.from_equation(["A", "B"], {"Intercept": 0, "A": 1, "B": 1})
    # ŷ = A + B: from (0.5, −0.5), where ŷ = 0, the nearest point with ŷ = 0.5 lies along
    # the normal (1, 1): (0.75, −0.25)
    result = optimize({"y": plane}, [Goal("y", "target", -2, 2.5, 0.5)],
                      near={"A": 0.5, "B": -0.5})
    assert len(result.solutions) == 1
    best = result.solutions[0]
    assert best.coded == pytest.approx({"A": 0.75, "B": -0.25}, abs=1e-6)
    assert best.desirability == pytest.approx(1.0)
    # ŷ = 2.4 lies outside the box (ŷ ≤ 2 there): the search ends at the corner nearest it
    far = optimize({"y": plane}, [Goal("y", "target", -2, 2.5, 2.4)],
                   near={"A": 0.5, "B": -0.5}).solutions[0]
    assert far.coded == pytest.approx({"A": 1.0, "B": 1.0}, abs=1e-4)
