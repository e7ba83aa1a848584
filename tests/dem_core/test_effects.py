"""The optional model effects, each off by default, each checked against what it should do."""

import math

import numpy as np
import pytest

from dem_core import BondParameters, ContactLaw, Material, Scene
from dem_core.model import REFERENCE_MOISTURE_PERCENT, SEED_BONDS, Effects, bond_sets
from dem_core.model import strength_multipliers as draw_multipliers
from dem_core.simulate import run_simulation, spec_for

R = 0.001


def test_all_effects_are_off_by_default():
    assert Effects().active() == {}
    sets = bond_sets({}, Effects())
    assert sets["skin_core"] == sets["skin_skin"]  # the seed paper's simplification
    assert sets["core_core"] == SEED_BONDS["core_core"]


def test_viscous_bond_damping_decays_an_axial_vibration_at_its_damping_ratio():
    zeta = 0.05
    energies = []
    for ratio in (0.0, zeta):
        scene = Scene()
        m = scene.add_material(Material("m", 1e8, 0.3, 1000))
        scene.add_particles([[0, 0, 0], [2.02 * R, 0, 0]], R, m,
                            velocities_m_s=[[0, 0, 0], [0.01, 0, 0]])
        scene.set_bond_parameters(m, m, BondParameters(1e10, 4e9, 1e15, 1e15,
                                                       normal_damping_ratio=ratio))
        scene.form_bonds(contact_radius_ratio=1.02)
        scene.prescribe([0], [0, 0, 0])
        dt = scene.prepare(time_step_s=2e-8)  # ω·δt = 0.02: the continuous-time decay
        e0 = scene.kinetic_energy_j()
        kn = 1e10 * math.pi * R**2
        omega = math.sqrt(kn / scene.mass_kg[1])  # the partner is gripped
        periods = 5
        steps = round(periods * 2 * math.pi / omega / dt)
        scene.run(steps)
        energies.append((scene.kinetic_energy_j() + scene.bond_energy_j()) / e0)
        # c = 2ζ√(m* k), m* = m/2 of two equal spheres: the energy decays as exp(−c t/m)
        decay = 2 * ratio * math.sqrt(scene.mass_kg[1] / 2 * kn) / scene.mass_kg[1]
        expected = math.exp(-decay * steps * dt)
    assert energies[0] == pytest.approx(1.0, abs=0.02)
    assert energies[1] == pytest.approx(expected, rel=0.03)


def test_strength_scatter_is_seeded_weibull_with_mean_one():
    effects = Effects().with_values({"strength_scatter.weibull_modulus": 5.0})
    draws = draw_multipliers(effects, seed=3)(20000)
    assert np.array_equal(draws, draw_multipliers(effects, seed=3)(20000))
    assert draws.mean() == pytest.approx(1.0, abs=0.01)
    assert draws.std() == pytest.approx(math.sqrt(math.gamma(1.4) / math.gamma(1.2) ** 2 - 1),
                                        rel=0.03)
    assert draw_multipliers(Effects(), seed=3) is None


@pytest.mark.slow
def test_strength_scatter_changes_the_failure_of_a_specimen():
    plain = run_simulation(spec_for("tension", "coarse", threads=1))
    scattered = run_simulation(spec_for("tension", "coarse", threads=1,
                                        effects={"strength_scatter.weibull_modulus": 3.0}))
    assert scattered.responses["peak_force_n"] < plain.responses["peak_force_n"]
    assert scattered.diagnostics["effects"] == {"strength_scatter": {"weibull_modulus": 3.0}}


@pytest.mark.slow
def test_moisture_scales_stiffness_and_strength_exponentially():
    effects = Effects().with_values({"moisture.content_percent": REFERENCE_MOISTURE_PERCENT + 10,
                                     "moisture.softening_per_percent": 0.02})
    sets = bond_sets({}, effects)
    factor = math.exp(-0.02 * 10)
    for pair in ("core_core", "skin_skin"):
        assert sets[pair].normal_stiffness == pytest.approx(
            SEED_BONDS[pair].normal_stiffness * factor)
        assert sets[pair].critical_shear_stress == pytest.approx(
            SEED_BONDS[pair].critical_shear_stress * factor)
    wet = run_simulation(spec_for("tension", "coarse", threads=1, effects={
        "moisture.content_percent": REFERENCE_MOISTURE_PERCENT + 10,
        "moisture.softening_per_percent": 0.02}))
    dry = run_simulation(spec_for("tension", "coarse", threads=1))
    assert wet.responses["initial_stiffness_n_per_m"] / \
        dry.responses["initial_stiffness_n_per_m"] == pytest.approx(factor, rel=0.03)


def test_rolling_resistance_decelerates_a_rolling_sphere_at_five_sevenths_mu_g():
    mu_r, g, v0 = 0.05, 9.81, 0.5
    scene = Scene(gravity_m_s2=(0, 0, -g))
    m = scene.add_material(Material("m", 1e7, 0.3, 1000))
    radius = 0.005
    scene.add_plane([0, 0, 0], [0, 0, 1], law=ContactLaw(0.3, 0.8, mu_r))
    scene.add_particles([[0, 0, radius - 2e-6]], radius, m, velocities_m_s=[[v0, 0, 0]],
                        angular_velocities_rad_s=[[0, v0 / radius, 0]])
    dt = scene.prepare()
    scene.run(round(0.02 / dt))  # settle on the plane
    v1, t1 = scene.velocities_m_s[0, 0], scene.time_s
    scene.run(round(0.1 / dt))
    deceleration = (v1 - scene.velocities_m_s[0, 0]) / (scene.time_s - t1)
    assert deceleration == pytest.approx(5 / 7 * mu_r * g, rel=0.03)


def test_interface_ratios_set_the_skin_core_bonds_unless_given_explicitly():
    effects = Effects().with_values({"interface.stiffness_ratio": 0.5,
                                     "interface.strength_ratio": 0.25})
    sets = bond_sets({}, effects)
    skin = sets["skin_skin"]
    assert sets["skin_core"].normal_stiffness == pytest.approx(0.5 * skin.normal_stiffness)
    assert sets["skin_core"].critical_normal_stress == pytest.approx(
        0.25 * skin.critical_normal_stress)
    explicit = bond_sets({"skin_core.normal_stiffness": 1e9}, effects)
    assert explicit["skin_core"].normal_stiffness == 1e9
    assert explicit["skin_core"].shear_stiffness == pytest.approx(0.5 * skin.shear_stiffness)
