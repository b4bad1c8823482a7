"""Memetic's TSP phase on long routes: repeatable, valid, within endurance, never worse."""

from __future__ import annotations

import numpy as np

from sprayplan import MaxIterations, demo_mission, solve, validate
from sprayplan.solvers.memetic import Params, _Search

# the phase normally runs on fields of 400 targets or more; these knobs turn it on here
PARAMS = Params(ils_from=1, ils_steps=4, ils_ruin=(3, 10), route_tsp_from=10,
                route_tsp_every=1, route_tsp_kicks=5)


def test_tsp_phase_is_repeatable_valid_and_within_endurance():
    mission = demo_mission(n=90, drones=2, spray_time=2)
    free = solve(mission, "memetic", stop=MaxIterations(8), seed=4, params=PARAMS)
    again = solve(mission, "memetic", stop=MaxIterations(8), seed=4, params=PARAMS)
    assert free.plan.routes == again.plan.routes and free.makespan == again.makespan
    validate(free.plan)
    tight = demo_mission(n=90, drones=2, spray_time=2, endurance=free.makespan * 1.02)
    validate(solve(tight, "memetic", stop=MaxIterations(8), seed=4, params=PARAMS).plan)


def test_tsp_phase_only_returns_better_solutions_of_the_same_targets():
    mission = demo_mission(n=120, drones=3, spray_time=1)
    search = _Search(mission, PARAMS, np.random.default_rng(0))
    start = search.educate(search.random_giant())
    assert start is not None
    cost = np.asarray(mission.cost_matrix())
    found = search.tsp_phase(start)
    assert found is not None  # a random start's routes are far from their best tours
    assert found.key < start.key
    assert sorted(np.concatenate(found.routes).tolist()) == list(range(1, mission.n + 1))
    for route in found.routes:  # the reported makespan is the longest route's true cost
        nodes = np.concatenate([[0], route, [0]])
        assert cost[nodes[:-1], nodes[1:]].sum() <= found.makespan * (1 + 1e-12)
    again = search.tsp_phase(found)
    assert again is None or again.key < found.key
