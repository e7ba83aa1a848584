"""Chung & Ooi (2011) impact benchmarks 1–4 against their closed forms
(../shared/reference/physics/impact_benchmarks.md), each also with the particles' roles
swapped."""

import math

import numpy as np
import pytest

from dem_core import ContactLaw, Material, Scene

HERTZ_TIME = 2.9432752  # t_c = C δ_max / v


def hertz(mstar, estar, rstar, v):
    """Closed-form maximum overlap, force and contact duration of an elastic impact."""
    delta = (15 * mstar * v**2 / (16 * estar * math.sqrt(rstar))) ** 0.4
    force = 4 / 3 * estar * math.sqrt(rstar) * delta**1.5
    return delta, force, HERTZ_TIME * delta / v


def record_pair_impact(scene, a, b, radius_sum, steps):
    peak_force = peak_overlap = 0.0
    touching_steps = 0
    for _ in range(steps):
        scene.run(1)
        overlap = radius_sum - np.linalg.norm(scene.positions_m[a] - scene.positions_m[b])
        if overlap > 0:
            touching_steps += 1
            peak_overlap = max(peak_overlap, overlap)
            peak_force = max(peak_force, np.linalg.norm(scene.forces_n[a]))
    return peak_force, peak_overlap, touching_steps * scene.time_step_s


@pytest.mark.parametrize("swap", [False, True])
@pytest.mark.parametrize("name, youngs, poisson, density, expected_force", [
    ("glass", 4.8e10, 0.20, 2800, 10697), ("limestone", 2.0e10, 0.25, 2500, 7108)])
def test_1_elastic_normal_impact_of_two_spheres(name, youngs, poisson, density,
                                               expected_force, swap):
    radius, speed = 0.010, 10.0
    scene = Scene()
    material = scene.add_material(Material(name, youngs, poisson, density))
    scene.set_contact_law(material, material, ContactLaw(restitution=1.0, friction=0.35))
    positions = [[0, 0, -radius - 1e-6], [0, 0, radius + 1e-6]]
    velocities = [[0, 0, speed], [0, 0, -speed]]
    if swap:
        positions, velocities = positions[::-1], velocities[::-1]
    scene.add_particles(positions, radius, material, velocities_m_s=velocities)
    scene.prepare(time_step_s=2e-7)
    mass = density * 4 / 3 * math.pi * radius**3
    estar = youngs / (2 * (1 - poisson**2))
    delta, force, duration = hertz(mass / 2, estar, radius / 2, 2 * speed)
    assert force == pytest.approx(expected_force, rel=1e-3)  # the closed form itself
    peak_force, peak_overlap, contact_s = record_pair_impact(scene, 0, 1, 2 * radius, 300)
    assert peak_force == pytest.approx(force, rel=0.01)
    assert peak_overlap == pytest.approx(delta, rel=0.01)
    assert contact_s == pytest.approx(duration, rel=0.01)
    rebound = [-velocities[0][2], -velocities[1][2]]  # e = 1: each reverses
    assert scene.velocities_m_s[:, 2] == pytest.approx(rebound, rel=1e-3)


def sphere_on_plane(youngs, poisson, density, radius, velocity, law, dt):
    scene = Scene()
    material = scene.add_material(Material("ball", youngs, poisson, density))
    scene.add_particles([[0, 0, radius + 1e-7]], radius, material, velocities_m_s=[velocity])
    scene.add_plane([0, 0, 0], [0, 0, 1], law=law)
    scene.prepare(time_step_s=dt)
    return scene


def bounce(scene, radius, steps):
    """Run until the sphere has left the plane; returns peak force, overlap and duration."""
    peak_force = peak_overlap = 0.0
    touching = 0
    for _ in range(steps):
        scene.run(1)
        overlap = radius - scene.positions_m[0, 2]
        if overlap > 0:
            touching += 1
            peak_overlap = max(peak_overlap, overlap)
            peak_force = max(peak_force, -scene.wall_force_n(0)[2])
        elif touching:
            break
    return peak_force, peak_overlap, touching * scene.time_step_s


@pytest.mark.parametrize("youngs, poisson, density, expected_force", [
    (7.0e10, 0.30, 2699, 11370), (4.0e10, 0.35, 1800, 7233)])
def test_2_elastic_normal_impact_on_a_rigid_plane(youngs, poisson, density, expected_force):
    radius, speed = 0.10, 0.2
    scene = sphere_on_plane(youngs, poisson, density, radius, [0, 0, -speed],
                            ContactLaw(1.0, 0.0), 4e-6)
    mass = density * 4 / 3 * math.pi * radius**3
    delta, force, duration = hertz(mass, youngs / (1 - poisson**2), radius, speed)
    assert force == pytest.approx(expected_force, rel=1e-3)
    peak_force, peak_overlap, contact_s = bounce(scene, radius, 1000)
    assert peak_force == pytest.approx(force, rel=0.01)
    assert peak_overlap == pytest.approx(delta, rel=0.01)
    assert contact_s == pytest.approx(duration, rel=0.01)
    assert scene.velocities_m_s[0, 2] == pytest.approx(speed, rel=1e-3)


@pytest.mark.parametrize("restitution", [0.2, 0.4, 0.6, 0.8, 1.0])
@pytest.mark.parametrize("youngs, poisson, density", [(3.8e11, 0.23, 4000),
                                                      (1.0e11, 0.25, 7000)])
def test_3_restitution_equals_its_input(restitution, youngs, poisson, density):
    radius, speed = 0.0025, 3.9
    scene = sphere_on_plane(youngs, poisson, density, radius, [0, 0, -speed],
                            ContactLaw(restitution, 0.0), 2e-8)
    bounce(scene, radius, 5000)
    assert scene.velocities_m_s[0, 2] / speed == pytest.approx(restitution, rel=0.01)


@pytest.mark.parametrize("angle_deg", [40, 50, 60, 70, 80, 85])
@pytest.mark.parametrize("youngs, poisson, density", [(3.8e11, 0.23, 4000),
                                                      (7.0e10, 0.33, 2700)])
def test_4_oblique_impact_in_gross_sliding(angle_deg, youngs, poisson, density):
    radius, speed, mu, e = 0.0025, 3.9, 0.092, 0.98
    theta = math.radians(angle_deg)
    vn, vt = speed * math.cos(theta), speed * math.sin(theta)
    scene = sphere_on_plane(youngs, poisson, density, radius, [vt, 0, -vn],
                            ContactLaw(e, mu), 2e-8)
    bounce(scene, radius, 5000)
    v_out = scene.velocities_m_s[0]
    spin = scene.angular_velocities_rad_s[0, 1]
    assert v_out[2] / vn == pytest.approx(e, rel=0.01)
    assert v_out[0] / vt == pytest.approx(1 - mu * (1 + e) / math.tan(theta), rel=0.01)
    assert radius * abs(spin) == pytest.approx(2.5 * mu * (1 + e) * vn, rel=0.01)
    assert spin > 0  # the spin picked up reduces the slip of the contact point
    contact_point = v_out[0] - radius * spin
    rebound = math.degrees(math.atan(contact_point / v_out[2]))
    expected = math.degrees(math.atan((vt - 3.5 * mu * (1 + e) * vn) / (e * vn)))
    assert rebound == pytest.approx(expected, rel=0.01)
