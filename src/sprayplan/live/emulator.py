"""A MAVLink vehicle emulator for tests and benchmarks (no ArduPilot SITL needed).

Each :class:`EmulatedVehicle` speaks, over UDP on 127.0.0.1 (it sends to the ground station's
port, as ``sim_vehicle.py --out=udp:127.0.0.1:PORT`` does), the parts of ArduCopter's
MAVLink that ``sprayplan fly`` uses: HEARTBEAT (armed flag, custom mode), GLOBAL_POSITION_INT,
BATTERY_STATUS and SYS_STATUS, EKF_STATUS_REPORT, GPS_RAW_INT, HOME_POSITION, MISSION_CURRENT,
MISSION_ITEM_REACHED, SERVO_OUTPUT_RAW, STATUSTEXT, the mission upload and download protocol
(MISSION_COUNT / MISSION_REQUEST_INT / MISSION_ITEM_INT / MISSION_ACK) and COMMAND_LONG with
COMMAND_ACK (arm/disarm, set mode, mission start, set current item, home position).

How it flies: in AUTO it runs the uploaded items. DO_SET_SERVO switches an output at once;
navigation items are flown in legs from one stop to the next (a stop: a spray point, where
a waypoint is followed by one at the same place, or the base at the end). A leg between two
of the mission's nodes takes the motion model's leg time (``Mission.leg_time``, which under
the vehicle model is the flight controller's stop-to-stop profile with take-off and end
phases) with the real turn from the heading it flew last (``Mission.turn_extra``); a leg
started from rest at a point in the air (after LOITER or BRAKE) flies the corners left of
its leg, each in its ``Drone.travel_time`` (a straight leg: as the simulator's legs from a
point); an RTL from a point in the air takes the
motion model's RTL time from there (``fleet_view.rtl_time``). The time is spread along the leg's corners in
proportion to their length, and every corner is reported reached. A waypoint hold lasts the
whole seconds ArduCopter keeps (``motion.flown_hold``). Battery: seconds of endurance,
drained in the air at ``Faults.drain`` per second, reported in percent; it is swapped
(full again) half the drone's swap time after a landing (or a battery drop on the ground),
standing in for the operator.

Pacing (:class:`PacedClock`): sped up, a stall of the ground station (its process
descheduled on a loaded machine, or busy computing) would cost the vehicles ``scale`` times
its length; against real vehicles it costs its length. So while the ground station has not
beaten (``PacedClock.beat``, at each read of its links) for more than ``stall`` wall
seconds (or, with ``lead``, it has reports to handle that old or older), the emulated time
runs at real speed:
the vehicles fly on through the stall (real vehicles do not wait) for what it would last
at real time.

Every event goes out stamped with its exact emulated time: a GLOBAL_POSITION_INT with that
``time_boot_ms`` precedes each MISSION_ITEM_REACHED, COMMAND_ACK and mode change, so the
ground station can time events by the vehicle's clock even when the emulator runs faster
than real time (``ScaledClock``).

BRAKE, LOITER and GUIDED stop a vehicle flying a leg: it decelerates along the leg at its
``WPNAV_ACCEL`` (stopping short of the leg's next corner), reports its velocity falling to
zero in GLOBAL_POSITION_INT and holds where it came to rest; AUTO resumes from the current
item (MAV_CMD_DO_SET_MISSION_CURRENT), from rest at that point. Every upload begun while
it flies in AUTO (a leg or a waypoint hold) is noted in ``auto_uploads`` (refused with
``Faults.strict_uploads``), every mode change in ``modes``.

Injectable faults (:class:`Faults`): a lost link (the radio goes silent and the vehicle
returns home, as ArduPilot's GCS failsafe FS_GCS_ENABLE=1 does, sprayer off), a crash
(disarmed in the air; it stays where it fell), a battery drop, faster drain, and refused
uploads (MISSION_ACK with MAV_MISSION_DENIED; ``refuse_in_air``: only those in the air), and
a muted radio (``mute``: its reports held back for a while, then delivered late, in order).

The emulator also keeps the physical truth, ``sprays``: every hold completed at a spray
point with the sprayer on, so tests can compare it with what the ground station believed,
and ``uploads``: for each mission accepted, whether it was in the air, the item it was
flying and the first item the new mission changed.
"""

from __future__ import annotations

import math
import multiprocessing as mp
import select
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..mission import Mission
from ..motion import model as motion_model
from ..sim import fleet_view as fv
from ..sim.check import AIR_POINT_EPS
from ._mav import ML, mavutil
from .clock import ScaledClock

COPTER_MODES = {"STABILIZE": 0, "AUTO": 3, "GUIDED": 4, "LOITER": 5, "RTL": 6, "LAND": 9,
                "BRAKE": 17}
HOLDING = (COPTER_MODES["LOITER"], COPTER_MODES["GUIDED"], COPTER_MODES["BRAKE"])
EKF_GOOD = (ML.EKF_ATTITUDE | ML.EKF_VELOCITY_HORIZ | ML.EKF_VELOCITY_VERT
            | ML.EKF_POS_HORIZ_ABS | ML.EKF_POS_VERT_ABS)
NODE_TOL = 0.05  # metres: a point this close to a node is that node (items hold 1e-7 degrees)
BRAKE_SHORT = 0.2  # metres: a stop ends at least this far short of the leg's next corner


class PacedClock(ScaledClock):
    """A :class:`ScaledClock` shared by the emulator's process and the ground station's
    (forked with it): ``scale`` times real speed, but real speed while either side has not
    beaten for more than ``stall`` wall seconds, or the ground station's last beat said it
    was ``lead`` or more vehicle seconds behind the vehicles' reports (default: no bound;
    with one, every protocol exchange, during which the other vehicles' reports wait, runs
    at real speed and its timeouts in the vehicles' time last ``scale`` times longer; see
    the module doc;
    the emulator's own stalls are no more real than the ground station's: a flight
    controller is never descheduled). Both processes read the same time, a pure function
    of the wall clock and the shared state, so it never runs backwards."""

    GCS, EMULATOR = 1, 2  # the beat slots in the shared state

    def __init__(self, scale: float = 1.0, start: float | None = None,
                 stall: float = 0.01, lead: float = math.inf) -> None:
        super().__init__(scale, start)
        if not (stall > 0 and lead >= 0):
            raise ValueError(f"stall must be > 0 and lead >= 0, got {stall}, {lead}")
        self.stall, self.lead = float(stall), float(lead)
        # withheld emulated seconds, the wall time each side's allowance ends, wall time
        # accounted up to
        self._state = mp.get_context("fork").Array("d", [0.0, self.start, self.start,
                                                         self.start])

    def _withheld_at(self, wall: float) -> float:
        withheld, gcs, emu, acct = self._state[:]
        return withheld + (self.scale - 1.0) * max(0.0, wall - max(acct, min(gcs, emu)))

    def now(self) -> float:
        with self._state.get_lock():
            wall = time.monotonic()
            return (wall - self.start) * self.scale - self._withheld_at(wall)

    def beat(self, side: int = GCS, behind: float = 0.0) -> None:
        """That side runs (the ground station: at each read of its links, ``behind``: the
        age of the oldest report it has still to handle; the emulator: at each tick)."""
        with self._state.get_lock():
            wall = time.monotonic()
            self._state[0] = self._withheld_at(wall)
            room = max(0.0, self.lead - behind) / self.scale
            self._state[side] = wall + min(self.stall, room)
            self._state[3] = wall

    def withheld(self) -> float:
        """Emulated seconds the pacing has withheld so far (run at real speed)."""
        with self._state.get_lock():
            return self._withheld_at(time.monotonic())


@dataclass
class Faults:
    """Faults one emulated vehicle suffers (times in emulated seconds)."""

    link_lost_at: float | None = None
    crash_at: float | None = None
    battery_drop: tuple[float, float] | None = None  # (time, percentage points lost)
    # (time, s): from that time, once in the air, the battery drops to what an RTL from
    # where it is then needs plus s seconds (the worst drop a ground station acting at once
    # can still save)
    battery_to: tuple[float, float] | None = None
    drain: float = 1.0
    refuse_uploads: int = 0  # the first N uploads are refused
    corrupt_readback: bool = False  # the mission read back differs from the one uploaded
    no_fix: bool = False  # EKF without absolute position, no GPS fix
    strict_uploads: bool = False  # refuse a mission upload that comes while flying in AUTO
    refuse_in_air: int = 0  # the first N uploads that come while it is in the air are refused
    # (from, to): its reports are held back (a stalled radio), then all arrive at ``to``; it
    # still hears the ground station meanwhile
    mute: tuple[float, float] | None = None


@dataclass
class _Leg:
    t: list[float]  # time at each corner, t[0] the start
    p: list[np.ndarray]
    seqs: list[int | None]  # item reached at each corner (None: none)
    end: str  # "stop" (a spray point), "land" (the base)


@dataclass
class _Upload:
    count: int
    items: list[Any] = field(default_factory=list)


def _first_change(old: list[Any], new: list[Any]) -> int | None:
    """The first sequence number (home, item 0, left out) where two missions differ, or
    None when they are the same."""
    fields = ("frame", "command", "param1", "param2", "param3", "param4", "x", "y", "z")
    for s in range(1, max(len(old), len(new))):
        if s >= len(old) or s >= len(new) \
                or any(getattr(old[s], f) != getattr(new[s], f) for f in fields):
            return s
    return None


class EmulatedVehicle:
    """One emulated copter; drone ``drone`` of ``mission`` (system id drone + 1)."""

    def __init__(self, mission: Mission, drone: int, port: int, clock: ScaledClock,
                 faults: Faults | None = None) -> None:
        if mission.geo is None:
            raise ValueError("the emulator needs a geo-referenced mission")
        self.mission = mission
        self.k = drone
        self.d = mission.drones[drone]
        self.geo = mission.geo
        self.clock = clock
        self.faults = faults or Faults()
        self.fp = np.asarray(mission.flight_points, dtype=np.float64)
        self.pos = self.fp[0].copy()
        self.endurance = fv.endurance(self.d)
        self.battery = self.endurance
        self.armed = False
        self.landed = True
        self.crashed = False
        self.link_up = True
        self.mode = COPTER_MODES["STABILIZE"]
        self.items: list[Any] = []
        self.cur = 0
        self.servo: dict[int, int] = {}
        self.leg: _Leg | None = None
        self.hold: tuple[float, float, int, np.ndarray] | None = None  # (t0, t1, seq, point)
        self.from_point = False
        self.course: float | None = None  # heading of the last leg that moved horizontally
        self.landed_at: float | None = None
        self.t = 0.0
        self.upload: _Upload | None = None
        self.sprays: list[tuple[int, float, float]] = []  # (target, t0, t1) sprayed for real
        self.landings: list[tuple[float, float]] = []  # (time, battery seconds left)
        # each mission accepted: (time, in the air, current item, first item it changed)
        self.uploads: list[tuple[float, bool, int, int | None]] = []
        # battery seconds an RTL straight after the battery drop would land with
        self.after_drop: tuple[float, float] | None = None  # (drop time, seconds)
        self.armed_ever = False
        self.braking: tuple[float, float, np.ndarray, np.ndarray, float, float] | None = None
        # uploads begun while it flew in AUTO (a leg or a waypoint hold): (time, current item)
        self.auto_uploads: list[tuple[float, int]] = []
        self.holds: list[tuple[float, int]] = []  # (time, mode) of each BRAKE / LOITER taken
        self.modes: list[tuple[float, int]] = []  # (time, mode) of every mode change
        self._drop_done = False
        self._muted = False
        self._held: list[tuple[str, tuple[Any, ...]]] = []  # reports held back while muted
        self._last_command: tuple[int, float, float] | None = None
        self._last_result = 0
        self._tick = 0
        self.conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}",
                                               source_system=drone + 1, source_component=1)

    # helpers ---------------------------------------------------------------------------
    def _node(self, p: np.ndarray) -> int | None:
        d = np.linalg.norm(self.fp - p, axis=1)
        j = int(np.argmin(d))
        return j if d[j] < NODE_TOL else None

    def _enu(self, it: Any) -> np.ndarray:
        alt = it.z + (self.geo.alt if it.frame == ML.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
                      or it.frame == ML.MAV_FRAME_GLOBAL_RELATIVE_ALT else 0.0)
        return np.asarray(self.geo.to_enu(it.x / 1e7, it.y / 1e7, alt), dtype=np.float64)

    def _position_at(self, t: float) -> np.ndarray:
        lg = self.leg
        if lg is None:
            return self.pos
        for i in range(1, len(lg.t)):
            if t <= lg.t[i]:
                dt = lg.t[i] - lg.t[i - 1]
                lam = 1.0 if dt <= 0 else (t - lg.t[i - 1]) / dt
                return lg.p[i - 1] + lam * (lg.p[i] - lg.p[i - 1])
        return lg.p[-1]

    # sending -----------------------------------------------------------------------------
    def _send(self, fn: str, *args: Any) -> None:
        if self.link_up and self._muted:
            self._held.append((fn, args))
        elif self.link_up:
            getattr(self.conn.mav, fn)(*args)

    def _ms(self, t: float) -> int:
        return round(float(t * 1000.0)) & 0xFFFFFFFF

    def send_position(self, t: float) -> None:
        lla = self.geo.to_geodetic(self.pos)
        v = np.clip(np.round(self._velocity() * 100.0), -32767, 32767)  # cm/s (int16)
        self._send("global_position_int_send", self._ms(t), round(float(lla[0] * 1e7)),
                   round(float(lla[1] * 1e7)), round(float(lla[2] * 1000)),
                   round(float((lla[2] - self.geo.alt) * 1000)), int(v[1]), int(v[0]),
                   int(-v[2]), 65535)

    def send_heartbeat(self) -> None:
        base = ML.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (ML.MAV_MODE_FLAG_SAFETY_ARMED
                                                       if self.armed else 0)
        status = ML.MAV_STATE_ACTIVE if self.armed else ML.MAV_STATE_STANDBY
        self._send("heartbeat_send", ML.MAV_TYPE_QUADROTOR, ML.MAV_AUTOPILOT_ARDUPILOTMEGA,
                   base, self.mode, status)

    def _percent(self) -> int:
        if not math.isfinite(self.endurance):
            return 100
        return int(max(0.0, min(100.0, 100.0 * self.battery / self.endurance)))

    def send_status(self, t: float) -> None:
        self.send_heartbeat()
        pct = self._percent()
        volt = [16000] + [65535] * 9
        self._send("battery_status_send", 0, ML.MAV_BATTERY_FUNCTION_ALL,
                   ML.MAV_BATTERY_TYPE_LIPO, 2500, volt, 1000, -1, -1, pct)
        self._send("sys_status_send", 0, 0, 0, 500, 16000, 1000, pct, 0, 0, 0, 0, 0, 0)
        bad = self.faults.no_fix
        self._send("ekf_status_report_send", 0 if bad else EKF_GOOD, 0.1, 0.1, 0.1, 0.1, 0.1)
        lla = self.geo.to_geodetic(self.pos)
        self._send("gps_raw_int_send", self._ms(t) * 1000, 1 if bad else 3,
                   round(float(lla[0] * 1e7)), round(float(lla[1] * 1e7)), round(float(lla[2] * 1000)),
                   80, 80, 0, 0, 12)
        self.send_servo(t)

    def send_servo(self, t: float) -> None:
        out = [self.servo.get(i, 1100) for i in range(1, 17)]
        self._send("servo_output_raw_send", (self._ms(t) * 1000) & 0xFFFFFFFF, 0, *out)

    def send_home(self) -> None:
        self._send("home_position_send", round(float(self.geo.lat * 1e7)),
                   round(float(self.geo.lon * 1e7)), round(float(self.geo.alt * 1000)), 0.0, 0.0,
                   0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0)

    def _event(self, t: float) -> None:
        """Stamp the next message with time t (a position report first)."""
        self.send_position(t)

    def _text(self, t: float, severity: int, text: str) -> None:
        self._event(t)
        self._send("statustext_send", severity, text.encode()[:50])

    # flying ---------------------------------------------------------------------------------
    def _start_leg(self, t: float) -> None:
        """Execute DO items from the current item and start the leg to the next stop."""
        items = self.items
        corners: list[np.ndarray] = [self.pos.copy()]
        seqs: list[int | None] = [None]
        end = "stop"
        s = max(self.cur, 1)
        while s < len(items):
            it = items[s]
            if it.command == ML.MAV_CMD_DO_SET_SERVO and len(corners) == 1:
                self.servo[int(it.param1)] = int(it.param2)
                self.send_servo(t)
                s += 1
                continue
            if it.command == ML.MAV_CMD_DO_CHANGE_SPEED:
                s += 1
                continue
            if it.command in (ML.MAV_CMD_NAV_RETURN_TO_LAUNCH, ML.MAV_CMD_NAV_LAND):
                corners.append(self.fp[0].copy())
                seqs.append(s)
                end = "land"
                break
            if it.command == ML.MAV_CMD_NAV_TAKEOFF:
                p = self.fp[0].copy()
                p[2] += it.z
                corners.append(p)
                seqs.append(s)
                s += 1
                continue
            if it.command == ML.MAV_CMD_NAV_WAYPOINT:
                p = self._enu(it)
                if len(corners) == 1 and np.linalg.norm(p - self.pos) < NODE_TOL \
                        and it.param1 >= 1.0:
                    self.cur = s  # a hold here: start it
                    self._reached(t, s)
                    hold = float(motion_model.flown_hold(it.param1))
                    self.hold = (t, t + hold, s, self.pos.copy())
                    return
                corners.append(p)
                seqs.append(s)
                nxt = s + 1
                while nxt < len(items) and items[nxt].command >= 100:
                    nxt += 1
                if nxt < len(items) and items[nxt].command == ML.MAV_CMD_NAV_WAYPOINT \
                        and np.linalg.norm(self._enu(items[nxt]) - p) < NODE_TOL:
                    break  # the arrive waypoint of a spray point
                s += 1
                continue
            s += 1  # an item the emulator does not fly: skipped
        if len(corners) == 1:
            self.cur = len(items)
            return
        a = None if self.from_point else self._node(corners[0])
        b = self._node(corners[-1])
        if a is not None and b is not None:  # with the real turn from the heading flown last
            extra, self.course = self.mission.turn_extra(self.k, [a, b], self.course)
            dur = float(self.mission.leg_time(self.k, a, b)) + float(extra[0])
        else:  # from rest at a point in the air: along the corners left, each at the
            # cruise and vertical speeds (never sooner than the straight line to its end)
            dur = self._from_point_time(corners, b)
            dx, dy = (corners[-1] - corners[0])[:2]
            if math.hypot(dx, dy) > AIR_POINT_EPS:  # as the history checker reads it
                self.course = math.degrees(math.atan2(dx, dy))
        self.from_point = False
        # the leg's time spread over its corners as the cruise and vertical speeds share it
        lengths = [float(self.d.travel_time(corners[i - 1], corners[i]))
                   for i in range(1, len(corners))]
        total = sum(lengths)
        ts = [t]
        for ln in lengths:
            ts.append(ts[-1] + (dur * ln / total if total > 0 else 0.0))
        ts[-1] = t + dur
        self.leg = _Leg(ts, corners, seqs, end)
        self.cur = next((q for q in seqs if q is not None), s)
        self._event(t)
        self._send("mission_current_send", self.cur)

    def _from_point_time(self, corners: list[np.ndarray], b: int | None) -> float:
        """Seconds of a leg from rest at ``corners[0]`` through its other corners: the sum
        of ``Drone.travel_time`` over them. A corner within ``NODE_TOL`` of a node's
        vertical (the climb above the tree just left, the descent to the next) is taken on
        it, and the last, a node's item, at the node's point: items hold 1e-7 degrees, up
        to 7 mm off, a millisecond each at 5 m/s, the checker's whole tolerance on a short
        leg."""
        pts = [corners[0]]
        for i, c in enumerate(corners[1:], start=1):
            if i == len(corners) - 1 and b is not None:
                pts.append(self.fp[b])
                continue
            gap = np.hypot(*(self.fp[:, :2] - c[:2]).T)
            j = int(np.argmin(gap))
            pts.append(np.array([self.fp[j, 0], self.fp[j, 1], c[2]]) if gap[j] < NODE_TOL
                       else c)
        return float(sum(float(self.d.travel_time(pts[i - 1], pts[i]))
                         for i in range(1, len(pts))))

    def _reached(self, t: float, seq: int) -> None:
        self._event(t)
        self._send("mission_item_reached_send", seq)

    def _advance_to(self, t: float) -> None:
        """Run the flight up to time t, event by event."""
        while True:
            if self.crashed or not self.armed:
                self.t = t
                return
            if self.braking is not None:
                self._braking_to(t)
                return
            if self.hold is not None:
                t0, t1, seq, p = self.hold
                if t1 > t:
                    break
                self.hold = None
                node = self._node(p)
                if node is not None and node > 0 and any(
                        v >= 1500 for v in self.servo.values()):
                    self.sprays.append((node - 1, t0, t1))
                self.cur = seq + 1
                self._event(t1)
                self._send("mission_current_send", self.cur)
                self._drain(t1)
                self._start_leg(t1)
                continue
            lg = self.leg
            if lg is None:
                break
            done = False
            for i in range(1, len(lg.t)):
                if lg.seqs[i] is not None and lg.t[i] <= t:
                    self.pos = lg.p[i].copy()
                    self._drain(lg.t[i])
                    seq = int(lg.seqs[i])  # type: ignore[arg-type]
                    if seq >= 0:  # -1: the end of an RTL
                        self._reached(lg.t[i], seq)
                    nxt = seq + 1
                    lg.seqs[i] = None
                    if i == len(lg.t) - 1:
                        self.leg = None
                        done = True
                        if lg.end == "land":
                            self._land(lg.t[i])
                        else:
                            self.cur = nxt
                            self._send("mission_current_send", self.cur)
                            self._start_leg(lg.t[i])
                        break
                    self.cur = nxt
                    self._send("mission_current_send", self.cur)
            if not done:
                break
        if self.leg is not None:
            self.pos = self._position_at(t)
        self._drain(t)

    def _drain(self, t: float) -> None:
        if self.armed and not self.landed and t > self.t:
            self.battery -= self.faults.drain * (t - self.t)
        self.t = max(self.t, t)

    def _land(self, t: float) -> None:
        self._drain(t)
        self.pos = self.fp[0].copy()
        self.landed = True
        self.armed = False
        self.landed_at = t
        self.landings.append((t, self.battery))
        self.leg = None
        self.hold = None
        for ch in self.servo:
            self.servo[ch] = 1100
        self._text(t, ML.MAV_SEVERITY_INFO, "Disarming motors")
        self.send_heartbeat()

    def _stop(self, t: float) -> None:
        """Hold position where it is (LOITER, BRAKE, GUIDED)."""
        self._advance_to(t)
        self.leg = None
        self.hold = None
        self.braking = None
        if not self.landed:
            # stopped at a node (a waypoint hold cut there): the next leg is that node's
            self.from_point = self._node(self.pos) is None
            # hold exactly the point it reports, so the ground station's record is exact
            lla = self.geo.to_geodetic(self.pos)
            q = (round(lla[0] * 1e7) / 1e7, round(lla[1] * 1e7) / 1e7,
                 round(lla[2] * 1000) / 1000)
            self.pos = np.asarray(self.geo.to_enu(*q), dtype=np.float64)

    def _rtl(self, t: float) -> None:
        self._stop(t)
        self.mode = COPTER_MODES["RTL"]
        for ch in self.servo:
            self.servo[ch] = 1100
        if self.landed:
            return
        # the flight controller's RTL from rest here: climb, fly home, (loiter,) land
        dur = fv.rtl_time(self.mission, self.k, self.pos)
        base = self.fp[0]
        top = self.pos[2]
        if self.d.vehicle is not None and self.d.flies_vehicle:
            top = base[2] + float(motion_model.rtl_altitude(
                self.d.vehicle, float(np.hypot(*(self.pos[:2] - base[:2]))),
                float(self.pos[2] - base[2])))
        up = np.array([self.pos[0], self.pos[1], top])
        over = np.array([base[0], base[1], top])
        corners = [self.pos.copy(), up, over, base.copy()]
        lengths = [float(self.d.travel_time(corners[i - 1], corners[i])) for i in range(1, 4)]
        total = sum(lengths)
        ts = [t]
        for ln in lengths:
            ts.append(ts[-1] + (dur * ln / total if total > 0 else 0.0))
        ts[-1] = t + dur
        self.leg = _Leg(ts, corners, [None, None, None, -1], "land")
        self.from_point = False

    def set_mode(self, t: float, mode: int) -> None:
        if mode == self.mode and mode != COPTER_MODES["AUTO"]:
            return
        self.modes.append((t, mode))
        if mode == COPTER_MODES["RTL"]:
            self._rtl(t)
        elif mode == COPTER_MODES["AUTO"]:
            self._stop(t) if self.mode != COPTER_MODES["AUTO"] else None
            self.mode = mode
            if self.armed and self.leg is None and self.hold is None:
                if self.landed:
                    if self.cur == 0:
                        self.cur = 1
                    self.landed = False
                    self.landed_at = None
                self._start_leg(t)
        elif mode in HOLDING:
            self._hold_mode(t, mode)
        else:
            self._stop(t)
            self.mode = mode
        self._event(t)
        self.send_heartbeat()

    # holding (BRAKE, LOITER) and resuming ---------------------------------------------------
    def _decel(self) -> float:
        """The horizontal deceleration of a stop, m/s² (the vehicle's WPNAV_ACCEL)."""
        vp = self.d.vehicle
        return float(vp.WPNAV_ACCEL) if vp is not None else 2.5

    def _hold_mode(self, t: float, mode: int) -> None:
        """BRAKE / LOITER / GUIDED: from a leg it decelerates along the leg at ``_decel``
        (stopping short of the leg's next corner) and then holds where it came to rest; from
        a waypoint hold or at rest it holds where it is."""
        self._advance_to(t)
        lg = self.leg
        if not self.landed:
            self.holds.append((t, mode))
        if lg is None or self.landed:
            self._stop(t)
            self.mode = mode
            return
        i = next((j for j in range(1, len(lg.t)) if t <= lg.t[j]), len(lg.t) - 1)
        seg = lg.p[i] - lg.p[i - 1]
        dt = lg.t[i] - lg.t[i - 1]
        length = float(np.linalg.norm(seg))
        v = length / dt if dt > 0 else 0.0
        a = self._decel()
        left = float(np.linalg.norm(lg.p[i] - self.pos))
        dist = min(v * v / (2.0 * a), max(0.0, left - BRAKE_SHORT))
        self.leg = None
        self.mode = mode
        if v <= 0.0 or dist <= 0.0 or length <= 0.0:
            self._stop(t)
            return
        tau = (v - math.sqrt(max(0.0, v * v - 2.0 * a * dist))) / a
        self.braking = (t, t + tau, self.pos.copy(), seg / length, v, a)
        self.from_point = True

    def _braking_to(self, t: float) -> None:
        """Move along a stop in progress up to t; at rest it holds the point it reports."""
        t0, t1, p0, u, v, a = self.braking  # type: ignore[misc]
        tau = min(t, t1) - t0
        self.pos = p0 + u * (v * tau - 0.5 * a * tau * tau)
        self._drain(t)
        if t >= t1:
            self.braking = None
            self._stop(t)

    def _velocity(self) -> np.ndarray:
        """Velocity now (east, north, up), m/s: along the leg's corner, or of the stop."""
        if self.braking is not None:
            t0, t1, _, u, v, a = self.braking
            return u * max(0.0, v - a * (min(self.t, t1) - t0))
        lg = self.leg
        if lg is None or self.hold is not None:
            return np.zeros(3)
        for i in range(1, len(lg.t)):
            if self.t <= lg.t[i]:
                dt = lg.t[i] - lg.t[i - 1]
                return (lg.p[i] - lg.p[i - 1]) / dt if dt > 0 else np.zeros(3)
        return np.zeros(3)

    def _upload_in_auto(self, t: float) -> bool:
        """Note an upload begun while it flies in AUTO (a leg or a waypoint hold); True when
        it is refused for that (``Faults.strict_uploads``) or as ``Faults.refuse_in_air``."""
        if not self.landed and self.faults.refuse_in_air > 0:
            self.faults.refuse_in_air -= 1
            return True
        if self.landed or self.mode != COPTER_MODES["AUTO"] or not self.armed:
            return False
        if self.leg is None and self.hold is None:
            return False
        self.auto_uploads.append((t, self.cur))
        return self.faults.strict_uploads

    # receiving ----------------------------------------------------------------------------
    def _ack(self, t: float, command: int, result: int) -> None:
        self._event(t)
        self._send("command_ack_send", command, result)

    def handle(self, t: float, msg: Any) -> None:
        kind = msg.get_type()
        if getattr(msg, "target_system", self.k + 1) not in (0, self.k + 1):
            return
        if kind == "MISSION_COUNT":
            if self._upload_in_auto(t):
                self._send("mission_ack_send", 255, 0, ML.MAV_MISSION_DENIED)
                return
            if self.faults.refuse_uploads > 0:
                self.faults.refuse_uploads -= 1
                self._send("mission_ack_send", 255, 0, ML.MAV_MISSION_DENIED)
                return
            self.upload = _Upload(int(msg.count))
            self._send("mission_request_int_send", 255, 0, 0)
        elif kind == "MISSION_ITEM_INT" and self.upload is not None:
            up = self.upload
            if msg.seq != len(up.items):
                if len(up.items) < up.count:
                    self._send("mission_request_int_send", 255, 0, len(up.items))
                return
            up.items.append(msg)
            if len(up.items) < up.count:
                self._send("mission_request_int_send", 255, 0, len(up.items))
            else:
                self.uploads.append((t, not self.landed, self.cur,
                                     _first_change(self.items, up.items)))
                self.items = up.items
                self.upload = None
                self.cur = 0 if self.landed else self.cur
                self._send("mission_ack_send", 255, 0, ML.MAV_MISSION_ACCEPTED)
        elif kind == "MISSION_REQUEST_LIST":
            self._send("mission_count_send", 255, 0, len(self.items))
        elif kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            if 0 <= msg.seq < len(self.items):
                it = self.items[msg.seq]
                z = it.z + (1.0 if self.faults.corrupt_readback and msg.seq > 0 else 0.0)
                self._send("mission_item_int_send", 255, 0, it.seq, it.frame, it.command,
                           it.current, it.autocontinue, it.param1, it.param2, it.param3,
                           it.param4, it.x, it.y, z)
        elif kind == "MISSION_SET_CURRENT":
            self.cur = int(msg.seq)
            self._send("mission_current_send", self.cur)
        elif kind == "SET_MODE":
            self.set_mode(t, int(msg.custom_mode))
        elif kind == "COMMAND_LONG":
            self._command(t, msg)

    def _command(self, t: float, msg: Any) -> None:
        c = int(msg.command)
        key = (c, msg.param1, msg.param2)
        if msg.confirmation > 0 and key == self._last_command:
            self._ack(t, c, self._last_result)  # a repeat of one already carried out
            return
        self._last_command = key
        self._last_result = ML.MAV_RESULT_ACCEPTED
        if c == ML.MAV_CMD_COMPONENT_ARM_DISARM:
            if msg.param1 == 1:
                if self.crashed or not self.landed or self._percent() < 5:
                    self._last_result = ML.MAV_RESULT_DENIED
                    self._ack(t, c, ML.MAV_RESULT_DENIED)
                    return
                self.armed = True
                self.armed_ever = True
            elif self.landed or msg.param2 == 21196:
                self.armed = False
            self._ack(t, c, ML.MAV_RESULT_ACCEPTED)
            self.send_heartbeat()
        elif c == ML.MAV_CMD_DO_SET_MODE:
            self.set_mode(t, int(msg.param2))
            self._ack(t, c, ML.MAV_RESULT_ACCEPTED)
        elif c == ML.MAV_CMD_MISSION_START:
            if not self.armed or len(self.items) < 2:
                self._last_result = ML.MAV_RESULT_DENIED
                self._ack(t, c, ML.MAV_RESULT_DENIED)
                return
            if msg.param1 >= 1:
                self.cur = int(msg.param1)
            self.set_mode(t, COPTER_MODES["AUTO"])
            self._ack(t, c, ML.MAV_RESULT_ACCEPTED)
        elif c == ML.MAV_CMD_DO_SET_MISSION_CURRENT:
            self.cur = int(msg.param1)
            self._ack(t, c, ML.MAV_RESULT_ACCEPTED)
            self._send("mission_current_send", self.cur)
        elif c in (ML.MAV_CMD_GET_HOME_POSITION, ML.MAV_CMD_REQUEST_MESSAGE):
            self._ack(t, c, ML.MAV_RESULT_ACCEPTED)
            self.send_home()
        else:
            self._ack(t, c, ML.MAV_RESULT_UNSUPPORTED)

    # the loop -------------------------------------------------------------------------------
    def step(self, t: float, telemetry: bool = True) -> None:
        """Advance to emulated time t: faults, flight, incoming messages, and (if
        ``telemetry``) the periodic reports."""
        f = self.faults
        self._muted = f.mute is not None and f.mute[0] <= t < f.mute[1]
        if not self._muted and self._held:
            for fn, args in self._held:
                getattr(self.conn.mav, fn)(*args)
            self._held.clear()
        drop = f.battery_drop if f.battery_drop is not None else f.battery_to
        if drop is not None and not self._drop_done and t >= drop[0] \
                and (f.battery_drop is not None or not self.landed):
            t_d = drop[0] if f.battery_drop is not None else max(drop[0], self.t)
            self._advance_to(t_d)
            self._drop_done = True
            if f.battery_drop is None:
                self.battery = min(self.battery, drop[1] + fv.rtl_time(self.mission, self.k,
                                                                       self.pos))
            elif math.isfinite(self.endurance):
                self.battery -= f.battery_drop[1] / 100.0 * self.endurance
            if not self.landed:  # what an RTL at once would leave on landing
                self.after_drop = (t_d, self.battery
                                   - fv.rtl_time(self.mission, self.k, self.pos))
            elif not self.armed:  # on the ground: the operator swaps it as after a landing
                self.landed_at = t_d
            self._text(t_d, ML.MAV_SEVERITY_WARNING, "Battery cell failure")
            self.send_status(t_d)  # the battery monitor reports it at once
        if f.crash_at is not None and not self.crashed and t >= f.crash_at:
            self._advance_to(f.crash_at)
            self._stop(f.crash_at)
            self.crashed = True
            self.armed = False
            self._text(f.crash_at, ML.MAV_SEVERITY_CRITICAL, "Crash: disarming")
            self.send_heartbeat()
        if f.link_lost_at is not None and self.link_up and t >= f.link_lost_at:
            self._advance_to(f.link_lost_at)
            self.link_up = False
            if not self.landed:
                self._rtl(f.link_lost_at)  # the GCS failsafe: home, sprayer off
        self._advance_to(t)
        if self.landed and self.landed_at is not None and not self.armed \
                and t >= self.landed_at + 0.5 * fv.swap_time(self.d):
            self.battery = self.endurance  # the operator swaps the battery
        while True:
            msg = self.conn.recv_match(blocking=False)
            if msg is None:
                break
            if self.link_up:
                self.handle(t, msg)
        if not telemetry:
            return
        self._tick += 1
        self.send_position(t)
        self._send("mission_current_send", self.cur)
        if self._tick % 4 == 1:
            self.send_status(t)
        if self._tick % 40 == 1:
            self.send_home()

    def close(self) -> None:
        self.conn.close()


class EmulatorFleet:
    """Several emulated vehicles run by one background thread: reports every ``period`` wall
    seconds at the clock's full speed (``period`` times its scale in the vehicles' time)."""

    def __init__(self, vehicles: list[EmulatedVehicle], clock: ScaledClock,
                 period: float = 0.01) -> None:
        self.vehicles = vehicles
        self.clock = clock
        self.period = period
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._run, name="mavlink-emulator", daemon=True)

    def _run(self) -> None:
        socks = [v.conn.port for v in self.vehicles]
        last = -math.inf
        paced = self.clock if isinstance(self.clock, PacedClock) else None
        # paced, it beats at least twice within the clock's stall allowance
        wait = min(self.period, 0.5 * paced.stall) if paced is not None else self.period
        # the reports' period in the vehicles' time (a flight controller streams at rates of
        # its own clock): while the paced clock runs at real speed, so do the reports
        every = self.period * self.clock.scale
        while not self._stop.is_set():
            if paced is not None:
                paced.beat(PacedClock.EMULATOR)
            ready, _, _ = select.select(socks, [], [], wait)
            t = self.clock.now()
            telemetry = t - last >= every
            if telemetry:
                last = t
            with self._lock:
                for v, sock in zip(self.vehicles, socks, strict=True):
                    if telemetry or sock in ready:
                        v.step(t, telemetry=telemetry)

    def start(self) -> EmulatorFleet:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        for v in self.vehicles:
            v.close()

    def __enter__(self) -> EmulatorFleet:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


@dataclass(frozen=True)
class VehicleRecord:
    """What one emulated vehicle really did (its physical truth)."""

    drone: int
    sprays: list[tuple[int, float, float]]  # (target, t0, t1)
    landings: list[tuple[float, float]]  # (time, battery seconds left)
    armed_ever: bool
    uploads: list[tuple[float, bool, int, int | None]] = field(default_factory=list)
    after_drop: tuple[float, float] | None = None  # (drop time, left by an RTL at the drop)
    auto_uploads: list[tuple[float, int]] = field(default_factory=list)
    holds: list[tuple[float, int]] = field(default_factory=list)
    modes: list[tuple[float, int]] = field(default_factory=list)


def _serve(mission: Mission, ports: list[int], faults: list[Faults], clock: ScaledClock,
           period: float, stop: Any, out: Any) -> None:
    vehicles = [EmulatedVehicle(mission, k, p, clock, f)
                for k, (p, f) in enumerate(zip(ports, faults, strict=True))]
    fleet = EmulatorFleet(vehicles, clock, period)
    fleet._stop = stop
    fleet._run()
    out.send([VehicleRecord(v.k, v.sprays, v.landings, v.armed_ever, v.uploads, v.after_drop,
                            v.auto_uploads, v.holds, v.modes) for v in vehicles])
    out.close()
    for v in vehicles:
        v.close()


class EmulatorProcess:
    """The emulated fleet in a child process (its own interpreter lock, as a real vehicle
    would be): one vehicle per drone of ``mission``, vehicle k sending to ``ports[k]``.
    ``stop()`` returns each vehicle's :class:`VehicleRecord`."""

    def __init__(self, mission: Mission, ports: list[int], clock: ScaledClock,
                 faults: list[Faults] | None = None, period: float = 0.01) -> None:
        self.records: list[VehicleRecord] = []
        ctx = mp.get_context("fork")
        self._stop = ctx.Event()
        self._conn, child = ctx.Pipe(duplex=False)
        faults = faults or [Faults() for _ in ports]
        # forked: the clock (a PacedClock's shared state too) is the ground station's
        self._proc = ctx.Process(target=_serve, args=(mission, ports, faults, clock, period,
                                                      self._stop, child),
                                 daemon=True, name="mavlink-emulator")

    def start(self) -> EmulatorProcess:
        self._proc.start()
        return self

    def stop(self) -> list[VehicleRecord]:
        self._stop.set()
        if self._conn.poll(10):
            self.records = self._conn.recv()
        self._proc.join(timeout=5)
        if self._proc.is_alive():
            self._proc.kill()
        return self.records

    def __enter__(self) -> EmulatorProcess:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
