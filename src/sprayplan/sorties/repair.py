"""The last step of every solve: sorties checked by the times the drone really flies.

Solvers search on cost matrices, which charge every stop the mean turn (90°); a sortie's
real time (``Plan.sortie_time``: the real turn at every stop) may differ. A sortie whose
real time breaks its drone's endurance less reserve is cut here into the fewest, then
quickest, contiguous pieces that each fit (each flown in its quicker direction); a piece
the drone did not fly before goes to the drone that then finishes first among those whose
battery and tank it fits.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence

from ..plan import Plan, Route, Sortie

log = logging.getLogger("sprayplan")
TOL = 1e-9  # relative, as the validator's endurance check allows


def _fits(plan: Plan, drone: int, sortie: Sequence[int]) -> tuple[bool, float, Sortie]:
    """(within the battery and tank, real working time, quicker direction) of a sortie."""
    d = plan.mission.drones[drone]
    best: tuple[float, Sortie] | None = None
    for s in (tuple(sortie), tuple(reversed(sortie))):
        t = sum(plan.sortie_time(drone, s))
        if best is None or t < best[0] * (1 - 1e-12):
            best = (t, s)
        if len(sortie) < 2:
            break
    assert best is not None
    lim = d.sortie_limit
    ok = lim is None or best[0] <= lim * (1 + TOL) + TOL
    if d.tank is not None:
        ok = ok and plan.sortie_litres(sortie) <= d.tank * (1 + TOL) + TOL
    return ok, best[0], best[1]


def cut(plan: Plan, drone: int, sortie: Sequence[int]) -> list[Sortie]:
    """The fewest contiguous pieces of ``sortie`` that each fit ``drone`` by real times,
    the least total time among them (each piece in its quicker direction)."""
    s = tuple(sortie)
    n = len(s)
    # best[j] = (pieces, time, cut before j) over the first j targets
    best: list[tuple[float, float, int]] = [(0.0, 0.0, -1)] + [(math.inf, math.inf, -1)] * n
    pieces: dict[tuple[int, int], Sortie] = {}
    for j in range(1, n + 1):
        for i in range(j - 1, -1, -1):
            if best[i][0] == math.inf:
                continue
            ok, t, oriented = _fits(plan, drone, s[i:j])
            if not ok:
                continue
            cand = (best[i][0] + 1, best[i][1] + t, i)
            if cand[:2] < best[j][:2]:
                best[j] = cand
                pieces[(i, j)] = oriented
    if best[n][0] == math.inf:
        raise ValueError("a single target does not fit its drone")
    out: list[Sortie] = []
    j = n
    while j > 0:
        i = best[j][2]
        out.append(pieces[(i, j)])
        j = i
    return out[::-1]


def fit_true_times(plan: Plan) -> Plan:
    """``plan`` with every sortie within its drone's limits by the real flown times (see the
    module docstring); the plan itself when every sortie already fits."""
    mission = plan.mission
    if not mission.has_limits or not any(d.flies_vehicle for d in mission.drones):
        return plan
    routes = [list(r.sorties) for r in plan.routes]
    spare: list[tuple[int, Sortie]] = []
    for r in plan.routes:
        kept: list[Sortie] = []
        lim = mission.drones[r.drone].sortie_limit
        for s in r.sorties:
            if lim is None or sum(plan.sortie_time(r.drone, s)) <= lim * (1 + TOL) + TOL:
                kept.append(s)  # flown as it is (the tank is the solver's, met already)
                continue
            parts = cut(plan, r.drone, s)
            kept.append(parts[0])
            spare += [(r.drone, p) for p in parts[1:]]
        routes[r.drone] = kept
    if not spare:
        return plan

    def work(k: int) -> float:
        d = mission.drones[k]
        return sum(sum(plan.sortie_time(k, s)) for s in routes[k]) \
            + d.swap_time * max(len(routes[k]) - 1, 0)

    for owner, piece in sorted(spare, key=lambda x: -sum(plan.sortie_time(x[0], x[1]))):
        choice: tuple[float, int, Sortie] | None = None
        for k in range(mission.m):
            ok, t, oriented = _fits(plan, k, piece)
            if not ok:
                continue
            end = work(k) + t + (mission.drones[k].swap_time if routes[k] else 0.0)
            if choice is None or end < choice[0] - 1e-9 or (abs(end - choice[0]) <= 1e-9
                                                               and k == owner):
                choice = (end, k, oriented)
        if choice is None:  # it fits its own drone, as cut made it
            choice = (0.0, owner, piece)
        routes[choice[1]].append(choice[2])
    log.info("%d sortie piece(s) added: their real turns put sorties over the battery limit",
             len(spare))
    info = dict(plan.info)
    info["true_time_cuts"] = len(spare)
    return plan.derived(tuple(Route(k, tuple(routes[k])) for k in range(mission.m)),
                        plan.lower_bound, info)
