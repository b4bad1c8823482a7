"""Predicted flight time of a mission file, item by item, from arming to disarming.

The walk follows what ArduCopter does with the items: NAV_TAKEOFF climbs above home; a
NAV_WAYPOINT with a (whole-second) hold, or whose next leg has zero length or is not a
waypoint, is a stop; other waypoints are passed through with the corner blended into the
path to the next stop; DO commands run when the navigation item before them completes and
take no time; NAV_RETURN_TO_LAUNCH and NAV_LAND end the sortie (items after them never fly).
"""

from __future__ import annotations

import functools
import math
from dataclasses import asdict, dataclass, field

import numpy as np

from ..errors import InputError, Option
from . import missions as mc
from .model import end_time, flown_hold, limits, stop_delay, takeoff_time
from .params import VehicleParams
from .profile import Limits, path_time

EARTH_RADIUS_M = 6378137.0
_WAYPOINTS = {mc.NAV_WAYPOINT, 82}  # waypoint and spline waypoint (flown as straight legs here)
_STOPS = {mc.NAV_LOITER_TIME}
_ENDS = {mc.NAV_RETURN_TO_LAUNCH, mc.NAV_LAND}
_KNOWN_NAV = _WAYPOINTS | _STOPS | _ENDS | {mc.NAV_TAKEOFF, mc.NAV_DELAY}


@dataclass
class ItemTime:
    """One mission item's share of the flight (seconds since arming)."""

    seq: int
    command: str
    start: float
    travel: float
    hold: float
    note: str = ""
    kind: str = "do"  # takeoff, stop, pass, delay, end or do

    @property
    def end(self) -> float:
        return self.start + self.travel + self.hold


@dataclass
class Estimate:
    """The predicted times of a mission: per item, per stop-to-stop leg, and in total."""

    file: str
    items: list[ItemTime]
    takeoff: float
    legs: list[float]  # departure (or take-off done) to arrival at each stop, s
    holds: list[float]
    end: float | None  # last departure to disarm, s; None when the mission has no end item
    end_kind: str | None
    total: float  # arming to disarming (to the last item when there is no end)
    warnings: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, object]:
        return {"file": self.file, "total_s": self.total, "takeoff_s": self.takeoff,
                "end_s": self.end, "end": self.end_kind, "legs_s": self.legs, "holds_s": self.holds,
                "items": [asdict(i) | {"end": i.end} for i in self.items], "warnings": self.warnings}


@functools.lru_cache(maxsize=8192)
def _path_time(segs: tuple[tuple[float, float, float], ...], lim: Limits, speed: float) -> float:
    """Cached: calibration re-walks the same missions many times."""
    return float(path_time(list(segs), lim, speed))


def _local(home: tuple[float, float, float], lat: float, lon: float) -> tuple[float, float]:
    """East and north metres from home (local tangent plane; fine over a few kilometres)."""
    lat0 = math.radians(home[0])
    x = EARTH_RADIUS_M * math.cos(lat0) * math.radians(lon - home[1])
    y = EARTH_RADIUS_M * math.radians(lat - home[0])
    return x, y


def _target(mf: mc.MissionFile, it: mc.Item, pos: np.ndarray, warnings: list[str]) -> np.ndarray:
    """Where a navigation item sends the vehicle (x east, y north, z above home), as ArduCopter reads it."""
    if it.lat == 0 and it.lon == 0:
        x, y = float(pos[0]), float(pos[1])  # 0, 0 means "here"
    else:
        x, y = _local(mf.home, it.lat, it.lon)
    if it.frame in (mc.FRAME_GLOBAL, mc.FRAME_GLOBAL_INT):
        z = it.alt - mf.home[2]
    elif it.frame in (mc.FRAME_TERRAIN, mc.FRAME_TERRAIN_INT):
        z = it.alt
        msg = "terrain-frame altitudes are taken as above home (flat ground)"
        if msg not in warnings:
            warnings.append(msg)
    elif it.frame in (mc.FRAME_RELATIVE, mc.FRAME_RELATIVE_INT):
        z = it.alt
    else:
        raise InputError(f"unsupported frame {it.frame} for {it.name}", file=mf.path, row=it.row,
                         field="frame")
    if it.alt == 0 and it.command in _WAYPOINTS:
        z = float(pos[2])  # altitude 0 keeps the current one
    return np.array([x, y, z])


def estimate(mf: mc.MissionFile, params: VehicleParams | None = None, *, end: str = "auto") -> Estimate:
    """Walk a mission and predict each item's time with the vehicle model.

    ``end``: "auto" uses the mission's own NAV_RETURN_TO_LAUNCH/NAV_LAND (none: the estimate stops
    at the last item, where ArduCopter hovers); "rtl" or "land" replace the mission's end with one.
    """
    if end not in ("auto", "rtl", "land"):
        raise InputError(f"must be auto, rtl or land, got {end!r}", field=Option("end"))
    base = params if params is not None else VehicleParams()
    p = base
    speed = p.WPNAV_SPEED
    warnings: list[str] = []
    rows: list[ItemTime] = []
    legs: list[float] = []
    holds: list[float] = []
    t = 0.0
    t_takeoff = 0.0
    pos = np.zeros(3)
    airborne = False
    pending: list[np.ndarray] = []
    pending_rows: list[ItemTime] = []
    items = list(mf.items)
    end_kind: str | None = None
    t_end: float | None = None

    def next_nav(k: int) -> mc.Item | None:
        for it in items[k + 1:]:
            if it.command in _KNOWN_NAV or it.command < 100:
                return it
        return None

    heading: list[float | None] = [None]  # degrees from north; None until the first horizontal move

    def fly_pending(hold: float) -> float:
        if not pending:
            return 0.0
        segs = [(float(s[0]), float(s[1]), float(s[2])) for s in pending]
        horiz = [s for s in pending if math.hypot(s[0], s[1]) > 1e-6]
        turn = None
        if horiz:
            new = math.degrees(math.atan2(horiz[0][0], horiz[0][1]))
            if heading[0] is not None:
                turn = abs((new - heading[0] + 180.0) % 360.0 - 180.0)
            last = horiz[-1]
            heading[0] = math.degrees(math.atan2(last[0], last[1]))
        h = sum(math.hypot(s[0], s[1]) for s in pending)
        return _path_time(tuple(segs), limits(p, speed), speed) + float(stop_delay(p, h, turn))

    for k, it in enumerate(items):
        c = it.command
        if c == mc.NAV_TAKEOFF:
            z = _target(mf, it, pos, warnings)[2] if it.frame != mc.FRAME_MISSION else it.alt
            dur = 0.0 if airborne else float(takeoff_time(p, z))
            rows.append(ItemTime(it.seq, it.name, t, dur, 0.0, f"to {z:.1f} m", "takeoff"))
            t += dur
            t_takeoff = dur
            pos = np.array([0.0, 0.0, max(z, float(pos[2]))])
            airborne = True
        elif c == mc.DO_CHANGE_SPEED:
            kind, value = int(it.params[0]), it.params[1]
            note = "no change"
            if value > 0 or value == -2:
                default = value == -2
                if kind in (0, 1):
                    speed = p.WPNAV_SPEED if default else value
                    note = f"horizontal {speed:g} m/s"
                elif kind == 2:
                    p = p.replace(WPNAV_SPEED_UP=base.WPNAV_SPEED_UP if default else value)
                    note = f"climb {p.WPNAV_SPEED_UP:g} m/s"
                elif kind == 3:
                    p = p.replace(WPNAV_SPEED_DN=base.WPNAV_SPEED_DN if default else value)
                    note = f"descent {p.WPNAV_SPEED_DN:g} m/s"
            rows.append(ItemTime(it.seq, it.name, t, 0.0, 0.0, note))
        elif c in _WAYPOINTS or c in _STOPS:
            if not airborne:
                raise InputError(f"{it.name} before NAV_TAKEOFF: ArduCopter does not take off on it",
                                 file=mf.path, row=it.row, field="command")
            target = _target(mf, it, pos, warnings)
            seg = target - pos
            if np.linalg.norm(seg) > 1e-6:
                pending.append(seg)
            pos = target
            hold = float(flown_hold(it.params[0]))
            if it.params[0] != hold:
                warnings.append(f"item {it.seq}: hold {it.params[0]:g} s is flown as {hold:g} s")
            nxt = next_nav(k)
            next_zero = True
            if nxt is not None and nxt.command in _WAYPOINTS:
                next_zero = bool(np.linalg.norm(_target(mf, nxt, pos, []) - pos) <= 1e-6)
            stop = hold > 0 or c in _STOPS or nxt is None or nxt.command not in _WAYPOINTS or next_zero
            row = ItemTime(it.seq, it.name, t, 0.0, 0.0, kind="stop")
            rows.append(row)
            if not stop:
                row.note, row.kind = "pass-through", "pass"
                pending_rows.append(row)
                continue
            dur = fly_pending(hold)
            if pending:
                legs.append(dur)
                holds.append(hold)
            elif legs and hold > 0:
                holds[-1] += hold
            row.travel, row.hold = dur, hold
            row.note = f"{len(pending_rows)} pass-through point(s)" if pending_rows else row.note
            for pr in pending_rows:
                pr.start = t
            t += dur + hold
            pending, pending_rows = [], []
        elif c == mc.NAV_DELAY:
            d = max(it.params[0], 0.0)
            rows.append(ItemTime(it.seq, it.name, t, 0.0, d, "delay", "delay"))
            t += d
        elif c in _ENDS:
            end_kind = "rtl" if c == mc.NAV_RETURN_TO_LAUNCH else "land"
            if end != "auto":
                end_kind = end
            if end_kind == "land" and c == mc.NAV_LAND and not (it.lat == 0 and it.lon == 0):
                xy = np.array(_local(mf.home, it.lat, it.lon))
            else:
                xy = np.zeros(2)
            dist = float(np.hypot(*(pos[:2] - xy)))
            t_end = float(end_time(p, end_kind, dist, float(pos[2]), speed))
            rows.append(ItemTime(it.seq, it.name if end == "auto" else f"{end_kind.upper()} (--end)", t,
                                 t_end, 0.0, f"{dist:.1f} m from home at {pos[2]:.1f} m", "end"))
            t += t_end
            break
        elif c == 177:
            raise InputError("DO_JUMP is not supported by the estimate", file=mf.path, row=it.row,
                             field="command")
        elif c < 100 and c not in _KNOWN_NAV:
            raise InputError(f"navigation command {it.name} is not supported by the estimate",
                             file=mf.path, row=it.row, field="command")
        else:
            rows.append(ItemTime(it.seq, it.name, t, 0.0, 0.0))
    if pending:  # the mission ended on pass-through points: the last one is a stop
        dur = fly_pending(0.0)
        legs.append(dur)
        holds.append(0.0)
        pending_rows[-1].travel = dur
        pending_rows[-1].kind = "stop"
        t += dur
    if t_end is None and end != "auto" and airborne:
        end_kind = end
        t_end = float(end_time(p, end, float(np.hypot(pos[0], pos[1])), float(pos[2]), speed))
        rows.append(ItemTime(len(items) + 1, f"{end.upper()} (--end)", t, t_end, 0.0, "added", "end"))
        t += t_end
    if t_end is None:
        warnings.append("the mission has no NAV_RETURN_TO_LAUNCH or NAV_LAND: the total stops at the "
                        "last item (use --end rtl or --end land)")
    if not airborne:
        warnings.append("the mission has no NAV_TAKEOFF")
    return Estimate(mf.path, rows, t_takeoff, legs, holds, t_end, end_kind, t, warnings)
