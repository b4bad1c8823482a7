"""The open-start local search on a random case, with its plain-Python twin's answer: the
re-plan tests run a few dozen, ``benchmarks/twin_check.py`` runs thousands."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sprayplan._kernels import reference_memetic as ref
from sprayplan._kernels.local_search import local_search
from sprayplan._kernels.routes import refresh_route
from sprayplan.routing import neighbour_lists


@dataclass(frozen=True)
class OpenStartCase:
    """Routes from virtual start nodes ``starts`` (n+1..n+a) to the base, before (``tours``)
    and after the kernel's search (``got``, ``routes`` and ``rcost`` its arrays), and what
    the twin finds from the same tours (``want``)."""

    cost: np.ndarray
    starts: list[int]
    tours: list[list[int]]
    routes: np.ndarray
    rcost: np.ndarray
    got: list[list[int]]
    want: list[list[int]]


def open_start_case(rng: np.random.Generator, base_cost: np.ndarray, a: int) -> OpenStartCase:
    """``a`` routes over ``base_cost``'s targets, each from its own start node: a copy of a
    random node's costs plus an offset, so equal-cost moves (ties) are common."""
    n = len(base_cost) - 1
    size = n + 1 + a
    cost = np.full((size, size), 1e12)
    cost[: n + 1, : n + 1] = base_cost
    for r in range(a):
        row = rng.uniform(0, 2) + base_cost[int(rng.integers(0, n + 1))]
        cost[n + 1 + r, : n + 1] = cost[: n + 1, n + 1 + r] = row
        cost[n + 1 + r, n + 1 + r] = 0.0
    cost.setflags(write=False)  # read-only, as the re-planner's (one compiled signature)
    perm = rng.permutation(n) + 1
    cuts = np.sort(rng.integers(0, n + 1, size=a - 1))
    tours = [list(map(int, t)) for t in np.split(perm, cuts)]
    k = min(5, n - 1)
    neigh = np.zeros((size, k), dtype=np.int64)
    neigh[: n + 1] = neighbour_lists(np.ascontiguousarray(base_cost), k)
    routes = np.zeros((a, n + 2), dtype=np.int64)
    lens = np.zeros(a, dtype=np.int64)
    pre = np.zeros((a, n + 2))
    rcost = np.zeros(a)
    route_of = np.full(size, -1, dtype=np.int64)
    pos = np.zeros(size, dtype=np.int64)
    for r, t in enumerate(tours):
        routes[r, : len(t) + 2] = [n + 1 + r, *t, 0]
        lens[r] = len(t)
        refresh_route(cost, routes, lens, pre, rcost, route_of, pos, r)
    order = (rng.permutation(n) + 1).astype(np.int64)
    local_search(cost, neigh, routes, lens, pre, rcost, route_of, pos, order, math.inf, 10**6)
    got = [[int(x) for x in routes[r, 1 : lens[r] + 1]] for r in range(a)]
    starts = [n + 1 + r for r in range(a)]
    want = ref.local_search(cost, neigh, tours, list(order), math.inf, starts)
    return OpenStartCase(cost, starts, tours, routes, rcost, got, want)
