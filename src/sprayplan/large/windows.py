"""Windows of a mixed-fleet part's sorties cut anew (as ``solve.recut``, on the part's own
costs, turns and limits, in local ids; each stop's turn on the window's own points):
the sorties around a random target along the
part's rows, their targets joined as they fly or in the order of either strip tour, split
by ``split_turned`` and kept when that lowers the part's total work + swaps; then the
local search around them. The uniform fleet's search (``solve.py``) gains most of its
improvements at scale this way."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .._kernels.split_sparse import split_turned, tour_turns
from .solve import RTOL, WINDOW, _around, known_legs, linked, local_search, replace
from .strips import Rows, joined, pick_window


def split_window(part: Any, tour: np.ndarray) -> tuple[float, list[list[int]]] | None:
    """(total work + swaps, sorties) of the least split of ``tour`` (local ids) on the
    legs the part's lists know, each stop's turn as the part's kernels count it; None
    when some target fits no sortie."""
    kd = part.kind
    xy, delay, home = part.turns
    w = len(tour)
    if delay == 0.0:
        inner = first = last = single = np.zeros(w)
    else:
        inner, first, last, single = tour_turns(tour, xy, delay, home)
    legs = np.ascontiguousarray(known_legs(tour, part.near, part.ncost))
    value, starts = split_turned(tour, legs, part.base, part.dose, inner, first, last, single,
                                 part.limit, kd.tank, kd.swap, RTOL)
    if not math.isfinite(value):
        return None
    bounds = [*starts.tolist(), w]
    return float(value), [tour[a:b].tolist() for a, b in zip(bounds[:-1], bounds[1:])]


def recut_window(part: Any, rows: Rows, rng: np.random.Generator) -> bool:
    """One window of ``part``'s sorties cut anew, in place; True when it gained."""
    sol = part.sol
    n = len(part.ids)
    order, by = pick_window(sol, rows, rng, WINDOW)
    now = float(sum(sol.rwork[r] for r in order)) + part.kind.swap * len(order)
    cut = split_window(part, joined(sol, order, by))
    if cut is None or not cut[0] < now - 1e-9 * max(1.0, now) or \
            not replace(sol, order, cut[1], part.args()[:7]):
        return False
    window = np.asarray([t for c in cut[1] for t in c], dtype=np.int64)
    local_search(_around(window, part.near), 10 * len(window), n, *sol.arrays(), *part.args())
    if np.count_nonzero(sol.rsize == 0) < 2:  # keep empty sorties for the ruin
        sorties = sol.sorties()
        fresh = linked(n, sorties, max(8, len(sorties) // 10))
        part.sol = fresh
        from .mixed import _rebuild

        _rebuild(part)
    return True
