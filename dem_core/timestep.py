"""The critical time step: Rayleigh (EDEM's formula) and the bond-spring limits.

Rayleigh:  T_R = π R √(ρ/G) / (0.1631 ν + 0.8766),  G = E / 2(1 + ν), smallest particle.

Bonds (velocity Verlet is stable while ω δt ≤ 2); per bond, with I_i = 2/5 m_i R_i²:

    axial    ω² = S_n A (1/m₁ + 1/m₂)
    shear    ω² = S_t A (1/m₁ + 1/m₂ + a₁²/I₁ + a₂²/I₂)   (a_i: lever arm to the contact point)
    bending  ω² = S_n I (1/I₁ + 1/I₂)
    twist    ω² = S_t J (1/I₁ + 1/I₂)

With the optional bond dashpots (damping ratio ζ), the explicit scheme is stable while
ω δt ≤ 2(√(1 + ζ²) − ζ) (a damped oscillator integrated with velocity Verlet), so each
mode's limit shrinks by that factor, using the larger of the bond's two damping ratios.

A particle with Z bonds couples their modes; Gershgorin bounds the largest frequency of the
network by √Z_max times the largest pair frequency, so the stability limit used here is
δt_crit = 2 / (ω_max √Z_max), a conservative bound. The automatic step is
min(f_R T_R, f_b δt_crit) with f_R = 0.2 and f_b = 0.5 (see the reference note on the
critical time step); an explicit step above min(T_R, δt_crit) is refused.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

RAYLEIGH_FRACTION = 0.2
BOND_FRACTION = 0.5


def rayleigh_time_step_s(radius_m: float, density_kg_m3: float, youngs_modulus_pa: float,
                         poisson_ratio: float) -> float:
    """EDEM's Rayleigh time step T_R of a sphere."""
    shear_modulus = youngs_modulus_pa / (2.0 * (1.0 + poisson_ratio))
    return (math.pi * radius_m * math.sqrt(density_kg_m3 / shear_modulus)
            / (0.1631 * poisson_ratio + 0.8766))


@dataclass(frozen=True)
class BondLimit:
    """The bond-network stability limit and which mode sets it."""

    limit_s: float
    mode: str
    max_bonds_per_particle: int


MODES = ("axial", "shear", "bending", "twist")


def damping_factor(damping_ratio) -> np.ndarray:
    """√(1 + ζ²) − ζ: how much a dashpot of damping ratio ζ shrinks the stable step."""
    zeta = np.asarray(damping_ratio, float)
    return np.sqrt(1.0 + zeta**2) - zeta


def bond_limit(bond_i, bond_j, rb, normal_stiffness, shear_stiffness, mass, inertia,
               lever_i, lever_j, n_particles: int, damping_ratio=0.0) -> BondLimit | None:
    """δt_crit = 2 (√(1+ζ²) − ζ) / (ω_max √Z_max) over the given bonds (per-bond arrays of
    stiffness per area and of the larger damping ratio)."""
    if len(bond_i) == 0:
        return None
    area = np.pi * rb**2
    second = 0.25 * area * rb**2
    mi, mj = mass[bond_i], mass[bond_j]
    ii, ij = inertia[bond_i], inertia[bond_j]
    omega2 = np.stack([
        normal_stiffness * area * (1 / mi + 1 / mj),
        shear_stiffness * area * (1 / mi + 1 / mj + lever_i**2 / ii + lever_j**2 / ij),
        normal_stiffness * second * (1 / ii + 1 / ij),
        shear_stiffness * 2 * second * (1 / ii + 1 / ij),
    ])
    effective = omega2 / np.broadcast_to(damping_factor(damping_ratio), rb.shape) ** 2
    mode, bond = np.unravel_index(np.argmax(effective), effective.shape)
    degree = np.bincount(np.concatenate([bond_i, bond_j]), minlength=n_particles).max()
    limit = 2.0 / (math.sqrt(effective[mode, bond]) * math.sqrt(degree))
    return BondLimit(float(limit), f"{MODES[mode]} mode of the bonds", int(degree))
