"""Live mission control: fly a plan on MAVLink vehicles, watch them, and re-plan in flight.

One loop, one thread: it reads every vehicle's messages (timed by the vehicle's clock, see
link.py), keeps each drone's record of what it really did (legs, sprays, swaps: the
simulator's ``Segment``), and takes decisions, each logged with its reason:

- **launch**: a drone at the base with a sortie to fly (and its swap time over) gets the
  sortie's exporter items uploaded, read back and compared; only then, on the operator's
  confirmation or with ``auto``, is it armed and started (MAV_CMD_MISSION_START). A refused
  or mismatched upload never arms: after ``retries`` attempts the drone is left out and
  its trees re-planned;
- **failure**: a disarm in the air (crash), or the operator's ``fail k`` → the drone's
  unsprayed trees go to the others (re-plan); a link silent beyond ``link_timeout`` (by
  the other vehicles' clocks) makes the drone *lost*: out of the plan and sent home, its
  reports still read, and the trees it could still spray before its own failsafe
  (``gcs_failsafe``) quarantined until its fate is known (``_lose``);
- **battery**: a drone whose measured battery is below what the rest of its sortie needs
  under the motion model plus its reserve is sent home (RTL) and the plan is redone;
- **re-plan** (sim/replan.py, open starts): by default (``upload="splice"``, which measured
  safer in the 200-scenario campaign) a drone in the air keeps its mission up to a
  take-over tree whose spray ends at least ``COMMIT_WALL`` wall seconds (at the clock's
  speed) ahead, or twice the slowest recent upload by the vehicle's clock; its new mission
  repeats every item up to that tree's sprayer-off item exactly and is uploaded while it
  flies the items the two missions share; its last item (the one that makes the vehicle
  take the mission) is withheld when the vehicle reported an item past them, or would be
  past them by its own time and the staleness below: the vehicle keeps its mission and is
  sent home. A drone whose vehicle had gone past them all the same is sent home too. With
  ``upload="hold"`` (holdup.py) every drone in the air with a tree ahead
  is stopped (BRAKE), the trees are re-planned, the new missions uploaded and read back at
  once, and each drone resumed (current item, AUTO) on the leg it stopped on: a mission goes
  to a vehicle only while it holds. Either way the new mission is the exporter's sortie
  over the trees it keeps and its new ones (clearance-checked). Drones at the base get
  their new sorties at their next launch.

Staleness: the ground station measures its own lag in the vehicles' time (how old each
battery report is when handled, and how long an RTL takes from being sent to being taken)
and keeps that much more battery in hand where a decision's outcome depends on when it
acts (finishing a spray before going home, coming home after a later tree).

Ground truth: a tree counts as sprayed when the vehicle reported its hold waypoint reached
with the sprayer output on at that spray point (SERVO_OUTPUT_RAW, or the DO_SPRAYER pattern
when no servo is reported) and then moved past the hold no sooner than its hold time
(``HOLD_TOL``): a hold passed through or cut short is no spray. The record is a
``sim.engine.History``, written as ``sprayplan.timeline/1`` so the simulator's checker
reads it.
"""

from __future__ import annotations

import logging
import math
import queue
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import InfeasibleError
from ..export.items import ExportOptions
from ..mission import Mission
from ..plan import Plan
from ..sim import fleet_view as fv
from ..sim.check import AIR_POINT_EPS
from ..sim.engine import History, ReplanRecord, Segment, Spray
from ..sim.replan import Start, replan
from ._mav import ML
from .clock import ScaledClock
from .emulator import COPTER_MODES
from .feed import LiveFeed
from .holdup import from_here, hold_allowance, leg_index, replan_hold, taking_off
from .link import Link, LinkError, upload_verified_all
from .sorties import Upload, base_sortie
from .starts import kept_start, planned_trees

log = logging.getLogger("sprayplan")
EKF_ABS = ML.EKF_POS_HORIZ_ABS | ML.EKF_POS_VERT_ABS
COMMIT_WALL = 1.0  # wall seconds a re-plan's decision and uploads may take before take-over
COMMIT_SLACK = 2.0  # times the slowest recent in-flight upload, in vehicle seconds
# seconds a hold's reports may fall short of its hold time and still count as a spray (the
# reports are timed by the last message with a time in it); a hold that ended sooner (a
# waypoint passed through, a cut hold) is no spray
HOLD_TOL = 0.25
SILENT_BEHIND = 2.0  # vehicle s a drone's last report may trail the others' for an upload
STALE_WINDOW = 30.0  # vehicle seconds of battery reports the staleness is the worst of


@dataclass(frozen=True)
class FlyOptions:
    """How ``fly`` runs (times in seconds of the controller's clock).

    auto: arm and start without asking. link_timeout: silence that takes a drone in the
    air for lost (by the other vehicles' clocks when any is heard). home_tolerance: metres
    between a vehicle's home and the plan's base. retries: uploads tried before a drone is
    left out. budget / rounds: the re-planner's. landed_alt: metres above home under which
    a disarm within ``home_tolerance`` of the base is a landing, not a crash. gcs_failsafe:
    see the field.
    """

    auto: bool = False
    link_timeout: float = 5.0
    home_tolerance: float = 5.0
    retries: int = 2
    budget: float = 0.1
    rounds: int = 50
    seed: int = 0
    landed_alt: float = 1.0
    connect_timeout: float = 10.0
    max_time: float = math.inf  # give up after this long (controller seconds)
    upload: str = "splice"  # in flight: "splice" (see module doc) or "hold" (stop, upload, resume)
    # seconds a vehicle that lost its link flies on before its own failsafe takes it home
    # (ArduCopter FS_GCS_ENABLE 1, FS_GCS_TIMEOUT); inf: no failsafe, it flies its mission out
    gcs_failsafe: float = 5.0

    def __post_init__(self) -> None:
        if self.upload not in ("hold", "splice"):
            raise ValueError(f"upload must be 'hold' or 'splice', got {self.upload!r}")
        if not self.gcs_failsafe >= 0:
            raise ValueError("gcs_failsafe must be >= 0")
        for name in ("link_timeout", "home_tolerance", "budget", "connect_timeout"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0")


@dataclass
class _Drone:
    k: int
    link: Link
    queue: list[list[int]]
    alive: bool = True
    # ground, air (on a sortie), hold (stopped for an upload), home (RTL), lost (silent in
    # the air: out of the plan, its reports still read), failed
    phase: str = "ground"
    upload: Upload | None = None
    node: int | None = 0  # where the current leg began (None: a point in the air)
    point: np.ndarray = field(default_factory=lambda: np.zeros(3))
    leg_t0: float = 0.0
    battery: float = math.inf  # the model's seconds of endurance left
    tank: float = math.inf
    landed_at: float | None = None
    swapped: bool = True  # battery and tank full (no swap owed before the next sortie)
    arrived: tuple[int, float] | None = None  # (target, time) at its spray point
    hold: tuple[int, int, float] | None = None  # (target, hold seq, arrival time)
    held_at: float = 0.0  # when the hold item itself was reported reached
    servo_on: bool = False  # the sprayer reported on since it reached this spray point
    home_eta: float = 0.0
    segments: list[Segment] = field(default_factory=list)
    uploads: int = 0
    armed_ever: bool = False
    since: float = 0.0  # when it was last started (older heartbeats are stale)
    next_idx: int = 0  # index in its mission's targets of the tree it flies to next
    pwm: list[int] = field(default_factory=list)  # servo outputs, as of the message handled
    lla: tuple[float, float, float] | None = None  # position, as of the message handled
    relative_alt: float | None = None
    pct: int | None = None  # battery percent, as of the message handled
    pct_at: float = 0.0  # vehicle time of that report
    rtl_sent: float = 0.0  # wall time of the last RTL sent to it while lost
    back: bool = False  # heard again after it was lost
    waiting: float | None = None  # since when it waits at the base for a charged battery


class MissionControl:
    """Fly ``plan`` on the vehicles at ``addresses`` (drone index -> connection string)."""

    def __init__(self, plan: Plan, addresses: dict[int, str], *,
                 export: ExportOptions | None = None, options: FlyOptions | None = None,
                 clock: ScaledClock | None = None,
                 confirm: Callable[[int, Upload], bool] | None = None,
                 feed: LiveFeed | None = None) -> None:
        self.plan = plan
        self.feed = feed
        self.mission: Mission = plan.mission
        self.export = export or ExportOptions()
        self.opt = options or FlyOptions()
        self.clock = clock or ScaledClock()
        self.confirm = confirm
        self.commands: queue.Queue[str] = queue.Queue()
        m = self.mission
        if m.geo is None:
            raise InfeasibleError("fly needs a geo-referenced plan (a lat/lon survey)")
        self.geo = m.geo
        self.fp = np.asarray(m.flight_points, dtype=np.float64)
        self.tau = np.asarray(m.hold_time, dtype=np.float64)
        self.dose = fv.dose(m)
        self.prepare()  # before the links open: no telemetry waits in their sockets meanwhile
        self.drones: list[_Drone] = []
        for k in range(m.m):
            if k not in addresses:
                raise InfeasibleError(f"no connection given for drone {k + 1}")
        for k in range(m.m):
            d = m.drones[k]
            link = Link(k, addresses[k], self.clock)
            st = _Drone(k, link, [list(s) for s in plan.routes[k].sorties])
            st.battery, st.tank = fv.endurance(d), fv.tank(d)
            st.point = self.fp[0].copy()
            self.drones.append(st)
        for st in self.drones:
            st.link.others = [o.link for o in self.drones if o is not st]
            st.link.hand_on = (lambda st=st: self._hand_on(st))
        self.sprays: dict[int, Spray] = {}
        self.doubled: list[Spray] = []
        self.aborted: list[tuple[int, int, float]] = []
        self.failed: dict[int, float] = {}
        self.log: list[dict[str, Any]] = []
        self.replans: list[ReplanRecord] = []
        self.unserved: list[int] = []
        self.latencies: list[float] = []  # decision + uploads to every vehicle, wall seconds
        self._pending: list[str] = []
        self._draining = False
        self._replanning = False
        self._handing = False
        self._recheck: set[int] = set()  # battery reports handed on, their check owed
        self._low: dict[int, int] = {}  # drone -> index of the tree to come home after
        self._took: list[float] = []  # vehicle seconds from decision to accepted upload
        self._holds: list[float] = []  # vehicle seconds each hold lasted
        self.mode_rtts: list[float] = []  # wall seconds from a BRAKE sent to its ack
        # the ground station's lag, in the vehicles' seconds: how old each battery report (or
        # report of a spray's end) was when handled, (report time, age), and from an RTL sent
        # to the vehicle taking it
        self.lags: list[tuple[float, float]] = []
        self.rtts: list[float] = []
        # drone -> trees a lost drone could still spray before its failsafe: given to no one
        # until its fate is known (heard again, or nothing else is left to fly)
        self.quarantine: dict[int, set[int]] = {}

    # record ---------------------------------------------------------------------------
    def note(self, t: float, kind: str, drone: int | None, message: str, **extra: Any) -> None:
        entry: dict[str, Any] = {"t": t, "type": kind, "drone": drone, "message": message}
        entry.update(extra)
        self.log.append(entry)
        log.info("t=%.1f %s", t, message)
        if self.feed is not None:
            self.feed.write({**entry, "type": "event", "kind": kind})

    def _seg(self, st: _Drone, kind: str, t0: float, t1: float, p0: np.ndarray, p1: np.ndarray,
             node0: int | None, node1: int | None, target: int | None = None,
             aborted: bool = False, rtl: bool = False) -> None:
        b0, l0 = st.battery, st.tank
        b1 = b0 - (t1 - t0) if kind != "swap" else fv.endurance(self.mission.drones[st.k])
        l1 = l0
        if kind == "spray" and not aborted and target is not None:
            l1 = l0 - float(self.dose[target])
        if kind == "swap":
            l1 = fv.tank(self.mission.drones[st.k])
        sortie = sum(1 for s in st.segments if s.kind == "swap") + 1
        st.segments.append(Segment(st.k, kind, t0, t1, np.asarray(p0, dtype=np.float64).copy(),
                                   np.asarray(p1, dtype=np.float64).copy(), node0, node1, b0, b1,
                                   l0, l1, sortie, target, started=t0, aborted=aborted,
                                   rtl=rtl))
        st.battery, st.tank = b1, l1

    def _position(self, st: _Drone) -> np.ndarray:
        if st.lla is None:
            return st.point.copy()
        return np.asarray(self.geo.to_enu(*st.lla), dtype=np.float64)

    def _cut(self, st: _Drone, t: float) -> np.ndarray:
        """End the leg in progress at t where the drone is; a spray in progress is aborted."""
        if st.phase == "hold":  # holding since leg_t0, at rest where it stopped
            self._seg(st, "hold", st.leg_t0, max(t, st.leg_t0), st.point, st.point, st.node,
                      st.node)
            st.leg_t0 = max(t, st.leg_t0)
            return st.point.copy()
        p = self._position(st)
        if st.hold is not None or st.arrived is not None:
            x, t_arr = (st.hold[0], st.hold[2]) if st.hold is not None else st.arrived  # type: ignore[misc]
            self._seg(st, "spray", t_arr, max(t, t_arr), self.fp[x + 1], self.fp[x + 1], x + 1,
                      x + 1, x, aborted=True)
            self.aborted.append((x, st.k, t))
            st.hold = st.arrived = None
            # it stays at the spray point: what comes next starts at that node
            st.node, st.point, st.leg_t0 = x + 1, self.fp[x + 1].copy(), max(t, t_arr)
            return st.point.copy()
        if st.phase in ("air", "home", "lost"):
            self._seg(st, "fly", st.leg_t0, max(t, st.leg_t0), st.point, p, st.node, None,
                      rtl=st.phase == "home")
        st.node, st.point, st.leg_t0 = None, p, t
        return p

    # messages -------------------------------------------------------------------------
    def _handle(self, st: _Drone, t: float, msg: Any) -> None:
        kind = msg.get_type()
        up = st.upload
        st.back = st.back or st.phase == "lost"
        if kind == "GLOBAL_POSITION_INT":
            st.lla = (msg.lat / 1e7, msg.lon / 1e7, msg.alt / 1000.0)
            st.relative_alt = msg.relative_alt / 1000.0
            if self.feed is not None and self.feed.due(st.k):
                self.feed.position(t, st.k, self._position(st), st.phase, st.link.t.battery)
        elif kind == "SERVO_OUTPUT_RAW":
            st.pwm = [int(getattr(msg, f"servo{i}_raw")) for i in range(1, 17)]
        elif kind in ("BATTERY_STATUS", "SYS_STATUS") and msg.battery_remaining >= 0:
            st.pct, st.pct_at = int(msg.battery_remaining), t
        if t < st.since and kind != "GLOBAL_POSITION_INT" and kind != "SERVO_OUTPUT_RAW":
            return  # queued before its last start: already acted on, or stale
        if kind == "MISSION_ITEM_REACHED" and up is not None and st.phase in ("air", "lost"):
            seq = int(msg.seq)
            if seq in up.arrive:
                x = up.targets[up.arrive.index(seq)]
                self._seg(st, "fly", st.leg_t0, t, st.point, self.fp[x + 1], st.node, x + 1)
                st.node, st.point, st.leg_t0 = x + 1, self.fp[x + 1].copy(), t
                st.arrived = (x, t)
                st.next_idx = up.targets.index(x)
                st.servo_on = self._servo_on(st)
            elif seq in up.hold:
                x = up.targets[up.hold.index(seq)]
                if st.arrived is None or st.arrived[0] != x:  # its arrival report was lost
                    self._seg(st, "fly", st.leg_t0, t, st.point, self.fp[x + 1], st.node, x + 1)
                    st.node, st.point, st.leg_t0 = x + 1, self.fp[x + 1].copy(), t
                    st.arrived = (x, t)
                    st.next_idx = up.targets.index(x)
                    st.servo_on = False  # what it reported before was of another point
                st.hold, st.held_at = (x, seq, st.arrived[1]), t
                st.servo_on = st.servo_on or self._servo_on(st)
        elif kind == "SERVO_OUTPUT_RAW":
            if (st.arrived is not None or st.hold is not None) and self._servo_on(st):
                st.servo_on = True
        elif kind == "MISSION_CURRENT" and st.hold is not None and int(msg.seq) > st.hold[1]:
            x, _, t_arr = st.hold
            # a decision taken on this report (home after the spray) acts as late as the
            # report is old: a vehicle may send it with its next telemetry, stamped with the
            # hold's end, so it can be older than any battery report
            self.lags.append((t, st.link.age(t)))
            st.hold = st.arrived = None
            sprayer = st.servo_on or self.export.sprayer == "sprayer"
            st.servo_on = False
            held = t - st.held_at >= float(self.tau[x]) - HOLD_TOL
            if up is not None and x in up.targets:
                st.next_idx = up.targets.index(x) + 1
            if sprayer and held:  # ground truth: the hold reached, held its time, sprayer on
                t0 = max(t - float(self.tau[x]), t_arr)
                self._seg(st, "spray", t0, t0 + float(self.tau[x]), self.fp[x + 1],
                          self.fp[x + 1], x + 1, x + 1, x)
                sp = Spray(x, st.k, t0, t0 + float(self.tau[x]))
                if x in self.sprays:
                    self.doubled.append(sp)
                else:
                    self.sprays[x] = sp
                self.quarantine.get(st.k, set()).discard(x)
                for o in self.drones:  # a race lost to a late upload: it must not spray it too
                    if o is not st and o.alive and o.phase == "air" and self._conflict(o) \
                            is not None:
                        self._pending.append(f"{self.mission.label(x)}, sprayed by drone "
                                             f"{st.k + 1}, is in drone {o.k + 1}'s mission")
                if self.feed is not None:
                    self.feed.write({"type": "spray", "t": sp.end, "drone": st.k, "target": x,
                                     "start": sp.t, "end": sp.end})
                st.leg_t0 = t0 + float(self.tau[x])
                self._check_battery(st, t)
            else:
                self._seg(st, "spray", t_arr, t, self.fp[x + 1], self.fp[x + 1], x + 1, x + 1, x,
                          aborted=True)
                self.aborted.append((x, st.k, t))
                self.note(t, "sprayer", st.k, f"drone {st.k + 1} left {self.mission.label(x)} "
                          + ("with the sprayer off" if held else
                             f"after {t - st.held_at:.2f} s of its {self.tau[x]:g} s hold")
                          + ": not counted")
                st.leg_t0 = t
        elif kind == "HEARTBEAT" and msg.type != ML.MAV_TYPE_GCS:
            armed = bool(msg.base_mode & ML.MAV_MODE_FLAG_SAFETY_ARMED)
            if armed and st.phase == "lost" and int(msg.custom_mode) == COPTER_MODES["RTL"]:
                p = self._cut(st, t)  # it took the RTL sent while it was silent: homing
                st.phase, st.home_eta = "home", t + fv.rtl_time(self.mission, st.k, p)
            if not armed and st.phase in ("air", "home", "hold", "lost"):
                rel = st.relative_alt
                off = float(np.hypot(*(self._position(st) - self.fp[0])[:2]))
                if rel is not None and rel < self.opt.landed_alt \
                        and off <= self.opt.home_tolerance:
                    self._landed(st, t)
                elif rel is not None and rel < self.opt.landed_alt:
                    self.fail(st.k, f"disarmed on the ground {off:.1f} m from the base", t)
                else:
                    self.fail(st.k, f"disarmed in the air ({rel:.1f} m above home)"
                              if rel is not None else "disarmed in the air", t)
        elif kind == "STATUSTEXT":
            self.note(t, "statustext", st.k, f"drone {st.k + 1} says: {msg.text}")
        elif kind in ("BATTERY_STATUS", "SYS_STATUS") and st.phase == "air":
            self.lags.append((t, st.link.age(t)))
            if st.hold is None and st.arrived is None:
                self._check_battery(st, t)
            else:
                self._check_battery_spraying(st, t)

    def _servo_on(self, st: _Drone) -> bool:
        sv = st.pwm
        ch = self.export.servo
        return len(sv) >= ch and sv[ch - 1] >= (self.export.pwm_on + self.export.pwm_off) / 2

    def staleness(self) -> float:
        """Vehicle seconds from a report to a command acting on it: the worst age of a
        battery report (or of a spray's end) when handled over the last ``STALE_WINDOW`` s
        of reports, plus the worst of the last RTL round trips. A decision whose outcome
        depends on when it acts keeps that much more battery in hand."""
        last = self.lags[-1][0] if self.lags else 0.0
        ages = [a for t, a in self.lags[-256:] if t >= last - STALE_WINDOW]
        return max(ages, default=0.0) + max(self.rtts[-8:], default=0.0)

    def _landed(self, st: _Drone, t: float) -> None:
        self._seg(st, "fly", st.leg_t0, max(t, st.leg_t0), st.point, self.fp[0], st.node, 0,
                  rtl=st.phase == "home")
        st.phase, st.node, st.point, st.leg_t0 = "ground", 0, self.fp[0].copy(), t
        st.landed_at, st.swapped, st.upload = t, False, None
        pct = st.pct
        d = self.mission.drones[st.k]
        left = (pct / 100.0 * fv.endurance(d)) if pct is not None else math.nan
        msg = f"drone {st.k + 1} landed at the base, battery {pct}%"
        if pct is not None and math.isfinite(left) and left < fv.reserve(d):
            msg += f": below the {fv.reserve(d):g} s reserve"
        self.note(t, "landed", st.k, msg, battery=pct)

    # decisions ----------------------------------------------------------------------------
    def fail(self, k: int, why: str, t: float | None = None, *, listening: bool = False) -> None:
        """Drone k is out (its unsprayed trees go to the others). ``listening``: its link
        still works, so it is first sent home (RTL, sprayer off) and what it did up to the
        acknowledgement is counted."""
        st = self.drones[k]
        if not st.alive:
            return
        airborne = st.phase not in ("ground", "failed")
        if airborne and listening:
            try:
                if st.link.set_mode(COPTER_MODES["RTL"]):
                    t = st.link.reply_time
                    self._draining = True
                    self._drain(st, until=t)
                    self._draining = False
            except LinkError:
                pass
            if not st.alive:
                return
        elif airborne:
            try:  # home, sprayer off, should a vehicle still be listening
                st.link.conn.mav.command_long_send(st.link.target, 1, ML.MAV_CMD_DO_SET_MODE, 0,
                                                   ML.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                                                   COPTER_MODES["RTL"], 0, 0, 0, 0, 0)
            except OSError:
                pass
        t = st.link.vehicle_time() if t is None else t
        if st.phase not in ("ground", "failed"):
            self._cut(st, t)
        st.alive, st.phase = False, "failed"
        st.queue = []
        self.quarantine.pop(k, None)  # its fate is known: what it did not spray is free
        self.failed[k] = t
        self.note(t, "fail", k, f"drone {k + 1} out: {why}; its trees go to the others")
        self._pending.append(f"drone {k + 1} failed")

    def _base_start(self, st: _Drone, t: float, planned: list[int], busy: set[int]) -> Start:
        """The re-plan start of a drone that keeps its sortie as it is (in the air: its trees
        join ``busy``), is on its way home or is at the base: full at the base after a swap."""
        d = self.mission.drones[st.k]
        if st.phase == "air":  # it finishes its sortie as uploaded, then swaps
            busy.update(x for x in (st.upload.targets if st.upload else ()) if x not in self.sprays)
            ready = t + self._remaining_need(st, t) + fv.swap_time(d)
        elif st.phase == "home":
            ready = st.home_eta + fv.swap_time(d)
        else:
            ready = max(t, st.leg_t0) + (0.0 if st.swapped else fv.swap_time(d))
        return Start(st.k, ready, 0, self.fp[0].copy(), fv.endurance(d), fv.tank(d), 1.0,
                     [x for x in planned if x not in busy], ready)

    def _remaining_need(self, st: _Drone, t: float) -> float:
        """Seconds the rest of the current sortie needs under the motion model."""
        up = st.upload
        if up is None:
            return 0.0
        rest = [x for x in up.targets if x not in self.sprays]
        nodes = [x + 1 for x in rest] + [0]
        a = st.node
        if a is None:
            first = from_here(self, st, nodes[0])  # from rest: the rest of its leg
            need = first - (t - st.leg_t0)
            legs = self.mission.route_leg_times(st.k, nodes)  # as flown: real turns
        else:
            flown = up.targets[:st.next_idx]
            heading = self.mission.turn_extra(st.k, [0, *(x + 1 for x in flown)])[1] \
                if a == (flown[-1] + 1 if flown else 0) else None
            legs = self.mission.route_leg_times(st.k, [a, *nodes], heading)
            need = float(legs[0]) - (t - st.leg_t0)
            legs = legs[1:]
        need = max(need, 0.0)
        for i, x in enumerate(rest):
            need += float(self.tau[x]) + float(legs[i])
        return need

    def _battery(self, st: _Drone, t: float) -> tuple[float, bool]:
        """Seconds of endurance drone st has left at t, and whether its last report agrees
        with the model's count. The report is whole percent, rounded down, and as old as it
        is: the truth lies in [pct, pct + 1) % less the time since. Within it the model's
        count stands; outside it (a battery drop, a faster drain) the report's lower bound."""
        e = fv.endurance(self.mission.drones[st.k])
        model = st.battery - max(0.0, t - st.leg_t0)
        if st.pct is None or not math.isfinite(e):
            return model, True
        low = st.pct / 100.0 * e - max(0.0, t - st.pct_at)
        high = low + e / 100.0
        if low - 1e-6 <= model <= high + 1e-6:
            return model, True
        return low, False

    def _check_battery(self, st: _Drone, t: float) -> None:
        pct = st.pct
        d = self.mission.drones[st.k]
        e = fv.endurance(d)
        if pct is None or not math.isfinite(e) or st.phase != "air" or self._draining:
            return
        have, _ = self._battery(st, t)
        need = self._remaining_need(st, t) + fv.reserve(d)
        if have >= need or st.k in self._low:
            return
        why = (f"battery {pct}% ({have:.0f} s) is below the {need:.0f} s the rest of its "
               "sortie and the reserve need")
        if self.opt.upload == "hold":
            self._low_hold(st, t, have, why)
            return
        cm = self._commit(st, t)
        if cm is not None and st.upload is not None:
            i, done = cm
            home = float(self._legs(st.k, st.upload.targets[:i + 1])[-1])
            if have >= (done - t) + home + fv.reserve(d) + self.staleness():
                self._low[st.k] = i
                self.note(t, "battery", st.k, f"drone {st.k + 1}: {why}; it goes home after "
                          f"{self.mission.label(st.upload.targets[i])}")
                self._pending.append(f"drone {st.k + 1} low battery")
                return
        if cm is None:
            why += "; no tree left before which it could take a new mission"
        else:
            why += f"; not enough to finish up to its next take-over point ({cm[1] - t:.0f} s) and fly home"
        self._home(st, t, why)
        self._pending.append(f"drone {st.k + 1} low battery")

    def _low_hold(self, st: _Drone, t: float, have: float, why: str) -> None:
        """Low battery, hold mode: home after the tree of the leg it flies when the battery
        covers that tree, a hold, the flight home and the reserve; else RTL now."""
        d = self.mission.drones[st.k]
        i = leg_index(st)
        up = st.upload
        if taking_off(st):  # it would not be stopped for an upload: home at once
            self._home(st, t, why + "; taking off: home at once")
            self._pending.append(f"drone {st.k + 1} low battery")
            return
        if i is not None and up is not None:
            x = up.targets[i]
            if st.hold is not None or st.arrived is not None:
                y, t_arr = (st.hold[0], st.hold[2]) if st.hold is not None \
                    else st.arrived  # type: ignore[misc]
                done = t_arr + float(self.tau[y]) + self._leg_to(st, i, y + 1)
            else:
                done = st.leg_t0 + self._leg_to(st, i, st.node)
            done += float(self.tau[x])
            home = float(self._legs(st.k, up.targets[:i + 1])[-1])  # as flown: its real turn
            if have >= (done - t) + hold_allowance(self) + home + fv.reserve(d):
                self._low[st.k] = i
                self.note(t, "battery", st.k, f"drone {st.k + 1}: {why}; it goes home after "
                          f"{self.mission.label(x)}")
                self._pending.append(f"drone {st.k + 1} low battery")
                return
        self._home(st, t, why + "; not enough to finish the tree it flies to and fly home")
        self._pending.append(f"drone {st.k + 1} low battery")

    def _check_battery_spraying(self, st: _Drone, t: float) -> None:
        """At a spray point: home at once (the spray aborted) when the battery cannot even
        finish this spray and fly home with the reserve left; else the check after it."""
        d = self.mission.drones[st.k]
        if st.pct is None or not math.isfinite(fv.endurance(d)) or self._draining \
                or st.k in self._low:
            return
        x, t_arr = (st.hold[0], st.hold[2]) if st.hold is not None else st.arrived  # type: ignore[misc]
        have, _ = self._battery(st, t)
        # after the spray the vehicle flies on to its next tree until an RTL sent on its
        # report of the spray's end acts: the staleness out, and as much back
        need = max(0.0, t_arr + float(self.tau[x]) - t) + 2.0 * self.staleness() \
            + fv.rtl_time(self.mission, st.k, self.fp[x + 1]) + fv.reserve(d)
        if have < need:
            self._home(st, t, f"battery {st.pct}% ({have:.0f} s) is below the {need:.0f} s "
                       f"that finishing the spray of {self.mission.label(x)}, flying home and "
                       "the reserve need")
            self._pending.append(f"drone {st.k + 1} low battery")

    def _home(self, st: _Drone, t: float, why: str) -> None:
        """RTL now (the drone's remaining trees go back to the pool)."""
        try:
            sent = st.link.vehicle_now()
            ok = st.link.set_mode(COPTER_MODES["RTL"])
            self.rtts.append(max(0.0, st.link.reply_time - sent))
        except LinkError as e:
            self.fail(st.k, str(e))
            return
        if not ok:
            self.fail(st.k, "refused RTL")
            return
        t = st.link.reply_time
        phase = st.phase
        self._draining = True
        # only what the vehicle did before it took the RTL: the leg is cut where the
        # acknowledgement found it (later reports are of the RTL, handled in its phase)
        self._drain(st, until=t)
        self._draining = False
        if st.phase != phase:
            return
        p = self._cut(st, t)
        st.phase, st.queue = "home", []
        st.home_eta = t + fv.rtl_time(self.mission, st.k, p)
        self.note(t, "home", st.k, f"drone {st.k + 1} sent home (RTL): {why}")

    def _upload(self, st: _Drone, up: Upload, t: float) -> bool:
        return self._upload_all([(st, up)], t)[0]

    def _guard(self, st: _Drone, end: int, due: float, out: dict[int, str]
               ) -> Callable[[], str | None]:
        """Asked before the last item of a drone's new mission goes: the reason to withhold
        it (noted in ``out``) when the vehicle reported an item past ``end`` (the last one
        the two missions share), or, by its own time and the ground station's staleness,
        would be past it (at ``due``) by the time the item acts; else None."""
        def check() -> str | None:
            cur = st.link.t.current
            at = st.link.vehicle_now() + self.staleness()
            why = None
            if cur is not None and cur > end:
                why = f"it had left item {end} (it was at {cur})"
            elif at > due:
                why = f"it would have left item {end} at {due:.1f} s (now {at:.1f} s)"
            if why is not None:
                out[st.k] = why
            return why
        return check

    def _upload_all(self, jobs: list[tuple[_Drone, Upload]], t: float, *,
                    retries: int | None = None, timeout: float | None = None,
                    guards: list[Callable[[], str | None]] | None = None) -> list[bool]:
        """Upload and verify each drone's mission, all vehicles at once, up to ``retries``
        attempts each (default the options'), each protocol step waiting up to ``timeout``
        seconds of the vehicle's time (default the link's); True where the vehicle holds
        exactly that mission."""
        ok = [False] * len(jobs)
        todo = list(range(len(jobs)))
        tries = self.opt.retries if retries is None else retries
        for attempt in range(1, tries + 1):
            if not todo:
                break
            for j in todo:
                jobs[j][0].uploads += 1
            errors = upload_verified_all([(jobs[j][0].link, jobs[j][1].items) for j in todo],
                                         timeout=timeout, guards=None if guards is None
                                         else [guards[j] for j in todo])
            left = []
            for j, e in zip(todo, errors, strict=True):
                st, up = jobs[j]
                if e is None:
                    ok[j] = True
                    self.note(t, "upload", st.k, f"drone {st.k + 1}: {len(up.items)} items "
                              f"uploaded and verified ({len(up.targets)} trees)")
                else:
                    left.append(j)
                    self.note(t, "upload", st.k, f"{e} (attempt {attempt}/{tries}); "
                              "not armed")
            todo = left
        return ok

    def _start(self, st: _Drone) -> float:
        if st.link.command(ML.MAV_CMD_DO_SET_MISSION_CURRENT, 1) != ML.MAV_RESULT_ACCEPTED:
            raise LinkError(f"drone {st.k + 1}: refused to set the current item")
        if st.link.command(ML.MAV_CMD_MISSION_START, 1, 0) != ML.MAV_RESULT_ACCEPTED:
            raise LinkError(f"drone {st.k + 1}: refused MISSION_START")
        return st.link.reply_time

    def _launch(self, st: _Drone, now: float) -> None:
        d = self.mission.drones[st.k]
        targets = [x for x in st.queue[0] if x not in self.sprays]
        if not targets:
            st.queue.pop(0)
            return
        if not st.swapped:  # the battery swap between two sorties
            t_sw = float(st.landed_at)  # type: ignore[arg-type]
            self._seg(st, "swap", t_sw, t_sw + fv.swap_time(d), self.fp[0], self.fp[0], 0, 0)
            st.swapped = True
        pct = st.link.t.battery
        need = self._sortie_time(st.k, targets) + fv.reserve(d)
        if pct is not None and math.isfinite(fv.endurance(d)) \
                and (pct + 1) / 100.0 * fv.endurance(d) < need:
            # wait for a charged battery, but not for ever: its trees go to the others
            st.waiting = now if st.waiting is None else st.waiting
            if now - st.waiting > 2.0 * fv.swap_time(d) + 10.0:
                self.fail(st.k, f"battery {pct}% is short of the {need:.0f} s its next sortie "
                          f"and the reserve need, and was not charged within "
                          f"{now - st.waiting:.0f} s", now)
            return
        st.waiting = None
        try:
            up = base_sortie(self.mission, st.k, targets, self.export)
        except InfeasibleError as e:
            self.fail(st.k, f"sortie not safe to fly: {e}", now)
            return
        if not self._upload(st, up, now):
            self.fail(st.k, "its mission could not be uploaded and verified", now)
            return
        if not self.opt.auto and not (self.confirm is not None and self.confirm(st.k, up)):
            self.fail(st.k, "the operator did not confirm the start", now)
            return
        try:
            if st.link.command(ML.MAV_CMD_COMPONENT_ARM_DISARM, 1) != ML.MAV_RESULT_ACCEPTED:
                self.fail(st.k, "refused to arm", now)
                return
            st.armed_ever = True
            t = self._start(st)
        except LinkError as e:
            self.fail(st.k, str(e), now)
            return
        st.queue.pop(0)
        st.upload, st.phase, st.node, st.point, st.leg_t0 = up, "air", 0, self.fp[0].copy(), t
        st.since, st.next_idx = t, 0
        self.note(t, "launch", st.k, f"drone {st.k + 1} armed and started: sortie of "
                  f"{len(targets)} trees, {self._sortie_time(st.k, targets):.0f} s planned")

    def _heading(self, st: _Drone) -> float | None:
        """The heading of the drone's last horizontal move (degrees from north), as its
        flight controller keeps it; None when it has made none since its take-off."""
        for sg in reversed(st.segments):
            if sg.kind == "swap":
                return None
            if sg.kind != "fly":
                continue
            dx, dy = (sg.p1 - sg.p0)[:2]
            if math.hypot(dx, dy) > AIR_POINT_EPS:
                return math.degrees(math.atan2(dx, dy))
        return None

    def _leg_to(self, st: _Drone, i: int, node: int | None) -> float:
        """Seconds of the leg to the tree of index i in the drone's mission from ``node``
        (None: from where it is, a point in the air), as flown: the mission's leg when it
        starts at the tree before, else from that node with the turn from the drone's
        heading."""
        up = st.upload
        assert up is not None
        x = up.targets[i]
        if node == (up.targets[i - 1] + 1 if i else 0):
            return float(self._legs(st.k, up.targets)[i])
        if node is None:  # from rest where it holds: the rest of its leg
            return from_here(self, st, x + 1)
        return float(self.mission.route_leg_times(st.k, [node, x + 1], self._heading(st))[0])

    def _legs(self, k: int, targets: Sequence[int]) -> np.ndarray:
        """Leg times of the mission base, ``targets``, base as flown (real turns): leg i
        flies to targets[i], the last one home."""
        return self.mission.route_leg_times(k, [0, *(x + 1 for x in targets), 0])

    def _sortie_time(self, k: int, targets: list[int]) -> float:
        nodes = [0, *(x + 1 for x in targets), 0]  # the route's time, real turns included
        return float(self.mission.route_leg_times(k, nodes).sum()
                     + sum(self.tau[x] for x in targets))

    # re-planning ------------------------------------------------------------------------------
    def _drain(self, st: _Drone, until: float | None = None) -> None:
        """Handle the messages a protocol exchange queued, in order (``until``: only those
        the vehicle sent up to that time)."""
        while st.link.events and st.alive:
            if until is not None and st.link.events[0][0] > until:
                return
            t, msg = st.link.events.popleft()
            self._handle(st, t, msg)

    def _hand_on(self, st: _Drone) -> None:
        """Handle drone st's reports read while another link waits for a reply (a
        command's acknowledgement), so that none queue; the battery check they call for is
        owed (``_recheck``), taken once the wait is over. Not during a re-plan: its
        exchanges read the links in their own order."""
        if self._replanning or self._handing or not st.alive or not st.link.events:
            return
        self._handing, draining = True, self._draining
        self._draining = True
        try:
            self._drain(st)
        finally:
            self._handing, self._draining = False, draining
        self._recheck.add(st.k)

    def _owed_checks(self) -> None:
        """The battery checks of the reports handed on during a wait (``_hand_on``)."""
        while self._recheck:
            st = self.drones[self._recheck.pop()]
            if not st.alive or st.phase != "air" or st.pct is None:
                continue
            if st.hold is None and st.arrived is None:
                self._check_battery(st, st.pct_at)
            else:
                self._check_battery_spraying(st, st.pct_at)

    def _conflict(self, st: _Drone) -> int | None:
        """The index in a flying drone's mission targets of the first tree it has still to
        spray that another drone has sprayed (after a late upload), or None."""
        up = st.upload
        if up is None:
            return None
        for i in range(st.next_idx, len(up.targets)):
            sp = self.sprays.get(up.targets[i])
            if sp is not None and sp.drone != st.k:
                return i
        return None

    def _commit(self, st: _Drone, t: float) -> tuple[int, float] | None:
        """Where a drone on a sortie can take a new mission: the index i in its mission's
        targets of the first tree it will have finished spraying at least ``margin`` after t
        (margin: time for the upload at the emulator's speed), and when. None: no such tree
        left (it finishes its sortie as uploaded)."""
        up = st.upload
        if up is None:
            return None
        legs = self._legs(st.k, up.targets)  # as flown: the real turn at each stop
        margin = max(2.0, COMMIT_WALL * self.clock.scale,
                     COMMIT_SLACK * max(self._took[-8:], default=0.0))
        if st.hold is not None or st.arrived is not None:
            x = st.hold[0] if st.hold is not None else st.arrived[0]  # type: ignore[index]
            t_arr = st.hold[2] if st.hold is not None else st.arrived[1]  # type: ignore[index]
            i, done = up.targets.index(x), t_arr + float(self.tau[x])
        else:
            i = st.next_idx
            if i >= len(up.targets):
                return None
            x = up.targets[i]
            done = st.leg_t0 + self._leg_to(st, i, st.node) + float(self.tau[x])
        while done - t < margin:
            if i + 1 >= len(up.targets):
                return None
            i += 1
            done += float(legs[i]) + float(self.tau[up.targets[i]])
        return i, done

    def replan(self, why: str) -> None:
        """Re-plan the unsprayed trees over the drones left and upload the new missions.

        A drone on a sortie keeps its mission up to the spray of the first tree it can
        still be given a new mission before (``_commit``), so the item it is flying never
        changes; its new mission repeats those items exactly and goes on from that tree
        (the re-planner's open start), uploaded and read back while it flies."""
        self._pending.clear()  # what happens from here on calls for another re-plan
        forced: set[int] = set()
        once = replan_hold if self.opt.upload == "hold" else MissionControl._replan_once
        self._replanning = True  # its exchanges read the links in their own order
        try:
            for _ in range(3):  # each attempt timed from its own start: no stall twice
                if once(self, why, forced, time.perf_counter()):
                    break
        finally:
            self._replanning = False

    def _replan_once(self, why: str, forced: set[int], wall0: float) -> bool:
        m = self.mission
        for st in self.drones:  # what the vehicles reported while the ground station was busy
            self._drain(st)
        t = max(st.link.vehicle_time() for st in self.drones)
        starts: list[Start] = []
        keep: dict[int, tuple[list[int], int]] = {}  # drone -> (targets kept, index of the last)
        due: dict[int, float] = {}  # drone -> when it leaves the last item it keeps
        lows: set[int] = set()  # drones that go home after what they keep
        busy: set[int] = set().union(*self.quarantine.values())
        for st in self.drones:
            if not st.alive or st.phase == "lost":
                continue
            planned = planned_trees(self, st)
            heard = st.link.t.heard
            others = [o.link.vehicle_time() for o in self.drones
                      if o is not st and o.alive and o.link.t.heard is not None]
            # silent by the wall, or behind the others' reports (a link going down, not
            # yet lost): an upload to it would wait out its timeout while the others wait
            silent = heard is None or (self.clock.now() - heard) / self.clock.scale > 1.0 \
                or max(others, default=-math.inf) - st.link.vehicle_time() > SILENT_BEHIND
            if st.phase == "air" and silent:
                forced.add(st.k)  # no upload to a drone out of touch: it keeps its mission
            cm = self._commit(st, t) if st.phase == "air" and st.k not in forced else None
            j = self._conflict(st) if st.phase == "air" else None
            if j is not None and (cm is None or j <= cm[0]):
                # it would fly to a tree already sprayed before a new mission can take over
                # (never a second dose): home, its trees to the others
                x = st.upload.targets[j]  # type: ignore[union-attr]
                self._home(st, t, f"{m.label(x)}, ahead in the items it flies, was sprayed by "
                           f"drone {self.sprays[x].drone + 1} meanwhile")
                forced.add(st.k)
                cm = None
                if not st.alive:
                    continue
            if cm is not None and st.upload is not None and st.k in self._low:
                i, done = cm  # low battery: home after the tree chosen then, then a swap
                j = self._low[st.k]
                legs = self._legs(st.k, st.upload.targets)
                while i > j:  # the decision's take-over point, not a later one
                    done -= float(legs[i]) + float(self.tau[st.upload.targets[i]])
                    i -= 1
                kept = list(st.upload.targets[:i + 1])
                keep[st.k], due[st.k] = (kept, i), done
                self._low.pop(st.k, None)
                lows.add(st.k)
                starts.append(kept_start(self, st, t, kept, done, planned, busy, low=True))
                continue
            if cm is not None and st.upload is not None:
                i, done = cm
                kept = list(st.upload.targets[:i + 1])
                keep[st.k], due[st.k] = (kept, i), done
                starts.append(kept_start(self, st, t, kept, done, planned, busy))
                continue
            starts.append(self._base_start(st, t, planned, busy))
        pool = [x for x in range(m.n) if x not in self.sprays and x not in busy]
        res = replan(m, t, starts, pool, budget=self.opt.budget, rounds=self.opt.rounds,
                     seed=self.opt.seed * 1_000_003 + len(self.replans))
        ok = True
        jobs: list[tuple[_Drone, Upload, Upload, int]] = []  # (drone, new, old, last item kept)
        for s, dp in zip(starts, res.plans, strict=True):
            st = self.drones[s.drone]
            st.queue = [list(q) for q in dp.sorties]
            if st.k not in keep or not st.alive or st.upload is None:
                continue
            kept, i = keep[st.k]
            old = st.upload
            more = [] if st.k in lows else list(dp.first)
            if st.k in lows:
                st.queue = [list(q) for q in ([dp.first] if dp.first else []) + dp.sorties]
            try:
                up = base_sortie(m, st.k, kept + more, self.export)
            except InfeasibleError as e:
                self.note(t, "clearance", st.k, f"drone {st.k + 1}: {e}; it finishes its "
                          "sortie as it is")
                forced.add(st.k)
                ok = False
                continue
            end = old.off[i]
            if up.items[:end + 1] != old.items[:end + 1]:
                self.note(t, "upload", st.k, f"drone {st.k + 1}: the new mission would change "
                          "items it is flying; it finishes its sortie as it is")
                forced.add(st.k)
                ok = False
                continue
            jobs.append((st, up, old, end))
        # in flight one attempt, each step at most twice the commit time: beyond it the
        # take-over point is gone, and a vehicle that slow is treated as lost
        withheld: dict[int, str] = {}
        verified_all = self._upload_all([(st, up) for st, up, _, _ in jobs], t, retries=1,
                                        timeout=2.0 * COMMIT_WALL * self.clock.scale,
                                        guards=[self._guard(st, end, due[st.k], withheld)
                                                for st, _, _, end in jobs])
        for (st, up, old, end), verified in zip(jobs, verified_all, strict=True):
            if st.k in withheld:  # it keeps its mission: what it reported is of that one
                self._drain(st)
                if st.alive and st.phase == "air":
                    self._home(st, st.link.vehicle_time(), f"its new mission was withheld: "
                               f"{withheld[st.k]}")
                forced.add(st.k)
                ok = False
                continue
            if not verified:
                # what it did on the items both missions share counts (a spray missed here
                # would be given to another drone); later reports may be of either mission
                while st.link.events and st.alive:
                    t_e, msg = st.link.events[0]
                    if msg.get_type() in ("MISSION_CURRENT", "MISSION_ITEM_REACHED") \
                            and int(msg.seq) > end:
                        break
                    st.link.events.popleft()
                    self._handle(st, t_e, msg)
                self.fail(st.k, "its new mission could not be uploaded and verified")
                ok = False
                continue
            # what it reported before the vehicle accepted the new mission was of the old
            # one, what came after of the new one (the two agree up to item ``end``)
            ack, late = st.link.reply_time, None
            self._took.append(max(0.0, ack - t))  # how long it took, by the vehicle's clock
            while st.link.events and st.alive:
                t_e, msg = st.link.events.popleft()
                if st.upload is old and t_e >= ack:
                    st.upload = up
                if st.upload is old and msg.get_type() == "MISSION_CURRENT" \
                        and int(msg.seq) > end:
                    late = int(msg.seq)
                self._handle(st, t_e, msg)
            if st.alive and st.upload is old:
                st.upload = up
            if late is not None and st.alive and st.phase == "air":
                # too late: it had left the items the two missions share, so the item it
                # flies was replaced under it: home, and its trees go to the others
                self._home(st, st.link.vehicle_time(), f"the new mission came after it had "
                           f"left item {end} (it was at {late})")
                forced.add(st.k)
                ok = False
        latency = time.perf_counter() - wall0
        self.latencies.append(latency)
        positions = {s.drone: [float(v) for v in s.point] for s in starts}
        self.replans.append(ReplanRecord(t, latency, res.makespan, len(pool), res.unserved,
                                         res.rounds, res.moves, res.plans, positions))
        self.unserved = list(res.unserved)
        msg = (f"re-plan ({why}): {len(pool)} trees for {len(starts)} drones, completion "
               f"{res.makespan:.1f} s; decision and uploads {latency * 1000:.0f} ms")
        if res.unserved:
            msg += f"; {len(res.unserved)} trees no drone left can reach: unserved"
        self.note(t, "replan", None, msg, latency=latency, makespan=res.makespan)
        if self.feed is not None:
            self.feed.write({"type": "replan", "t": t, "unserved": list(res.unserved),
                             "plans": [{"drone": p.drone, "first": p.first,
                                        "sorties": p.sorties} for p in res.plans]})
        return ok

    # the loop -----------------------------------------------------------------------------
    def _pump_all(self, wait: float = 0.0) -> None:
        for st in self.drones:
            try:
                st.link.pump(wait=wait if st is self.drones[0] else 0.0)
            except (OSError, ConnectionError) as e:
                if st.alive:
                    self.fail(st.k, f"link error: {e}")
            while st.link.events:
                t, msg = st.link.events.popleft()
                if st.alive:
                    self._handle(st, t, msg)
        for st in self.drones:
            if st.alive and st.back:  # heard again: what it did is known now; home
                st.back = False
                self.fail(st.k, "its link came back after it was lost", listening=True)
            elif st.phase == "lost" and time.monotonic() - st.rtl_sent > 0.5:
                self._send_rtl(st)

    def prepare(self) -> None:
        """What every re-plan needs, done before the flight so that no decision waits for
        it: the re-planner's kernels (compiled or loaded from numba's cache), each drone's
        leg times and the clearance check's ground model."""
        from ..warmup import warm_up
        from .sorties import prepare as prepare_sorties

        warm_up(simulator=True)
        m = self.mission
        for k in range(m.m):
            m.time_matrix(k)
            m.cost_matrix(k)
        prepare_sorties(self.plan, self.export)

    def ready(self) -> None:
        """Wait for every vehicle and check it can fly; a drone not ready is left out."""
        for st in self.drones:
            if not st.link.wait_heartbeat(self.opt.connect_timeout):
                self.fail(st.k, f"no heartbeat from {st.link.address}", 0.0)
                continue
            st.link.request_home()
        deadline = self.clock.now() + self.opt.connect_timeout * self.clock.scale
        while self.clock.now() < deadline:
            self._pump_all(wait=0.01)
            if all(not s.alive or (s.link.t.home is not None and s.link.t.battery is not None
                                   and (s.link.t.ekf_flags is not None
                                        or s.link.t.gps_fix is not None))
                   for s in self.drones):
                break
        for st in self.drones:
            if not st.alive:
                continue
            why = self._not_ready(st)
            if why:
                self.fail(st.k, f"not ready: {why}", 0.0)
            else:
                self.note(0.0, "ready", st.k, f"drone {st.k + 1} ready at {st.link.address}: "
                          f"battery {st.link.t.battery}%, home within "
                          f"{self.opt.home_tolerance:g} m of the base")

    def _not_ready(self, st: _Drone) -> str | None:
        tel = st.link.t
        flags, fix = tel.ekf_flags, tel.gps_fix
        if not ((flags is not None and flags & EKF_ABS == EKF_ABS) or (fix or 0) >= 3):
            return "no absolute position (EKF flags / GPS fix)"
        if tel.home is None:
            return "no home position"
        h = np.asarray(self.geo.to_enu(*tel.home), dtype=np.float64)
        off = float(np.hypot(h[0] - self.fp[0][0], h[1] - self.fp[0][1]))
        if off > self.opt.home_tolerance:
            return f"home is {off:.1f} m from the plan's base"
        if tel.armed:
            return "already armed"
        if tel.battery is None:
            return "no battery report"
        return None

    def _operator(self) -> None:
        while True:
            try:
                line = self.commands.get_nowait().strip().lower()
            except queue.Empty:
                return
            parts = line.split()
            if len(parts) == 3 and parts[0] == "fail" and parts[1] == "drone" \
                    and parts[2].isdigit():
                parts = ["fail", parts[2]]
            if len(parts) == 2 and parts[0] == "fail" and parts[1].isdigit() \
                    and 1 <= int(parts[1]) <= self.mission.m:
                self.fail(int(parts[1]) - 1, "the operator failed it", listening=True)
            else:
                self.note(self.clock.now(), "operator", None, f"unknown command {line!r} "
                          "(try: fail K)")

    def _check_links(self, now: float) -> None:
        """A drone is lost when silent beyond the timeout by the controller's clock and,
        when other drones are heard, by theirs too (so a stalled ground station, which then
        reads everyone's backlog, takes no one for lost); with no other drone heard, also
        for more than a second of wall time (a stall of the ground station is no silence)."""
        heard = [s for s in self.drones if s.alive and s.link.t.heard is not None]
        for st in heard:
            silent = now - float(st.link.t.heard)  # type: ignore[arg-type]
            others = [o.link.vehicle_time() for o in heard if o is not st]
            if others:
                silent = min(silent, max(others) - st.link.vehicle_time())
            elif silent / self.clock.scale <= 1.0:
                continue
            if silent > self.opt.link_timeout and st.phase != "lost":
                try:  # read it once more: the others may just have been read later
                    if st.link.pump():
                        continue
                except (OSError, ConnectionError):
                    pass
                self._drain(st)  # what it reported before it went silent counts
                if st.alive:
                    self._lose(st, f"link silent for {silent:.1f} s")

    def _lose(self, st: _Drone, why: str) -> None:
        """A drone in the air gone silent: out of the plan, told to come home (RTL, resent
        while it stays silent), its reports still read. The trees it could still spray
        before its own failsafe takes it home are quarantined (it may have heard the ground
        station up to now, so its failsafe may come ``gcs_failsafe`` after now, in the
        vehicles' time; it flies on from its last report meanwhile): given to no other
        drone until it is heard again (its reports then tell what it sprayed, and it is sent
        home) or nothing else is left to fly. The rest of its trees go to the others at
        once."""
        if st.phase not in ("air", "hold"):
            self.fail(st.k, why)
            return
        t = st.link.vehicle_time()
        self._send_rtl(st)
        now = max([self.clock.now()] + [o.link.vehicle_time() for o in self.drones])
        held = self._reachable(st, now + self.opt.gcs_failsafe)
        self.quarantine[st.k] = set(held)
        if st.phase == "hold":  # at rest: its record goes on from there
            self._cut(st, t)
        st.phase, st.queue = "lost", []
        self.note(t, "lost", st.k, f"drone {st.k + 1} lost: {why}; sent home (RTL); "
                  + (f"{', '.join(self.mission.label(x) for x in held)} it could still spray "
                     "before its failsafe stay its own until it is heard again or nothing "
                     "else is left" if held else "it can spray no tree before its failsafe")
                  + "; its other trees go to the others")
        self._pending.append(f"drone {st.k + 1} lost")

    def _send_rtl(self, st: _Drone) -> None:
        st.rtl_sent = time.monotonic()
        try:  # home, sprayer off, should the vehicle still be listening
            st.link.send_command(ML.MAV_CMD_DO_SET_MODE, ML.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                                 COPTER_MODES["RTL"])
        except OSError:
            pass

    def _reachable(self, st: _Drone, t_end: float) -> list[int]:
        """The unsprayed trees of a drone's mission it could begin to spray by ``t_end``
        from its last reported state, on route leg times 20 % faster than the model's."""
        up = st.upload
        if up is None:
            return []
        legs = self._legs(st.k, up.targets)
        out: list[int] = []
        if st.hold is not None or st.arrived is not None:
            x, t_arr = (st.hold[0], st.hold[2]) if st.hold is not None \
                else st.arrived  # type: ignore[misc]
            i = up.targets.index(x)
            out.append(x)
            clock, i = t_arr + float(self.tau[x]), i + 1
            first = float(legs[i]) if i < len(up.targets) else 0.0
        else:
            i = st.next_idx
            clock = st.leg_t0
            if i >= len(up.targets):
                return out
            first = self._leg_to(st, i, st.node)
        t0 = clock
        while i < len(up.targets):
            x = up.targets[i]
            arrive = clock + first
            if t0 + 0.8 * (arrive - t0) > t_end:
                break
            out.append(x)
            clock = arrive + float(self.tau[x])
            i += 1
            first = float(legs[i]) if i < len(up.targets) else 0.0
        return [x for x in out if x not in self.sprays]

    def _done(self) -> bool:
        alive = [s for s in self.drones if s.alive and s.phase != "lost"]
        if not all(s.phase == "ground" and not s.queue for s in alive):
            return False
        lost = [s for s in self.drones if s.alive and s.phase == "lost"]
        for st in lost:  # nothing else left to fly: the quarantined trees go to the others
            self.fail(st.k, "never heard again")
        return not lost

    def run(self) -> History:
        """Fly until every drone left is on the ground with nothing more to fly."""
        self.ready()
        if self._pending:
            self.replan("; ".join(self._pending))
        start = self.clock.now()
        while True:
            self._pump_all(wait=0.002)
            self._owed_checks()
            now = self.clock.now()
            self._operator()
            self._check_links(now)
            if self._pending:
                self.replan("; ".join(self._pending))
                continue
            for st in self.drones:
                if st.alive and st.phase == "ground" and st.queue:
                    swap_end = (st.landed_at or 0.0) + (0.0 if st.swapped else fv.swap_time(
                        self.mission.drones[st.k]))
                    if st.link.vehicle_time() >= swap_end:
                        self._launch(st, st.link.vehicle_time())
            if self._done():
                break
            if now - start > self.opt.max_time:
                self.note(now, "timeout", None, "gave up: max time reached")
                break
        return self.history()

    def history(self) -> History:
        m = self.mission
        final = [x for x in range(m.n) if x not in self.sprays]
        ends = [s.segments[-1].t1 for s in self.drones if s.alive and s.segments]
        completion = max(ends + [s.end for s in self.sprays.values()], default=0.0)
        if final:
            self.note(completion, "unserved", None,
                      f"{len(final)} trees left unsprayed: " + ", ".join(
                          m.ids[x] for x in final[:20]) + (" ..." if len(final) > 20 else ""))
        return History(
            plan=self.plan, segments=[s.segments for s in self.drones],
            sprays=sorted([*self.sprays.values(), *self.doubled], key=lambda s: (s.end, s.target)),
            aborted=self.aborted, unserved=final, events=self.log, replans=self.replans,
            factors=[[(0.0, 1.0)] for _ in range(m.m)], failed=self.failed, joins={},
            completion=completion, planned=self.plan.makespan)

    def close(self) -> None:
        for st in self.drones:
            st.link.close()
