"""The bond network as a linear elastic structure: its stiffness matrix and what it tells.

Each intact bond (seed paper Eqs. 1–3, small displacements) couples the six degrees of
freedom (u, θ) of its two particles through the relative displacement of its contact point
and the relative rotation,

    Δ  = u₂ + a₂ [n]× θ₂ − u₁ + a₁ [n]× θ₁,     Δθ = θ₂ − θ₁

(a₁, a₂ the lever arms from the centres to the contact point, [n]× the cross-product
matrix),

with energy ½ k_n (n·Δ)² + ½ k_t |PΔ|² + ½ k_tw (n·Δθ)² + ½ k_b |PΔθ|² (P = I − nnᵀ,
k_n = S_n A, k_t = S_t A, k_tw = S_t J, k_b = S_n I). Summed over the bonds this is the
sparse stiffness K of the network (6 degrees of freedom per particle).

* :func:`highest_frequency_rad_s`: the largest ω of M⁻¹K (ARPACK's Lanczos on
  M^-½ K M^-½), whose stable explicit step is 2/ω; the per-bond bound times √Z_max that
  :mod:`dem_core.timestep` uses is far more cautious (see the reference note on
  quasi-static tests, section 2).
* :func:`translational_frequency_rad_s` and :func:`least_inertia_scale`: rotational
  inertia scaling. A bond's bending and twisting stiffness grow with λ⁴R⁴ (k_b = S_n I,
  k_tw = S_t J, I = πR_B⁴/4) while a sphere's rotational inertia grows with R² (0.4 m R²),
  so at a wide bond radius the highest mode is a rotation and sets the stable step, while
  the slow modes that a quasi-static test excites are translational. Multiplying every
  particle's rotational inertia by s lowers ω_max(s) towards ω_t, the highest frequency
  with every rotation held (K's translational block K_uu with the masses), which no
  scaling can go below; statics do not depend on inertia at all. This is the density
  scaling of PFC applied to rotations only (O'Sullivan & Bray 2004 on the critical step of
  rotating particles).
"""

from __future__ import annotations

import math

import numpy as np
from scipy import sparse
from scipy.sparse.linalg import ArpackError, ArpackNoConvergence, eigsh

DOF = 6


def _skew(n: np.ndarray) -> np.ndarray:
    """[n]× for each row of n (k × 3 → k × 3 × 3)."""
    out = np.zeros((len(n), 3, 3))
    out[:, 0, 1], out[:, 0, 2] = -n[:, 2], n[:, 1]
    out[:, 1, 0], out[:, 1, 2] = n[:, 2], -n[:, 0]
    out[:, 2, 0], out[:, 2, 1] = -n[:, 1], n[:, 0]
    return out


def stiffness_matrix(n_particles: int, bond_i, bond_j, normal, lever_i, lever_j,
                     normal_stiffness_n_m, shear_stiffness_n_m, bending_stiffness_n_m,
                     twisting_stiffness_n_m) -> sparse.csr_matrix:
    """K (6N × 6N, ordering u_x, u_y, u_z, θ_x, θ_y, θ_z per particle) of the given bonds,
    each with its unit axis ``normal`` (from i to j), lever arms to the contact point and
    its four stiffnesses (N/m for forces, N·m/rad for moments)."""
    k = len(bond_i)
    nn = normal[:, :, None] * normal[:, None, :]
    plane = np.eye(3)[None] - nn
    force_block = normal_stiffness_n_m[:, None, None] * nn + shear_stiffness_n_m[:, None,
                                                                                 None] * plane
    moment_block = (twisting_stiffness_n_m[:, None, None] * nn
                    + bending_stiffness_n_m[:, None, None] * plane)
    skew = _skew(normal)
    eye = np.broadcast_to(np.eye(3), (k, 3, 3))
    zero = np.zeros((k, 3, 3))
    # B maps (u_i, θ_i, u_j, θ_j) to (Δ, Δθ): 6 × 12 per bond.
    b_delta = np.concatenate([-eye, lever_i[:, None, None] * skew, eye,
                              lever_j[:, None, None] * skew], axis=2)
    b_theta = np.concatenate([zero, -eye, zero, eye], axis=2)
    local = (np.einsum("kai,kab,kbj->kij", b_delta, force_block, b_delta)
             + np.einsum("kai,kab,kbj->kij", b_theta, moment_block, b_theta))
    dofs = np.concatenate([DOF * bond_i[:, None] + np.arange(DOF),
                           DOF * bond_j[:, None] + np.arange(DOF)], axis=1)
    rows = np.repeat(dofs, 2 * DOF, axis=1)
    cols = np.tile(dofs, (1, 2 * DOF))
    size = DOF * n_particles
    return sparse.csr_matrix((local.ravel(), (rows.ravel(), cols.ravel())),
                             shape=(size, size))


def mass_diagonal(mass_kg, inertia_kg_m2) -> np.ndarray:
    """The lumped mass matrix's diagonal in K's ordering."""
    return np.column_stack([np.repeat(mass_kg[:, None], 3, axis=1),
                            np.repeat(inertia_kg_m2[:, None], 3, axis=1)]).ravel()


def highest_frequency_rad_s(stiffness: sparse.csr_matrix, mass: np.ndarray,
                            tolerance: float = 1e-3) -> float:
    """The largest natural frequency ω_max = √λ_max(M^-½ K M^-½) of the network.

    ARPACK converges on the largest eigenvalue in a few dozen products with K, from a
    seeded random start (a uniform one can lie in the null space of rigid motions); should
    it fail, the Gershgorin bound (largest absolute row sum) is returned, which is never
    below the true value.
    """
    scale = sparse.diags(1.0 / np.sqrt(mass))
    scaled = (scale @ stiffness @ scale).tocsr()
    if scaled.nnz == 0:
        return 0.0
    start = np.random.default_rng(0).standard_normal(scaled.shape[0])
    try:
        value = eigsh(scaled, k=1, which="LA", tol=tolerance, return_eigenvectors=False,
                      v0=start, maxiter=2000)[0]
        value *= 1.0 + tolerance
    except (ArpackNoConvergence, ArpackError):
        value = float(abs(scaled).sum(axis=1).max())
    return math.sqrt(max(float(value), 0.0))


def translational_frequency_rad_s(stiffness: sparse.csr_matrix, mass_kg: np.ndarray) -> float:
    """ω_t: the highest frequency of the network with every rotation held, the limit of
    ω_max as the rotational inertia grows without bound (the block K_uu with the masses)."""
    dofs = (DOF * np.arange(len(mass_kg))[:, None] + np.arange(3)).ravel()
    return highest_frequency_rad_s(stiffness[dofs][:, dofs].tocsr(), np.repeat(mass_kg, 3))


def least_inertia_scale(stiffness: sparse.csr_matrix, mass_kg: np.ndarray,
                        inertia_kg_m2: np.ndarray, tolerance: float = 0.02,
                        largest: float = 64.0) -> tuple[float, float]:
    """The least power of two s ≤ ``largest`` at which rotations no longer limit the stable
    step: ω_max with every rotational inertia × s within ``tolerance`` of ω_t. Returns
    (s, ω_max at s); ω_max falls monotonically with s (a heavier mass matrix lowers
    every Rayleigh quotient)."""
    translational = translational_frequency_rad_s(stiffness, mass_kg)
    scale = 1.0
    while True:
        highest = highest_frequency_rad_s(stiffness, mass_diagonal(mass_kg,
                                                                   scale * inertia_kg_m2))
        if highest <= (1.0 + tolerance) * translational or scale >= largest:
            return scale, highest
        scale *= 2.0
