"""Failure semantics: the mode and place of a failure from its broken bonds, on
constructed sets of bonds and on constructed specimens."""

import dataclasses

import numpy as np
import pytest

from dem_core.failure import AT_SUPPORT, FLEXURE, NONE, SHEAR, UNDER_INDENTER, classify
from dem_core.kernels.bond import SHEAR as SHEAR_BREAK
from dem_core.kernels.bond import TENSILE
from dem_core.simulate import run_simulation, spec_for

LENGTH, RADIUS, SPAN, INDENTER = 0.048, 0.004, 0.04, 0.005


def broken_at(x, z, mode, count=8, seed=0):
    """``count`` bonds broken (steps 1..count) around (x, 0, z), among 40 intact ones."""
    rng = np.random.default_rng(seed)
    intact = rng.uniform([0, -RADIUS, -RADIUS], [LENGTH, RADIUS, RADIUS], (40, 3))
    broken = np.column_stack([x + rng.normal(0, 3e-4, count), rng.normal(0, 3e-4, count),
                              z + rng.normal(0, 2e-4, count)])
    midpoints = np.vstack([broken, intact])
    steps = np.concatenate([np.arange(1, count + 1), np.full(40, -1)])
    modes = np.concatenate([np.full(count, mode), np.zeros(40)]).astype(np.int8)
    return midpoints, steps, modes


@pytest.mark.parametrize("x, z, mode, expected", [
    (0.024, -0.0035, TENSILE, FLEXURE),
    (0.024, 0.0035, SHEAR_BREAK, UNDER_INDENTER),
    (0.004, -0.0035, SHEAR_BREAK, AT_SUPPORT),
    (0.044, -0.0035, TENSILE, AT_SUPPORT),
    (0.014, 0.0, SHEAR_BREAK, SHEAR),
    (0.024, 0.0, SHEAR_BREAK, SHEAR),
])
def test_the_bending_mode_follows_where_and_how_the_first_bonds_broke(x, z, mode, expected):
    midpoints, steps, modes = broken_at(x, z, mode)
    failure = classify(True, "three-point-bending", midpoints, steps, modes, LENGTH, RADIUS,
                       SPAN, INDENTER)
    assert failure.mode == expected
    assert failure.location_m[0] == pytest.approx(x, abs=1e-3)
    assert failure.location_m[2] == pytest.approx(z, abs=1e-3)
    assert failure.bonds_broken == 8


def test_the_origin_is_the_earliest_breaks_not_the_crack_s_later_path():
    # a crack from the tension face that later runs up under the indenter
    first, steps_first, modes_first = broken_at(0.024, -0.0035, TENSILE, count=10)
    later, _, _ = broken_at(0.024, 0.0035, SHEAR_BREAK, count=30, seed=1)
    midpoints = np.vstack([first, later[:30]])
    steps = np.concatenate([steps_first, np.arange(100, 130)])
    modes = np.concatenate([modes_first, np.full(30, SHEAR_BREAK)]).astype(np.int8)
    failure = classify(True, "three-point-bending", midpoints, steps, modes, LENGTH, RADIUS,
                       SPAN, INDENTER)
    assert failure.mode == FLEXURE and failure.bonds_broken == 40


def test_a_run_that_did_not_fail_has_no_mode_and_no_place_even_with_broken_bonds():
    midpoints, steps, modes = broken_at(0.024, 0.0035, SHEAR_BREAK)
    failure = classify(False, "three-point-bending", midpoints, steps, modes, LENGTH, RADIUS,
                       SPAN, INDENTER)
    assert (failure.failed, failure.mode, failure.location_m) == (False, NONE, None)
    assert failure.bonds_broken == 8


@pytest.mark.slow
def test_a_pre_notched_specimen_fails_at_its_notch():
    spec = spec_for("three-point-bending", "coarse", threads=1, notch_x_m=0.030,
                    notch_depth_m=0.003)
    result = run_simulation(spec)
    plain = run_simulation(spec_for("three-point-bending", "coarse", threads=1))
    x, _, z = result.failure["location_m"]
    assert result.failure["failed"] and result.failure["mode"] == FLEXURE
    assert x == pytest.approx(0.030, abs=0.002) and z < 0
    assert abs(plain.failure["location_m"][0] - 0.030) > 0.004
    assert result.responses["peak_force_n"] < plain.responses["peak_force_n"]


@pytest.mark.slow
def test_a_core_weak_in_shear_cracks_from_its_neutral_axis_in_shear():
    """Bonds that cannot fail in tension but do in shear break in the inner half of the
    depth, where the shear stress of a bent beam peaks (at the neutral axis, z = 0), not
    at the tension face."""
    spec = spec_for("three-point-bending", "coarse", threads=1,
                    parameters={"core_core.critical_normal_stress": 1e10,
                                "core_core.critical_shear_stress": 3e7})
    spec = dataclasses.replace(spec, rig=dataclasses.replace(spec.rig,
                                                             indenter_radius_m=0.001))
    failure = run_simulation(spec).failure
    assert failure["failed"] and failure["mode"] == SHEAR and failure["tensile_share"] == 0
    assert abs(failure["location_m"][2]) < RADIUS / 2


@pytest.mark.slow
def test_a_stiff_skin_round_a_soft_core_crushes_under_a_narrow_indenter():
    """A skin ring as stiff and strong as the seed's core round a core 700 times softer
    than the seed's: under a 1 mm indenter the ring's local bending beneath the load breaks
    it first (crushing under the indenter, from the compression side's outer third), while
    under the default 5 mm indenter the same specimen fails in flexure at mid-span."""
    parameters = {"core_core.normal_stiffness": 1e9, "core_core.shear_stiffness": 1e8,
                  "skin_skin.normal_stiffness": 7e11, "skin_skin.shear_stiffness": 9e10,
                  "skin_skin.critical_normal_stress": 9e7,
                  "skin_skin.critical_shear_stress": 2.5e8}
    spec = spec_for("three-point-bending", "coarse", threads=1, parameters=parameters)
    narrow = run_simulation(dataclasses.replace(
        spec, rig=dataclasses.replace(spec.rig, indenter_radius_m=0.001))).failure
    assert narrow["failed"] and narrow["mode"] == UNDER_INDENTER
    x, _, z = narrow["location_m"]
    assert z > RADIUS / 3 and abs(x - LENGTH / 2) < RADIUS
    wide = run_simulation(spec).failure
    assert wide["failed"] and wide["mode"] == FLEXURE and wide["location_m"][2] < 0
