"""The quasi-static criterion on constructed runs: the ramp's kinematics, which runs it
judges as ramped, and the speed it suggests for the next run."""

import math

import pytest

from dem_core import run_control
from dem_core.run_control import (
    MIN_PERIODS,
    MIN_PERIODS_AFTER_RAMP,
    MIN_RAMP_PERIODS,
    RAMP_PERIODS,
    TARGET_PERIODS_AFTER_RAMP,
    assess,
    time_to_travel_s,
)

PERIOD_S = 1e-3
SPEED_M_S = 0.5


def test_the_time_to_a_travel_follows_the_ramp_and_then_the_constant_speed():
    ramp_s = 2e-3
    # within the ramp the travel is v t² / (2 t_r): 0.125 mm at 1 ms
    assert time_to_travel_s(0.125e-3, SPEED_M_S, ramp_s) == pytest.approx(1e-3, rel=1e-12)
    # the ramp ends after v t_r / 2 = 0.5 mm, half a ramp behind a run at constant speed
    assert time_to_travel_s(0.5e-3, SPEED_M_S, ramp_s) == pytest.approx(2e-3, rel=1e-12)
    assert time_to_travel_s(1.5e-3, SPEED_M_S, ramp_s) == pytest.approx(4e-3, rel=1e-12)
    assert time_to_travel_s(1.5e-3, SPEED_M_S, 0.0) == pytest.approx(3e-3, rel=1e-12)


def _peak_after(periods_after_ramp: float, ramp_periods: float) -> float:
    """The displacement at which a ramped run peaks that many periods after its ramp."""
    return SPEED_M_S * PERIOD_S * (0.5 * ramp_periods + periods_after_ramp)


def test_a_ramped_run_needs_its_peak_four_periods_after_a_ramp_of_two():
    ramp_s = MIN_RAMP_PERIODS * PERIOD_S
    on_time = assess(SPEED_M_S, True, _peak_after(MIN_PERIODS_AFTER_RAMP + 0.01, 2), PERIOD_S,
                     0.001, ramp_s=ramp_s)
    early = assess(SPEED_M_S, True, _peak_after(MIN_PERIODS_AFTER_RAMP - 0.01, 2), PERIOD_S,
                   0.001, ramp_s=ramp_s)
    assert on_time.ramped and on_time.met
    assert on_time.periods_to_peak == pytest.approx(MIN_RAMP_PERIODS + MIN_PERIODS_AFTER_RAMP
                                                    + 0.01)
    assert early.ramped and not early.met
    assert "ramp ≥ 2 T₁" in on_time.as_dict()["criterion"]


def test_a_ramp_shorter_than_two_periods_is_judged_as_a_constant_speed_run():
    ramp_s = 1.9 * PERIOD_S
    short = assess(SPEED_M_S, True, _peak_after(6.0, 1.9), PERIOD_S, 0.001, ramp_s=ramp_s)
    assert not short.ramped and not short.met  # 7.9 periods: below the constant-speed floor
    assert short.periods_to_peak < MIN_PERIODS
    long_enough = assess(SPEED_M_S, True, _peak_after(MIN_PERIODS, 1.9), PERIOD_S, 0.001,
                         ramp_s=ramp_s)
    assert long_enough.met and "time to peak ≥ 10 T₁" in long_enough.as_dict()["criterion"]


def test_too_much_kinetic_energy_fails_a_ramped_run_on_time():
    late = _peak_after(TARGET_PERIODS_AFTER_RAMP, RAMP_PERIODS)
    assert not assess(SPEED_M_S, True, late, PERIOD_S, 0.02, ramp_s=RAMP_PERIODS * PERIOD_S).met


@pytest.mark.parametrize("ramp_periods", [0.0, RAMP_PERIODS])
def test_the_suggested_speed_puts_the_next_ramped_run_on_its_target(ramp_periods):
    """Whatever ramp the run had, the next run at the suggested speed, ramped over
    RAMP_PERIODS of this run's T₁, peaks TARGET_PERIODS_AFTER_RAMP periods after its ramp
    (the initial stiffness, and so T₁ and the displacement at peak, being the specimen's)."""
    peak_m = 3e-3
    outcome = assess(SPEED_M_S, True, peak_m, PERIOD_S, 0.001,
                     ramp_s=ramp_periods * PERIOD_S)
    speed = outcome.suggested_speed_m_s
    next_ramp_s = run_control.ramp_for_s(outcome.lowest_period_s)
    assert next_ramp_s == pytest.approx(RAMP_PERIODS * PERIOD_S)
    after = (time_to_travel_s(peak_m, speed, next_ramp_s) - next_ramp_s) / PERIOD_S
    assert after == pytest.approx(TARGET_PERIODS_AFTER_RAMP, rel=1e-12)
    assert assess(speed, True, peak_m, PERIOD_S, 0.001, ramp_s=next_ramp_s).met


def test_no_period_no_verdict_and_no_suggestion():
    outcome = assess(SPEED_M_S, True, 3e-3, math.nan, 0.001, ramp_s=1e-3)
    assert not outcome.met and math.isnan(outcome.periods_to_peak)
    assert outcome.suggested_speed_m_s is None
    assert run_control.ramp_for_s(None) == 0.0
