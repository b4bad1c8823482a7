"""The memetic solver's kernels against their plain-Python twins and brute force."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from sprayplan._kernels import reference_memetic as ref
from sprayplan._kernels.local_search import (
    DONE,
    SCANS,
    local_search,
    local_search_active,
    local_search_resume,
    search_state,
)
from sprayplan._kernels.mtree import mtree_value
from sprayplan._kernels.routes import load_routes
from sprayplan._kernels.split import split_minmax
from sprayplan._kernels.split_fast import is_monotone, split_auto, split_bisect
from sprayplan._kernels.tours import broken_pairs, nearest_neighbour, order_crossover, route_links
from sprayplan.routing import neighbour_lists

from .conftest import brute_force_split, frozen, random_mission

seeds = st.integers(0, 2**31 - 1)


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 8), st.integers(1, 4), seeds, st.booleans())
def test_bisection_split_is_optimal_and_matches_twin_and_dp(n, m, seed, limited):
    rng = np.random.default_rng(seed)
    cost = random_mission(rng, n, m).cost_matrix()
    tour = rng.permutation(n).astype(np.int64) + 1
    assert is_monotone(cost, tour)  # Euclidean costs plus spray terms are metric
    limit = float(np.quantile(cost[0, 1:] * 2.5, 0.7)) + 5 if limited else np.inf
    value, bounds = split_bisect(cost, tour, m, limit)
    best = brute_force_split(cost, list(tour), m, limit)
    twin = ref.split_bisect(cost, list(tour), m, limit)
    dp, _ = split_minmax(cost, tour, m, limit)
    if np.isinf(best):
        assert np.isinf(value) and np.isinf(twin) and np.isinf(dp)
        return
    assert value == pytest.approx(best, rel=1e-12)
    assert twin == pytest.approx(best, rel=1e-12)
    assert value == pytest.approx(dp, rel=1e-12)
    assert bounds[0] == 0 and bounds[-1] == n and np.all(np.diff(bounds) >= 0)
    worst = max(ref.route_cost(cost, [0, *tour[a:b], 0]) for a, b in zip(bounds[:-1], bounds[1:]) if b > a)
    assert worst == pytest.approx(value, rel=1e-12) and worst <= limit


def test_split_auto_falls_back_to_the_dp_on_non_metric_costs():
    rng = np.random.default_rng(3)
    for _ in range(30):
        n, m = int(rng.integers(2, 8)), int(rng.integers(1, 4))
        c = rng.uniform(1, 10, size=(n + 1, n + 1))
        cost = np.triu(c, 1) + np.triu(c, 1).T
        cost[0, 1:] = cost[1:, 0] = rng.uniform(0.1, 30, size=n)  # breaks monotonicity often
        tour = rng.permutation(n).astype(np.int64) + 1
        value, _ = split_auto(frozen(cost), tour, m, np.inf)
        assert value == pytest.approx(brute_force_split(cost, list(tour), m), rel=1e-12)


def _feasible_limit(cost, giant, m, rng):
    """An endurance limit that the giant tour's best split just meets (up to 20 % above
    its value), so that the limited draws are feasible."""
    best, _ = split_auto(cost, giant, m, np.inf)
    return float(best) * (1 + 1e-9 + 0.2 * rng.random())


def _routes_of(cost, giant, bounds, m):
    routes, lens, *_ = load_routes(cost, giant, bounds, m)
    return [list(routes[r, 1 : lens[r] + 1]) for r in range(m)]


def _searchable(n, m, seed, limited):  # type: ignore[no-untyped-def]
    """A random mission's cost matrix, a giant tour, an endurance limit (inf unless
    ``limited``), the tour's best split within it, 5-neighbour lists and a scan order."""
    rng = np.random.default_rng(seed)
    cost = random_mission(rng, n, m).cost_matrix()
    giant = rng.permutation(n).astype(np.int64) + 1
    limit = _feasible_limit(cost, giant, m, rng) if limited else np.inf
    value, bounds = split_auto(cost, giant, m, limit)
    assert np.isfinite(value)
    neigh = neighbour_lists(cost, 5)
    order = rng.permutation(n).astype(np.int64) + 1
    return rng, cost, giant, limit, bounds, neigh, order


@settings(max_examples=40, deadline=None)
@given(st.integers(2, 14), st.integers(1, 4), seeds, st.booleans())
@example(8, 4, 19, False)  # a reversal tie broken differently by rounding, before the fix
@example(8, 4, 8529, False)
def test_local_search_matches_its_twin(n, m, seed, limited):
    _, cost, giant, limit, bounds, neigh, order = _searchable(n, m, seed, limited)
    start = _routes_of(cost, giant, bounds, m)
    arrays = load_routes(cost, giant, bounds, m)
    local_search(cost, neigh, *arrays, order, limit, 10**6)
    got = _sound_routes(cost, arrays, m, n, limit)
    assert got == ref.local_search(cost, neigh, start, list(order), limit)
    # never worse than the start in (makespan, total)
    before = [ref.route_cost(cost, [0, *t, 0]) for t in start]
    rcost = arrays[3]
    assert (rcost.max(), rcost.sum()) <= (max(before) + 1e-9, sum(before) + 1e-9)


def _sound_routes(cost, arrays, m, n, limit):  # type: ignore[no-untyped-def]
    """The routes of the kernel's arrays, after checking their bookkeeping: every target
    served once, route costs and positions consistent, every route within the limit."""
    routes, lens, _pre, rcost, route_of, pos = arrays
    got = [[int(x) for x in routes[r, 1 : lens[r] + 1]] for r in range(m)]
    assert sorted(t for r in got for t in r) == list(range(1, n + 1))
    for r in range(m):
        assert rcost[r] == pytest.approx(ref.route_cost(cost, [0, *got[r], 0]), rel=1e-12)
        assert rcost[r] <= limit
        for q, node in enumerate(got[r]):
            assert route_of[node] == r and pos[node] == q + 1
    return got


@settings(max_examples=40, deadline=None)
@given(st.integers(2, 40), st.integers(1, 4), seeds, st.integers(1, 7), st.booleans())
def test_local_search_in_parts_honours_the_scan_budget_and_makes_the_same_moves(
        n, m, seed, budget, limited):
    _, cost, giant, limit, bounds, neigh, order = _searchable(n, m, seed, limited)
    whole = load_routes(cost, giant, bounds, m)
    want_moves = local_search(cost, neigh, *whole, order, limit, 10**6)
    parts = load_routes(cost, giant, bounds, m)
    paused = search_state(parts[0], parts[1], parts[3], n + 1)
    state = paused[0]
    assert local_search_resume(cost, neigh, *parts, order, limit, 10**6, 0, *paused) == 0
    assert state[SCANS] == 0 and state[DONE] == 0
    moves = calls = 0
    while state[DONE] == 0:
        scans = state[SCANS]
        moves += local_search_resume(cost, neigh, *parts, order, limit, 10**6, budget, *paused)
        assert 0 < state[SCANS] - scans <= budget
        calls += 1
    # at least one full pass of n targets, in parts of at most ``budget``
    assert state[SCANS] >= n and calls >= state[SCANS] // budget
    assert moves == want_moves
    assert _sound_routes(cost, parts, m, n, limit) == _sound_routes(cost, whole, m, n, limit)
    # a move budget ends it too, after the target whose scan reached it
    capped = load_routes(cost, giant, bounds, m)
    paused = search_state(capped[0], capped[1], capped[3], n + 1)
    made = local_search_resume(cost, neigh, *capped, order, limit, 1, budget, *paused)
    assert made <= neigh.shape[1] + 1
    _sound_routes(cost, capped, m, n, limit)


@settings(max_examples=60, deadline=None)
@given(st.integers(2, 30), st.integers(1, 4), seeds, st.booleans())
def test_local_search_from_active_targets_matches_its_twin(n, m, seed, limited):
    rng, cost, giant, limit, bounds, neigh, order = _searchable(n, m, seed, limited)
    # nothing active: nothing moves
    arrays = load_routes(cost, giant, bounds, m)
    copy = [a.copy() for a in arrays]
    assert local_search_active(cost, neigh, *arrays, order, limit, 10**6,
                               np.zeros(n + 1, dtype=np.bool_)) == 0
    assert all(np.array_equal(a, b) for a, b in zip(arrays, copy, strict=True))
    # some targets active: a sound solution, never worse, every route within the limit
    active = rng.random(n + 1) < 0.3
    active[0] = False
    start = _routes_of(cost, giant, bounds, m)
    want = ref.local_search(cost, neigh, start, list(order), limit,
                            active=np.flatnonzero(active).tolist())
    local_search_active(cost, neigh, *arrays, order, limit, 10**6, active)
    assert _sound_routes(cost, arrays, m, n, limit) == want
    rcost = arrays[3]
    before = copy[3]
    assert (rcost.max(), rcost.sum()) <= (before.max() + 1e-9, before.sum() + 1e-9)


@settings(max_examples=50, deadline=None)
@given(st.integers(1, 30), seeds)
def test_order_crossover_matches_twin(n, seed):
    rng = np.random.default_rng(seed)
    p1 = rng.permutation(n).astype(np.int64) + 1
    p2 = rng.permutation(n).astype(np.int64) + 1
    a, b = sorted(int(x) for x in rng.integers(0, n, size=2))
    child = order_crossover(p1, p2, a, b)
    assert list(child) == ref.order_crossover(list(p1), list(p2), a, b)
    assert sorted(child) == list(range(1, n + 1))
    assert list(child[a : b + 1]) == list(p1[a : b + 1])


@settings(max_examples=50, deadline=None)
@given(st.integers(1, 20), st.integers(1, 4), seeds)
def test_broken_pairs_matches_twin(n, m, seed):
    rng = np.random.default_rng(seed)
    cost = frozen(np.zeros((n + 1, n + 1)))

    def solution():
        giant = rng.permutation(n).astype(np.int64) + 1
        cuts = np.sort(rng.integers(0, n + 1, size=m - 1))
        bounds = np.concatenate([[0], cuts, [n]]).astype(np.int64)
        routes, lens, *_ = load_routes(cost, giant, bounds, m)
        return routes, lens, [list(routes[r, 1 : lens[r] + 1]) for r in range(m)]

    r1, l1, t1 = solution()
    r2, l2, t2 = solution()
    s1, p1 = route_links(r1, l1, n + 1)
    s2, p2 = route_links(r2, l2, n + 1)
    nodes = np.arange(1, n + 1, dtype=np.int64)
    assert broken_pairs(s1, p1, s2, p2, nodes) == ref.broken_pairs(t1, t2)
    assert broken_pairs(s1, p1, s1, p1, nodes) == 0


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 25), seeds)
def test_nearest_neighbour_matches_twin(n, seed):
    rng = np.random.default_rng(seed)
    cost = random_mission(rng, n, 1).cost_matrix()
    start = int(rng.integers(0, n + 1))
    assert list(nearest_neighbour(cost, start)) == ref.nearest_neighbour(cost, start)


@settings(max_examples=40, deadline=None)
@given(st.integers(2, 25), st.integers(1, 5), seeds, st.booleans())
def test_mtree_matches_twin(n, k, seed, twice):
    rng = np.random.default_rng(seed)
    cost = random_mission(rng, n, 1).cost_matrix()
    pi = rng.normal(0, 1, size=n + 1)
    degree = np.zeros(n + 1, dtype=np.int64)
    k = 1 if not twice else min(k, n)
    value = mtree_value(cost, pi, k, twice, degree)
    assert value == pytest.approx(ref.mtree_value(cost, pi, k, twice), rel=1e-9, abs=1e-9)
    assert degree[1:].sum() == 2 * (n - k) + 2 * k
