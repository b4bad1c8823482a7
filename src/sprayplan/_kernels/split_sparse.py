"""The split of a giant tour into sorties on sparse costs: least total work plus swaps.

Sortie [i, j) of the tour costs base[t_i] + legs[i..j-2] + base[t_{j-1}] (the symmetric
cost, spray folded in) plus its turn terms (``split_turned``: ``inner[q]`` for a stop
with both tour neighbours in the sortie, ``first[i]`` and ``last[j - 1]`` at its ends,
``single[i]`` for a lone target; ``cvrp.turn_at``'s terms, see ``tour_turns``) and holds
dose[t_i..t_{j-1}]; it must keep within ``limit`` and ``tank``. Every sortie is charged
``swap``: the split minimises total work + swaps, what a fleet of many sorties per drone
spends (the makespan is then set by the scheduler). O(n L) for sorties of at most L
targets; memory O(n).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .cvrp import turn_at


@njit(cache=True)
def tour_turns(tour: np.ndarray, xy: np.ndarray, delay: float, home: float
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(inner, first, last, single): the turn terms of each tour position as an inner
    stop, the first or last stop of a sortie, or a sortie's lone target (``xy``: the
    targets' points with the base's in its last row; the tour may be any of them)."""
    n = tour.shape[0]
    b = xy.shape[0] - 1  # the base's id
    inner = np.zeros(n)
    first = np.zeros(n)
    last = np.zeros(n)
    single = np.zeros(n)
    for q in range(n):
        x = tour[q]
        single[q] = turn_at(b, x, b, b, xy, delay, home)
        if q + 1 < n:
            first[q] = turn_at(b, x, tour[q + 1], b, xy, delay, home)
        if q > 0:
            last[q] = turn_at(tour[q - 1], x, b, b, xy, delay, home)
        if 0 < q < n - 1:
            inner[q] = turn_at(tour[q - 1], x, tour[q + 1], b, xy, delay, home)
    return inner, first, last, single


@njit(cache=True)
def split_turned(tour: np.ndarray, legs: np.ndarray, base: np.ndarray, dose: np.ndarray,
                 inner: np.ndarray, first: np.ndarray, last: np.ndarray, single: np.ndarray,
                 limit: float, tank: float, swap: float, rtol: float
                 ) -> tuple[float, np.ndarray]:
    """(least total, start of each sortie in tour positions, ascending); total is inf when
    some target fits no sortie. ``legs[q]`` is the cost of tour[q] -> tour[q + 1] (inf:
    never in one sortie)."""
    n = tour.shape[0]
    best = np.full(n + 1, np.inf)
    arg = np.full(n + 1, -1, dtype=np.int64)
    best[0] = 0.0
    lim = limit * (1.0 + rtol) + rtol
    cap = tank * (1.0 + rtol) + rtol
    for j in range(1, n + 1):
        end = base[tour[j - 1]]
        path = 0.0  # legs and inner turns of positions i + 1 .. j - 2
        load = 0.0
        i = j - 1
        while i >= 0:
            load += dose[tour[i]]
            if i < j - 1:
                path += legs[i]
                if i + 1 < j - 1:
                    path += inner[i + 1]
            if load > cap or path > lim:
                break
            work = base[tour[i]] + path + end
            work += single[i] if i == j - 1 else first[i] + last[j - 1]
            if work <= lim and best[i] < np.inf:
                v = best[i] + work + swap
                if v < best[j]:
                    best[j] = v
                    arg[j] = i
            i -= 1
    if not best[n] < np.inf:
        return np.inf, np.zeros(0, dtype=np.int64)
    count = 0
    e = n
    while e > 0:
        e = arg[e]
        count += 1
    starts = np.empty(count, dtype=np.int64)
    e = n
    q = count - 1
    while e > 0:
        e = arg[e]
        starts[q] = e
        q -= 1
    return float(best[n]), starts


@njit(cache=True)
def split_total(tour: np.ndarray, legs: np.ndarray, base: np.ndarray, dose: np.ndarray,
                limit: float, tank: float, swap: float, rtol: float) -> tuple[float, np.ndarray]:
    """``split_turned`` without turn terms."""
    z = np.zeros(tour.shape[0])
    return split_turned(tour, legs, base, dose, z, z, z, z, limit, tank, swap, rtol)
