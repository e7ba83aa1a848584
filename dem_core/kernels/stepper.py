"""One velocity-Verlet time step of the whole scene, and the loop over many.

    v(t + δt/2) = v(t) + F(t) δt / 2m,   x(t + δt) = x(t) + v(t + δt/2) δt
    F(t + δt) from x(t + δt) and the half-step velocities (contacts, bonds, walls, gravity)
    v(t + δt) = v(t + δt/2) + F(t + δt) δt / 2m

and likewise for spins with the moment of inertia (spheres need no orientation). Optional
local (non-viscous) damping, as Potyondy & Cundall use for quasi-static tests, replaces
each force component F by F − α|F| sgn(v) before the kicks. Prescribed particles (grips) move at
their group's velocity (and may spin each particle about its own centre at a set angular
velocity); the force the rest of the scene exerts on them is summed per group. External
forces act on free particles. Walls move at their own velocity and the force on each is
summed likewise.
"""

import math

import numba
import numpy as np
from numba import get_thread_id, njit, prange

from dem_core.kernels.bond import bond_range
from dem_core.kernels.contact import pair_range, wall_range
from dem_core.kernels.serial import serial_twin
from dem_core.kernels.vector import LANES, WORK_SIZE

BLOCKS = 64
APART = 64  # padding after each thread's work row: two threads never write one cache line
OK = 0
REBUILD = 1
NON_FINITE = 2

# Layout of the ``options`` array.
GRAVITY_X, GRAVITY_Y, GRAVITY_Z, LOCAL_DAMPING, BOND_MOMENTS, SKIN = range(6)
# Layout of the ``totals`` array, accumulated over the steps of one call.
WORK, STEPS_SUMMED = range(2)


def scratch_arrays(n_walls: int, n_groups: int):
    """Arrays reused every step: the per-block sums (wall forces, grip forces, first bad
    particle and largest displacement of each block) and each thread's work arrays."""
    threads = numba.config.NUMBA_NUM_THREADS
    return (np.zeros((BLOCKS, n_walls, 3)), np.zeros((BLOCKS, max(n_groups, 1), 3)),
            np.full(BLOCKS, -1, np.int64), np.zeros(BLOCKS), np.zeros((threads, WORK_SIZE + APART)),
            np.zeros((threads, LANES + APART), np.int64))


@njit(cache=True, nogil=True, parallel=True)
def compute_forces(step, dt, particles, pairs, bonds, walls, options, wall_step, group_step,
                   scratch):
    """Zero and recompute every force and torque at the current positions.

    Fills ``wall_step`` (force on each wall) and ``group_step`` (force on each grip group);
    ``scratch`` holds the per-block sums (see :func:`scratch_arrays`), allocated once.
    """
    (pos, vel, omega, force, torque, radius, mass, inv_mass, _, material, group, _,
     external) = particles
    pair_i, pair_j, pair_xi, pair_tasks, pair_phases, law = pairs
    (bond_i, bond_j, bond_kind, intact, broken_step, broken_mode, d0, rb, strength, normal,
     ft, mb, mn, table, bond_tasks, bond_phases) = bonds
    (kind, point, direction, wall_radius, wall_vel, wall_law, wall_xi, wall_p, wall_w,
     wall_start, _) = walls
    n = pos.shape[0]
    size = (n + BLOCKS - 1) // BLOCKS
    wall_blocks, group_blocks, _, _, work, index = scratch
    for p in prange(n):
        for a in range(3):
            force[p, a] = 0.0
            torque[p, a] = 0.0
    # The tasks of one phase share no particle (see neighbors.slab_schedule); a phase
    # without edges starts no parallel region.
    for phase in range(pair_phases.size - 1):
        if pair_tasks[pair_phases[phase]] == pair_tasks[pair_phases[phase + 1]]:
            continue
        for t in prange(pair_phases[phase], pair_phases[phase + 1]):
            pair_range(pair_tasks[t], pair_tasks[t + 1], pair_i, pair_j, pos, vel, omega,
                       radius, mass, material, law, pair_xi, force, torque, dt,
                       work[get_thread_id()], index[get_thread_id()])
    moments_on = options[BOND_MOMENTS] != 0.0
    for phase in range(bond_phases.size - 1):
        if bond_tasks[bond_phases[phase]] == bond_tasks[bond_phases[phase + 1]]:
            continue
        for t in prange(bond_phases[phase], bond_phases[phase + 1]):
            bond_range(bond_tasks[t], bond_tasks[t + 1], step, bond_i, bond_j, bond_kind,
                       intact, broken_step, broken_mode, d0, rb, strength, normal, ft, mb, mn,
                       table, moments_on, pos, vel, omega, radius, mass, force, torque, dt,
                       work[get_thread_id()], index[get_thread_id()])
    alpha = options[LOCAL_DAMPING]
    for blk in prange(BLOCKS):
        first = blk * size
        last = min(n, (blk + 1) * size)
        wall_blocks[blk] = 0.0
        group_blocks[blk] = 0.0
        wall_range(wall_start[blk], wall_start[blk + 1], wall_p, wall_w, kind, point,
                   direction, wall_radius, wall_vel, pos, vel, omega, radius, mass, material,
                   wall_law, wall_xi, force, torque, dt, wall_blocks[blk])
        for p in range(first, last):
            g = group[p]
            if g >= 0:
                for a in range(3):
                    group_blocks[blk, g, a] += force[p, a]
                continue
            for a in range(3):
                force[p, a] += options[GRAVITY_X + a] / inv_mass[p] + external[p, a]
            if alpha > 0.0:
                for a in range(3):
                    force[p, a] -= alpha * abs(force[p, a]) * np.sign(vel[p, a])
                    torque[p, a] -= alpha * abs(torque[p, a]) * np.sign(omega[p, a])
    sum_blocks(wall_blocks, wall_step)
    sum_blocks(group_blocks, group_step)


@njit(cache=True, nogil=True)
def sum_blocks(blocks, total):
    """total[k, a] = Σ_blk blocks[blk, k, a], in block order: a plain loop, because in a
    parallel function numba would turn ``sum()`` into a reduction whose order (and last
    bit) depends on the thread count."""
    for k in range(total.shape[0]):
        for a in range(3):
            s = 0.0
            for blk in range(blocks.shape[0]):
                s += blocks[blk, k, a]
            total[k, a] = s


@njit(cache=True, nogil=True, parallel=True)
def kick_drift(dt, particles, group_vel, group_spin):
    """First half kick and the drift; grips take their group's velocity and spin."""
    (pos, vel, omega, force, torque, _, _, inv_mass, inv_inertia, _, group, _, _) = particles
    half = 0.5 * dt
    for p in prange(pos.shape[0]):
        g = group[p]
        for a in range(3):
            if g >= 0:
                vel[p, a] = group_vel[g, a]
                omega[p, a] = group_spin[g, a]
            else:
                vel[p, a] += force[p, a] * inv_mass[p] * half
                omega[p, a] += torque[p, a] * inv_inertia[p] * half
            pos[p, a] += vel[p, a] * dt


@njit(cache=True, nogil=True, parallel=True)
def kick_check(dt, particles, skin, scratch):
    """Second half kick; returns (first non-finite particle or −1, rebuild needed)."""
    (pos, vel, omega, force, torque, _, _, inv_mass, inv_inertia, _, group, reference,
     _) = particles
    n = pos.shape[0]
    size = (n + BLOCKS - 1) // BLOCKS
    half = 0.5 * dt
    _, _, bad, moved, _, _ = scratch
    for blk in prange(BLOCKS):
        bad[blk] = -1
        moved[blk] = 0.0
        for p in range(blk * size, min(n, (blk + 1) * size)):
            if group[p] < 0:
                for a in range(3):
                    vel[p, a] += force[p, a] * inv_mass[p] * half
                    omega[p, a] += torque[p, a] * inv_inertia[p] * half
            d = 0.0
            finite = True
            for a in range(3):
                d += (pos[p, a] - reference[p, a]) ** 2
                finite = finite and math.isfinite(vel[p, a]) and math.isfinite(omega[p, a])
            if not finite and bad[blk] < 0:
                bad[blk] = p
            moved[blk] = max(moved[blk], d)
    for blk in range(BLOCKS):
        if bad[blk] >= 0:
            return bad[blk], False
    return -1, math.sqrt(moved.max()) > 0.45 * skin


@njit(cache=True, nogil=True)
def advance(n_steps, first_step, dt, particles, pairs, bonds, walls, group_vel, group_spin,
            options, wall_step, group_step, wall_sum, group_sum, totals, scratch):
    """Run up to ``n_steps`` steps; returns (steps done, status, offending particle).

    Stops early with status REBUILD when a particle or a wall has moved 0.45 skin since the
    pair and wall lists were built, or NON_FINITE (naming the particle) when a velocity
    stops being finite.
    ``wall_step``/``group_step`` hold the last step's forces on walls and grips,
    ``wall_sum``/``group_sum`` accumulate them, ``totals`` the work done by walls and grips
    on the scene and the number of steps summed.
    """
    point = walls[1]
    wall_reference = walls[10]
    wall_vel = walls[4]
    n_walls = point.shape[0]
    n_groups = group_vel.shape[0]
    skin = options[SKIN]
    for s in range(n_steps):
        step = first_step + s
        kick_drift(dt, particles, group_vel, group_spin)
        for w in range(n_walls):
            for a in range(3):
                point[w, a] += wall_vel[w, a] * dt
        compute_forces(step, dt, particles, pairs, bonds, walls, options, wall_step,
                       group_step, scratch)
        bad, rebuild = kick_check(dt, particles, skin, scratch)
        for w in range(n_walls):
            moved = 0.0
            for a in range(3):
                moved += (point[w, a] - wall_reference[w, a]) ** 2
            rebuild = rebuild or math.sqrt(moved) > 0.45 * skin
        power = 0.0
        for w in range(n_walls):
            for a in range(3):
                wall_sum[w, a] += wall_step[w, a]
                power -= wall_step[w, a] * wall_vel[w, a]
        for g in range(n_groups):
            for a in range(3):
                group_sum[g, a] += group_step[g, a]
                power -= group_step[g, a] * group_vel[g, a]
        totals[WORK] += power * dt
        totals[STEPS_SUMMED] += 1.0
        if bad >= 0:
            return s + 1, NON_FINITE, bad
        if rebuild:
            return s + 1, REBUILD, -1
    return n_steps, OK, -1


serial_twin(advance, kick_drift=serial_twin(kick_drift),
            compute_forces=serial_twin(compute_forces), kick_check=serial_twin(kick_check))
