"""Ruin and recreate on the route arrays of ``routes.py``: remove a set of targets, then
put them back one by one, each at its cheapest position (the memetic ILS step).

A target goes next to one of its granular neighbours still in a route (before or after
it), or anywhere when none is or no such position keeps its route within the endurance
``limit``; among the positions whose route stays within ``ref`` (the makespan before the
ruin) the smallest added cost wins, else the position whose route ends shortest. Ties go
to the first candidate: the neighbours' "before" positions in list order, then their
"after" positions; without neighbours, route by route, front to back. The plain-Python
twin is ``reference_insert.py``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .routes import refresh_route


@njit(cache=True)
def _place(cost: np.ndarray, routes: np.ndarray, lens: np.ndarray, rcost: np.ndarray,
           x: int, r: int, q: int, limit: float, ref: float, best: np.ndarray) -> None:
    """Score inserting x between positions q and q + 1 of route r into ``best``
    (kind, score, route, position; kind 1: within ref by the added cost, 0: by the end)."""
    a = routes[r, q]
    b = routes[r, q + 1]
    delta = cost[a, x] + cost[x, b] - cost[a, b]
    new = rcost[r] + delta
    if not new <= limit:
        return
    if new <= ref:
        if best[0] < 1 or delta < best[1]:
            best[0], best[1], best[2], best[3] = 1.0, delta, r, q
    elif best[0] < 0 or (best[0] == 0 and new < best[1]):
        best[0], best[1], best[2], best[3] = 0.0, new, r, q


@njit(cache=True)
def insert_cheapest(cost: np.ndarray, neigh: np.ndarray, routes: np.ndarray, lens: np.ndarray,
                    pre: np.ndarray, rcost: np.ndarray, route_of: np.ndarray, pos: np.ndarray,
                    x: int, ref: float, limit: float) -> bool:
    """Insert target x (in no route) at its cheapest position (see the module); False
    when no position keeps its route within ``limit``."""
    best = np.array([-1.0, 0.0, 0.0, 0.0])
    near = 0
    for v in neigh[x]:
        if route_of[v] >= 0:
            near += 1
            _place(cost, routes, lens, rcost, x, route_of[v], pos[v] - 1, limit, ref, best)
    for v in neigh[x]:
        if route_of[v] >= 0:
            _place(cost, routes, lens, rcost, x, route_of[v], pos[v], limit, ref, best)
    if best[0] < 0:
        for r in range(lens.shape[0]):
            for q in range(lens[r] + 1):
                _place(cost, routes, lens, rcost, x, r, q, limit, ref, best)
    if best[0] < 0:
        return False
    r, q = int(best[2]), int(best[3])
    ln = lens[r]
    for i in range(ln + 2, q + 1, -1):
        routes[r, i] = routes[r, i - 1]
    routes[r, q + 1] = x
    lens[r] = ln + 1
    refresh_route(cost, routes, lens, pre, rcost, route_of, pos, r)
    return True


@njit(cache=True)
def ruin_recreate(cost: np.ndarray, neigh: np.ndarray, routes: np.ndarray, lens: np.ndarray,
                  pre: np.ndarray, rcost: np.ndarray, route_of: np.ndarray, pos: np.ndarray,
                  gone: np.ndarray, order: np.ndarray, ref: float, limit: float,
                  active: np.ndarray) -> bool:
    """Remove the targets ``gone`` from their routes, then insert them in ``order`` (a
    permutation of ``gone``) cheapest first. Marks in ``active`` the targets whose links
    changed (the removed ones and their old and new neighbours, never the base). False
    (arrays partly rebuilt) when a target fits nowhere within ``limit``."""
    out = np.zeros(route_of.shape[0], dtype=np.bool_)
    touched = np.zeros(lens.shape[0], dtype=np.bool_)
    for x in gone:
        out[x] = True
        touched[route_of[x]] = True
    for r in range(lens.shape[0]):
        if not touched[r]:
            continue
        ln = lens[r]
        k = 0
        for i in range(1, ln + 1):
            node = routes[r, i]
            if out[node]:
                active[routes[r, i - 1]] = True
                active[routes[r, i + 1]] = True
            else:
                k += 1
                routes[r, k] = node
        routes[r, k + 1] = 0
        lens[r] = k
        refresh_route(cost, routes, lens, pre, rcost, route_of, pos, r)
    for x in gone:
        route_of[x] = -1
    for x in order:
        if not insert_cheapest(cost, neigh, routes, lens, pre, rcost, route_of, pos, x, ref, limit):
            return False
        r, p = route_of[x], pos[x]
        active[routes[r, p - 1]] = True
        active[routes[r, p + 1]] = True
        active[x] = True
    active[0] = False
    return True
