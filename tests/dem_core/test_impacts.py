"""Chung & Ooi (2011) impact benchmarks: tests 1–4 against their closed forms
(../shared/reference/physics/impact_benchmarks.md), each also with the particles' roles
swapped; tests 5–8 against rigid-body theory and the paper's digitised curves."""

import json
import math
from pathlib import Path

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


# Tests 5–8: the paper's curves as digitised (tests/dem_core/data, with their sources).
CHUNG = json.loads((Path(__file__).parent / "data" / "chung_ooi_2011_tests_5_8.json").read_text())
STEPS_PER_CONTACT = 1000
# Absolute tolerance on β (which spans −1…1) in the micro-slip regime, where the result
# depends on the tangential law and no closed form exists.
MICRO_SLIP_BETA = 0.05


def impact_on_plane(material, radius, normal_speed, tangential_speed, spin, law):
    """Rebound of a sphere thrown onto the plane z = 0 (spin about y; the contact point
    moves at v_x − R ω_y); returns its velocity and spin after it has left the plane."""
    youngs, poisson, density = material
    mass = density * 4 / 3 * math.pi * radius**3
    delta, _, contact_s = hertz(mass, youngs / (1 - poisson**2), radius, normal_speed)
    dt = contact_s / STEPS_PER_CONTACT
    scene = Scene()
    ball = scene.add_material(Material("ball", youngs, poisson, density))
    scene.add_particles([[0, 0, radius + 0.01 * delta]], radius, ball,
                        velocities_m_s=[[tangential_speed, 0, -normal_speed]],
                        angular_velocities_rad_s=[[0, spin, 0]])
    scene.add_plane([0, 0, 0], [0, 0, 1], law=law)
    scene.prepare(time_step_s=dt)
    scene.run(int(1.2 * STEPS_PER_CONTACT))
    assert scene.positions_m[0, 2] > radius  # left the plane
    return scene.velocities_m_s[0].copy(), scene.angular_velocities_rad_s[0, 1]


def rebound_of_test_5(material, x):
    """Test 5's outputs at x = V_t/(μ V_n): recoil (V_t′ − Rω′)/(μ V_n′), spin −Rω′/(μ V_n)."""
    radius, vn, mu = 1e-5, 5.0, 0.3
    v, spin = impact_on_plane(CHUNG["test_5"]["materials"][material], radius, vn, x * mu * vn,
                              0.0, ContactLaw(1.0, mu))
    return (v[0] - radius * spin) / (mu * v[2]), -radius * spin / (mu * vn)


@pytest.mark.parametrize("x", [9.98792, 12.96073])
def test_5_gross_sliding_of_steel_follows_rigid_body_theory(x):
    recoil, _ = rebound_of_test_5("steel", x)
    assert recoil == pytest.approx(x - 7.0, rel=0.01)  # V_ct′ = V_t − (7/2) μ (1 + e) V_n
    reference = dict(map(tuple, CHUNG["test_5"]["recoil_curves"]["steel"]))[x]
    assert recoil == pytest.approx(reference, rel=0.01)


@pytest.mark.parametrize("material", ["steel", "polyethylene"])
def test_5_spin_after_gross_sliding_matches_the_paper(material):
    """The plateau Rω′ = (5/2) μ (1 + e) V_n of rigid-body theory, less the lever arm's
    δ/2: Chung & Ooi's polyethylene curve lies 0.7–1.2 % below 5, its steel curve on it."""
    for x, reference in CHUNG["test_5"]["spin_curves"][material]:
        if x >= 9:
            assert rebound_of_test_5(material, x)[1] == pytest.approx(reference, rel=0.005)
    if material == "steel":
        assert rebound_of_test_5("steel", 20.0)[1] == pytest.approx(-5.0, rel=0.005)
    else:  # the soft sphere's lever arm R − δ/2 shows, as in the paper
        assert rebound_of_test_5("polyethylene", 20.0)[1] > -5.0 * 0.995


def beta_of_test_6(material, x):
    radius, vn, mu, e = 0.1, 0.2, 0.4, 0.5
    contact_speed = 3.5 * mu * (1 + e) * vn / x
    v, spin = impact_on_plane(CHUNG["test_6"]["materials"][material], radius, vn, 0.0,
                              -contact_speed / radius, ContactLaw(e, mu))
    return -(v[0] - radius * spin) / contact_speed


@pytest.mark.parametrize("material", ["aluminium_alloy", "nylon"])
def test_6_gross_sliding_with_damping_follows_rigid_body_theory(material):
    """β = x − 1 while the contact slides throughout (x < 1): the friction impulse is μ
    times the normal impulse, also for e = 0.5 (the Coulomb limit takes the elastic
    normal force, so no friction acts in the damped, attractive end of the contact)."""
    for x in (0.2, 0.5, 0.8):
        assert beta_of_test_6(material, x) == pytest.approx(x - 1.0, rel=0.01)


@pytest.mark.parametrize("material, largest_x", [("aluminium_alloy", 25.0), ("nylon", 5.0)])
def test_6_micro_slip_matches_the_paper(material, largest_x):
    """The paper's curve within ±0.05 in β. Past x = 5 its nylon curve flattens at −0.12
    while ours goes on falling like its aluminium curve (docs/engine.md)."""
    for x, reference in CHUNG["test_6"]["beta_curves"][material]:
        if 0.9 < x <= largest_x:
            assert beta_of_test_6(material, x) == pytest.approx(reference, abs=MICRO_SLIP_BETA)


def sphere_pair(first, second, velocities, spins, law):
    """Two spheres (material, radius) on the x axis, touching at the origin."""
    scene = Scene()
    for side, (material, radius), velocity, spin in zip((-1, 1), (first, second), velocities,
                                                        spins, strict=True):
        index = scene.add_material(Material(f"sphere{side}", *material))
        scene.add_particles([[side * radius * 1.00001, 0, 0]], radius, index,
                            velocities_m_s=[velocity], angular_velocities_rad_s=[spin])
    scene.set_contact_law(0, 1, law)
    return scene


def run_pair_impact(scene, contact_s):
    scene.prepare(time_step_s=contact_s / STEPS_PER_CONTACT)
    scene.run(int(1.2 * STEPS_PER_CONTACT))
    gap = np.linalg.norm(scene.positions_m[1] - scene.positions_m[0])
    assert gap > scene.radius_m.sum()  # apart again


@pytest.mark.parametrize("swap", [False, True])
@pytest.mark.parametrize("material", ["aluminium_alloy", "copper"])
def test_7_opposite_spins_do_not_slip(material, swap):
    """Contact points that move together build no tangential force: V_t′ = 0, ω′ = ω₀."""
    youngs, poisson, density = CHUNG["test_7"]["materials"][material]
    radius, speed, sign = 0.1, 0.2, (-1 if swap else 1)
    mass = density * 4 / 3 * math.pi * radius**3
    contact_s = hertz(mass / 2, youngs / (2 * (1 - poisson**2)), radius / 2, 2 * speed)[2]
    for spin in CHUNG["test_7"]["spins_rad_s"]:
        scene = sphere_pair(((youngs, poisson, density), radius), ((youngs, poisson, density),
                            radius), [[speed, 0, 0], [-speed, 0, 0]],
                            [[0, sign * spin, 0], [0, -sign * spin, 0]], ContactLaw(0.5, 0.4))
        run_pair_impact(scene, contact_s)
        assert np.abs(scene.velocities_m_s[:, 2]).max() < 1e-9 * speed
        assert scene.angular_velocities_rad_s[:, 1] == pytest.approx([sign * spin,
                                                                      -sign * spin], rel=1e-9)
        assert scene.velocities_m_s[:, 0] == pytest.approx([-0.5 * speed, 0.5 * speed],
                                                           rel=0.01)


def test_8_spinning_sphere_on_a_heavy_stiff_sphere_matches_the_paper():
    """Case A as Kratos sets it up: the large sphere is 1000 times denser and stiffer."""
    aluminium = CHUNG["test_6"]["materials"]["aluminium_alloy"]
    youngs, poisson, density = aluminium
    heavy = (1000 * youngs, poisson, 1000 * density)
    radius, big, vn, mu, e = 0.1, 0.5, 0.2, 0.4, 0.5
    mass = density * 4 / 3 * math.pi * radius**3
    estar = 1 / ((1 - poisson**2) / youngs + (1 - poisson**2) / heavy[0])
    contact_s = hertz(mass, estar, radius * big / (radius + big), vn)[2]
    for x, reference in CHUNG["test_8"]["beta_curve_case_a"]:
        contact_speed = 3.5 * mu * (1 + e) * vn / x
        # The small sphere's contact point (at +R x̂) moves at R ω_y along −z.
        scene = sphere_pair((aluminium, radius), (heavy, big), [[vn, 0, 0], [0, 0, 0]],
                            [[0, contact_speed / radius, 0], [0, 0, 0]], ContactLaw(e, mu))
        run_pair_impact(scene, contact_s)
        v = scene.velocities_m_s[0]
        beta = (v[2] - radius * scene.angular_velocities_rad_s[0, 1]) / contact_speed
        if x < 0.9:
            assert beta == pytest.approx(x - 1.0, rel=0.01)
        assert beta == pytest.approx(reference, abs=MICRO_SLIP_BETA)
