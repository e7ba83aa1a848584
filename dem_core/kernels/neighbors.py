"""Neighbour search (cell lists with a Verlet skin; the walls within the skin of each
particle), history transfer and the slab schedule of the pair and bond lists.

Pairs are every (i, j), i < j, closer than R_i + R_j + skin; a rebuilt list finds each
surviving pair's tangential history by binary search on the key i·n + j. The pair and bond
lists are then scheduled by slabs (:func:`slab_schedule`): tasks that share no particle
run in parallel without atomics, in an order that does not depend on the thread count
(results are identical on 1 or N threads), and each task works on one region of space.
"""

import numpy as np
from numba import njit, prange

from dem_core.kernels.contact import wall_geometry
from dem_core.kernels.serial import serial_twin


@njit(cache=True, nogil=True)
def _bucket(keys, n_buckets):
    """Stable counting sort: (order, start), bucket b's items at order[start[b]:start[b + 1]]."""
    start = np.zeros(n_buckets + 1, np.int64)
    for k in keys:
        start[k + 1] += 1
    for b in range(n_buckets):
        start[b + 1] += start[b]
    fill = start[:-1].copy()
    order = np.empty(keys.size, np.int64)
    for item in range(keys.size):
        order[fill[keys[item]]] = item
        fill[keys[item]] += 1
    return order, start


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
    members, start = _bucket(cell, dims[0] * dims[1] * dims[2])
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
def build_wall_pairs(pos, radius, kind, point, direction, wall_radius, skin, blocks):
    """Every (particle, wall) closer than ``skin``, surface to surface, by particle then wall;
    and where each of ``blocks`` equal blocks of particles begins in that list (so that a
    block of particles finds its candidates, and two blocks share none)."""
    n = pos.shape[0]
    n_walls = point.shape[0]
    near = np.zeros(n * n_walls, np.bool_)
    for p in range(n):
        for w in range(n_walls):
            gap = wall_geometry(p, w, pos, radius, kind, point, direction, wall_radius)[0]
            near[p * n_walls + w] = gap < skin
    rows = np.flatnonzero(near)
    particle = (rows // max(n_walls, 1)).astype(np.int32)
    wall = (rows % max(n_walls, 1)).astype(np.int32)
    size = (n + blocks - 1) // blocks
    start = np.searchsorted(particle, np.arange(blocks + 1) * size).astype(np.int64)
    return particle, wall, start


MAX_SLABS = 64


@njit(cache=True, nogil=True)
def _cut(c, by_coordinate, ends, reach, target):
    """Cut the particles, in coordinate order, into up to ``target`` slabs, each holding at
    least an equal share of the edge ends still to place (so that no slab is left short at
    the end), a cut only where the slab begun is wider than ``reach`` and none after the
    last edge end. Returns (slab of each particle, slabs made, the most and the fewest edge
    ends a slab holds)."""
    total = ends.sum()
    slab = np.zeros(c.size, np.int64)
    s = 0
    held = 0
    begun = 0
    most = 0
    fewest = total
    low = c[by_coordinate[0]]
    for p in by_coordinate:
        if (held < total and s + 1 < target and held - begun >= (total - begun) / (target - s)
                and c[p] - low > reach):
            most = max(most, held - begun)
            fewest = min(fewest, held - begun)
            s += 1
            begun = held
            low = c[p]
        slab[p] = s
        held += ends[p]
    return slab, s + 1, max(most, held - begun), min(fewest, held - begun)


@njit(cache=True, nogil=True)
def slab_schedule(first, second, pos):
    """Split the edges (i, j) into tasks and phases; the tasks of a phase share no particle.

    The particles are cut into slabs along the scene's longest axis, each slab wider than
    the longest edge along that axis, so an edge joins two particles of one slab or of
    neighbouring slabs: it goes to the task of its lower slab. Even slabs' tasks form
    phase 0 and odd slabs' tasks phase 1; two tasks of a phase lie at least two slabs
    apart, so they can add their forces in parallel without atomics, and each particle
    receives its forces in an order that does not depend on the thread count. The cuts
    fall at equal shares of edge ends (:func:`_cut`). The number of slabs is a multiple of
    four where it can be, so that a phase's tasks split evenly between two threads: as
    many as the width rule allows over the particles that have edges, up to MAX_SLABS,
    and four fewer at a time while the width rule leaves fewer slabs than that or one slab
    holds more than 1.5 or fewer than 0.5 equal shares (a dense region narrower than its
    share of slabs, next to a sparse one). An edge that spans more slabs (only one with a
    non-finite coordinate can) goes to a third phase of one task. Each task keeps the
    edges in their given order.

    Returns (order, task_start, phase_start): the edges task by task, each task's first
    edge (in ``order``) and each phase's first task.
    """
    n = pos.shape[0]
    axis = 0
    extent = -1.0
    for a in range(3):
        span = pos[:, a].max() - pos[:, a].min()
        if span > extent:
            extent = span
            axis = a
    c = pos[:, axis]
    reach = 0.0
    ends = np.zeros(n, np.int64)
    for e in range(first.size):
        reach = max(reach, abs(c[second[e]] - c[first[e]]))
        ends[first[e]] += 1
        ends[second[e]] += 1
    by_coordinate = np.argsort(c)
    widest = 0
    low = -np.inf
    for p in by_coordinate:
        if ends[p] > 0 and not c[p] - low <= reach:
            widest += 1
            low = c[p]
    target = min(max(widest, 1), MAX_SLABS)
    if target >= 4:
        target -= target % 4
    slab, n_slabs, most, fewest = _cut(c, by_coordinate, ends, reach, target)
    share = 2 * first.size / target
    while target > 4 and (n_slabs < target or most > 1.5 * share or fewest < 0.5 * share):
        target -= 4
        share = 2 * first.size / target
        slab, n_slabs, most, fewest = _cut(c, by_coordinate, ends, reach, target)
    evens = (n_slabs + 1) // 2
    odds = n_slabs // 2
    task = np.empty(first.size, np.int64)
    for e in range(first.size):
        a = min(slab[first[e]], slab[second[e]])
        if max(slab[first[e]], slab[second[e]]) - a > 1:
            task[e] = evens + odds
        elif a % 2 == 0:
            task[e] = a // 2
        else:
            task[e] = evens + a // 2
    n_tasks = evens + odds + 1
    order, task_start = _bucket(task, n_tasks)
    phase_start = np.array([0, evens, evens + odds, n_tasks], np.int64)
    return order, task_start, phase_start


serial_twin(build_pairs)
serial_twin(carry_history)
