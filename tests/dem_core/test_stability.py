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


def lattice_block(seed=1, speed=0.01, damping_ratio=0.0, **scene_options):
    """A 3×3×3 block of spheres, 2 % apart, bonded to their lattice neighbours."""
    scene = Scene(**scene_options)
    m = scene.add_material(Material("m", 1e8, 0.3, 1000))
    spacing = 2.04 * R
    points = [[i * spacing, j * spacing, k * spacing]
              for i in range(3) for j in range(3) for k in range(3)]
    rng = np.random.default_rng(seed)
    scene.add_particles(points, R, m, velocities_m_s=rng.normal(0, speed, (27, 3)),
                        angular_velocities_rad_s=rng.normal(0, speed / R, (27, 3)))
    scene.set_bond_parameters(m, m, BondParameters(1e10, 4e9, 1e15, 1e15,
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


@pytest.mark.slow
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
def test_energy_stays_bounded_at_the_automatic_step_and_twice_it(multiple):
    scene = lattice_block()
    dt = scene.prepare()
    scene = lattice_block()
    scene.prepare(time_step_s=multiple * dt)
    errors = energy_errors(scene, 20, 500)
    assert errors.max() < 0.1 * multiple**2
    assert errors[10:].max() < 2 * errors[:10].max() + 1e-3  # no growth


def test_rayleigh_time_step_matches_edem_formula():
    # reference table: ρ = 1000 kg/m³, ν = 0.3, R = 0.25 mm, E = 10 MPa → 13.7 µs
    assert rayleigh_time_step_s(0.25e-3, 1000, 10e6, 0.3) == pytest.approx(13.7e-6, rel=3e-3)
    assert rayleigh_time_step_s(0.5e-3, 1000, 1e9, 0.3) == pytest.approx(2.74e-6, rel=3e-3)


def test_automatic_step_is_half_the_bond_limit_and_an_explicit_one_above_it_is_refused():
    scene = lattice_block()
    dt = scene.prepare()
    assert "bonds" in scene.time_step_mode
    assert dt == pytest.approx(0.5 * scene.time_step_limit_s)
    limit = scene.time_step_limit_s
    with pytest.raises(UnstableTimeStepError, match="exceeds the stability limit") as error:
        lattice_block().prepare(time_step_s=1.01 * limit)
    assert error.value.mode == scene.time_step_mode
    with pytest.raises(InvalidSpecError, match="time_step_s"):
        lattice_block().prepare(time_step_s=-1.0)


def test_a_step_far_beyond_the_limit_blows_up_with_a_typed_error():
    """The limit is a conservative (Gershgorin) bound; ten times it is unstable here, and
    the run stops on the energy check although every velocity stays finite."""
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
    """A dashpot of damping ratio ζ is stable under velocity Verlet while
    ω δt ≤ 2(√(1 + ζ²) − ζ); the limit shrinks by that factor and the block's energy
    decays at the automatic step instead of blowing up."""
    undamped = lattice_block()
    undamped.prepare()
    scene = lattice_block(damping_ratio=zeta)
    scene.prepare()
    assert scene.time_step_limit_s == pytest.approx(
        undamped.time_step_limit_s * (np.sqrt(1 + zeta**2) - zeta))
    start = scene.kinetic_energy_j() + scene.bond_energy_j()
    scene.run(20_000)
    assert scene.kinetic_energy_j() + scene.bond_energy_j() < 0.1 * start
