"""What a flight log says about timing: the mission flown, the parameters, and when each item ran.

Reads ArduPilot DataFlash logs (``.BIN``, ``.log``) and MAVLink telemetry logs (``.tlog``) with
pymavlink. DataFlash times are the firmware's own (``TimeUS``); in a telemetry log, messages that
carry no time of their own are stamped with the boot time of the last message that does.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import sys
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import InputError
from . import missions as mc

_MISSION_TEXT = re.compile(r"^Mission: (\d+)\b")
_REACHED_TEXT = re.compile(r"^Reached command #(\d+)")
MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_TYPE_GCS = 6
EV_ARMED, EV_DISARMED, EV_LAND_COMPLETE = 10, 11, 18


@dataclass
class FlightLog:
    """Timing facts from one log (times in seconds on the log's clock)."""

    path: str
    mission: mc.MissionFile | None
    params: dict[str, float]  # as logged, file units
    arm: float | None = None
    disarm: float | None = None
    landed: float | None = None
    item_start: dict[int, float] = field(default_factory=dict)  # first start of each item
    item_reached: dict[int, float] = field(default_factory=dict)  # first "reached" of each item

    def completion(self, seq: int, nav_after: list[int]) -> float | None:
        """When item ``seq`` completed: its "reached" report, else the start of the next nav item."""
        if seq in self.item_reached:
            return self.item_reached[seq]
        for s in nav_after:
            if s in self.item_start:
                return self.item_start[s]
        return None


def _first(d: dict[int, float], seq: int, t: float) -> None:
    if seq not in d:
        d[seq] = t


def _text_event(log: FlightLog, t: float, text: str) -> None:
    m = _MISSION_TEXT.match(text)
    if m:
        _first(log.item_start, int(m.group(1)), t)
    m = _REACHED_TEXT.match(text)
    if m:
        _first(log.item_reached, int(m.group(1)), t)
    if text.startswith("Arming motors") and log.arm is None:
        log.arm = t
    if text.startswith("Disarming motors"):
        log.disarm = t


def _mission(path: str, rows: dict[int, tuple[int, int, tuple[float, float, float, float], float, float,
                                             float]]) -> mc.MissionFile | None:
    if 0 not in rows or len(rows) < 2:
        return None
    items = []
    for seq in sorted(rows):
        if seq == 0:
            continue
        cmd, frame, prm, lat, lon, alt = rows[seq]
        items.append(mc.Item(seq=seq, command=cmd, frame=frame, params=prm, lat=lat, lon=lon, alt=alt,
                             row=seq))
    h = rows[0]
    return mc.MissionFile(path, (h[3], h[4], h[5]), tuple(items))


def _read_dataflash(path: str, conn: Any) -> FlightLog:
    log = FlightLog(path, None, {})
    rows: dict[int, Any] = {}
    types = ["CMD", "MSG", "EV", "ARM", "PARM"]
    while True:
        m = conn.recv_match(type=types)
        if m is None:
            break
        t = m.TimeUS * 1e-6
        kind = m.get_type()
        if kind == "MSG":
            _text_event(log, t, str(m.Message))
        elif kind == "CMD":
            rows[int(m.CNum)] = (int(m.CId), int(m.Frame), (float(m.Prm1), float(m.Prm2), float(m.Prm3),
                                 float(m.Prm4)), float(m.Lat), float(m.Lng), float(m.Alt))
        elif kind == "EV":
            if m.Id == EV_ARMED and log.arm is None:
                log.arm = t
            elif m.Id == EV_DISARMED:
                log.disarm = t
            elif m.Id == EV_LAND_COMPLETE:
                log.landed = t
        elif kind == "ARM":
            if m.ArmState and log.arm is None:
                log.arm = t
            elif not m.ArmState:
                log.disarm = t
        elif kind == "PARM":
            log.params[str(m.Name)] = float(m.Value)
    # a CMD logged when an item starts repeats the mission's own; the first full set is the mission
    log.mission = _mission(path, rows)
    return log


def _read_tlog(path: str, conn: Any) -> FlightLog:
    log = FlightLog(path, None, {})
    rows: dict[int, Any] = {}
    boot: float | None = None
    armed: bool | None = None
    last_current: int | None = None
    texts_seen = False
    currents: list[tuple[float, int]] = []
    while True:
        m = conn.recv_match()
        if m is None:
            break
        kind = m.get_type()
        if kind == "BAD_DATA":
            continue
        tb = getattr(m, "time_boot_ms", None)
        if tb is not None:
            boot = tb * 1e-3
        t = boot if boot is not None else float(getattr(m, "_timestamp", 0.0))
        if kind == "HEARTBEAT":
            if m.type == MAV_TYPE_GCS or m.get_srcComponent() not in (1,):
                continue
            now = bool(m.base_mode & MAV_MODE_FLAG_SAFETY_ARMED)
            if armed is not None and now != armed:
                if now and log.arm is None:
                    log.arm = t
                elif not now:
                    log.disarm = t
            armed = now
        elif kind == "STATUSTEXT":
            text = str(m.text)
            texts_seen = texts_seen or bool(_MISSION_TEXT.match(text))
            _text_event(log, t, text)
        elif kind == "MISSION_CURRENT":
            if m.seq != last_current:
                currents.append((t, int(m.seq)))
                last_current = int(m.seq)
        elif kind == "MISSION_ITEM_REACHED":
            _first(log.item_reached, int(m.seq), t)
        elif kind in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            scale = 1e-7 if kind == "MISSION_ITEM_INT" else 1.0
            rows[int(m.seq)] = (int(m.command), int(m.frame), (float(m.param1), float(m.param2),
                                float(m.param3), float(m.param4)), m.x * scale, m.y * scale, float(m.z))
        elif kind == "PARAM_VALUE":
            log.params[str(m.param_id)] = float(m.param_value)
        elif kind == "EXTENDED_SYS_STATE":
            if m.landed_state == 1 and log.arm is not None and log.landed is None and armed:
                log.landed = t
    if not texts_seen:  # no "Mission: N" texts: fall back on MISSION_CURRENT (sampled)
        for t, seq in currents:
            _first(log.item_start, seq, t)
    log.mission = _mission(path, rows)
    return log


LOG_SUFFIXES = (".bin", ".log", ".tlog")


class _Captured:
    text = ""


@contextlib.contextmanager
def _stderr_captured() -> Iterator[_Captured]:
    """Catch what is written to file descriptor 2 (C code's fprintf too) meanwhile."""
    out = _Captured()
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            with contextlib.redirect_stderr(io.StringIO()) as py:
                yield out
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            out.text = tmp.read().decode(errors="replace") + py.getvalue()


def read_log(path: str | os.PathLike[str]) -> FlightLog:
    """Read a DataFlash (``.BIN``/``.log``) or telemetry (``.tlog``) log."""
    from pymavlink import mavutil

    p = Path(path)
    if not p.is_file():
        raise InputError("no such log file", file=str(p))
    if p.suffix.lower() not in LOG_SUFFIXES:
        raise InputError("not a flight log: expected a DataFlash log (.BIN, .log) or a "
                         "telemetry log (.tlog)", file=str(p))
    with _stderr_captured() as noise:  # pymavlink's indexer prints per unreadable byte
        try:
            conn = mavutil.mavlink_connection(str(p), dialect="ardupilotmega")
        except Exception as e:  # pymavlink raises bare exceptions on unreadable files
            raise InputError(f"cannot read the log: {e}", file=str(p)) from None
        try:
            if p.suffix.lower() == ".tlog":
                log = _read_tlog(str(p), conn)
            else:
                log = _read_dataflash(str(p), conn)
        except InputError:
            raise
        except Exception as e:
            raise InputError(f"cannot read the log: {e}", file=str(p)) from None
        finally:
            close = getattr(conn, "close", None)
            if close is not None:
                close()
    if log.arm is None and "bad header" in noise.text:
        raise InputError("not a readable flight log (no valid DataFlash or MAVLink messages)",
                         file=str(p))
    if log.arm is None or log.disarm is None:
        raise InputError("the log holds no arming and disarming", file=str(p))
    return log
