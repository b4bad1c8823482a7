"""The checker of a whole simulated history. It shares no code with the engine or the
re-planner: it recomputes every leg, spray, battery and tank level itself.

Guarantees checked:
- every target is sprayed exactly once, or reported unserved, and then only when no drone
  still flying at the end could reach it from the base (endurance less reserve, at its
  drain factor) and carry its dose; a target in neither list is **lost**;
- no target is sprayed twice (**doubled**);
- no drone's battery goes below zero (its battery recomputed from the segment times and
  the drain factors), and every recorded level matches the recomputation;
- each drone's segments follow one another in time, legs take the mission's route time
  (the leg time with the real turn from the heading flown before it),
  sprays their spray time at the target's spray point, swaps the swap time at the base;
  nothing happens after a drone fails;
- each segment starts where the previous one ended (the first at the base) and, while the
  drone is in the air, when it ended: no hovering between segments, and a drone whose
  history ends in the air failed at that moment;
- a leg from a node starts at that node's point and at the node the previous segment
  ended at;
- a hold (live logs: stopped in the air for a new mission) stays where it is; the leg cut
  by that stop ended no further from either end of its leg than the whole leg takes; the
  leg after the hold, from rest at that point, flies the rest of its leg's shape
  (``Mission.legs``: climb, level part, descent) from there, each part in its
  ``travel_time`` (a hold point within ``AIR_POINT_EPS`` of a corner is on both parts
  there, short of the corner or past it: between the two times; off that shape: no sooner
  than the straight flight time; straight legs:
  the straight flight time; from a report
  within ``AIR_POINT_EPS`` of its node, the node itself: at most that); cut again, it is
  no further from rest than the straight flight time allows;
- an RTL (the vehicle's return from rest at a point in the air, a spray point's or not, in
  live logs) ends at the base and takes the RTL time from that point (``fleet_view.rtl_time``);
- a leg cut in the air has flown what its duration allows (the paper's straight legs), or
  (flight-height or vehicle model) stopped on its leg where its time fraction puts it and is
  finished by its rest, or is no further from its start than its time allows, its end a
  reported position good to ``AIR_POINT_EPS``;
  a swap shorter than the swap time is the last segment, cut short by the drone's failure.
Landings below the reserve are listed (a drone whose drain rose may have no better way home).
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from ..fleet import Drone
from . import fleet_view as fv
from .engine import History, Segment


@dataclass
class HistoryReport:
    lost: list[int] = field(default_factory=list)
    doubled: list[int] = field(default_factory=list)
    violations: list[str] = field(default_factory=list)
    reserve_breaches: list[tuple[int, float, float]] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not (self.lost or self.doubled or self.violations)


# m: a horizontal move this short from or to a point in the air (a reported position,
# 1e-7 degrees) sets no heading; a cut leg's reported end is good to this much
AIR_POINT_EPS = 0.05

def _drain(steps: list[tuple[float, float]], a: float, b: float) -> float:
    """Integral of the drain factor over [a, b] (steps: (from t, factor), sorted)."""
    total = 0.0
    for i, (t, f) in enumerate(steps):
        end = steps[i + 1][0] if i + 1 < len(steps) else math.inf
        lo, hi = max(a, t), min(b, end)
        if hi > lo:
            total += f * (hi - lo)
    return total


def _close(a: float, b: float, tol: float) -> bool:
    if math.isinf(a) or math.isinf(b):
        return a == b
    return abs(a - b) <= tol * max(1.0, abs(a), abs(b))


def check_history(h: History, tol: float = 1e-6) -> HistoryReport:
    mission = h.plan.mission
    n, m = mission.n, mission.m
    rep = HistoryReport()
    out = rep.violations
    counts = Counter(s.target for s in h.sprays)
    rep.doubled = sorted(t for t, c in counts.items() if c > 1)
    sprayed = set(counts)
    unserved = set(h.unserved)
    for x in sorted(sprayed & unserved):
        out.append(f"{mission.label(x)} is both sprayed and reported unserved")
    survivors = [k for k in range(m) if k not in h.failed]
    dose = fv.dose(mission)
    trips: dict[int, np.ndarray] = {}
    for x in range(n):
        if x in sprayed:
            continue
        if x not in unserved:
            rep.lost.append(x)
            continue
        for k in survivors:
            d = mission.drones[k]
            f = h.factors[k][-1][1]
            if k not in trips:
                trips[k] = mission.round_trip_time(k)  # with the real turn back home
            trip = float(trips[k][x])
            if f * trip <= (fv.endurance(d) - fv.reserve(d)) * (1 + tol) \
                    and dose[x] <= fv.tank(d) * (1 + tol):
                rep.lost.append(x)
                out.append(f"{mission.label(x)} reported unserved, but drone {k} could reach it")
                break
    rep.lost.sort()
    fp = np.asarray(mission.flight_points)
    tau = mission.hold_time
    spray_ends: dict[tuple[int, int], float] = {}
    for k in range(m):
        _check_drone(h, k, fp, tau, dose, tol, rep, spray_ends)
    for s in h.sprays:
        end = spray_ends.get((s.drone, s.target))
        if end is None or not _close(end, s.end, tol):
            out.append(f"spray of {mission.label(s.target)} by drone {s.drone} at {s.end:.3f} s "
                       "has no finished spray segment")
        elif not _close(s.end - s.t, float(tau[s.target]), tol):
            out.append(f"spray of {mission.label(s.target)} took {s.end - s.t:.3f} s, not "
                       f"{float(tau[s.target]):.3f} s")
    return rep


def _off_by(a: np.ndarray, b: np.ndarray, eps: float) -> bool:
    return bool(np.linalg.norm(np.asarray(a, dtype=np.float64) - b) > eps)


def _off(a: np.ndarray, b: np.ndarray) -> bool:
    return _off_by(a, b, 1e-6)


def _pt(p: np.ndarray) -> str:
    return "(" + ", ".join(f"{float(v):.2f}" for v in p) + ")"


def _in_air(s: Segment) -> bool:
    return s.kind in ("spray", "hold") or (s.kind == "fly" and s.node1 != 0)


def _check_drone(h: History, k: int, fp: np.ndarray, tau: np.ndarray, dose: np.ndarray,
                 tol: float, rep: HistoryReport, spray_ends: dict[tuple[int, int], float]) -> None:
    mission = h.plan.mission
    d = mission.drones[k]
    out = rep.violations
    e_full, c_full, res, swap = fv.endurance(d), fv.tank(d), fv.reserve(d), fv.swap_time(d)
    failed = h.failed.get(k)
    segs = h.segments[k]
    battery, tank = e_full, c_full
    clock = h.joins.get(k, 0.0)
    point: np.ndarray = fp[0]  # where the previous segment ended: the base at first
    node: int | None = 0
    airborne = False
    pieces: dict[tuple[int, float], float] = {}  # (target, started) -> seconds sprayed so far
    course: list[float | None] = [None, None]  # heading flown last; and before the current leg
    for i, s in enumerate(segs):
        where = f"drone {k} segment {i} ({s.kind} {s.t0:.2f}-{s.t1:.2f} s)"
        last = i == len(segs) - 1
        if _off(s.p0, point):
            out.append(f"{where} starts at {_pt(s.p0)}, the previous one ended at {_pt(point)}")
        if airborne and not _close(s.t0, clock, tol):
            out.append(f"{where} starts at {s.t0:.3f} s in the air, the previous one ended "
                       f"at {clock:.3f} s")
        elif s.t0 < clock - tol * max(1.0, clock):
            out.append(f"{where} starts before the previous one ends ({clock:.3f} s)")
        if s.t1 < s.t0:
            out.append(f"{where} ends before it starts")
        if s.node0 is not None and s.node0 != node:
            out.append(f"{where} starts at node {s.node0}, the previous one ended "
                       + ("in the air" if node is None else f"at node {node}"))
        elif s.node0 is None and node is not None:
            out.append(f"{where} starts in the air, the previous one ended at node {node}")
        clock, point, node, airborne = s.t1, s.p1, s.node1, _in_air(s)
        if failed is not None and s.t1 > failed + tol * max(1.0, failed):
            out.append(f"{where} goes on after the drone failed at {failed:.3f} s")
        dur = s.t1 - s.t0
        if not (_close(s.battery0, battery, tol) and _close(s.tank0, tank, tol)):
            out.append(f"{where} starts with battery {s.battery0:.3f} / tank {s.tank0:.3f}, "
                       f"recomputed {battery:.3f} / {tank:.3f}")
        if s.kind == "swap":
            if _off(s.p0, fp[0]) or _off(s.p1, fp[0]):
                out.append(f"{where} is not at the base")
            if _close(dur, swap, tol):
                battery, tank = e_full, c_full
            elif not (last and failed is not None and _close(s.t1, failed, tol)):
                out.append(f"{where} lasts {dur:.3f} s: not the {swap:.3f} s swap time, nor "
                           "cut short by the drone's failure")
        else:
            battery -= _drain(h.factors[k], s.t0, s.t1)
            if battery < -tol * max(1.0, e_full if math.isfinite(e_full) else 1.0):
                out.append(f"{where}: battery {battery:.3f} s below zero")
        if s.kind == "hold" and (_off(s.p0, s.p1) or s.node0 != s.node1):
            out.append(f"{where} moves while it holds")
        if s.kind == "fly":
            if s.leg_from is None:
                course[1] = course[0]
            _check_leg(h, k, i, fp, tol, out, course[1])
            dx, dy = float(s.p1[0] - s.p0[0]), float(s.p1[1] - s.p0[1])
            # an end off the nodes is a reported position: no heading from its noise
            eps = 1e-6 if s.node0 is not None and s.node1 is not None else AIR_POINT_EPS
            if math.hypot(dx, dy) > eps:
                course[0] = math.degrees(math.atan2(dx, dy))
            if s.node1 == 0 and math.isfinite(e_full) and battery < res - tol * e_full:
                rep.reserve_breaches.append((k, s.t1, battery))
        if s.kind == "spray":
            x = int(s.target)  # type: ignore[arg-type]
            if _off(s.p0, fp[x + 1]) or _off(s.p1, fp[x + 1]):
                out.append(f"{where} is not at the spray point of {mission.label(x)}")
            key = (x, float(s.started))  # type: ignore[arg-type]
            pieces[key] = pieces.get(key, 0.0) + dur
            if not s.aborted and _close(s.t1 - float(s.started), float(tau[x]), tol):  # type: ignore[arg-type]
                if not _close(pieces[key], float(tau[x]), tol):
                    out.append(f"{where}: the spray's pieces add up to {pieces[key]:.3f} s")
                tank -= float(dose[x])
                spray_ends[(k, x)] = s.t1
                if tank < -tol * max(1.0, c_full if math.isfinite(c_full) else 1.0):
                    out.append(f"{where}: tank {tank:.3f} L below zero")
        if not (_close(s.battery1, battery, tol) and _close(s.tank1, tank, tol)):
            out.append(f"{where} ends with battery {s.battery1:.3f} / tank {s.tank1:.3f}, "
                       f"recomputed {battery:.3f} / {tank:.3f}")
    if segs and airborne:
        end = segs[-1].t1
        if failed is None:
            out.append(f"drone {k}'s history ends in the air at {end:.3f} s")
        elif not _close(end, failed, tol):
            out.append(f"drone {k}'s history ends in the air at {end:.3f} s, but it failed "
                       f"at {failed:.3f} s")


def _check_leg(h: History, k: int, i: int, fp: np.ndarray, tol: float, out: list[str],
               course: float | None = None) -> None:
    """Segment i of drone k, a flight: a whole leg, the rest of a leg cut earlier, a leg
    from a point in the air, or a leg cut in the air (``node1`` None). A leg between nodes
    takes its time with the real turn from ``course`` (the heading flown before it)."""
    mission = h.plan.mission
    d = mission.drones[k]
    segs = h.segments[k]
    s = segs[i]
    where = f"drone {k} segment {i} ({s.kind} {s.t0:.2f}-{s.t1:.2f} s)"
    dur = s.t1 - s.t0
    if s.rtl and (s.leg_from is not None or s.node1 not in (0, None)):
        out.append(f"{where} is marked RTL but is not a flight home from a point in the air")
    if s.node0 is not None and _off(s.p0, fp[s.node0]):
        out.append(f"{where} leaves node {s.node0} from {_pt(s.p0)}, not from its point "
                   f"{_pt(fp[s.node0])}")
    if s.leg_from is not None:  # a leg's later part: the previous segment cut the same leg
        prev = segs[i - 1] if i else None
        origin = None if prev is None else (
            prev.node0 if prev.node0 is not None else prev.leg_from)
        if prev is None or prev.kind != "fly" or prev.node1 is not None \
                or origin != s.leg_from or prev.started is None or s.started is None \
                or not _close(prev.started, s.started, tol):
            out.append(f"{where} goes on with a leg from node {s.leg_from} that the previous "
                       "segment was not flying")
        elif s.node1 is not None:
            a, b = fp[s.leg_from], fp[s.node1]
            leg = float(mission.route_leg_times(k, [s.leg_from, s.node1], course)[0])
            frac = (prev.t1 - s.started) / leg if leg > 0 else 1.0
            if _off(prev.p1, a + frac * (b - a)):
                out.append(f"drone {k} segment {i - 1}: the leg from node {s.leg_from} to "
                           f"{s.node1}, cut {prev.t1 - s.started:.3f} s after it began, is at "
                           f"{_pt(prev.p1)}, not at {_pt(a + frac * (b - a))}")
    if s.node1 is not None:
        if s.rtl:  # home by the vehicle's own RTL from rest in the air (a node's point or not)
            got, want = dur, fv.rtl_time(mission, k, s.p0)
            if s.node1 != 0:
                out.append(f"{where} is an RTL that does not end at the base")
        elif s.node0 is not None:  # a whole leg between two nodes
            got, want = dur, float(mission.route_leg_times(k, [s.node0, s.node1], course)[0])
        elif s.leg_from is not None:  # the rest of a leg cut by a re-plan
            got = s.t1 - float(s.started)  # type: ignore[arg-type]
            want = float(mission.route_leg_times(k, [s.leg_from, s.node1], course)[0])
        else:  # from a point in the air
            got, want = dur, float(d.travel_time(s.p0, fp[s.node1]))
            rest = i > 0 and segs[i - 1].kind == "hold"  # from rest, where it held
            if not _off_by(s.p0, fp[s.node1], AIR_POINT_EPS) and -tol <= got <= want + tol:
                want = got  # from a report that close to the node: the node, or on the way
            elif rest and mission.legs is not None:  # on along its leg's shape from there
                along = _rest_of_leg(h, k, i, fp)
                if along is not None:  # by a corner: on either part, so between the two
                    want = min(max(got, along[0]), along[1])
                elif got >= want - tol * max(1.0, want):
                    want = got  # off its leg's shape: no sooner than the straight line
            if not rest and (mission.heights is not None or mission.motion == "vehicle"):
                out.append(f"{where} flies straight from a point in the air: with the "
                           "flight-height or vehicle model a cut leg must be finished first")
        if not _close(got, want, tol):
            out.append(f"{where} lasts {got:.3f} s, the leg takes {want:.3f} s")
        if _off(s.p1, fp[s.node1]):
            out.append(f"{where} does not end at node {s.node1}")
        return
    # cut in the air: by a failure (the last segment) or by a re-plan
    nxt = segs[i + 1] if i + 1 < len(segs) else None
    if nxt is not None and nxt.kind == "fly" and nxt.leg_from is not None:
        return  # the next segment checks where this one stopped on their common leg
    straight = float(d.travel_time(s.p0, s.p1))
    after = segs[i + 2] if nxt is not None and nxt.kind == "hold" and i + 2 < len(segs) else None
    if after is not None and after.kind == "fly" and after.node1 is not None and not after.rtl:
        # stopped for a hold, from rest to rest: no sooner than the straight flight between
        # (a re-plan may send it on to another node than the one it was flying to)
        if straight > dur + tol * max(1.0, dur):
            out.append(f"{where}: stopped at {_pt(s.p1)} after {dur:.3f} s, where a flight "
                       f"from rest takes {straight:.3f} s")
        return
    if nxt is not None and nxt.kind == "hold":
        return  # stopped, then sent home from there: the RTL is timed from that point
    if i > 0 and segs[i - 1].kind == "hold":
        # a leg from rest after a hold flies its leg's corners: cut, no sooner than straight
        if _reported_straight(d, s.p0, s.p1) > dur + tol * max(1.0, dur):
            out.append(f"{where}: stopped at {_pt(s.p1)} after {dur:.3f} s, where a flight "
                       f"from rest takes {straight:.3f} s")
        return
    if mission.heights is None and mission.motion == "paper":
        if not _close(straight, dur, tol):
            out.append(f"{where}: a leg cut in the air after {dur:.3f} s has flown "
                       f"{straight:.3f} s of it")
    elif _reported_straight(d, s.p0, s.p1) > dur + tol * max(1.0, dur):
        out.append(f"{where}: a leg cut in the air after {dur:.3f} s is {straight:.3f} s "
                   "of straight flight from its start")


def _rest_of_leg(h: History, k: int, i: int, fp: np.ndarray) -> tuple[float, float] | None:
    """Seconds of drone k's segment i, a flight from rest where it held to its node, along
    the rest of the leg it was stopped on: the mission's shape of that leg (climb, level
    part, descent; ``Mission.legs``) from the corner after the hold point, each part at the
    drone's ``travel_time``, as (least, most) over the parts the hold point lies on: a
    point within ``AIR_POINT_EPS`` of a corner (a report's resolution) is on both parts
    there, short of the corner (on to it, then the next part) or past it (on along the
    next part). None when the hold point is not on the shape of the leg from the node it
    last left (a transit the export raised over a crown)."""
    mission = h.plan.mission
    shapes = mission.legs
    segs = h.segments[k]
    s = segs[i]
    j = i - 1  # the hold; before it the cut leg, itself maybe from rest after a hold
    origin: int | None = None
    while j >= 1 and segs[j].kind == "hold" and segs[j - 1].kind == "fly" \
            and segs[j - 1].node1 is None:
        origin = segs[j - 1].node0
        if origin is not None:
            break
        j -= 2
    if shapes is None or origin is None or s.node1 is None or origin == s.node1:
        return None
    pts = shapes.path(origin, s.node1)
    p = np.asarray(s.p0, dtype=np.float64)
    d = mission.drones[k]
    times = []
    for q in range(1, len(pts)):  # each part of the shape the point is on
        a, b = pts[q - 1], pts[q]
        ab = b - a
        lam = float(np.clip(np.dot(p - a, ab) / max(float(np.dot(ab, ab)), 1e-18), 0.0, 1.0))
        if np.linalg.norm(a + lam * ab - p) <= AIR_POINT_EPS:
            way = [p, *pts[q:-1], fp[s.node1]]
            times.append(float(sum(float(d.travel_time(way[r - 1], way[r]))
                                   for r in range(1, len(way)))))
    return (min(times), max(times)) if times else None


def _reported_straight(d: Drone, p0: np.ndarray, p1: np.ndarray) -> float:
    """Seconds of straight flight from p0 to p1, a reported position: p1 is taken the
    report's resolution (``AIR_POINT_EPS``) nearer to p0, where the vehicle may have been."""
    gap = float(np.linalg.norm(np.asarray(p1, dtype=np.float64) - p0))
    if gap <= AIR_POINT_EPS:
        return 0.0
    q = p1 - (np.asarray(p1, dtype=np.float64) - p0) * (AIR_POINT_EPS / gap)
    return float(d.travel_time(p0, q))
