"""Memetic's TSP phase on long routes (repeatable, valid, within endurance, never worse) and
the local search that stays near a change (against its twin)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sprayplan import MaxIterations, demo_mission, solve, validate
from sprayplan._kernels import reference_memetic as ref
from sprayplan._kernels.local_search import local_search_near
from sprayplan._kernels.routes import load_routes
from sprayplan._kernels.split_fast import split_auto
from sprayplan.routing import neighbour_lists
from sprayplan.solvers.memetic import Params, _Search

from .conftest import random_mission
from .test_kernels_memetic import _feasible_limit, _routes_of, _sound_routes

# the phase normally runs on fields of 400 targets or more; these knobs turn it on here
PARAMS = Params(ils_from=1, ils_steps=4, ils_ruin=(3, 10), route_tsp_from=10,
                route_tsp_every=1, route_tsp_kicks=5, near_from=1)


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


@settings(max_examples=60, deadline=None)
@given(st.integers(2, 30), st.integers(1, 4), st.integers(0, 2**31 - 1), st.booleans())
def test_local_search_near_the_change_matches_its_twin(n, m, seed, limited):
    rng = np.random.default_rng(seed)
    cost = random_mission(rng, n, m).cost_matrix()
    giant = rng.permutation(n).astype(np.int64) + 1
    limit = _feasible_limit(cost, giant, m, rng) if limited else np.inf
    _value, bounds = split_auto(cost, giant, m, limit)
    neigh = neighbour_lists(cost, 5)
    order = rng.permutation(n).astype(np.int64) + 1
    arrays = load_routes(cost, giant, bounds, m)
    before = arrays[3].copy()
    active = rng.random(n + 1) < 0.3
    active[0] = False
    start = _routes_of(cost, giant, bounds, m)
    want = ref.local_search(cost, neigh, start, list(order), limit,
                            active=np.flatnonzero(active).tolist(), longest=False)
    local_search_near(cost, neigh, *arrays, order, limit, 10**6, active)
    assert _sound_routes(cost, arrays, m, n, limit) == want
    rcost = arrays[3]
    assert (rcost.max(), rcost.sum()) <= (before.max() + 1e-9, before.sum() + 1e-9)


def test_scaled_ruins_return_only_better_solutions_and_learn_their_rates():
    mission = demo_mission(n=120, drones=3, spray_time=1)
    params = Params(ils_from=1, ils_steps=8, ils_ruin=(3, 6), ils_scales=(1, 3), near_from=1)
    search = _Search(mission, params, np.random.default_rng(2))
    best = search.educate(search.random_giant())
    assert best is not None
    removed = []
    for _ in range(4):
        before = search.removed
        found = search.ils_scaled(best, params.ils_steps)
        removed.append(search.removed - before)
        if found is not None:
            assert found.key < best.key
            assert sorted(np.concatenate(found.routes).tolist()) == list(range(1, mission.n + 1))
            best = found
        assert search.scale == 1  # restored for the kicks of smaller fields
    # both scales tried first (the larger one first), each batch about equal work:
    # 8 steps of 3..6 targets, or 8 // 3 = 2 steps of 9..18
    assert 9 <= removed[0] <= 2 * 18 and 8 * 3 <= removed[1] <= 8 * 6
    assert all(r is not None and r >= 0.0 for r in search.rates)


def test_large_field_schedule_is_repeatable_without_children():
    mission = demo_mission(n=90, drones=3, spray_time=2)
    params = Params(ils_from=1, ils_steps=3, ils_ruin=(3, 8), route_tsp_from=10, near_from=1)
    runs = [solve(mission, "memetic", stop=MaxIterations(9), seed=1, params=params)
            for _ in range(2)]
    assert runs[0].plan.routes == runs[1].plan.routes
    validate(runs[0].plan)
    with_children = Params(ils_from=1, ils_steps=3, ils_ruin=(3, 8), route_tsp_from=10,
                           near_from=1, child_every=3)
    validate(solve(mission, "memetic", stop=MaxIterations(9), seed=1, params=with_children).plan)
