"""Balancing the drones' loads at the target level: the best single relocation of a
target out of the busiest drone's sorties into a sortie of another drone.

Arrays as in ``cvrp.py`` (the linked form); ``drone_of[r]`` is the drone flying sortie
r, ``load[d]`` a drone's working time (its sorties' costs + swaps between them).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .cvrp import insertion_turns, leg, removal_turns


@njit(cache=True)
def best_relocation(cands: np.ndarray, top: int, drone_of: np.ndarray, load: np.ndarray,
                    n: int, succ: np.ndarray, pred: np.ndarray, route: np.ndarray,
                    legc: np.ndarray, turnc: np.ndarray, rwork: np.ndarray,
                    rload: np.ndarray, rsize: np.ndarray, dose: np.ndarray,
                    near: np.ndarray, ncost: np.ndarray, base: np.ndarray, xy: np.ndarray,
                    delay: float, home: float, limit: float, tank: float,
                    rtol: float) -> tuple[float, int, int, int]:
    """(span, u, a, b): moving target u (one of ``cands``, all in drone ``top``'s
    sorties, none alone in its sortie) between a and b (b = succ[a]) in a sortie of
    another drone gives those two drones the larger load ``span``, the least over every
    such move whose legs are known and that keeps both sorties within limit and tank
    (turn terms as ``cvrp.turn_at``'s);
    (inf, -1, -1, -1) when there is none. Ties: the first in ``cands`` order, then
    neighbour order, then after v before before v."""
    k = near.shape[1]
    lim = limit * (1.0 + rtol) + rtol
    cap = tank * (1.0 + rtol) + rtol
    best = np.inf
    bu = -1
    ba = -1
    bb = -1
    for t in range(cands.shape[0]):
        u = cands[t]
        r = route[u]
        if rsize[r] < 2:
            continue
        pu = pred[u]
        su = succ[u]
        c = leg(pu, su, n, near, ncost, base)
        if c < 0.0:
            continue
        shed = c - legc[pu] - legc[u] + removal_turns(u, n, succ, pred, turnc, xy, delay, home)
        if rwork[r] + shed > lim:
            continue
        left = load[top] + shed
        for q in range(k):
            v = near[u, q]
            if v < 0:
                continue
            rv = route[v]
            dv = drone_of[rv]
            if dv == top or rv == r:
                continue
            if rload[rv] + dose[u] > cap:
                continue
            for side in range(2):
                a = v if side == 0 else pred[v]
                b = succ[v] if side == 0 else v
                c_au = ncost[u, q] if side == 0 else leg(a, u, n, near, ncost, base)
                c_ub = leg(u, b, n, near, ncost, base) if side == 0 else ncost[u, q]
                if c_au < 0.0 or c_ub < 0.0:
                    continue
                d = c_au + c_ub - legc[a] + insertion_turns(u, a, b, n, succ, pred, turnc,
                                                            xy, delay, home)
                if rwork[rv] + d > lim:
                    continue
                span = max(left, load[dv] + d)
                if span < best:
                    best = span
                    bu = u
                    ba = a
                    bb = b
    return best, bu, ba, bb
