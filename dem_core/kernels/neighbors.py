"""Neighbour search (cell lists with a Verlet skin), history transfer and edge colouring.

Pairs are every (i, j), i < j, closer than R_i + R_j + skin, sorted by the key i·n + j, so a
rebuilt list finds each surviving pair's tangential history by binary search. The pair and
bond lists are then split into colours (greedy edge colouring): no particle appears twice in
a colour, so a colour's forces can be added in parallel without atomics, in an order that
does not depend on the thread count (results are identical on 1 or N threads).
"""

import math

import numpy as np
from numba import njit, prange


@njit(cache=True, nogil=True)
def _cells(pos, cell_size):
    n = pos.shape[0]
    lo = np.empty(3)
    span = np.empty(3)
    for a in range(3):
        lo[a] = pos[:, a].min()
        span[a] = pos[:, a].max() - lo[a]
    # At most ~8 cells per particle: a scattered (or exploding) scene gets larger cells.
    while (span[0] / cell_size + 1) * (span[1] / cell_size + 1) * (span[2] / cell_size + 1) \
            > 8.0 * n + 27.0:
        cell_size *= 2.0
    dims = np.empty(3, np.int64)
    for a in range(3):
        dims[a] = max(1, int(span[a] / cell_size) + 1)
    cell = np.empty(n, np.int64)
    for p in range(n):
        cx = int((pos[p, 0] - lo[0]) / cell_size)
        cy = int((pos[p, 1] - lo[1]) / cell_size)
        cz = int((pos[p, 2] - lo[2]) / cell_size)
        cell[p] = (cx * dims[1] + cy) * dims[2] + cz
    n_cells = dims[0] * dims[1] * dims[2]
    start = np.zeros(n_cells + 1, np.int64)
    for p in range(n):
        start[cell[p] + 1] += 1
    for c in range(n_cells):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    members = np.empty(n, np.int64)
    for p in range(n):
        members[fill[cell[p]]] = p
        fill[cell[p]] += 1
    return lo, dims, start, members, cell_size


@njit(cache=True, nogil=True)
def _scan(i, pos, radius, skin, lo, dims, start, members, cell_size, second, offset, write):
    """Count (and with ``write`` store from ``offset``) the neighbours j > i of particle i."""
    cx = int((pos[i, 0] - lo[0]) / cell_size)
    cy = int((pos[i, 1] - lo[1]) / cell_size)
    cz = int((pos[i, 2] - lo[2]) / cell_size)
    found = 0
    for x in range(max(cx - 1, 0), min(cx + 2, dims[0])):
        for y in range(max(cy - 1, 0), min(cy + 2, dims[1])):
            for z in range(max(cz - 1, 0), min(cz + 2, dims[2])):
                c = (x * dims[1] + y) * dims[2] + z
                for m in range(start[c], start[c + 1]):
                    j = members[m]
                    if j <= i:
                        continue
                    dx = pos[j, 0] - pos[i, 0]
                    dy = pos[j, 1] - pos[i, 1]
                    dz = pos[j, 2] - pos[i, 2]
                    reach = radius[i] + radius[j] + skin
                    if dx * dx + dy * dy + dz * dz < reach * reach:
                        if write:
                            second[offset + found] = j
                        found += 1
    return found


@njit(cache=True, nogil=True, parallel=True)
def build_pairs(pos, radius, skin):
    """All pairs i < j with |x_i − x_j| < R_i + R_j + skin, sorted by (i, j)."""
    n = pos.shape[0]
    cell_size = 2.0 * radius.max() + skin
    lo, dims, start, members, cell_size = _cells(pos, cell_size)
    counts = np.zeros(n + 1, np.int64)
    nothing = np.empty(0, np.int32)
    for i in prange(n):
        counts[i + 1] = _scan(i, pos, radius, skin, lo, dims, start, members, cell_size,
                              nothing, 0, False)
    for p in range(n):
        counts[p + 1] += counts[p]
    first = np.empty(counts[n], np.int32)
    second = np.empty(counts[n], np.int32)
    for i in prange(n):
        found = _scan(i, pos, radius, skin, lo, dims, start, members, cell_size,
                      second, counts[i], True)
        first[counts[i]:counts[i] + found] = i
        second[counts[i]:counts[i] + found] = np.sort(second[counts[i]:counts[i] + found])
    return first, second


@njit(cache=True, nogil=True, parallel=True)
def carry_history(old_first, old_second, old_history, first, second, n):
    """Tangential history of the new pair list, copied from the old one where a pair survives."""
    old_keys = old_first.astype(np.int64) * n + old_second
    order = np.argsort(old_keys)
    sorted_keys = old_keys[order]
    history = np.zeros((first.size, 3))
    for k in prange(first.size):
        key = np.int64(first[k]) * n + second[k]
        at = np.searchsorted(sorted_keys, key)
        if at < sorted_keys.size and sorted_keys[at] == key:
            history[k, :] = old_history[order[at], :]
    return history


@njit(cache=True, nogil=True)
def colour_edges(first, second, n):
    """Greedy edge colouring: returns (order, colour_start) with edges grouped by colour."""
    used = np.zeros(n, np.int64)
    colour = np.empty(first.size, np.int64)
    n_colours = 0
    for e in range(first.size):
        taken = used[first[e]] | used[second[e]]
        c = 0
        while taken & (np.int64(1) << c):
            c += 1
        if c >= 63:
            raise ValueError("more than 63 edge colours: a particle has too many neighbours")
        colour[e] = c
        used[first[e]] |= np.int64(1) << c
        used[second[e]] |= np.int64(1) << c
        n_colours = max(n_colours, c + 1)
    start = np.zeros(n_colours + 1, np.int64)
    for e in range(first.size):
        start[colour[e] + 1] += 1
    for c in range(n_colours):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    order = np.empty(first.size, np.int64)
    for e in range(first.size):
        order[fill[colour[e]]] = e
        fill[colour[e]] += 1
    return order, start


@njit(cache=True, nogil=True, parallel=True)
def max_displacement(pos, reference):
    """Largest distance any particle moved since ``reference`` was taken."""
    n = pos.shape[0]
    blocks = 64
    best = np.zeros(blocks)
    size = (n + blocks - 1) // blocks
    for b in prange(blocks):
        top = 0.0
        for p in range(b * size, min(n, (b + 1) * size)):
            d = ((pos[p, 0] - reference[p, 0]) ** 2 + (pos[p, 1] - reference[p, 1]) ** 2
                 + (pos[p, 2] - reference[p, 2]) ** 2)
            top = max(top, d)
        best[b] = top
    return math.sqrt(best.max())
