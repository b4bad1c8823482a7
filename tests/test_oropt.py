"""The or-3opt kernel against its plain-Python twin, exhaustive checks and brute force."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sprayplan import MaxIterations, solve, validate
from sprayplan._kernels import reference_oropt as ref
from sprayplan._kernels.oropt import or_opt_route
from sprayplan._kernels.reference_memetic import route_cost
from sprayplan._kernels.routes import load_routes
from sprayplan.routing import neighbour_lists
from sprayplan.solvers.memetic import Params

from .conftest import random_mission

seeds = st.integers(0, 2**31 - 1)


def _arrays(cost, giant, m, rng):
    n = len(giant)
    cuts = np.sort(rng.integers(0, n + 1, size=m - 1))
    bounds = np.concatenate([[0], cuts, [n]]).astype(np.int64)
    return load_routes(cost, giant, bounds, m)


@settings(max_examples=60, deadline=None)
@given(st.integers(3, 25), st.integers(1, 3), st.integers(1, 30), st.integers(2, 8), seeds)
def test_or_opt_matches_its_twin_and_keeps_the_bookkeeping(n, m, maxlen, k, seed):
    rng = np.random.default_rng(seed)
    cost = random_mission(rng, n, m).cost_matrix()
    giant = rng.permutation(n).astype(np.int64) + 1
    routes, lens, pre, rcost, route_of, pos = _arrays(cost, giant, m, rng)
    neigh = neighbour_lists(cost, k)
    before = [list(routes[r, 1 : lens[r] + 1]) for r in range(m)]
    size = n + 1
    some = rng.random(size) < 0.3
    some[0] = False
    for r in range(m):
        # from some targets only, then in full
        active, touched = some.copy(), np.zeros(size, dtype=np.bool_)
        or_opt_route(cost, neigh, routes, lens, pre, rcost, route_of, pos, r, maxlen, 10**6,
                     active, touched, False)
        mid = [int(x) for x in routes[r, 1 : lens[r] + 1]]
        want, want_touched = ref.or_opt_route(cost, neigh, before[r], maxlen,
                                              active=np.flatnonzero(some).tolist())
        assert mid == want and set(np.flatnonzero(touched).tolist()) == want_touched
        assert not active[routes[r, 1 : lens[r] + 1]].any()  # consumed
        or_opt_route(cost, neigh, routes, lens, pre, rcost, route_of, pos, r, maxlen, 10**6,
                     active, touched, True)
        got = [int(x) for x in routes[r, 1 : lens[r] + 1]]
        assert got == ref.or_opt_route(cost, neigh, mid, maxlen)[0]
        assert sorted(got) == sorted(before[r])
        assert rcost[r] == pytest.approx(route_cost(cost, [0, *got, 0]), rel=1e-12)
        assert rcost[r] <= route_cost(cost, [0, *before[r], 0]) + 1e-9
        for q, node in enumerate(got):
            assert route_of[node] == r and pos[node] == q + 1


@settings(max_examples=40, deadline=None)
@given(st.integers(3, 12), seeds)
def test_with_every_neighbour_no_segment_move_improves_the_result(n, seed):
    rng = np.random.default_rng(seed)
    cost = random_mission(rng, n, 1).cost_matrix()
    giant = rng.permutation(n).astype(np.int64) + 1
    routes, lens, pre, rcost, route_of, pos = _arrays(cost, giant, 1, rng)
    flags = np.zeros(n + 1, dtype=np.bool_)
    or_opt_route(cost, neighbour_lists(cost, n), routes, lens, pre, rcost, route_of, pos, 0,
                 n, 10**6, flags, flags.copy(), True)
    cur = [int(x) for x in routes[0, : n + 2]]
    base = route_cost(cost, cur)
    # every segment, every place, both orientations: none is shorter
    for s in range(1, n + 1):
        for e in range(s, n + 1):
            for q in itertools.chain(range(0, s - 1), range(e + 1, n + 1)):
                for rev in (False, True):
                    assert route_cost(cost, ref.moved(cur, s, e, q, rev)) >= base - 1e-9 * base


def test_moved_writes_the_segment_where_asked():
    route = [0, 1, 2, 3, 4, 5, 0]
    assert ref.moved(route, 2, 3, 4, False) == [0, 1, 4, 2, 3, 5, 0]
    assert ref.moved(route, 2, 3, 4, True) == [0, 1, 4, 3, 2, 5, 0]
    assert ref.moved(route, 4, 5, 0, True) == [0, 5, 4, 1, 2, 3, 0]


def _tsp_optimum(cost, n):
    best = np.inf
    for perm in itertools.permutations(range(1, n + 1)):
        best = min(best, route_cost(cost, [0, *perm, 0]))
    return best


def test_single_route_reaches_the_brute_force_tsp_optimum():
    rng = np.random.default_rng(11)
    for case in range(12):
        n = int(rng.integers(4, 9))
        mission = random_mission(rng, n, 1)
        cost = mission.cost_matrix()
        result = solve(mission, "memetic", stop=MaxIterations(30), seed=case,
                       params=Params(kick_after=1))
        validate(result.plan)
        assert result.makespan == pytest.approx(_tsp_optimum(cost, n), rel=1e-9), case


def test_new_params_are_checked_and_the_old_search_is_still_there():
    for bad in (dict(kick_after=-1), dict(kick_every=0), dict(kick_steps=0), dict(or_opt_len=0)):
        with pytest.raises(ValueError):
            Params(**bad)
    mission = random_mission(np.random.default_rng(5), 30, 3)
    old = Params(or_opt=False, kick_after=None, walk=False)
    for params in (old, Params()):
        a = solve(mission, "memetic", stop=MaxIterations(30), seed=2, params=params)
        b = solve(mission, "memetic", stop=MaxIterations(30), seed=2, params=params)
        validate(a.plan)
        assert a.plan.routes == b.plan.routes
