"""Plain-Python twin of ``insert.py`` (ruin and recreate), on routes as lists of targets
(no base). Slow; for tests."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def _cost(cost: np.ndarray, route: Sequence[int]) -> float:
    nodes = [0, *route, 0]
    return float(sum(cost[a, b] for a, b in zip(nodes[:-1], nodes[1:], strict=False)))


def insert_cheapest(cost: np.ndarray, neigh: np.ndarray, routes: list[list[int]], x: int,
                    ref: float, limit: float) -> bool:
    """Insert x into ``routes`` (in place) at its cheapest position; False if none fits."""
    where = {v: (r, i + 1) for r, route in enumerate(routes) for i, v in enumerate(route)}
    near = [where[int(v)] for v in neigh[x] if int(v) in where]
    cands = [(r, p - 1) for r, p in near] + [(r, p) for r, p in near]
    every = [(r, q) for r, route in enumerate(routes) for q in range(len(route) + 1)]
    for group in (cands, every):
        scored = []  # (kind, score, index): kind 0 within ref by the added cost, 1 by the end
        for i, (r, q) in enumerate(group):
            nodes = [0, *routes[r], 0]
            a, b = nodes[q], nodes[q + 1]
            delta = cost[a, x] + cost[x, b] - cost[a, b]
            new = _cost(cost, routes[r]) + delta
            if new <= limit:
                scored.append((0, delta, i) if new <= ref else (1, new, i))
        if scored:
            r, q = group[min(scored)[2]]
            routes[r].insert(q, x)
            return True
    return False


def ruin_recreate(cost: np.ndarray, neigh: np.ndarray, routes: list[list[int]],
                  gone: Sequence[int], order: Sequence[int], ref: float,
                  limit: float) -> tuple[bool, set[int]]:
    """Remove ``gone``, insert them in ``order`` (routes changed in place); whether all fit,
    and the targets whose links changed (removed ones, their old and new neighbours)."""
    out = set(gone)
    active: set[int] = set()
    for k, route in enumerate(routes):
        nodes = [0, *route, 0]
        for i in range(1, len(nodes) - 1):
            if nodes[i] in out:
                active.update((nodes[i - 1], nodes[i + 1]))
        routes[k] = [v for v in route if v not in out]
    for x in order:
        if not insert_cheapest(cost, neigh, routes, x, ref, limit):
            return False, active - {0}
        for route in routes:
            if x in route:
                nodes = [0, *route, 0]
                i = nodes.index(x)
                active.update((nodes[i - 1], x, nodes[i + 1]))
    return True, active - {0}
