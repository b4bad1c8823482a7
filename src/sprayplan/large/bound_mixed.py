"""A lower bound on the makespan of a mixed fleet, or a fleet without limits, in O(n k) memory.

- Farthest target: some drone flies to it and back (the least round trip over the
  types, ``Mission.round_trip_time``; with straight paper legs, a metric).
- Work: every target costs its hold plus a leg out of it (to another target or the
  base), at least the least over the motion classes of its neighbour-list legs, of the
  floor on longer legs (``bound.far_floors``) and of its return leg; every sortie adds
  a take-off, at least the least one. With S sorties at least (``sorties``) the whole
  work W bounds the makespan T through the fleet's capacity: drone k does at most
  max_c min(c L_k, T - (c - 1) s_k) work in T (``bounds._work_capacity``).
- Assignment: a linear programme over the fraction x_it of target i flown by type t.
  A sortie R of type t works at least sum_{i in R} c_it + f_t, with c_it = hold_i +
  min(xo_i, x_land) + kappa h_i w_i (the radial decomposition of ``bound.py`` at the
  type's speeds; far(R) >= sum w_i h_i for the tank weights w_i = dose_i / tank, which sum
  to at most 1 over a sortie) and f_t its least take-off excess; without limits c_it is
  hold_i + its least out-leg and f_t the least take-off. Type t's S_t sorties carry every
  litre (S_t >= sum dose x / tank), keep within the limit (sum c x + f S <= S L) and cost
  max(0, S_t - m_t) swaps, so sum_i c_it x_it + f_t S_t + swap_t Y_t <= m_t T with
  Y_t >= S_t - m_t: its least T (a relaxation of every plan) bounds the makespan.
  With limits it also has, per type and speed scale, the by-degrees rows of
  ``bound.degree_terms`` (``sortie_bound``'s: a target's hold and share of the legs
  between targets with its turn, the sortie's least take-off and landing part), each
  with the radial part kappa h w for every weight family that sums to at most 1 over a
  sortie of that type (the tank's; the battery's, share / room with the room a sortie
  that far leaves), and S_t at least each family's sum: each class's own work rate,
  tank and battery, the work split between the classes by the programme.
- The strongest drone: when the drones differ only in speed, limits, tanks and swaps, a
  fleet of m drones with the top speed, the longest limit, the largest tank and the
  shortest swap flies every plan of the fleet no slower (a leg's time does not grow with
  the cruise speed; tests check it on a grid for straight legs, so not under a height
  model with the vehicle model), so that uniform fleet's radial sorties
  bound (``bound.sortie_bound``) holds too.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..fleet import Drone
from ..mission import Mission
from .bound import DegreeTerms, degree_terms, far_floors, radial_lengths
from .costs import neighbour_times, top_speed

K = 16
CELLS = 768  # horizontal-length cells of the far-leg floors (fine: long fields span many radii)


def _ceil(x: float) -> int:
    return max(1, math.ceil(x - 1e-9 * max(1.0, abs(x))))


def least_out(mission: Mission, k: int = K) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(least leg out of each target to another target, least return leg, least take-off
    leg) over the motion classes; flight seconds, (n,) each."""
    reps, _ = mission.motion_classes()
    n = mission.n
    tgt = np.arange(1, n + 1)
    zero = np.zeros(n, dtype=np.int64)
    inter = np.full(n, np.inf)
    home = np.full(n, np.inf)
    up = np.full(n, np.inf)
    for rep in reps:
        if n > 1:
            _near, radius, fwd, back = neighbour_times(mission, rep, k)
            far_t, _ = far_floors(mission, rep, radius, np.asarray([1.0]))
            inter = np.minimum(inter, np.minimum(np.minimum(fwd, back).min(axis=1), far_t))
        home = np.minimum(home, mission.leg_times(rep, tgt, zero))
        up = np.minimum(up, mission.leg_times(rep, zero, tgt))
    return inter, home, up


@dataclass(frozen=True)
class Terms:
    """A motion class's per-target and per-sortie work floors (see the module doc): the
    out-leg form (``out``, ``takeoff``) and the radial form (``excess`` + kappa h w per
    target, ``first`` per sortie)."""

    out: np.ndarray
    takeoff: float
    excess: np.ndarray
    first: float
    kappa: float


def class_terms(mission: Mission, rep: int, k: int = K) -> Terms:
    """The work floors of drone ``rep``'s motion class."""
    from .bound import speeds

    n = mission.n
    pts = np.asarray(mission.flight_points)
    hold = np.asarray(mission.hold_time)
    tgt = np.arange(1, n + 1)
    zero = np.zeros(n, dtype=np.int64)
    up = mission.leg_times(rep, zero, tgt)
    home = mission.leg_times(rep, tgt, zero)
    h0 = np.hypot(*(pts[1:, :2] - pts[0, :2]).T)
    v1, v2 = speeds(mission, rep)
    x_land = max(float((home - h0 / v2).min()), 0.0)
    x_first = max(float((up - h0 / v1).min()), 0.0)
    inter = np.full(n, np.inf)
    xo = np.full(n, x_land)
    if n > 1:
        near, radius, fwd, back = neighbour_times(mission, rep, k)
        leg = np.minimum(fwd, back)
        far_t, far_x = far_floors(mission, rep, radius, np.asarray([v1]), cells=CELLS)
        inter = np.minimum(leg.min(axis=1), far_t)
        # beyond each leg's radial travel (see ``bound``'s module doc)
        dr = radial_lengths(h0, near)
        xo = np.maximum(np.minimum((leg - dr / v1).min(axis=1), far_x[:, 0]), 0.0)
    return Terms(hold + np.minimum(inter, home), float(up.min()),
                 hold + np.minimum(xo, x_land), x_first, 1.0 / v1 + 1.0 / v2)


def assignment_bound(mission: Mission) -> float:
    """The least makespan of the linear programme of the module doc (0 when it fails)."""
    from scipy.optimize import linprog
    from scipy.sparse import coo_matrix

    from .mixed import capable, drone_types

    kinds = drone_types(mission)
    n, nt = mission.n, len(kinds)
    pts = np.asarray(mission.flight_points)
    h0 = np.hypot(*(pts[1:, :2] - pts[0, :2]).T)
    dose = np.asarray(mission.dose, dtype=np.float64)
    terms: dict[Any, Terms] = {}
    degrees: dict[Any, DegreeTerms] = {}
    ok = capable(mission, kinds)
    # variables: x (type-major, nt * n), then per type S, Y, W; then T
    nx = nt * n
    size = nx + 3 * nt + 1
    ti = size - 1
    rows: list[np.ndarray] = []
    cols: list[np.ndarray] = []
    vals: list[np.ndarray] = []
    rhs: list[float] = []

    def row(entries: list[tuple[Any, Any]], bound: float) -> None:
        r = len(rhs)
        for col, val in entries:
            col_a = np.atleast_1d(np.asarray(col, dtype=np.int64))
            rows.append(np.full(col_a.shape, r, dtype=np.int64))
            cols.append(col_a)
            vals.append(np.broadcast_to(np.asarray(val, dtype=np.float64), col_a.shape))
        rhs.append(bound)

    for t, kd in enumerate(kinds):
        key = mission.drones[kd.rep].motion_key
        if key not in terms:
            terms[key] = class_terms(mission, kd.rep)
        tm = terms[key]
        xs = t * n + np.arange(n)
        si, yi, wi = nx + 3 * t, nx + 3 * t + 1, nx + 3 * t + 2
        m_t = float(len(kd.drones))
        w = dose / kd.tank if math.isfinite(kd.tank) else np.zeros(n)
        row([(xs, tm.out), (si, tm.takeoff), (wi, -1.0)], 0.0)  # W >= out-leg form
        row([(xs, tm.excess + tm.kappa * h0 * w), (si, tm.first), (wi, -1.0)], 0.0)  # radial
        if n >= 2:  # by degrees, at each speed scale, with every weight family
            if key not in degrees:
                degrees[key] = degree_terms(mission, kd.rep)
            dg = degrees[key]
            for c in range(dg.kappa.shape[0]):
                families = [w] if math.isfinite(kd.tank) else []
                if math.isfinite(kd.limit):
                    rm = kd.limit - dg.ends[c] - dg.h0 * dg.kappa[c]
                    if rm.min() > 0:
                        families.append(dg.share[c] / rm)
                        row([(xs, families[-1]), (si, -1.0)], 0.0)  # S >= its sum
                for f in families or [np.zeros(n)]:
                    row([(xs, dg.share[c] + dg.kappa[c] * dg.h0 * f), (si, dg.ends[c]),
                         (wi, -1.0)], 0.0)
        row([(wi, 1.0), (yi, kd.swap), (ti, -m_t)], 0.0)  # work + swaps within m_t T
        row([(si, 1.0), (yi, -1.0)], m_t)  # Y >= S - m_t
        if math.isfinite(kd.tank):  # the sorties carry every litre
            row([(xs, w), (si, -1.0)], 0.0)
        if math.isfinite(kd.limit):  # each sortie within the limit
            row([(wi, 1.0), (si, -kd.limit)], 0.0)
    a_ub = coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(len(rhs), size)).tocsr()
    a_eq = coo_matrix((np.ones(nx), (np.tile(np.arange(n), nt), np.arange(nx))),
                      shape=(n, size)).tocsr()
    upper = np.concatenate([ok.astype(np.float64).ravel(), np.full(3 * nt + 1, np.inf)])
    cost = np.zeros(size)
    cost[ti] = 1.0
    res = linprog(cost, A_ub=a_ub, b_ub=np.asarray(rhs), A_eq=a_eq, b_eq=np.ones(n),
                  bounds=np.column_stack([np.zeros(size), upper]), method="highs")
    if res.status != 0:
        return 0.0
    return max(0.0, float(res.fun) * (1 - 1e-6))  # the solver's tolerance


def strongest(mission: Mission) -> Drone | None:
    """A drone at least as good as every drone of the fleet: the fastest's speed, the
    longest sortie limit, the largest tank, the shortest swap; None when the drones differ
    in anything else their legs depend on (motion model, vertical speeds, flight
    controller figures, end, take-off height)."""
    d0 = mission.drones
    rest = {(d.motion, d.climb_speed, d.descent_speed, d.vehicle, d.end, d.takeoff_height)
            for d in d0}
    if len(rest) > 1 or (mission.heights is not None and d0[0].flies_vehicle):
        return None  # (blended corners over crowns are not monotone in the speed)
    fast = max(d0, key=lambda d: d.speed)
    limits = [d.sortie_limit for d in d0]
    tanks = [d.tank for d in d0]
    return dataclasses.replace(
        fast, reserve=0.0, swap_time=min(d.swap_time for d in d0),
        endurance=None if None in limits else max(x for x in limits if x is not None),
        tank=None if None in tanks else max(x for x in tanks if x is not None))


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
    if mission.has_limits:
        out["assignment"] = assignment_bound(mission)
    best = strongest(mission)
    if best is not None and mission.has_limits and mission.n >= 2:
        from .bound import sortie_bound

        strong = mission.replace(drones=(best,) * mission.m)
        # the same field and leg model: what the mission keeps for that class holds
        for key, value in mission._cache.items():
            if key in ("points", "legs") or (isinstance(key, tuple) and best.motion_key in key):
                strong._cache.setdefault(key, value)
        out["sorties"] = sortie_bound(strong)["makespan"]
    elif not mission.has_limits:
        out["assignment"] = assignment_bound(mission)
    return out


def mixed_lower_bound(mission: Mission) -> float:
    """The best of ``mixed_bound``."""
    return max(mixed_bound(mission).values())
