"""The four rigs on the seed's stem (48 mm, 40 mm span) at the coarse resolution: the
responses, failure and run control they report, and reproducibility."""

import dataclasses
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from dem_core import InvalidSpecError
from dem_core.failure import FLEXURE
from dem_core.rigs import RIGS
from dem_core.run_control import (
    KINETIC_RATIO_LIMIT,
    MIN_PERIODS,
    MIN_PERIODS_AFTER_RAMP,
    RAMP_PERIODS,
)
from dem_core.simulate import responses_of, run_simulation, spec_for
from dem_core.specimen import specimen
from tests.conftest import ROOT

MODES = {"three-point-bending": FLEXURE, "tension": "tension", "compression": "crushing",
         "shear": "shear"}


@pytest.fixture(scope="module")
def results():
    return {rig: run_simulation(spec_for(rig, "coarse", threads=1)) for rig in RIGS}


@pytest.mark.slow
@pytest.mark.parametrize("rig", RIGS)
def test_each_rig_reports_responses_curve_and_diagnostics(results, rig):
    result = results[rig]
    r = result.responses
    d = result.diagnostics
    assert r["peak_force_n"] > 10
    assert 0 < r["displacement_at_peak_m"] < d["travel_limit_m"]
    assert r["initial_stiffness_n_per_m"] > 0
    assert r["work_to_failure_j"] > 0 and r["failed"] == 1.0
    assert d["particles"] > 1000 and d["bonds"] > d["particles"]
    assert d["density_scale"] == 1.0 and d["local_damping"] == 0.0
    displacement = np.array(result.curve["displacement_m"])
    assert np.all(np.diff(displacement) > 0)
    assert max(result.curve["force_n"]) == r["peak_force_n"]
    assert sum(result.bonds_broken.values()) == result.curve["broken_core_core"][-1] + \
        result.curve["broken_skin_skin"][-1] + result.curve["broken_skin_core"][-1]


@pytest.mark.slow
@pytest.mark.parametrize("rig", RIGS)
def test_each_rig_fails_in_its_own_mode_under_the_quasi_static_criterion(results, rig):
    result = results[rig]
    assert result.failure["failed"] and result.failure["mode"] == MODES[rig]
    control = result.diagnostics["quasi_static"]
    assert control["automatic"] and control["met"]
    if control["ramped"]:  # a rerun, ramped over the first attempt's T₁
        assert control["attempts"] > 1
        assert control["periods_to_peak"] - control["ramp_periods"] >= MIN_PERIODS_AFTER_RAMP
    else:
        assert control["periods_to_peak"] >= MIN_PERIODS
    assert control["kinetic_to_work_ratio"] <= KINETIC_RATIO_LIMIT


@pytest.mark.slow
def test_the_bending_failure_starts_at_the_tension_face_under_the_indenter(results):
    x, _, z = results["three-point-bending"].failure["location_m"]
    assert abs(x - 0.024) < 0.004 and z < 0


@pytest.mark.slow
@pytest.mark.parametrize("rig", RIGS)
def test_a_failing_specimen_stops_soon_after_its_peak(results, rig):
    result = results[rig]
    rig_spec = spec_for(rig, "coarse").rig
    last = result.curve["displacement_m"][-1]
    assert last < result.diagnostics["travel_limit_m"]
    assert last >= result.responses["displacement_at_peak_m"] + rig_spec.stop_after_peak_m
    assert result.curve["force_n"][-1] < rig_spec.failure_drop_fraction * \
        result.responses["peak_force_n"]


@pytest.mark.slow
def test_tension_peak_lies_on_a_linear_rise_of_the_initial_stiffness(results):
    r = results["tension"].responses
    assert r["peak_force_n"] / r["displacement_at_peak_m"] == pytest.approx(
        r["initial_stiffness_n_per_m"], rel=0.1)


@pytest.mark.slow
def test_a_run_that_reaches_its_travel_is_censored_without_work_to_failure():
    spec = spec_for("three-point-bending", "coarse", threads=1)
    short = dataclasses.replace(spec, rig=dataclasses.replace(spec.rig,
                                                              max_displacement_m=0.002))
    result = run_simulation(short)
    assert result.responses["failed"] == 0.0
    assert "work_to_failure_j" not in result.responses
    assert result.failure == {"failed": False, "mode": "none within travel",
                              "location_m": None, "bonds_broken": 0, "tensile_share": None}
    assert result.diagnostics["quasi_static"]["attempts"] == 1


@pytest.mark.slow
def test_a_too_fast_automatic_run_is_rerun_slower_until_quasi_static():
    spec = spec_for("three-point-bending", "coarse", threads=1)
    fast = dataclasses.replace(spec, rig=dataclasses.replace(spec.rig, first_speed_m_s=2.0))
    control = run_simulation(fast).diagnostics["quasi_static"]
    assert control["attempts"] == 2 and control["met"]
    assert control["loading_speed_m_s"] < 2.0 / 1.5
    # the rerun ramps up over RAMP_PERIODS of the first attempt's T₁, which, read off a
    # too-fast loading, is a little longer than the rerun's own (2.79 of them, measured)
    assert control["ramped"] and control["ramp_periods"] == pytest.approx(RAMP_PERIODS,
                                                                          rel=0.2)


@pytest.mark.slow
def test_a_run_with_a_known_period_ramps_up_and_measures_what_a_constant_speed_one_does(
        results):
    """Given the T₁ and suggested speed of a run like it, a bending run ramps its indenter
    up over 2.5 T₁, meets the criterion at the first try in fewer steps, and measures the
    same peak, displacement at peak and stiffness as the automatic constant-speed run."""
    plain = results["three-point-bending"]
    pilot = plain.diagnostics["quasi_static"]
    spec = spec_for("three-point-bending", "coarse", threads=1)
    rig = dataclasses.replace(spec.rig, first_speed_m_s=pilot["suggested_speed_m_s"],
                              first_period_s=pilot["lowest_period_s"])
    ramped = run_simulation(dataclasses.replace(spec, rig=rig))
    control = ramped.diagnostics["quasi_static"]
    assert control["attempts"] == 1 and control["met"] and control["ramped"]
    assert ramped.diagnostics["ramp_s"] == pytest.approx(RAMP_PERIODS
                                                         * pilot["lowest_period_s"])
    assert ramped.diagnostics["steps"] < 0.9 * plain.diagnostics["steps"]
    # the indenter's travel per sample grows during the ramp, then stays constant
    steps = np.diff(ramped.curve["displacement_m"])
    assert np.all(np.diff(steps[:6]) > 0) and steps[5] > 2 * steps[0]
    assert steps[-1] == pytest.approx(steps[-2], rel=1e-9)
    for response in ("peak_force_n", "displacement_at_peak_m", "initial_stiffness_n_per_m"):
        assert ramped.responses[response] == pytest.approx(plain.responses[response],
                                                           rel=0.02)
    assert ramped.failure["mode"] == plain.failure["mode"]


@pytest.mark.slow
def test_a_given_speed_is_kept_and_judged():
    spec = spec_for("three-point-bending", "coarse", threads=1)
    given = dataclasses.replace(spec, rig=dataclasses.replace(spec.rig, loading_speed_m_s=2.0))
    control = run_simulation(given).diagnostics["quasi_static"]
    assert control["attempts"] == 1 and not control["automatic"]
    assert control["loading_speed_m_s"] == 2.0 and not control["met"]
    assert control["periods_to_peak"] < MIN_PERIODS


def test_a_bending_span_below_four_depths_is_refused_naming_the_field():
    spec = spec_for("three-point-bending", "coarse")
    deep = dataclasses.replace(spec, rig=dataclasses.replace(spec.rig, span_m=0.016))
    with pytest.raises(InvalidSpecError, match=r"rig\.span_m.*span/depth is 2"):
        run_simulation(deep)


def test_responses_of_a_known_curve():
    d = np.linspace(0, 2e-3, 21)
    f = np.where(d <= 1e-3, 1e5 * d, 100 - 5e4 * (d - 1e-3))
    r = responses_of(d, f)
    assert r["peak_force_n"] == pytest.approx(100)
    assert r["displacement_at_peak_m"] == pytest.approx(1e-3)
    assert r["initial_stiffness_n_per_m"] == pytest.approx(1e5)
    assert r["work_to_failure_j"] == pytest.approx(0.5 * 100 * 1e-3)
    assert r["first_peak_force_n"] == r["peak_force_n"]  # one peak: the first is the peak
    assert r["displacement_at_first_peak_m"] == r["displacement_at_peak_m"]


def test_a_two_peak_curve_takes_its_stiffness_and_first_peak_from_the_first_rise():
    """Issue 34's tension curve: 480 N at 0.96 mm, a drop, then 506 N at 3.05 mm. The
    10–50 % window of the higher peak used to span the drop and the second rise; the
    first peak is the 480 N one, whichever of the two is higher."""
    d = np.concatenate([np.linspace(0, 0.96e-3, 25), np.linspace(1.0e-3, 1.3e-3, 7),
                        np.linspace(1.4e-3, 3.05e-3, 20)])
    first = 5e5 * d[:25]
    fallen = np.linspace(300.0, 120.0, 7)
    second = 120.0 + (506.0 - 120.0) * (d[32:] - 1.4e-3) / (3.05e-3 - 1.4e-3)
    r = responses_of(d, np.concatenate([first, fallen, second]))
    assert r["peak_force_n"] == pytest.approx(506.0)
    assert r["initial_stiffness_n_per_m"] == pytest.approx(5e5)
    assert r["first_peak_force_n"] == pytest.approx(480.0)
    assert r["displacement_at_first_peak_m"] == pytest.approx(0.96e-3)
    lower = responses_of(d, np.concatenate([first, fallen, second - 60.0]))
    assert lower["peak_force_n"] == pytest.approx(480.0)  # the second peak, 446 N, is lower
    assert lower["first_peak_force_n"] == pytest.approx(480.0)


def short_tension(threads: int):
    """The tension test on a 16 mm specimen, a third of the stem (421 spheres, 1,208
    bonds): every kernel of the full test at a third of its cost."""
    spec = spec_for("tension", "coarse", threads=threads)
    return dataclasses.replace(spec, specimen=dataclasses.replace(spec.specimen,
                                                                  length_m=0.016))


@pytest.mark.slow
def test_same_inputs_same_result_and_thread_counts_agree():
    first = run_simulation(short_tension(1))
    assert first.failure["failed"] and sum(first.bonds_broken.values()) > 0
    again = run_simulation(short_tension(1))
    assert again.responses == first.responses
    assert again.curve["force_n"] == first.curve["force_n"]
    assert again.failure == first.failure
    two = run_simulation(short_tension(2))
    assert two.responses == first.responses
    assert two.curve["force_n"] == first.curve["force_n"]
    assert two.failure == first.failure


def test_bad_rig_and_parameter_names_are_refused_by_name():
    with pytest.raises(InvalidSpecError, match=r"rig\.kind"):
        run_simulation(spec_for("torsion", "coarse"))
    with pytest.raises(InvalidSpecError, match=r"core_core\.stiffness"):
        run_simulation(spec_for("tension", "coarse", parameters={"core_core.stiffness": 1.0}))
    with pytest.raises(InvalidSpecError, match="fidelity"):
        spec_for("tension", "ultra")
    with pytest.raises(InvalidSpecError, match=r"moisture\.colour"):
        spec_for("tension", "coarse", effects={"moisture.colour": 1.0})


WARM_UP_PROBE = """
import json, time
from tests.dem_core.test_rigs import short_tension
from dem_core.simulate import run_simulation
seconds, warm_ups = [], []
for _ in range(2):
    started = time.perf_counter()
    result = run_simulation(short_tension(1))
    seconds.append(time.perf_counter() - started)
    warm_ups.append(result.diagnostics["warmup_s"])
print(json.dumps([seconds, warm_ups]))
"""


@pytest.mark.slow
def test_a_process_s_first_run_reports_its_kernel_compilation_as_warm_up(tmp_path):
    # A cold numba cache, as a fresh worker has: the first run compiles every kernel. The
    # packing is made here first, so that its time is not the first run's.
    specimen(short_tension(1).specimen)
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    out = subprocess.run([sys.executable, "-c", WARM_UP_PROBE], env=env, check=True,
                         capture_output=True, text=True, timeout=600, cwd=ROOT)
    (first_s, second_s), (first_warm_up, second_warm_up) = json.loads(
        out.stdout.strip().splitlines()[-1])
    extra_s = first_s - second_s
    assert extra_s > 5.0
    assert first_warm_up == pytest.approx(extra_s, rel=0.2)
    assert second_warm_up < 0.1 * first_warm_up
