"""Ruin and recreate (``_kernels/insert.py``) against its plain-Python twin and brute force."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sprayplan._kernels import reference_insert as ref
from sprayplan._kernels.insert import insert_cheapest, ruin_recreate
from sprayplan._kernels.routes import load_routes
from sprayplan.routing import neighbour_lists

from .conftest import random_mission

seeds = st.integers(0, 2**31 - 1)


def _case(seed: int, n: int, m: int, k: int):
    rng = np.random.default_rng(seed)
    cost = random_mission(rng, n, m).cost_matrix()
    giant = rng.permutation(n).astype(np.int64) + 1
    cuts = np.sort(rng.integers(0, n + 1, size=m - 1))
    bounds = np.concatenate([[0], cuts, [n]]).astype(np.int64)
    return rng, cost, neighbour_lists(cost, k), giant, bounds


def _lists(routes: np.ndarray, lens: np.ndarray) -> list[list[int]]:
    return [routes[r, 1 : lens[r] + 1].tolist() for r in range(len(lens))]


@settings(max_examples=80, deadline=None)
@given(seeds, st.integers(1, 12), st.integers(1, 4), st.integers(0, 6), st.integers(1, 12),
       st.sampled_from(["none", "ref", "tight"]))
def test_ruin_recreate_matches_twin(seed, n, m, k, drop, bind):
    rng, cost, neigh, giant, bounds = _case(seed, n, m, k)
    arr = load_routes(cost, giant, bounds, m)
    before = _lists(arr[0], arr[1])
    top = float(arr[3].max())
    gone = rng.choice(np.arange(1, n + 1), size=min(drop, n), replace=False).astype(np.int64)
    order = rng.permutation(gone)
    refv = {"none": np.inf, "ref": top, "tight": 0.6 * top}[bind]
    limit = np.inf if bind != "tight" else top * 1.05
    active = np.zeros(n + 1, dtype=np.bool_)
    ok = ruin_recreate(cost, neigh, *arr, gone, order, refv, limit, active)
    twin_routes = [list(r) for r in before]
    twin_ok, twin_active = ref.ruin_recreate(cost, neigh, twin_routes, gone.tolist(),
                                             order.tolist(), refv, limit)
    assert ok == twin_ok
    if not ok:
        return
    routes, lens, _pre, rcost, route_of, pos = arr
    assert _lists(routes, lens) == twin_routes
    assert set(np.flatnonzero(active).tolist()) == twin_active
    assert sorted(v for r in twin_routes for v in r) == list(range(1, n + 1))
    for r in range(m):  # the arrays stay consistent
        nodes = routes[r, : lens[r] + 2]
        assert nodes[0] == 0 and nodes[-1] == 0
        assert rcost[r] <= limit
        assert np.isclose(rcost[r], cost[nodes[:-1], nodes[1:]].sum())
        for i, v in enumerate(nodes[1:-1], start=1):
            assert route_of[v] == r and pos[v] == i


@settings(max_examples=60, deadline=None)
@given(seeds, st.integers(2, 9), st.integers(1, 3))
def test_insert_cheapest_is_the_cheapest_position_when_unbound(seed, n, m):
    """With every target a neighbour and no limit, x goes where it adds least (brute force)."""
    _rng, cost, neigh, giant, bounds = _case(seed, n, m, n)
    x = int(giant[-1])
    arr = load_routes(cost, giant[:-1], np.minimum(bounds, n - 1), m)
    routes = _lists(arr[0], arr[1])
    best = min(cost[a, x] + cost[x, b] - cost[a, b]
               for route in routes for a, b in zip([0, *route], [*route, 0], strict=True))
    before = float(arr[3].sum())
    assert insert_cheapest(cost, neigh, *arr, x, np.inf, np.inf)
    assert np.isclose(float(arr[3].sum()) - before, best)
    assert sorted(v for r in _lists(arr[0], arr[1]) for v in r) == list(range(1, n + 1))


def test_insert_cheapest_fails_when_nothing_fits_the_limit():
    _rng, cost, neigh, giant, _bounds = _case(3, 6, 1, 3)
    arr = load_routes(cost, giant[:-1], np.array([0, 5]), 1)
    limit = float(arr[3][0])  # one route: every insertion lengthens it past this
    assert not insert_cheapest(cost, neigh, *arr, int(giant[-1]), np.inf, limit)
    assert insert_cheapest(cost, neigh, *arr, int(giant[-1]), np.inf, np.inf)
