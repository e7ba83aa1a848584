"""The benchmark scenes are the peers' problems (benchmarks/peer_inputs/problems.json), and
behave sanely."""

import json

import numpy as np

from benchmarks.peers import PROBLEMS_FILE
from dem_core.bench import PEER_STEPS, beam_scene, granular_scene

PROBLEMS = json.loads(PROBLEMS_FILE.read_text())


def test_beam_scene_is_the_peers_bonded_beam():
    problem = PROBLEMS["bonded_beam"]
    scene = beam_scene()
    assert scene.n_particles == problem["particles"]["count"]
    assert scene.n_bonds == problem["bonds"]["count"]
    assert scene.time_step_s == problem["time_step"]
    assert int(np.sum(scene.group >= 0)) == (problem["boundary_conditions"]["fixed"]["count"]
                                             + problem["boundary_conditions"]["loaded"]["count"])
    scene.run(200)
    assert scene.bond_intact.all()


def test_granular_scene_is_the_peers_packing_and_stays_in_its_box():
    problem = PROBLEMS["granular"]
    scene = granular_scene()
    assert scene.n_particles == problem["particles"]["count"]
    assert scene.time_step_s == problem["time_step"]
    scene.run(200)
    pos = scene.positions_m
    assert pos[:, :2].min() > 0 and pos[:, :2].max() < 0.020 and pos[:, 2].min() > 0
    assert scene.contacts() > scene.n_particles  # a dense, touching packing


def test_dem_core_is_timed_over_the_peers_steps():
    for problem, (warmup, timed) in PEER_STEPS.items():
        assert (warmup, timed) == (PROBLEMS[problem]["warmup_steps"],
                                   PROBLEMS[problem]["timed_steps"])
