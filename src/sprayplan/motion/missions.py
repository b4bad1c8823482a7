"""Readers for mission files as ground stations save them: ``QGC WPL 110`` and QGroundControl ``.plan``.

Both give a :class:`MissionFile`: the home position and the items in upload order, each with its
MAVLink command, frame, the four parameters and the position. Bad files raise ``InputError``
naming the file, the line (WPL) or item (``.plan``) and the field.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..structured import load_data
from .params import finite_number

# MAVLink command numbers (common.xml) that the estimate knows
NAV_WAYPOINT = 16
NAV_LOITER_TIME = 19
NAV_RETURN_TO_LAUNCH = 20
NAV_LAND = 21
NAV_TAKEOFF = 22
NAV_DELAY = 93
DO_CHANGE_SPEED = 178
DO_SET_SERVO = 183
COMMAND_NAMES = {
    16: "NAV_WAYPOINT", 17: "NAV_LOITER_UNLIM", 18: "NAV_LOITER_TURNS", 19: "NAV_LOITER_TIME",
    20: "NAV_RETURN_TO_LAUNCH", 21: "NAV_LAND", 22: "NAV_TAKEOFF", 82: "NAV_SPLINE_WAYPOINT",
    93: "NAV_DELAY", 177: "DO_JUMP", 178: "DO_CHANGE_SPEED", 181: "DO_SET_RELAY",
    183: "DO_SET_SERVO", 201: "DO_SET_ROI", 206: "DO_SET_CAM_TRIGG_DIST", 216: "DO_SPRAYER",
    530: "SET_CAMERA_MODE", 2000: "IMAGE_START_CAPTURE",
}
# MAV_FRAME values for positions
FRAME_GLOBAL = 0
FRAME_MISSION = 2
FRAME_RELATIVE = 3
FRAME_TERRAIN = 10
FRAME_GLOBAL_INT = 5
FRAME_RELATIVE_INT = 6
FRAME_TERRAIN_INT = 11
POSITION_FRAMES = {FRAME_GLOBAL, FRAME_RELATIVE, FRAME_TERRAIN, FRAME_GLOBAL_INT, FRAME_RELATIVE_INT,
                   FRAME_TERRAIN_INT}


@dataclass(frozen=True)
class Item:
    """One mission item as stored in the file."""

    seq: int
    command: int
    frame: int
    params: tuple[float, float, float, float]
    lat: float
    lon: float
    alt: float
    row: int  # line (WPL) or item number (.plan), for error messages

    @property
    def name(self) -> str:
        return COMMAND_NAMES.get(self.command, f"MAV_CMD_{self.command}")


@dataclass(frozen=True)
class MissionFile:
    """A mission: home (lat, lon, alt AMSL) and the items after it (seq 1, 2, ...)."""

    path: str
    home: tuple[float, float, float]
    items: tuple[Item, ...]


_WPL_FIELDS = ("seq", "current", "frame", "command", "param1", "param2", "param3", "param4",
               "lat", "lon", "alt", "autocontinue")


def parse_wpl(text: str, file: str = "<mission>") -> MissionFile:
    """Parse a ``QGC WPL 110`` file; item 0 is the home position (ArduPilot's convention)."""
    lines = text.splitlines()
    if not lines or not lines[0].strip().startswith("QGC WPL"):
        raise InputError("not a waypoint file: the first line must be 'QGC WPL 110'", file=file, row=1)
    items: list[Item] = []
    home: tuple[float, float, float] | None = None
    for row, raw in enumerate(lines[1:], start=2):
        if not raw.strip():
            continue
        cols = raw.split()
        if len(cols) != 12:
            raise InputError(f"expected 12 columns, found {len(cols)}", file=file, row=row)
        vals = [finite_number(c, file, row, f) for c, f in zip(cols, _WPL_FIELDS)]
        for k in (0, 2, 3):
            if vals[k] != int(vals[k]) or vals[k] < 0:
                raise InputError(f"must be a whole number >= 0, got {cols[k]}", file=file, row=row,
                                 field=_WPL_FIELDS[k])
        it = Item(seq=int(vals[0]), command=int(vals[3]), frame=int(vals[2]),
                  params=(vals[4], vals[5], vals[6], vals[7]), lat=vals[8], lon=vals[9], alt=vals[10],
                  row=row)
        if home is None:
            home = (it.lat, it.lon, it.alt)
            continue
        items.append(it)
    if home is None:
        raise InputError("no items (not even the home position)", file=file, row=len(lines))
    return _checked(MissionFile(file, home, tuple(items)))


def parse_plan(text: str, file: str = "<mission>") -> MissionFile:
    """Parse a QGroundControl ``.plan`` (JSON): ``mission.plannedHomePosition`` and ``SimpleItem``s."""
    doc = load_data(text, file)
    mission = doc.get("mission") if isinstance(doc, dict) else None
    if not isinstance(mission, dict):
        raise InputError("no 'mission' object", file=file, field="mission")
    hp = mission.get("plannedHomePosition")
    if not (isinstance(hp, list) and len(hp) == 3):
        raise InputError("must be [lat, lon, alt]", file=file, field="mission.plannedHomePosition")
    home = tuple(finite_number(str(v), file, 0, "mission.plannedHomePosition") for v in hp)
    raw_items = mission.get("items")
    if not isinstance(raw_items, list):
        raise InputError("must be a list", file=file, field="mission.items")
    items: list[Item] = []
    for k, obj in enumerate(raw_items, start=1):
        where: dict[str, Any] = {"file": file, "row": k}
        if not isinstance(obj, dict):
            raise InputError("an item must be an object", field="mission.items", **where)
        if obj.get("type") != "SimpleItem":
            raise InputError(f"unsupported item type {obj.get('type')!r} (only SimpleItem; "
                             "QGroundControl expands surveys into SimpleItems on upload)",
                             field="type", **where)
        params = obj.get("params")
        if not (isinstance(params, list) and len(params) == 7):
            raise InputError("must be a list of 7 numbers", field="params", **where)
        vals = [0.0 if p is None else finite_number(str(p), file, k, f"params[{i}]")
                for i, p in enumerate(params)]
        for f in ("command", "frame"):
            if not isinstance(obj.get(f), int) or obj[f] < 0:
                raise InputError(f"must be a whole number >= 0, got {obj.get(f)!r}", field=f, **where)
        items.append(Item(seq=k, command=int(obj["command"]), frame=int(obj["frame"]),
                          params=(vals[0], vals[1], vals[2], vals[3]), lat=vals[4], lon=vals[5],
                          alt=vals[6], row=k))
    return _checked(MissionFile(file, (home[0], home[1], home[2]), tuple(items)))


def _checked(mf: MissionFile) -> MissionFile:
    lat, lon, _ = mf.home
    if not (-90 <= lat <= 90 and -180 <= lon <= 180):
        raise InputError(f"home position out of range: {lat}, {lon}", file=mf.path, field="home")
    for it in mf.items:
        if it.frame in POSITION_FRAMES and (it.lat != 0 or it.lon != 0):
            if not (-90 <= it.lat <= 90):
                raise InputError(f"latitude out of range: {it.lat}", file=mf.path, row=it.row, field="lat")
            if not (-180 <= it.lon <= 180):
                raise InputError(f"longitude out of range: {it.lon}", file=mf.path, row=it.row, field="lon")
    return mf


def read_mission_file(path: str | os.PathLike[str]) -> MissionFile:
    """Read a ``.waypoints``/``.txt``/``.mission`` (QGC WPL 110) or ``.plan`` file."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8", errors="replace")
    except OSError as e:
        raise InputError(f"cannot read mission file: {e.strerror}", file=str(p)) from None
    if p.suffix.lower() == ".plan" or text.lstrip().startswith("{"):
        return parse_plan(text, str(p))
    return parse_wpl(text, str(p))
