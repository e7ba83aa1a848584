"""The four rigs at the "test" fidelity, the responses they report, and reproducibility."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from dem_core import InvalidSpecError
from dem_core.rigs import RIGS
from dem_core.simulate import responses_of, run_simulation, spec_for


@pytest.fixture(scope="module")
def results():
    return {rig: run_simulation(spec_for(rig, "test", threads=1)) for rig in RIGS}


@pytest.mark.parametrize("rig", RIGS)
def test_each_rig_reports_responses_curve_and_diagnostics(results, rig):
    result = results[rig]
    r = result.responses
    assert r["peak_force_n"] > 10
    assert 0 < r["displacement_at_peak_m"] <= 0.004 * 1.001
    assert r["initial_stiffness_n_per_m"] > 0
    assert r["work_to_failure_j"] > 0
    d = result.diagnostics
    assert d["particles"] > 300 and d["bonds"] > d["particles"]
    assert d["kinetic_to_work_ratio"] < 0.02  # quasi-static
    assert d["density_scale"] == 100.0 and d["local_damping"] == 0.0
    displacement = np.array(result.curve["displacement_m"])
    assert np.all(np.diff(displacement) > 0)
    assert max(result.curve["force_n"]) == r["peak_force_n"]
    assert sum(result.bonds_broken.values()) == result.curve["broken_core_core"][-1] + \
        result.curve["broken_skin_skin"][-1] + result.curve["broken_skin_core"][-1]


@pytest.mark.parametrize("rig", ["tension", "shear"])
def test_a_failing_specimen_stops_soon_after_its_peak(results, rig):
    result = results[rig]
    assert sum(result.bonds_broken.values()) > 0
    rig_spec = spec_for(rig, "test").rig
    last = result.curve["displacement_m"][-1]
    assert last < rig_spec.max_displacement_m
    assert last >= result.responses["displacement_at_peak_m"] + rig_spec.stop_after_peak_m
    assert result.curve["force_n"][-1] < rig_spec.failure_drop_fraction * \
        result.responses["peak_force_n"]


def test_tension_peak_lies_on_a_linear_rise_of_the_initial_stiffness(results):
    r = results["tension"].responses
    assert r["peak_force_n"] / r["displacement_at_peak_m"] == pytest.approx(
        r["initial_stiffness_n_per_m"], rel=0.1)


def test_responses_of_a_known_curve():
    d = np.linspace(0, 2e-3, 21)
    f = np.where(d <= 1e-3, 1e5 * d, 100 - 5e4 * (d - 1e-3))
    r = responses_of(d, f)
    assert r["peak_force_n"] == pytest.approx(100)
    assert r["displacement_at_peak_m"] == pytest.approx(1e-3)
    assert r["initial_stiffness_n_per_m"] == pytest.approx(1e5)
    assert r["work_to_failure_j"] == pytest.approx(0.5 * 100 * 1e-3)


def test_same_inputs_same_result_and_thread_counts_agree(results):
    again = run_simulation(spec_for("tension", "test", threads=1))
    assert again.responses == results["tension"].responses
    assert again.curve["force_n"] == results["tension"].curve["force_n"]
    two = run_simulation(spec_for("tension", "test", threads=2))
    assert two.responses == results["tension"].responses
    assert two.curve["force_n"] == results["tension"].curve["force_n"]


def test_bad_rig_and_parameter_names_are_refused_by_name():
    with pytest.raises(InvalidSpecError, match=r"rig\.kind"):
        run_simulation(spec_for("torsion", "test"))
    with pytest.raises(InvalidSpecError, match=r"core_core\.stiffness"):
        run_simulation(spec_for("tension", "test", parameters={"core_core.stiffness": 1.0}))
    with pytest.raises(InvalidSpecError, match="fidelity"):
        spec_for("tension", "ultra")
    with pytest.raises(InvalidSpecError, match=r"moisture\.colour"):
        spec_for("tension", "test", effects={"moisture.colour": 1.0})


WARM_UP_PROBE = """
import json, time
from dem_core.simulate import run_simulation, spec_for
seconds, warm_ups = [], []
for _ in range(2):
    started = time.perf_counter()
    result = run_simulation(spec_for("tension", "test", threads=1))
    seconds.append(time.perf_counter() - started)
    warm_ups.append(result.diagnostics["warmup_s"])
print(json.dumps([seconds, warm_ups]))
"""


@pytest.mark.slow
def test_a_process_s_first_run_reports_its_kernel_compilation_as_warm_up(tmp_path):
    # A cold numba cache, as a fresh worker has: the first run compiles every kernel.
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    out = subprocess.run([sys.executable, "-c", WARM_UP_PROBE], env=env, check=True,
                         capture_output=True, text=True, timeout=600)
    (first_s, second_s), (first_warm_up, second_warm_up) = json.loads(
        out.stdout.strip().splitlines()[-1])
    extra_s = first_s - second_s
    assert extra_s > 5.0
    assert first_warm_up == pytest.approx(extra_s, rel=0.2)
    assert second_warm_up < 0.1 * first_warm_up
