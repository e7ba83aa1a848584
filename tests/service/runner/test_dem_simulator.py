"""The default simulator: a service run executed by dem_core."""

import pytest

from service.runner.dem_simulator import dem_name, run_spec, simulate
from service.runner.simulation import SimulationError, SimulationRequest


def request(actual, study=None, seed=3):
    return SimulationRequest(run_id=1, attempt=1, coded={}, actual=actual, seed=seed,
                             study=study or {})


def test_factor_names_map_to_dem_parameters_and_effects():
    assert dem_name("core_core_normal_stiffness") == "core_core.normal_stiffness"
    assert dem_name("skin_skin.critical_shear_stress") == "skin_skin.critical_shear_stress"
    assert dem_name("moisture_content_percent") == "moisture.content_percent"
    with pytest.raises(ValueError, match="factor delay_s"):
        dem_name("delay_s")


def test_study_and_run_settings_reach_the_run_spec():
    study = {"specimen": {"fidelity": "coarse", "length_m": 0.018},
             "rig": {"kind": "tension", "loading_speed_m_s": 0.1},
             "material": {"parameters": {"skin_skin.shear_stiffness": 6e8},
                          "effects": {"rolling.friction": 0.01}, "local_damping": 0.1}}
    spec = run_spec(request({"core_core_normal_stiffness": 5e11,
                             "moisture.content_percent": 55.0, "bond_radius_ratio": 1.5},
                            study, seed=9))
    assert spec.parameters == {"skin_skin.shear_stiffness": 6e8,
                               "core_core.normal_stiffness": 5e11}
    assert spec.effects.rolling == {"friction": 0.01}
    assert spec.effects.moisture["content_percent"] == 55.0
    assert spec.rig.kind == "tension" and spec.rig.loading_speed_m_s == 0.1
    assert spec.specimen.length_m == 0.018 and spec.specimen.seed == 9
    assert spec.local_damping == 0.1 and spec.threads == 1
    assert spec.bond_radius_ratio == 1.5
    assert spec.specimen.core_particle_diameter_m == 0.002


def test_a_run_returns_responses_curve_and_provenance():
    fractions = []
    out = simulate(request({"core_core_critical_shear_stress": 2.0e8},
                           {"rig": {"kind": "shear"}}), fractions.append)
    assert set(out.responses) == {"peak_force_n", "displacement_at_peak_m",
                                  "initial_stiffness_n_per_m", "work_to_failure_j",
                                  "first_peak_force_n", "displacement_at_first_peak_m",
                                  "failed"}
    assert out.responses["failed"] == 1.0
    diagnostics = out.curve["diagnostics"]
    assert diagnostics["failure"]["mode"] == "shear"
    assert diagnostics["quasi_static"]["met"]
    assert diagnostics["bond_radius_ratio"] == {"core_core": 1.0, "skin_skin": 1.0,
                                                "skin_core": 1.0}
    assert out.engine_version.startswith("dem_core")
    assert len(out.curve["force_n"]) == len(out.curve["displacement_m"]) > 10
    assert out.curve["diagnostics"]["seed"] == 3
    assert fractions == sorted(fractions) and 0 < fractions[-1] <= 1
    assert sum(out.bond_breaks.values()) > 0


@pytest.mark.parametrize("study, field", [({"rig": {"kind": "torsion"}}, "rig.kind"),
                                          ({"specimen": {"colour": 1}}, "specimen.colour"),
                                          ({"rig": {"span_m": -1.0}}, "rig.span_m")])
def test_bad_study_settings_fail_the_run_by_name(study, field):
    with pytest.raises(SimulationError, match=field):
        simulate(request({}, study), lambda fraction: None)
