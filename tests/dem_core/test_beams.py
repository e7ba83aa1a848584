"""A straight bonded chain as a cantilever and in three-point bending deflects as the
equivalent discrete beam predicts: rigid spheres joined at their contact points by a
rotational spring k_b = S_n I and a shear spring k_s = S_t A. With joints at x_k = (k + ½)L
and a tip load P, the joint k carries the moment P (x_tip − x_k), so

    w_tip = Σ_k [ P (x_tip − x_k)² / k_b + P / k_s ].
"""

import math

import numpy as np
import pytest

from dem_core import BondParameters, Material, Scene

R = 0.001
L = 2 * R
SN, ST = 1.0e10, 4.0e9
KB = SN * math.pi * R**4 / 4
KS = ST * math.pi * R**2


def discrete_beam_deflection(load_n, spans):
    """Tip deflection of a chain of ``spans`` bonds clamped at one end (derived above)."""
    return sum(load_n * ((spans - k - 0.5) * L) ** 2 / KB + load_n / KS for k in range(spans))


def chain(count):
    scene = Scene(local_damping=0.7)
    m = scene.add_material(Material("m", 1e8, 0.3, 1000))
    scene.add_particles([[k * L, 0, 0] for k in range(count)], R, m)
    scene.set_bond_parameters(m, m, BondParameters(SN, ST, 1e15, 1e15))
    assert scene.form_bonds(contact_radius_ratio=1.001) == count - 1
    return scene


def settle(scene, steps=400_000, chunk=20_000):
    """Run (locally damped) until the kinetic energy has died away."""
    scene.prepare()
    for _ in range(steps // chunk):
        scene.run(chunk)
        if scene.kinetic_energy_j(free_only=True) < 1e-22:
            break


def test_cantilever_tip_deflection():
    spans = 10
    scene = chain(spans + 1)
    scene.prescribe([0], [0, 0, 0])
    expected_per_newton = discrete_beam_deflection(1.0, spans)
    load = 1e-3 * L / expected_per_newton  # a tip deflection of 0.1 % of a diameter
    scene.apply_force([spans], [0, 0, load])
    settle(scene)
    assert scene.positions_m[spans, 2] == pytest.approx(load * expected_per_newton, rel=0.01)
    assert np.abs(scene.positions_m[1:, 2]).argmax() == spans - 1


def test_three_point_bending_mid_span_deflection():
    """Supports at the ends, load P at mid-span: by symmetry the middle does not rotate,
    so each half is a cantilever carrying P/2 (the support reaction) at its end. The test
    grips the middle sphere and loads both ends, which is that beam seen from the load."""
    half = 6
    scene = chain(2 * half + 1)
    scene.prescribe([half], [0, 0, 0])
    load = 1e-3 * L / discrete_beam_deflection(0.5, half)
    scene.apply_force([0, 2 * half], [0, 0, load / 2])
    settle(scene)
    expected = discrete_beam_deflection(load / 2, half)
    assert scene.positions_m[0, 2] == pytest.approx(expected, rel=0.01)
    assert scene.positions_m[2 * half, 2] == pytest.approx(expected, rel=0.01)
