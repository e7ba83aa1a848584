"""Energy conservation, the critical time step, and what happens beyond it."""

import numpy as np
import pytest

from dem_core import (
    BondParameters,
    InvalidSpecError,
    Material,
    Scene,
    SimulationBlowUp,
    UnstableTimeStepError,
)
from dem_core.timestep import rayleigh_time_step_s

R = 0.001


def lattice_block(seed=1, speed=0.01, damping_ratio=0.0, normal_stiffness=1e10,
                  **scene_options):
    """A 3×3×3 block of spheres, 2 % apart, bonded to their lattice neighbours."""
    scene = Scene(**scene_options)
    m = scene.add_material(Material("m", 1e8, 0.3, 1000))
    spacing = 2.04 * R
    points = [[i * spacing, j * spacing, k * spacing]
              for i in range(3) for j in range(3) for k in range(3)]
    rng = np.random.default_rng(seed)
    scene.add_particles(points, R, m, velocities_m_s=rng.normal(0, speed, (27, 3)),
                        angular_velocities_rad_s=rng.normal(0, speed / R, (27, 3)))
    scene.set_bond_parameters(m, m, BondParameters(normal_stiffness, 0.4 * normal_stiffness,
                                                   1e15, 1e15,
                                                   normal_damping_ratio=damping_ratio,
                                                   shear_damping_ratio=damping_ratio))
    assert scene.form_bonds(contact_radius_ratio=1.05) == 54
    return scene


def energy_errors(scene, chunks, chunk):
    start = scene.kinetic_energy_j() + scene.bond_energy_j()
    errors = []
    for _ in range(chunks):
        scene.run(chunk)
        errors.append((scene.kinetic_energy_j() + scene.bond_energy_j()) / start - 1)
    return np.abs(errors)


def test_undamped_bonded_block_conserves_energy_over_1e5_steps():
    """Velocity Verlet's energy error is bounded and O(δt²): at an eighth of the automatic
    step it stays within 0.1 % over 10⁵ steps."""
    scene = lattice_block()
    scene.prepare(time_step_s=lattice_block().prepare() / 8)
    start = scene.kinetic_energy_j() + scene.bond_energy_j()
    worst = 0.0
    for _ in range(100):
        scene.run(1000)
        assert scene.contacts() == 0  # bonds only: no Hertz–Mindlin dissipation
        energy = scene.kinetic_energy_j() + scene.bond_energy_j()
        worst = max(worst, abs(energy / start - 1))
    assert scene.step == 100_000
    assert scene.bond_energy_j() > 0.1 * start  # it really vibrates
    assert worst < 1e-3


@pytest.mark.parametrize("multiple", [1.0, 2.0])
def test_energy_stays_bounded_at_the_automatic_step_and_twice_it_inside_the_limit(multiple):
    """This block's automatic step is the Rayleigh fraction, so twice it still lies below
    the network's limit (asserted): the test shows the margin, not a step past the bound."""
    scene = lattice_block()
    dt = scene.prepare()
    scene = lattice_block()
    scene.prepare(time_step_s=multiple * dt)
    assert multiple * dt < scene.time_step_limit_s
    errors = energy_errors(scene, 20, 500)
    assert errors.max() < 0.1 * multiple**2
    assert errors[10:].max() < 2 * errors[:10].max() + 1e-3  # no growth


def test_rayleigh_time_step_matches_edem_formula():
    # reference table: ρ = 1000 kg/m³, ν = 0.3, R = 0.25 mm, E = 10 MPa → 13.7 µs
    assert rayleigh_time_step_s(0.25e-3, 1000, 10e6, 0.3) == pytest.approx(13.7e-6, rel=3e-3)
    assert rayleigh_time_step_s(0.5e-3, 1000, 1e9, 0.3) == pytest.approx(2.74e-6, rel=3e-3)


def test_automatic_step_is_0_8_of_the_network_limit_and_one_above_the_limit_is_refused():
    scene = lattice_block(normal_stiffness=1e12)
    dt = scene.prepare()
    assert scene.time_step_mode == "highest mode of the bond network"
    assert dt == pytest.approx(0.8 * scene.time_step_limit_s)
    assert scene.time_step_limit_s == pytest.approx(2.0 / scene.highest_bond_frequency_rad_s())
    limit = scene.time_step_limit_s
    with pytest.raises(UnstableTimeStepError, match="exceeds the stability limit") as error:
        lattice_block(normal_stiffness=1e12).prepare(time_step_s=1.01 * limit)
    assert error.value.mode == scene.time_step_mode
    with pytest.raises(InvalidSpecError, match="time_step_s"):
        lattice_block().prepare(time_step_s=-1.0)


def test_the_network_frequency_of_one_bond_is_its_fastest_pair_mode():
    """Equal spheres m, R, λ = 1 (reference note on the critical time step, pair-mode
    table): ω² = 2k_n/m (axial), 7k_s/m (shear), 2k_b/I₁ = 1.25 S_n A/m (bending) and
    2.5 S_t A/m (twist); with S_t = S_n the shear mode is the fastest."""
    scene = Scene()
    m = scene.add_material(Material("m", 1e8, 0.3, 1000))
    scene.add_particles([[0, 0, 0], [2 * R, 0, 0]], R, m)
    stiffness = 1e11
    scene.set_bond_parameters(m, m, BondParameters(stiffness, stiffness, 1e15, 1e15))
    scene.form_bonds(contact_radius_ratio=1.01)
    scene.prepare()
    mass = 1000 * 4 / 3 * np.pi * R**3
    area = np.pi * R**2
    expected = max(2, 7, 1.25, 2.5) * stiffness * area / mass
    assert scene.highest_bond_frequency_rad_s() == pytest.approx(np.sqrt(expected), rel=1e-3)


def _stays_stable(scene, steps=4000) -> bool:
    try:
        scene.run(steps)
    except SimulationBlowUp:
        return False
    return True


@pytest.mark.parametrize("alpha", [0.0, 0.7])
def test_the_network_limit_is_sharp_with_and_without_local_damping(alpha):
    """Just below the limit (local damping's 1/√(1 + α) included) the block runs; 15 %
    above it, it blows up: the bound is tight, not merely safe."""
    scene = lattice_block(normal_stiffness=1e12, local_damping=alpha)
    scene.prepare()
    limit = scene.time_step_limit_s
    below = lattice_block(normal_stiffness=1e12, local_damping=alpha)
    below.prepare(time_step_s=0.97 * limit)
    assert _stays_stable(below)
    above = lattice_block(normal_stiffness=1e12, local_damping=alpha)
    above.prepare()
    above.time_step_s = 1.15 * limit  # bypasses the check in prepare()
    assert not _stays_stable(above)


def test_a_step_far_beyond_the_limit_blows_up_with_a_typed_error():
    """Ten times the limit is unstable, and the run stops on the energy check although
    every velocity stays finite."""
    scene = lattice_block()
    scene.prepare()
    scene.time_step_s = 10.0 * scene.time_step_limit_s  # bypasses the check in prepare()
    with pytest.raises(SimulationBlowUp) as error:
        scene.run(100_000)
    assert error.value.step < 100_000
    assert 0 <= error.value.particle < 27
    assert "step" in str(error.value) and "particle" in str(error.value)


@pytest.mark.parametrize("zeta", [1.0, 3.0])
def test_bond_dashpots_shrink_the_step_and_a_damped_block_stays_stable(zeta):
    """A mode damped at the rate c is stable under velocity Verlet while
    ω²δt²/4 + cδt/2 ≤ 1; with the network's largest rate the limit shrinks by more than a
    single bond's √(1 + ζ²) − ζ, and the block's energy decays at the automatic step
    instead of blowing up."""
    undamped = lattice_block(normal_stiffness=1e12)
    undamped.prepare()
    scene = lattice_block(damping_ratio=zeta, normal_stiffness=1e12)
    scene.prepare()
    omega, rate = scene.highest_bond_frequency_rad_s(), scene.highest_bond_damping_rate_s()
    limit = scene.time_step_limit_s
    assert omega**2 * limit**2 / 4 + rate * limit / 2 == pytest.approx(1.0)
    assert limit < undamped.time_step_limit_s * (np.sqrt(1 + zeta**2) - zeta)
    start = scene.kinetic_energy_j() + scene.bond_energy_j()
    scene.run(20_000)
    assert scene.kinetic_energy_j() + scene.bond_energy_j() < 0.1 * start
