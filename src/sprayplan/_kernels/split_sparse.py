"""The split of a giant tour into sorties on sparse costs: least total work plus swaps.

Sortie [i, j) of the tour costs base[t_i] + legs[i..j-2] + base[t_{j-1}] (the symmetric
cost, spray folded in) and holds dose[t_i..t_{j-1}]; it must keep within ``limit`` and
``tank``. Every sortie is charged ``swap``: the split minimises total work + swaps, what
a fleet of many sorties per drone spends (the makespan is then set by the scheduler).
O(n L) for sorties of at most L targets; memory O(n).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def split_total(tour: np.ndarray, legs: np.ndarray, base: np.ndarray, dose: np.ndarray,
                limit: float, tank: float, swap: float, rtol: float) -> tuple[float, np.ndarray]:
    """(least total, start of each sortie in tour positions, ascending); total is inf when
    some target fits no sortie. ``legs[q]`` is the cost of tour[q] -> tour[q + 1]."""
    n = tour.shape[0]
    best = np.full(n + 1, np.inf)
    arg = np.full(n + 1, -1, dtype=np.int64)
    best[0] = 0.0
    lim = limit * (1.0 + rtol) + rtol
    cap = tank * (1.0 + rtol) + rtol
    for j in range(1, n + 1):
        last = base[tour[j - 1]]
        path = 0.0
        load = 0.0
        i = j - 1
        while i >= 0:
            load += dose[tour[i]]
            if i < j - 1:
                path += legs[i]
            if load > cap or path > lim:
                break
            work = base[tour[i]] + path + last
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
