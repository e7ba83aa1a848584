"""Rotational inertia scaling (:func:`dem_core.network.least_inertia_scale`): it lifts the
stable step where a wide bond's rotation sets it, and leaves the slow, translational modes
of a quasi-static test where they are.

The slow mode checked is the first bending mode of a bonded chain clamped at one end,
against the Euler–Bernoulli cantilever: ω₁ = (β₁ℓ)² √(EI / μℓ⁴) with β₁ℓ = 1.87510, for
spheres of mass m a distance L apart joined by bonds of bending stiffness k_b = S_n I,
EI = k_b L and μ = m / L (the tip sphere has half the density, so that the lumped masses
are the beam's own and the chain's discretisation error is of order 1/N²).
"""

import dataclasses
import math

import numpy as np
import pytest

from dem_core import BondParameters, InvalidSpecError, Material, Scene
from dem_core.network import translational_frequency_rad_s
from dem_core.simulate import build_scene, spec_for

R = 0.001
L = 2 * R
SPANS = 30
SN, ST = 1.0e10, 4.0e9
DENSITY = 1000.0
BETA_L = 1.8751040687
SIGMA = 0.7340955137  # (cosh βℓ + cos βℓ) / (sinh βℓ + sin βℓ) of the first mode


def mode_shape(xi):
    """The first cantilever mode φ(ξ) (ξ = x/ℓ) and its slope dφ/dx · ℓ."""
    b = BETA_L * xi
    phi = np.cosh(b) - np.cos(b) - SIGMA * (np.sinh(b) - np.sin(b))
    slope = BETA_L * (np.sinh(b) + np.sin(b) - SIGMA * (np.cosh(b) - np.cos(b)))
    return phi, slope


def closed_form_period_s():
    mass = DENSITY * 4.0 / 3.0 * math.pi * R**3
    ei = SN * math.pi * R**4 / 4 * L
    length = SPANS * L
    omega = BETA_L**2 * math.sqrt(ei / (mass / L) / length**4)
    return 2 * math.pi / omega


def cantilever(inertia_scale, tip_speed_m_s=1e-3):
    """The clamped chain, moving in its first mode shape (positions straight, velocities
    and spins of the mode), stress-free, undamped."""
    scene = Scene(inertia_scale=inertia_scale)
    full = scene.add_material(Material("full", 1e8, 0.3, DENSITY))
    half = scene.add_material(Material("half", 1e8, 0.3, DENSITY / 2))
    x = np.arange(SPANS + 1) * L
    phi, slope = mode_shape(x / (SPANS * L))
    scale = tip_speed_m_s / phi[-1]
    velocities = np.column_stack([0 * x, 0 * x, scale * phi])
    spins = np.column_stack([0 * x, -scale * slope / (SPANS * L), 0 * x])
    positions = np.column_stack([x, 0 * x, 0 * x])
    scene.add_particles(positions[:-1], R, full, velocities[:-1], spins[:-1])
    scene.add_particles(positions[-1:], R, half, velocities[-1:], spins[-1:])
    bonds = BondParameters(SN, ST, 1e15, 1e15)
    for a, b in ((full, full), (full, half)):
        scene.set_bond_parameters(a, b, bonds)
    assert scene.form_bonds(contact_radius_ratio=1.001) == SPANS
    scene.prescribe([0], [0, 0, 0])
    return scene


def first_period_s(scene, periods=2):
    """The tip's period, from its downward zero crossings (linear between samples)."""
    dt = scene.prepare()
    period = closed_form_period_s()
    chunk = max(1, int(period / dt / 400))
    times, tips = [0.0], [0.0]
    while times[-1] < (periods + 0.6) * period:
        scene.run(chunk)
        times.append(scene.time_s)
        tips.append(scene.positions_m[-1, 2])
    t, z = np.array(times), np.array(tips)
    down = np.flatnonzero((z[:-1] > 0) & (z[1:] <= 0))
    crossings = t[down] + (t[down + 1] - t[down]) * z[down] / (z[down] - z[down + 1])
    return float(np.mean(np.diff(crossings)))


@pytest.fixture(scope="module")
def plain():
    """The unscaled chain's first period."""
    return first_period_s(cantilever(1.0))


def test_the_chain_s_first_bending_period_is_the_beam_s(plain):
    assert plain == pytest.approx(closed_form_period_s(), rel=0.005)


@pytest.mark.parametrize("scale", [8.0, None])
def test_scaling_the_rotational_inertia_moves_the_first_period_by_under_one_percent(plain,
                                                                                    scale):
    scene = cantilever(scale)
    scaled = first_period_s(scene)
    assert (scene.inertia_scale == scale) if scale else (scene.inertia_scale > 1.0)
    assert scaled == pytest.approx(plain, rel=0.01)
    assert scaled == pytest.approx(closed_form_period_s(), rel=0.01)


def test_on_the_stem_at_a_wide_bond_radius_the_automatic_scale_doubles_the_stable_step():
    """The seed's stem at the coarse resolution with λ = 2.26 (the paper campaign's): the
    bonds' bending and twisting stiffness grow with λ⁴, the spheres' rotational inertia
    does not, so rotations set the plain step; with the automatic factor the translations
    set it, at the bound no scaling can pass (issue 33 measured × 8 and 2.18 times the
    step on the fast specimen)."""
    spec = spec_for("three-point-bending", "coarse", seed=1)
    spec = dataclasses.replace(spec, bond_radius_ratio=2.26,
                               rig=dataclasses.replace(spec.rig, loading_speed_m_s=0.5))
    plain, _, _ = build_scene(spec)
    automatic, _, _ = build_scene(dataclasses.replace(spec, inertia_scale=None))
    plain_step, automatic_step = plain.prepare(), automatic.prepare()
    assert automatic.inertia_scale >= 4.0
    assert automatic_step > 1.8 * plain_step
    translational = translational_frequency_rad_s(automatic.bond_stiffness_matrix(),
                                                  automatic.mass_kg)
    assert automatic.highest_bond_frequency_rad_s() <= 1.02 * translational
    assert automatic.inertia_kg_m2 == pytest.approx(
        automatic.inertia_scale * plain.inertia_kg_m2)


def test_a_scale_below_one_is_refused_by_name():
    with pytest.raises(InvalidSpecError, match="inertia_scale"):
        Scene(inertia_scale=0.5)
