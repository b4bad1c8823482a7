"""The fewest routes a tour can be cut into when no route may work more than a limit.

Route [i, j) of the tour costs base[i] + legs[i..j-2] + base[j-1] (``base`` by tour
position: the symmetric cost of the leg between the base and that target, spray folded
in). With P the prefix sums of ``legs`` it is (base[i] - P[i]) + (P[j-1] + base[j-1]), a
sum of a start term and an end term, so the least count of routes ending at j is one more
than the least count over the starts i < j whose start term is small enough: a prefix
minimum over start terms in sorted order (a Fenwick tree). O(n log n); exact. Bisection
on the limit then gives the min-max cut into at most m routes.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def fewest_routes(legs: np.ndarray, base: np.ndarray, limit: float,
                  rtol: float) -> tuple[int, np.ndarray]:
    """(least number of routes, start of each in tour positions, ascending) of a cut of
    the tour into routes each within ``limit``; (0, empty) when some target fits no route."""
    n = base.shape[0]
    lim = limit * (1.0 + rtol) + rtol
    prefix = np.zeros(n)
    for q in range(1, n):
        prefix[q] = prefix[q - 1] + legs[q - 1]
    start = base - prefix  # start term of a route from position i
    order = np.argsort(start, kind="mergesort")
    rank = np.empty(n, dtype=np.int64)
    for r in range(n):
        rank[order[r]] = r
    keys = start[order]
    big = n + 1
    tree = np.full(n + 1, big, dtype=np.int64)  # Fenwick prefix minimum of counts
    arg = np.full(n + 1, -1, dtype=np.int64)
    count = np.full(n + 1, big, dtype=np.int64)
    back = np.full(n + 1, -1, dtype=np.int64)
    count[0] = 0
    r = rank[0] + 1  # position 0 starts the first route
    while r <= n:
        tree[r] = 0
        arg[r] = 0
        r += r & (-r)
    for j in range(1, n + 1):
        end = prefix[j - 1] + base[j - 1]
        # starts with start term <= lim - end: ranks below the first key above it
        hi = np.searchsorted(keys, lim - end, side="right")
        best = big
        at = -1
        r = hi
        while r > 0:
            if tree[r] < best or (tree[r] == best and arg[r] > at):
                best = tree[r]
                at = arg[r]
            r -= r & (-r)
        if best < big:
            count[j] = best + 1
            back[j] = at
        if j < n and count[j] < big:  # position j starts a route after a cut at j
            r = rank[j] + 1
            c = count[j]
            while r <= n:
                if c < tree[r] or (c == tree[r] and j > arg[r]):
                    tree[r] = c
                    arg[r] = j
                r += r & (-r)
    if count[n] >= big:
        return 0, np.zeros(0, dtype=np.int64)
    k = int(count[n])
    starts = np.empty(k, dtype=np.int64)
    e = n
    q = k - 1
    while e > 0:
        e = back[e]
        starts[q] = e
        q -= 1
    return k, starts
