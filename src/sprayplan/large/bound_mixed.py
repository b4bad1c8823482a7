"""A lower bound on the makespan of a mixed fleet, or a fleet without limits, in O(n k) memory.

- Farthest target: some drone flies to it and back (the least round trip over the
  types, ``Mission.round_trip_time``; with straight paper legs, a metric).
- Work: every target costs its hold plus a leg out of it (to another target or the
  base), at least the least over the motion classes of its neighbour-list legs, of the
  floor on longer legs (``bound.far_floors``) and of its return leg; every sortie adds
  a take-off, at least the least one. With S sorties at least (``sorties``) the whole
  work W bounds the makespan T through the fleet's capacity: drone k does at most
  max_c min(c L_k, T - (c - 1) s_k) work in T (``bounds._work_capacity``).
- Dominated types: when one type flies like every other drone (one motion class) and
  has the longest sortie limit, the largest tank and the shortest swap, every plan is a
  plan of that type's uniform fleet, whose radial sorties bound (``bound.sortie_bound``)
  holds too.
"""

from __future__ import annotations

import math

import numpy as np

from ..mission import Mission
from .bound import far_floors
from .costs import neighbour_times, top_speed

K = 16


def _ceil(x: float) -> int:
    return max(1, math.ceil(x - 1e-9 * max(1.0, abs(x))))


def least_out(mission: Mission, k: int = K) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(least leg out of each target to another target, least return leg, least take-off
    leg) over the motion classes; flight seconds, (n,) each."""
    reps, _ = mission.motion_classes()
    n = mission.n
    pts = np.asarray(mission.flight_points)
    span = float(np.linalg.norm(np.ptp(pts[1:], axis=0))) if n > 1 else 0.0
    tgt = np.arange(1, n + 1)
    zero = np.zeros(n, dtype=np.int64)
    inter = np.full(n, np.inf)
    home = np.full(n, np.inf)
    up = np.full(n, np.inf)
    for rep in reps:
        if n > 1:
            _near, radius, fwd, back = neighbour_times(mission, rep, k)
            far_t, _ = far_floors(mission, rep, radius, span, np.asarray([1.0]))
            inter = np.minimum(inter, np.minimum(np.minimum(fwd, back).min(axis=1), far_t))
        home = np.minimum(home, mission.leg_times(rep, tgt, zero))
        up = np.minimum(up, mission.leg_times(rep, zero, tgt))
    return inter, home, up


def dominant(mission: Mission) -> int | None:
    """A drone whose type dominates the fleet (see the module doc), or None."""
    d0 = mission.drones
    if len({d.motion_key for d in d0}) > 1:
        return None
    inf = math.inf
    for k, d in enumerate(d0):
        lim = inf if d.sortie_limit is None else d.sortie_limit
        tank = inf if d.tank is None else d.tank
        if all(lim >= (inf if e.sortie_limit is None else e.sortie_limit)
               and tank >= (inf if e.tank is None else e.tank)
               and d.swap_time <= e.swap_time for e in d0):
            return k
    return None


def mixed_bound(mission: Mission) -> dict[str, float]:
    """The bounds of the module doc, by name (makespan seconds each)."""
    from ..bounds import _least_t, _work_capacity

    drones = mission.drones
    hold = np.asarray(mission.hold_time)
    inter, home, up = least_out(mission)
    reps = mission.motion_classes()[0]
    if mission.heights is None and mission.motion == "paper":  # a metric: the trip itself
        trips = np.min([mission.round_trip_time(k) for k in reps], axis=0)
    else:  # there and back at no more than the top speed
        pts = np.asarray(mission.flight_points)
        dist = np.linalg.norm(pts[1:] - pts[0], axis=1)
        trips = hold + 2 * dist / max(top_speed(mission, k) for k in reps)
    out = {"round_trip": float(trips.max())}
    limits = [d.sortie_limit for d in drones]
    tanks = [d.tank for d in drones]
    need = 1
    if all(t is not None for t in tanks):
        need = max(need, _ceil(mission.total_dose / max(t for t in tanks if t is not None)))
    per_target = float((hold + np.minimum(inter, home)).sum())
    work = per_target + need * float(up.min())
    if all(x is not None for x in limits):
        longest = max(x for x in limits if x is not None)
        for _ in range(3):
            need = max(need, _ceil(work / longest))
            work = per_target + need * float(up.min())
    hi = work + sum((work / d.sortie_limit + 1) * (d.swap_time + d.sortie_limit)
                    for d in drones if d.sortie_limit is not None) + 1.0
    out["work"] = _least_t(lambda t: sum(_work_capacity(t, d.sortie_limit, d.swap_time)
                                         for d in drones) >= work * (1 - 1e-12), hi)
    k = dominant(mission)
    if k is not None and mission.has_limits and mission.n >= 2:
        from .bound import sortie_bound

        strong = mission.replace(drones=tuple(drones[k] for _ in drones))
        out["sorties"] = sortie_bound(strong)["makespan"]
    return out


def mixed_lower_bound(mission: Mission) -> float:
    """The best of ``mixed_bound``."""
    return max(mixed_bound(mission).values())
