"""Giant tours: the nearest-neighbour construction, the order crossover, route edges and
the broken-pairs distance between solutions."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def nearest_neighbour(cost: np.ndarray, start: int) -> np.ndarray:
    """Target nodes in nearest-neighbour order from node ``start`` (0 = the base; a target
    node opens the order itself); ties go to the lower node id."""
    size = cost.shape[0]
    free = np.ones(size, dtype=np.bool_)
    free[0] = False
    out = np.empty(size - 1, dtype=np.int64)
    q = 0
    cur = start
    if start > 0:
        free[start] = False
        out[0] = start
        q = 1
    while q < size - 1:
        best = np.inf
        nxt = -1
        for v in range(1, size):
            if free[v] and cost[cur, v] < best:
                best = cost[cur, v]
                nxt = v
        free[nxt] = False
        out[q] = nxt
        cur = nxt
        q += 1
    return out


@njit(cache=True)
def order_crossover(p1: np.ndarray, p2: np.ndarray, a: int, b: int) -> np.ndarray:
    """OX: keep p1[a..b] in place, fill the rest with p2's order starting after b (cyclic)."""
    n = p1.shape[0]
    child = np.empty(n, dtype=np.int64)
    used = np.zeros(n + 1 if n == 0 else max(p1.max(), p2.max()) + 1, dtype=np.bool_)
    for q in range(a, b + 1):
        child[q] = p1[q]
        used[p1[q]] = True
    at = (b + 1) % n
    for q in range(n):
        x = p2[(b + 1 + q) % n]
        if not used[x]:
            child[at] = x
            at = (at + 1) % n
    return child


@njit(cache=True)
def route_links(routes: np.ndarray, lens: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
    """succ and pred of every node along its route (0 = the base); arrays of length ``size``."""
    succ = np.zeros(size, dtype=np.int64)
    pred = np.zeros(size, dtype=np.int64)
    for r in range(routes.shape[0]):
        for i in range(1, lens[r] + 1):
            node = routes[r, i]
            succ[node] = routes[r, i + 1]
            pred[node] = routes[r, i - 1]
    return succ, pred


@njit(cache=True)
def broken_pairs(succ1: np.ndarray, pred1: np.ndarray, succ2: np.ndarray, pred2: np.ndarray,
                 nodes: np.ndarray) -> int:
    """How many edges of solution 1 (node -> succ, and base -> first) solution 2 lacks."""
    broken = 0
    for q in range(nodes.shape[0]):
        j = nodes[q]
        if succ1[j] != succ2[j] and succ1[j] != pred2[j]:
            broken += 1
        if pred1[j] == 0 and pred2[j] != 0 and succ2[j] != 0:
            broken += 1
    return broken
