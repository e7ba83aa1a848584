"""The slab schedule of pair and bond lists: every edge once, and the tasks of a phase
never share a particle (so they may add forces in parallel without atomics); the wall
list: every particle within the skin of a wall, kept up while the walls move."""

import numpy as np
import pytest

from dem_core.bench import lattice
from dem_core.kernels.contact import CYLINDER, PLANE
from dem_core.kernels.neighbors import build_pairs, build_wall_pairs, slab_schedule
from dem_core.scene import ContactLaw, Material, Scene


def check_schedule(first, second, order, task_start, phase_start):
    """Every edge exactly once; within each phase no particle in two tasks. Returns the
    number of tasks of each phase that hold edges."""
    assert np.array_equal(np.sort(order), np.arange(first.size))
    assert task_start[0] == 0 and task_start[-1] == first.size
    assert np.all(np.diff(task_start) >= 0) and np.all(np.diff(phase_start) >= 0)
    busy = []
    for phase in range(phase_start.size - 1):
        owner = {}
        tasks = 0
        for t in range(phase_start[phase], phase_start[phase + 1]):
            edges = order[task_start[t]:task_start[t + 1]]
            tasks += edges.size > 0
            for particle in np.concatenate([first[edges], second[edges]]):
                assert owner.setdefault(int(particle), t) == t, (
                    f"particle {particle} in tasks {owner[int(particle)]} and {t} of phase "
                    f"{phase}")
        busy.append(tasks)
    return busy


@pytest.mark.parametrize("seed", [0, 1])
def test_a_random_packing_is_split_into_many_parallel_tasks(seed):
    rng = np.random.default_rng(seed)
    pos = rng.uniform([0, 0, 0], [0.05, 0.01, 0.01], size=(3000, 3))
    radius = rng.uniform(0.4e-3, 0.6e-3, 3000)
    first, second = build_pairs(pos, radius, 1e-4)
    order, task_start, phase_start = slab_schedule(first, second, pos)
    busy = check_schedule(first, second, order, task_start, phase_start)
    assert busy[0] >= 10 and busy[1] >= 10
    assert busy[2] == 0  # finite coordinates never need the serial phase


def test_a_lattice_with_tied_coordinates_keeps_tasks_apart():
    pos = lattice((40, 4, 4), 1e-3, (0, 0, 0))
    first, second = build_pairs(pos, np.full(len(pos), 0.5e-3), 1e-6)
    order, task_start, phase_start = slab_schedule(first, second, pos)
    busy = check_schedule(first, second, order, task_start, phase_start)
    assert busy[0] >= 5 and busy[2] == 0


def test_an_edge_to_a_non_finite_particle_goes_to_the_serial_phase():
    pos = lattice((40, 2, 2), 1e-3, (0, 0, 0))
    first, second = build_pairs(pos, np.full(len(pos), 0.5e-3), 1e-6)
    far = np.flatnonzero(first == 0)
    pos[second[far[0]]] = np.nan
    order, task_start, phase_start = slab_schedule(first, second, pos)
    busy = check_schedule(first, second, order, task_start, phase_start)
    assert busy[2] == 1


def test_no_edges_no_work():
    order, task_start, phase_start = slab_schedule(np.zeros(0, np.int32),
                                                   np.zeros(0, np.int32), np.zeros((1, 3)))
    assert order.size == 0 and task_start[-1] == 0 and phase_start.size == 4


def test_a_sparse_cloud_gets_no_idle_tasks_and_two_threads_get_equal_shares():
    rng = np.random.default_rng(2)
    dense = rng.uniform([0, 0, 0], [0.01, 0.01, 0.03], size=(4000, 3))
    cloud = rng.uniform([0, 0, 0.04], [0.01, 0.01, 0.2], size=(300, 3))
    pos = np.vstack([dense, cloud])
    first, second = build_pairs(pos, np.full(len(pos), 0.5e-3), 1e-4)
    order, task_start, phase_start = slab_schedule(first, second, pos)
    check_schedule(first, second, order, task_start, phase_start)
    for phase in (0, 1):
        sizes = np.diff(task_start[phase_start[phase]:phase_start[phase + 1] + 1])
        assert np.count_nonzero(sizes == 0) <= 1
        # numba's prange gives each of two threads one contiguous half of the tasks
        half = (sizes.size + 1) // 2
        shares = sizes[:half].sum(), sizes[half:].sum()
        assert min(shares) > 0.9 * max(shares), (phase, sizes.tolist())


def test_the_wall_list_holds_exactly_the_particles_within_the_skin_of_each_wall():
    rng = np.random.default_rng(5)
    positions = rng.uniform(0.0, 10e-3, (400, 3))
    radii = rng.uniform(0.2e-3, 0.5e-3, 400)
    kind = np.array([PLANE, CYLINDER, PLANE])
    point = np.array([[0.0, 0.0, 0.0], [5e-3, 0.0, 5e-3], [0.0, 0.0, 10e-3]])
    direction = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]])
    wall_radius = np.array([0.0, 2e-3, 0.0])
    skin = 0.4e-3
    particle, wall, start = build_wall_pairs(positions, radii, kind, point, direction,
                                             wall_radius, skin, 8)
    gaps = np.column_stack([
        positions[:, 2] - radii,
        np.hypot(positions[:, 0] - 5e-3, positions[:, 2] - 5e-3) - 2e-3 - radii,
        10e-3 - positions[:, 2] - radii])
    expected = np.argwhere(gaps < skin)  # by particle, then wall
    assert 0 < len(expected) < gaps.size
    assert np.array_equal(np.column_stack([particle, wall]), expected)
    size = 50  # 400 particles in 8 blocks
    assert np.array_equal(start, np.searchsorted(particle, np.arange(9) * size))


def test_a_wall_moving_onto_a_particle_beyond_the_skin_still_pushes_it():
    """The wall list is rebuilt once a wall has moved 0.45 skin: a plane that starts 20
    skins away from a resting sphere reaches it and pushes it along."""
    scene = Scene(skin_m=1e-5)
    m = scene.add_material(Material("grain", 1e7, 0.3, 2500))
    scene.add_particles(np.array([[0.0, 0.0, 0.0]]), 0.5e-3, m)
    scene.add_plane([-0.5e-3 - 2e-4, 0, 0], [1, 0, 0], velocity_m_s=(0.1, 0, 0),
                    law=ContactLaw(0.5, 0.5))
    scene.prepare(time_step_s=1e-6)
    scene.run(4000)  # the plane travels 0.4 mm: past the 0.2 mm gap
    assert scene.velocities_m_s[0, 0] > 0.05
    assert scene.pair_list_builds > 10
