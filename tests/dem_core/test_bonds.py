"""A single bonded pair in pure tension, shear, bending and twisting: stiffness S·A (and the
moment stiffnesses S_n·I, S_t·J) and failure at the closed-form load (seed Eqs. 1–4);
objectivity under rigid rotation; the bond-moment switch; second-order convergence."""

import math

import numpy as np
import pytest

from dem_core import BondParameters, ContactLaw, Material, Scene

R = 0.001
SN, ST = 1.0e10, 4.0e9
SIGMA_C, TAU_C = 2.0e6, 1.5e6
AREA = math.pi * R**2
INERTIA = math.pi * R**4 / 4
POLAR = math.pi * R**4 / 2
DT = 1e-7


def bonded_pair(sigma_c=SIGMA_C, tau_c=TAU_C, grip=True, moments=True, spin=(0, 0, 0)):
    """Two touching spheres along x, bonded (λ = 1); with ``grip`` each is its own grip;
    ``spin`` is the second sphere's initial angular velocity."""
    scene = Scene(bond_moments=moments)
    m = scene.add_material(Material("m", 1e8, 0.3, 1000))
    scene.add_particles([[0, 0, 0], [2 * R, 0, 0]], R, m,
                        angular_velocities_rad_s=[[0, 0, 0], list(spin)])
    scene.set_bond_parameters(m, m, BondParameters(SN, ST, sigma_c, tau_c))
    assert scene.form_bonds(contact_radius_ratio=1.001) == 1
    if grip:
        scene.prescribe([0], [0, 0, 0])
        scene.prescribe([1], [0, 0, 0])
    return scene


def load_until_broken(scene, velocity, spin0, spin1, readout, max_steps=100_000):
    """Move grip 1 at ``velocity`` and spin the grips; return the peak readout and the
    step at which it was reached (read every 10 steps)."""
    scene.set_grip_motion(0, [0, 0, 0], spin0)
    scene.set_grip_motion(1, velocity, spin1)
    scene.prepare(time_step_s=DT)
    peak, peak_step = 0.0, 0
    while scene.bond_intact[0] and scene.step < max_steps:
        scene.run(10)
        value = readout(scene)
        if scene.bond_intact[0] and value > peak:
            peak, peak_step = value, scene.step
    assert not scene.bond_intact[0], "the bond never broke"
    return peak, peak_step


def test_pure_tension_stiffness_and_failure():
    scene = bonded_pair()
    v = 0.1
    peak, step = load_until_broken(scene, [v, 0, 0], [0, 0, 0], [0, 0, 0],
                                   lambda s: -s.bond_normal_force_n()[0])
    assert peak / (v * DT * step) == pytest.approx(SN * AREA, rel=1e-3)
    assert peak == pytest.approx(SIGMA_C * AREA, rel=0.01)
    assert scene.bond_broken_mode[0] == 1  # tensile


def test_pure_shear_stiffness_and_failure():
    scene = bonded_pair(sigma_c=1e12)
    v = 0.1
    peak, step = load_until_broken(scene, [0, v, 0], [0, 0, 0], [0, 0, 0],
                                   lambda s: np.linalg.norm(s.bond_shear_force_n[0]))
    # The bond axis turns as grip 1 slides, by φ = atan(y/d₀); only v·cos φ shears it,
    # so |F_t| = S_t A d₀ asinh(y/d₀) (→ S_t A y for small y).
    slide = v * DT * step
    assert peak == pytest.approx(ST * AREA * 2 * R * math.asinh(slide / (2 * R)), rel=1e-3)
    assert peak == pytest.approx(TAU_C * AREA, rel=0.01)
    assert scene.bond_broken_mode[0] == 2  # shear


def test_pure_bending_stiffness_and_failure():
    # Opposite spins about y: the contact point does not slip, only the bond bends.
    scene = bonded_pair(tau_c=1e12)
    w = 100.0
    peak, step = load_until_broken(scene, [0, 0, 0], [0, -w / 2, 0], [0, w / 2, 0],
                                   lambda s: np.linalg.norm(s.bond_bending_moment_n_m[0]))
    assert np.linalg.norm(scene.bond_shear_force_n[0]) == 0.0
    assert peak / (w * DT * step) == pytest.approx(SN * INERTIA, rel=1e-3)
    assert peak == pytest.approx(SIGMA_C * INERTIA / R, rel=0.01)


def test_pure_twisting_stiffness_and_failure():
    scene = bonded_pair(sigma_c=1e12)
    w = 100.0
    peak, step = load_until_broken(scene, [0, 0, 0], [-w / 2, 0, 0], [w / 2, 0, 0],
                                   lambda s: abs(s.bond_twisting_moment_n_m[0]))
    assert peak / (w * DT * step) == pytest.approx(ST * POLAR, rel=1e-3)
    assert peak == pytest.approx(TAU_C * POLAR / R, rel=0.01)


def test_compression_does_not_break_a_bond_in_tension_mode():
    """The signed criterion: pure compression raises no tensile stress (quirk Q3 avoided)."""
    scene = bonded_pair(tau_c=1e12)
    scene.set_grip_motion(1, [-0.1, 0, 0])
    scene.prepare(time_step_s=DT)
    scene.run(int(3 * SIGMA_C * AREA / (SN * AREA * 0.1 * DT)))
    assert scene.bond_intact[0] == 1
    assert scene.bond_normal_force_n()[0] == pytest.approx(3 * SIGMA_C * AREA, rel=1e-3)


def rigid_rotation(steps, spin):
    """Both grips translate on a circle and spin at Ω, so the pair rotates rigidly."""
    scene = bonded_pair()
    scene.prepare(time_step_s=DT)
    omega = np.array([0.0, 0.0, spin])
    for _ in range(steps):
        t_mid = (scene.step + 0.5) * DT
        for group, sign in ((0, -1.0), (1, 1.0)):
            angle = spin * t_mid
            arm = sign * R * np.array([math.cos(angle), math.sin(angle), 0.0])
            scene.set_grip_motion(group, np.cross(omega, arm), omega)
        scene.run(1)
    return scene, np.linalg.norm(scene.positions_m[1] - scene.positions_m[0])


def test_a_rigidly_rotating_pair_builds_no_force():
    spin = 100.0
    steps = 20_000  # a rotation of 0.2 rad
    scene, _ = rigid_rotation(steps, spin)
    naive_shear = ST * AREA * spin * R * steps * DT  # what centre velocities would build
    assert np.linalg.norm(scene.bond_shear_force_n[0]) < 1e-9 * naive_shear
    assert np.linalg.norm(scene.bond_bending_moment_n_m[0]) < 1e-12
    assert abs(scene.bond_twisting_moment_n_m[0]) < 1e-12
    assert abs(scene.bond_normal_force_n()[0]) < 1e-6 * SN * AREA * R


def test_bond_moments_act_on_the_particles_only_when_switched_on():
    """A free sphere spinning about the bond axis of a gripped partner: with moments on it
    oscillates at ω = √(S_t J / I); with them off nothing resists the twist."""
    spins = {}
    steps = 300
    for moments in (True, False):
        scene = bonded_pair(sigma_c=1e12, tau_c=1e12, grip=False, moments=moments,
                            spin=(50.0, 0, 0))
        scene.prescribe([0], [0, 0, 0])
        scene.prepare(time_step_s=DT)
        scene.run(steps)
        spins[moments] = scene.angular_velocities_rad_s[1, 0]
        inertia = scene.inertia_kg_m2[1]
    frequency = math.sqrt(ST * POLAR / inertia)
    assert spins[False] == pytest.approx(50.0, rel=1e-12)
    assert spins[True] == pytest.approx(50.0 * math.cos(frequency * steps * DT), abs=0.5)


def shear_force_on_a_path(dt, total_s=2e-3):
    """Grip 1 circles grip 0 while moving outwards; returns |F_t| at the end."""
    scene = bonded_pair(sigma_c=1e12, tau_c=1e12)
    scene.prepare(time_step_s=dt)
    spin, stretch = 500.0, 0.1
    steps = round(total_s / dt)
    for _ in range(steps):
        t = (scene.step + 0.5) * dt
        r = 2 * R + stretch * t
        radial = np.array([math.cos(spin * t), math.sin(spin * t), 0.0])
        tangent = np.array([-math.sin(spin * t), math.cos(spin * t), 0.0])
        scene.set_grip_motion(1, stretch * radial + r * spin * tangent)
        scene.run(1)
    exact = ST * AREA * spin * (2 * R * total_s + stretch * total_s**2 / 2)
    return abs(np.linalg.norm(scene.bond_shear_force_n[0]) - exact) / exact


def test_bond_force_converges_at_second_order_in_the_time_step():
    errors = [shear_force_on_a_path(dt) for dt in (4e-6, 2e-6, 1e-6)]
    orders = [math.log2(errors[k] / errors[k + 1]) for k in range(2)]
    assert min(orders) > 1.8, (errors, orders)


def axial_energy_decay(start_x, contact_radius_ratio, periods=20):
    """A bonded pair along x (sphere 0 gripped), stiff bond (S_n = 1e12 N/m³), e = 0.5 for
    the contact: the free sphere's largest kinetic energy in the last of ``periods`` axial
    periods over that in the first, and the decay that the Hertz–Mindlin dashpot at the
    initial overlap predicts for it."""
    scene = Scene()
    m = scene.add_material(Material("m", 1e8, 0.3, 1000))
    scene.set_contact_law(m, m, ContactLaw(restitution=0.5, friction=0.5))
    scene.add_particles([[0, 0, 0], [start_x, 0, 0]], R, m,
                        velocities_m_s=[[0, 0, 0], [0.01, 0, 0]])
    scene.set_bond_parameters(m, m, BondParameters(1e12, 4e11, 1e15, 1e15))
    assert scene.form_bonds(contact_radius_ratio=contact_radius_ratio) == 1
    scene.prescribe([0], [0, 0, 0])
    mass = 1000 * 4 / 3 * math.pi * R**3
    stiffness = 1e12 * AREA
    period = 2 * math.pi * math.sqrt(mass / stiffness)
    steps = 100
    scene.prepare(time_step_s=period / steps)
    peaks = []
    for _ in range(periods):
        energies = []
        for _ in range(steps):
            scene.run(1)
            energies.append(0.5 * mass * float(np.sum(scene.velocities_m_s[1] ** 2)))
        peaks.append(max(energies))
    overlap = max(2 * R - start_x, 0.0)
    estar, rstar = 1e8 / (2 * (1 - 0.3**2)), R / 2
    beta = math.log(0.5) / math.sqrt(math.log(0.5) ** 2 + math.pi**2)
    dashpot = 2 * math.sqrt(5 / 6) * abs(beta) * math.sqrt(
        2 * estar * math.sqrt(rstar * overlap) * mass / 2)  # c_n = 2√(5/6)|β|√(S_n m*)
    return peaks[-1] / peaks[0], math.exp(-dashpot / mass * (periods - 1) * period)


def test_a_touching_bonded_pair_loses_energy_through_the_contact_dashpot():
    """Hertz–Mindlin acts beside the bond while the spheres overlap, dashpot included, as
    in EDEM's bonding models (the bond forces are "in addition to the base contact
    model"): the axial vibration decays as exp(−c_n t/m)."""
    measured, expected = axial_energy_decay(1.98 * R, 1.0)
    assert expected < 0.5  # a decay worth measuring
    assert measured == pytest.approx(expected, rel=0.03)


def test_a_bonded_pair_with_a_gap_keeps_its_vibration_energy():
    measured, expected = axial_energy_decay(2.02 * R, 1.02)
    assert expected == 1.0
    assert measured == pytest.approx(1.0, abs=0.01)
