"""Sorties to drones, then targets between the drones: the makespan schedule of the
sorties (``sorties/schedule.assign``), after which single targets move out of the
busiest drone's sorties into neighbouring sorties of other drones while that lowers the
larger load of the two (``_kernels/balance.best_relocation``). With many sorties of
similar length the schedule alone leaves whole sorties' worth of idle time on some
drones; these moves even it out at the cost of a little total work."""

from __future__ import annotations

from typing import Any

import numpy as np

from .._kernels import cvrp
from .._kernels.balance import best_relocation as _best_relocation
from ..sorties.schedule import assign, loads

best_relocation: Any = _best_relocation
rebuild: Any = cvrp.rebuild


def balanced(sol: Any, m: int, swap: float, limit: float, tank: float, dose: np.ndarray,
             near: np.ndarray, ncost: np.ndarray, base: np.ndarray, rtol: float,
             max_moves: int = 2000, turns: tuple[np.ndarray, float, float] | None = None,
             groups: list[list[int]] | None = None) -> tuple[float, list[list[list[int]]]]:
    """(makespan, sorties per drone) of ``sol`` (a ``solve.Sortied``, changed in place):
    scheduled (``groups``: the drones' sorties, indices among the non-empty ones, instead),
    then balanced by target moves (at most ``max_moves``); ``turns``: the kernels' turn
    arguments (``solve.turn_model``), None for none."""
    n = sol.n
    xy, delay, home = (np.zeros((1, 2)), 0.0, 0.0) if turns is None else turns
    routes = [r for r in range(len(sol.rwork)) if sol.rsize[r]]
    dur = [float(sol.rwork[r]) for r in routes]
    if groups is None:
        groups = assign(dur, m, swap)
    drone_of = np.full(len(sol.rwork), -1, dtype=np.int64)
    for d, g in enumerate(groups):
        for i in g:
            drone_of[routes[i]] = d
    load = np.asarray(loads(dur, groups, swap), dtype=np.float64)
    mine = [[routes[i] for i in g] for g in groups]
    for _ in range(max_moves):
        top = int(np.argmax(load))
        cands = np.asarray([t for r in mine[top] for t in members(sol, r)], dtype=np.int64)
        if cands.size == 0:
            break
        span, u, a, b = best_relocation(cands, top, drone_of, load, n, sol.succ, sol.pred,
                                        sol.route, sol.legc, sol.turnc, sol.rwork,
                                        sol.rload, sol.rsize, dose, near, ncost, base, xy,
                                        delay, home, limit, tank, rtol)
        if not span < load[top] * (1 - 1e-12):
            break
        r, rv = int(sol.route[u]), int(sol.route[a])
        before = sol.rwork[r], sol.rwork[rv]
        pu, su = sol.pred[u], sol.succ[u]
        sol.succ[pu], sol.pred[su] = su, pu
        sol.succ[a], sol.pred[u], sol.succ[u], sol.pred[b] = u, a, b, u
        for x in (r, rv):
            rebuild(x, n, *sol.arrays(), dose, near, ncost, base, xy, delay, home)
        load[top] += sol.rwork[r] - before[0]
        load[drone_of[rv]] += sol.rwork[rv] - before[1]
    per_drone = [[members(sol, r) for r in rs if sol.rsize[r]] for rs in mine]
    return float(load.max()), per_drone


def members(sol: Any, r: int) -> list[int]:
    """Targets of sortie r in flight order."""
    d = sol.n + r
    x, out = int(sol.succ[d]), []
    while x != d:
        out.append(x)
        x = int(sol.succ[x])
    return out
