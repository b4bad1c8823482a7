"""The discrete-event simulator: drones fly a plan over time, events disturb them, and
every event triggers a re-plan (replan.py).

Each drone follows an itinerary of segments (fly a leg, spray a target, swap the battery
at the base), built from the plan with the mission's own route times
(``Mission.route_leg_times``: the leg times with the real turn at each stop), hold times
(``Mission.hold_time``) and swap times, so a run without events reproduces
``plan.schedule()`` exactly. Events are processed in time order; between them the
segments run as built. At an event the simulator advances every drone to its time (sprays
that have ended count; a spray in progress does not yet), applies it, and re-plans:

- a drone flying a leg starts from its current point (the paper's straight legs; with a
  flight-height model or the vehicle model it first finishes the leg, whose shape and
  stop-to-stop profile fix its times);
- a drone spraying finishes that spray if its battery allows, else aborts it;
- a drone at the base that has flown swaps its battery before its next sortie.

Battery: seconds of nominal endurance. In the air (flying or hovering) it drains at the
drone's factor (1 as planned) per second; a swap refills it and the tank. A drone whose
battery would run out in the air crashes there (a ``depleted`` event).
"""

from __future__ import annotations

import heapq
import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..plan import Plan
from . import fleet_view as fv
from .events import Event
from .replan import DronePlan, Start, replan

log = logging.getLogger("sprayplan")
EPS = 1e-9


@dataclass
class Segment:
    """One thing a drone does over [t0, t1]: ``fly`` (from node0/p0 to node1), ``spray``
    (target, hovering at its spray point) or ``swap`` (battery and tank, at the base)."""

    drone: int
    kind: str
    t0: float
    t1: float
    p0: np.ndarray
    p1: np.ndarray
    node0: int | None  # None: a point in the air
    node1: int | None
    battery0: float
    battery1: float
    tank0: float
    tank1: float
    sortie: int
    target: int | None = None
    started: float | None = None  # when the spray (or leg) began: they may be cut in pieces
    leg_from: int | None = None  # a leg's rest after a cut: the node the leg left
    aborted: bool = False  # spray cut short (failure or battery): it does not count
    rtl: bool = False  # a flight home from a point in the air by the vehicle's RTL (live logs)

    def at(self, t: float) -> tuple[np.ndarray, float, float]:
        """(position, battery, tank) at time t in [t0, t1] (linear in between)."""
        dur = self.t1 - self.t0
        lam = 0.0 if dur <= 0 else min(max((t - self.t0) / dur, 0.0), 1.0)
        pos = self.p0 + lam * (self.p1 - self.p0)
        return pos, _lerp(self.battery0, self.battery1, lam), _lerp(self.tank0, self.tank1, lam)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "kind": self.kind, "t0": self.t0, "t1": self.t1,
            "from": [float(v) for v in self.p0], "to": [float(v) for v in self.p1],
            "battery": [_num(self.battery0), _num(self.battery1)],
            "tank": [_num(self.tank0), _num(self.tank1)], "sortie": self.sortie,
        }
        if self.target is not None:
            out["target"] = self.target
        if self.aborted:
            out["aborted"] = True
        if self.rtl:
            out["rtl"] = True
        return out


def _lerp(a: float, b: float, lam: float) -> float:
    return a if a == b else a + lam * (b - a)  # inf stays inf


def _num(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


@dataclass
class _Cursor:
    """Where an itinerary being built has got to."""

    t: float
    node: int | None
    p: np.ndarray
    b: float
    l: float  # noqa: E741


@dataclass(frozen=True)
class Spray:
    target: int
    drone: int
    t: float  # spray start (arrival)
    end: float  # spray finished: the target counts from here


@dataclass
class ReplanRecord:
    t: float
    latency: float
    makespan: float
    remaining: int
    unserved: list[int]
    rounds: int
    moves: int
    plans: list[DronePlan]
    positions: dict[int, list[float]]  # where each re-planned drone started


@dataclass
class History:
    """Everything that happened in one simulated run."""

    plan: Plan
    segments: list[list[Segment]]
    sprays: list[Spray]
    aborted: list[tuple[int, int, float]]  # (target, drone, t) sprays cut short
    unserved: list[int]
    events: list[dict[str, Any]]
    replans: list[ReplanRecord]
    factors: list[list[tuple[float, float]]]  # per drone: (from t, drain factor) steps
    failed: dict[int, float]  # drone -> failure time (crash or depletion)
    joins: dict[int, float]  # drone -> join time (late joiners)
    completion: float  # last landing of a surviving drone
    planned: float  # the failure-free plan's makespan

    @property
    def sprayed(self) -> list[int]:
        return sorted({s.target for s in self.sprays})

    @property
    def penalty(self) -> float:
        """Completion time minus the failure-free makespan, seconds."""
        return self.completion - self.planned


class Simulator:
    """Run a plan with events. ``budget`` (seconds) and ``rounds`` bound each re-plan;
    ``seed`` makes re-plans repeatable (while the budget does not bind)."""

    def __init__(self, plan: Plan, events: Sequence[Event] = (), *, budget: float = 0.5,
                 rounds: int = 200, seed: int = 0) -> None:
        self.plan = plan
        self.mission = mission = plan.mission
        self.events = sorted(events, key=lambda e: e.t)
        self.budget = budget
        self.rounds = rounds
        self.seed = seed
        m = mission.m
        # legs cut in the air restart from the current point only under the paper's straight
        # legs; with a height model or the vehicle model the leg is finished first
        self.heights = mission.heights is not None or mission.motion == "vehicle"
        self.fp = np.asarray(mission.flight_points)
        self.dose = fv.dose(mission)
        self.alive = [True] * m
        self.joins = {e.drone: e.t for e in self.events if e.kind == "join"}
        self.joined = [k not in self.joins for k in range(m)]
        self.factor = [1.0] * m
        self.factors: list[list[tuple[float, float]]] = [[(0.0, 1.0)] for _ in range(m)]
        self.done: list[list[Segment]] = [[] for _ in range(m)]
        self.future: list[list[Segment]] = [[] for _ in range(m)]
        self.sortie_no = [0] * m
        self.version = [0] * m
        self.sprays: dict[int, Spray] = {}
        self.double: list[Spray] = []
        self.aborted: list[tuple[int, int, float]] = []
        self.failed: dict[int, float] = {}
        self.log: list[dict[str, Any]] = []
        self.replans: list[ReplanRecord] = []
        self.queue: list[tuple[float, int, str, int, float, int]] = []
        self._seq = 0
        self.unserved: list[int] = []

    # drone facts ---------------------------------------------------------------------------
    def _full(self, k: int) -> tuple[float, float]:
        d = self.mission.drones[k]
        return fv.endurance(d), fv.tank(d)

    def _state_end(self, k: int) -> tuple[np.ndarray, int | None, float, float, float]:
        """(position, node, battery, tank, time) at the end of drone k's committed history."""
        if self.done[k]:
            s = self.done[k][-1]
            return s.p1, s.node1, s.battery1, s.tank1, s.t1
        e, c = self._full(k)
        return np.asarray(self.mission.base, dtype=np.float64), 0, e, c, 0.0

    # building itineraries -------------------------------------------------------------------
    def _course(self, k: int, prefix: Sequence[Segment] = ()) -> float | None:
        """Drone k's heading after its history and ``prefix`` (degrees from north): that of
        its last flight that moved horizontally; None when it has not flown yet."""
        for seg in reversed([*self.done[k], *prefix]):
            if seg.kind == "fly":
                dx, dy = float(seg.p1[0] - seg.p0[0]), float(seg.p1[1] - seg.p0[1])
                if math.hypot(dx, dy) > 1e-6:
                    return math.degrees(math.atan2(dx, dy))
        return None

    def _build(self, k: int, clock: float, node: int | None, point: np.ndarray, battery: float,
               tank: float, first: list[int] | None, sorties: Sequence[Sequence[int]],
               swap_first: bool, course: float | None = None) -> list[Segment]:
        """Segments for: the open sortie ``first`` (None: the drone is at the base), then
        ``sorties`` from the base, a swap before each (before the first only if ``swap_first``).
        Legs take their route times (``Mission.route_leg_times``: the real turn at each stop,
        ``course`` the heading the drone flies at the start)."""
        mission = self.mission
        d = mission.drones[k]
        tau = mission.hold_time
        f = self.factor[k]
        e_full, c_full = self._full(k)
        out: list[Segment] = []
        st = _Cursor(clock, node, np.asarray(point, dtype=np.float64), battery, tank)

        legs: list[float] = []

        def route(nodes: list[int], heading: float | None) -> None:
            legs[:] = mission.route_leg_times(k, nodes, heading).tolist()[::-1]

        def fly(j: int) -> None:
            if st.node is None:
                dur = float(d.travel_time(st.p, self.fp[j]))
            else:
                dur = legs.pop()
            b1 = st.b - f * dur
            out.append(Segment(k, "fly", st.t, st.t + dur, st.p, self.fp[j], st.node, j, st.b,
                               b1, st.l, st.l, self.sortie_no[k], started=st.t))
            st.t, st.node, st.p, st.b = st.t + dur, j, self.fp[j], b1

        def spray(x: int) -> None:
            dur = float(tau[x])
            b1, l1 = st.b - f * dur, st.l - float(self.dose[x])
            out.append(Segment(k, "spray", st.t, st.t + dur, st.p, st.p, x + 1, x + 1, st.b, b1,
                               st.l, l1, self.sortie_no[k], target=x, started=st.t))
            st.t, st.b, st.l = st.t + dur, b1, l1

        def swap() -> None:
            dur = fv.swap_time(d)
            out.append(Segment(k, "swap", st.t, st.t + dur, st.p, st.p, 0, 0, st.b, e_full,
                               st.l, c_full, self.sortie_no[k]))
            st.t, st.b, st.l = st.t + dur, e_full, c_full

        if first is not None:
            if st.node is not None:
                route([st.node, *(x + 1 for x in first), 0], course)
            elif first:  # the first leg flies straight from the point (paper legs: no turns)
                route([*(x + 1 for x in first), 0], None)
            for x in first:
                fly(x + 1)
                spray(x)
            fly(0)
        for si, s in enumerate(sorties):
            if si > 0 or swap_first:
                swap()
            self.sortie_no[k] += 1
            mark = len(out)
            route([0, *(x + 1 for x in s), 0], None)
            for x in s:
                fly(x + 1)
                spray(x)
            fly(0)
            for seg in out[mark:]:
                seg.sortie = self.sortie_no[k]
        return out

    def _schedule_depletion(self, k: int) -> None:
        """Queue a crash where drone k's battery would run out in the air, if it would."""
        self.version[k] += 1
        for s in self.future[k]:
            if s.kind != "swap" and s.battery1 < -EPS * max(1.0, abs(s.battery0)):
                rate = (s.battery0 - s.battery1) / max(s.t1 - s.t0, EPS)
                td = s.t0 + max(s.battery0, 0.0) / rate if rate > 0 else s.t0
                self._push(td, "depleted", k, 0.0, self.version[k])
                return

    def _push(self, t: float, kind: str, k: int, factor: float, version: int) -> None:
        heapq.heappush(self.queue, (t, self._seq, kind, k, factor, version))
        self._seq += 1

    # time ------------------------------------------------------------------------------------
    def _commit(self, k: int, seg: Segment) -> None:
        self.done[k].append(seg)
        if seg.kind == "spray" and not seg.aborted:
            sp = Spray(int(seg.target), k, float(seg.started), seg.t1)  # type: ignore[arg-type]
            if seg.target in self.sprays:
                self.double.append(sp)
            else:
                self.sprays[int(seg.target)] = sp  # type: ignore[arg-type]

    def advance(self, t: float) -> None:
        """Commit every segment that ends by time t."""
        for k in range(self.mission.m):
            fut = self.future[k]
            while fut and fut[0].t1 <= t + EPS * max(1.0, abs(t)):
                self._commit(k, fut.pop(0))

    def _cut(self, k: int, t: float, abort: bool) -> Segment | None:
        """Split drone k's segment in progress at t: commit its first part; return the rest."""
        fut = self.future[k]
        if not fut or fut[0].t0 >= t:
            return None
        seg = fut.pop(0)
        pos, b, c = seg.at(t)
        if seg.kind == "swap":  # a swap cut short leaves the battery and tank as they were
            b, c = seg.battery0, seg.tank0
        head = Segment(k, seg.kind, seg.t0, t, seg.p0, pos, seg.node0,
                       seg.node1 if seg.kind != "fly" else None, seg.battery0, b, seg.tank0,
                       c if seg.kind != "spray" else seg.tank0, seg.sortie, seg.target,
                       seg.started, seg.leg_from, aborted=abort and seg.kind == "spray")
        if seg.kind == "spray" and abort:
            self.aborted.append((int(seg.target), k, t))  # type: ignore[arg-type]
        self.done[k].append(head)
        rest = Segment(k, seg.kind, t, seg.t1, pos, seg.p1, head.node1, seg.node1, b,
                       seg.battery1, c if seg.kind != "spray" else seg.tank0, seg.tank1,
                       seg.sortie, seg.target, seg.started,
                       leg_from=(seg.node0 if seg.node0 is not None else seg.leg_from)
                       if seg.kind == "fly" else None)
        return rest

    def _redrain(self, seg: Segment, k: int) -> Segment:
        """The same segment with its battery drain recomputed at drone k's current factor."""
        if seg.kind == "swap":
            return seg
        seg.battery1 = seg.battery0 - self.factor[k] * (seg.t1 - seg.t0)
        return seg

    # events ----------------------------------------------------------------------------------
    def _note(self, t: float, kind: str, drone: int | None, message: str,
              **extra: Any) -> None:
        entry: dict[str, Any] = {"t": t, "type": kind, "drone": drone, "message": message}
        entry.update(extra)
        self.log.append(entry)
        log.debug("t=%.2f %s", t, message)

    def _fail(self, t: float, k: int, why: str) -> None:
        if not self.alive[k]:
            return
        rest = self._cut(k, t, abort=True)
        seg_kind = rest.kind if rest is not None else None
        pos = self._state_end(k)[0]
        self.alive[k] = False
        self.future[k] = []
        self.version[k] += 1
        self.failed[k] = t
        where = "in the air" if self._state_end(k)[1] != 0 else "at the base"
        what = f" (spray of target {rest.target} lost)" if seg_kind == "spray" and rest else ""
        msg = f"drone {k + 1} {why} {where} at ({pos[0]:.1f}, {pos[1]:.1f}, {pos[2]:.1f}){what}"
        self._note(t, "fail" if why == "fails" else "depleted", k, msg,
                   position=[float(v) for v in pos])

    def _apply(self, t: float, kind: str, k: int, factor: float) -> None:
        if kind == "fail":
            if not self.joined[k] and self.alive[k]:
                self.alive[k] = False
                self.failed[k] = t
                self._note(t, "fail", k, f"drone {k + 1} fails before it joins")
                return
            self._fail(t, k, "fails")
        elif kind == "depleted":
            self._fail(t, k, "runs out of battery")
        elif kind == "battery":
            self.factor[k] = factor
            self.factors[k].append((t, factor))
            self._note(t, "battery", k, f"drone {k + 1} battery now drains x{factor:g}",
                       factor=factor)
        elif kind == "join":
            if not self.alive[k]:
                self._note(t, "join", k, f"drone {k + 1} would join but has failed")
                return
            self.joined[k] = True
            self._note(t, "join", k, f"drone {k + 1} joins at the base")

    # re-planning -----------------------------------------------------------------------------
    def _start(self, k: int, t: float, busy: set[int]) -> tuple[Start, list[Segment], bool]:
        """Drone k's start for a re-plan at t: (start, segments kept before the new plan,
        whether the kept prefix is only a swap added here)."""
        fut = self.future[k]
        e_full, c_full = self._full(k)
        planned = [s.target for s in fut if s.kind == "spray" and s.target is not None]
        prefix: list[Segment] = []
        cur = fut[0] if fut and fut[0].t0 < t - EPS else None
        if cur is not None and cur.kind == "swap":
            prefix = [cur]
            st = Start(k, cur.t1, 0, cur.p1, e_full, c_full, self.factor[k], [], cur.t0)
            return self._with_seq(st, planned), prefix, False
        if cur is not None and cur.kind == "spray":
            rest = self._cut(k, t, abort=False)
            assert rest is not None
            rest = self._redrain(rest, k)
            d = self.mission.drones[k]
            home = float(self.mission.route_leg_times(k, [int(cur.node1 or 0), 0],
                                                      self._course(k))[0])
            keep = rest.battery1 - self.factor[k] * home >= fv.reserve(d) - EPS \
                or not math.isfinite(e_full)
            if keep:
                prefix = [rest]
                busy.add(int(cur.target))  # type: ignore[arg-type]
                st = Start(k, rest.t1, cur.node1, rest.p1, rest.battery1, rest.tank1,
                           self.factor[k], [])
            else:  # not enough battery to finish it and get home: abort the spray
                self.done[k][-1].aborted = True
                self.aborted.append((int(cur.target), k, t))  # type: ignore[arg-type]
                st = Start(k, t, cur.node1, rest.p0, rest.battery0, rest.tank0, self.factor[k], [])
            planned = [x for x in planned if x != cur.target]
            return self._with_seq(st, planned), prefix, False
        if cur is not None and cur.kind == "fly":
            rest = self._cut(k, t, abort=False)
            assert rest is not None
            if not self.heights:
                st = Start(k, t, None, rest.p0, rest.battery0, rest.tank0, self.factor[k], [])
                return self._with_seq(st, planned), [], False
            rest = self._redrain(rest, k)  # height model: finish the leg first
            prefix = [rest]
            pos, node, b, c, ready = rest.p1, rest.node1, rest.battery1, rest.tank1, rest.t1
        else:
            pos, node, b, c, ready = self._state_end(k)
            ready = max(ready, t)
            if fut:  # between two segments, at the start of the next one
                pos, node, b, c = fut[0].p0, fut[0].node0, fut[0].battery0, fut[0].tank0
        added = False
        idle_end = ready
        if node == 0:
            if b < e_full - EPS or c < c_full - EPS:  # it has flown: swap before going again
                sw = self._build(k, ready, 0, pos, b, c, None, [[]], True)[0]
                prefix.append(sw)
                ready, b, c = sw.t1, e_full, c_full
                added = len(prefix) == 1
            idle_end = self._state_end(k)[4] if not prefix or added else prefix[0].t1
        st = Start(k, ready, node, pos, b, c, self.factor[k], [], idle_end)
        return self._with_seq(st, planned), prefix, added

    def _with_seq(self, st: Start, planned: list[int]) -> Start:
        st.sequence = [x for x in planned if x not in self.sprays]
        if st.node != 0:
            st.idle_end = st.ready  # replan adds the flight home
        return st

    def _replan(self, t: float) -> None:
        t0 = time.perf_counter()
        mission = self.mission
        busy: set[int] = set()
        starts: list[Start] = []
        kept: dict[int, tuple[list[Segment], bool]] = {}
        for k in range(mission.m):
            if not (self.alive[k] and self.joined[k]):
                continue
            st, prefix, added = self._start(k, t, busy)
            starts.append(st)
            kept[k] = (prefix, added)
        pool = [x for x in range(mission.n) if x not in self.sprays and x not in busy]
        res = replan(mission, t, starts, pool, budget=self.budget, rounds=self.rounds,
                     seed=self.seed * 1_000_003 + len(self.replans))
        for st, dp in zip(starts, res.plans, strict=True):
            k = st.drone
            prefix, added = kept[k]
            work = bool(dp.first or dp.sorties)
            if added and not work:
                prefix = []
            if st.airborne:
                segs = self._build(k, st.ready, st.node, st.point, st.battery, st.tank,
                                   dp.first, dp.sorties, True, self._course(k, prefix))
            else:
                segs = self._build(k, st.ready, 0, st.point, st.battery, st.tank, None,
                                   dp.sorties, False)
            self.future[k] = prefix + segs
            self._schedule_depletion(k)
            if dp.home_first or (st.airborne and not dp.first and dp.sorties):
                self._note(t, "home", k, f"drone {k + 1} flies home for a fresh battery first")
        latency = time.perf_counter() - t0
        positions = {st.drone: [float(v) for v in st.point] for st in starts}
        self.replans.append(ReplanRecord(t, latency, res.makespan, len(pool), res.unserved,
                                         res.rounds, res.moves, res.plans, positions))
        self.unserved = res.unserved
        msg = (f"re-plan: {len(pool)} targets for {len(starts)} drones, completion "
               f"{res.makespan:.1f} s, {latency * 1000:.0f} ms")
        if res.unserved:
            msg += f"; {len(res.unserved)} targets no drone left can reach"
        self._note(t, "replan", None, msg, latency=latency, makespan=res.makespan)

    # the run ---------------------------------------------------------------------------------
    def run(self) -> History:
        mission = self.mission
        for k, r in enumerate(self.plan.routes):
            if self.joined[k]:
                e, c = self._full(k)
                self.future[k] = self._build(k, 0.0, 0, mission.base, e, c, None,
                                             r.sorties, False)
                self._schedule_depletion(k)
        for ev in self.events:
            self._push(ev.t, ev.kind, ev.drone, ev.factor or 0.0, -1)
        if not all(self.joined):
            late = ", ".join(f"{k} (at {t:g} s)" for k, t in sorted(self.joins.items()))
            self._note(0.0, "absent", None, f"drones joining late: {late}")
            self._replan(0.0)
        while self.queue:
            t = self.queue[0][0]
            self.advance(t)
            applied = False
            while self.queue and self.queue[0][0] <= t:
                _, _, kind, k, factor, version = heapq.heappop(self.queue)
                if kind == "depleted" and version != self.version[k]:
                    continue
                self._apply(t, kind, k, factor)
                applied = True
            if applied:
                self._replan(t)
        self.advance(math.inf)
        final = [x for x in range(mission.n) if x not in self.sprays]
        ends = [self.done[k][-1].t1 for k in range(mission.m)
                if self.alive[k] and self.done[k]]
        completion = max(ends + [s.end for s in self.sprays.values()], default=0.0)
        if final:
            self._note(completion, "unserved", None,
                       f"{len(final)} targets left unsprayed: no drone left can reach them")
        self.unserved = final
        return History(
            plan=self.plan, segments=self.done, sprays=sorted(
                [*self.sprays.values(), *self.double], key=lambda s: (s.end, s.target)),
            aborted=self.aborted, unserved=final, events=self.log, replans=self.replans,
            factors=self.factors, failed=self.failed, joins=self.joins, completion=completion,
            planned=self.plan.makespan)


def simulate(plan: Plan, events: Sequence[Event] = (), *, budget: float = 0.5,
             rounds: int = 200, seed: int = 0) -> History:
    """Fly ``plan`` through ``events`` (see the module doc); returns the History."""
    return Simulator(plan, events, budget=budget, rounds=rounds, seed=seed).run()


