"""Overlap relaxation of a random sphere packing inside a two-layer cylinder.

Each sweep moves both spheres of every overlapping pair apart by half their overlap, one
pair after the other (Gauss–Seidel: a move is seen by the next pair), then projects every
sphere back into its layer: core
centres within r ≤ R_core − ½R_i, skin centres within R_core + ½R_i ≤ r ≤ R − R_i, and
R_i ≤ x ≤ L − R_i along the axis (x).
"""

import math

from numba import njit, prange


@njit(cache=True, nogil=True)
def push_apart(pos, radius, first, second):
    """One Gauss–Seidel sweep; returns the largest overlap relative to R_i + R_j."""
    worst = 0.0
    for k in range(first.size):
        i = first[k]
        j = second[k]
        dx = pos[j, 0] - pos[i, 0]
        dy = pos[j, 1] - pos[i, 1]
        dz = pos[j, 2] - pos[i, 2]
        dist = math.sqrt(dx * dx + dy * dy + dz * dz)
        reach = radius[i] + radius[j]
        overlap = reach - dist
        if overlap <= 0.0:
            continue
        worst = max(worst, overlap / reach)
        if dist == 0.0:
            dx, dy, dz, dist = 1.0, 0.0, 0.0, 1.0
        move = 0.5 * overlap / dist
        pos[i, 0] -= move * dx
        pos[i, 1] -= move * dy
        pos[i, 2] -= move * dz
        pos[j, 0] += move * dx
        pos[j, 1] += move * dy
        pos[j, 2] += move * dz
    return worst


@njit(cache=True, nogil=True, parallel=True)
def confine(pos, radius, is_skin, core_radius, outer_radius, length):
    """Project each sphere back into its layer and between the specimen's end faces."""
    for p in prange(pos.shape[0]):
        r = radius[p]
        pos[p, 0] = min(max(pos[p, 0], r), length - r)
        rho = math.sqrt(pos[p, 1] ** 2 + pos[p, 2] ** 2)
        if is_skin[p]:
            low = core_radius + 0.5 * r
            high = outer_radius - r
        else:
            low = 0.0
            high = core_radius - 0.5 * r
        target = min(max(rho, low), high)
        if rho > 0.0 and target != rho:
            pos[p, 1] *= target / rho
            pos[p, 2] *= target / rho
        elif rho == 0.0 and low > 0.0:
            pos[p, 1] = low
