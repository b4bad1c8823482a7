"""Mission JSON: base, targets, spray times and fleet in one file (also embedded in plan JSON)."""

from __future__ import annotations

import json
import re
from typing import Any

import numpy as np

from ..errors import InputError
from ..fleet import Drone, fleet_from_dict
from ..geo import GeoRef
from ..heights import HeightModel
from ..mission import Mission
from ..skipped import skipped_from_list
from ._values import number

FORMAT = "sprayplan.mission/1"
MAX_DRONES = 10_000  # drones one mission file may ask for (each one is built)
MAX_JSON_DEPTH = 64  # nesting levels (mission files need about 5)

_STRING = re.compile(rb'"[^"\\]*(?:\\.[^"\\]*)*"')
_NEST = np.zeros(256, dtype=np.int32)
_NEST[[ord("["), ord("{")]] = 1
_NEST[[ord("]"), ord("}")]] = -1


def json_depth(text: str | bytes) -> int:
    """The deepest nesting of ``[`` and ``{`` in JSON text, without parsing it."""
    data = text.encode() if isinstance(text, str) else text
    a = np.frombuffer(_STRING.sub(b"", data), dtype=np.uint8)  # brackets in strings don't nest
    return int(np.cumsum(_NEST[a]).max(initial=0))


def check_counts(d: Any, file: str | None = None, where: str = "", *,
                 max_drones: int = MAX_DRONES, max_targets: int | None = None) -> None:
    """Refuse counts beyond the limits before anything is built from them: ``drones``, the
    fleet's entries and their ``count`` (each one would become a Drone), ``targets``."""
    if not isinstance(d, dict):
        return
    n = d.get("drones")
    if isinstance(n, int) and not isinstance(n, bool) and n > max_drones:
        raise InputError(f"{n} drones, the limit is {max_drones}", file=file,
                         field=f"{where}drones")
    fleet = d.get("fleet")
    entries = fleet.get("drones") if isinstance(fleet, dict) else fleet
    if isinstance(entries, list):
        total = 0
        for i, e in enumerate(entries):
            c = e.get("count", 1) if isinstance(e, dict) else 1
            total += c if isinstance(c, int) and not isinstance(c, bool) and c > 0 else 1
            if total > max_drones:
                raise InputError(f"the fleet lists more than {max_drones} drones", file=file,
                                 field=f"{where}fleet[{i}].count")
    targets = d.get("targets")
    if max_targets is not None and isinstance(targets, list) and len(targets) > max_targets:
        raise InputError(f"{len(targets)} targets, the limit is {max_targets}", file=file,
                         field=f"{where}targets")


def mission_to_dict(mission: Mission) -> dict[str, Any]:
    """The JSON form; a fleet of identical paper-model drones is written as
    drones/speed/endurance, any other fleet also as ``fleet`` (one object per drone, every
    field that differs from the default), so plan files stay self-contained.

    ``geo`` (origin lat/lon/alt and source CRS), ``heights`` (the flight-height model) and
    ``dose`` (litres per target) and ``skipped`` (trees left out) are written when the
    mission has them.
    """
    d0 = mission.drones[0]
    out: dict[str, Any] = {
        "format": FORMAT,
        "name": mission.name,
        "base": [float(v) for v in mission.base],
        "targets": [[float(v) for v in p] for p in mission.targets],
        "ids": list(mission.ids),
        "spray_time": [float(v) for v in mission.spray_time],
        "drones": mission.m,
        "speed": d0.speed,
        "endurance": d0.endurance,
    }
    if not all(d.plain for d in mission.drones) or any(d != d0 for d in mission.drones):
        out["fleet"] = [d.to_dict() for d in mission.drones]
    if bool(np.any(mission.dose > 0)):
        out["dose"] = [float(v) for v in mission.dose]
    if mission.geo is not None:
        out["geo"] = mission.geo.to_dict()
    if mission.heights is not None:
        out["heights"] = mission.heights.to_dict()
    if mission.skipped:
        out["skipped"] = [t.to_dict() for t in mission.skipped]
    return out


def _geo_from(raw: Any, file: str | None, where: str) -> GeoRef | None:
    if raw is None:
        return None
    if not isinstance(raw, dict):
        raise InputError("geo must be an object {lat, lon, alt, crs}", file=file, field=f"{where}geo")
    vals = [number(_get(raw, k, file, f"{where}geo."), file=file, row=None, field=f"{where}geo.{k}")
            for k in ("lat", "lon")]
    alt = number(raw.get("alt", 0.0), file=file, row=None, field=f"{where}geo.alt")
    try:
        return GeoRef(vals[0], vals[1], alt, str(raw.get("crs", "EPSG:4326")))
    except InputError as e:
        raise InputError(e.message, file=file, field=f"{where}{e.field}") from None


def _heights_from(raw: Any, n: int, file: str | None, where: str) -> HeightModel | None:
    if raw is None:
        return None
    f = f"{where}heights"
    if not isinstance(raw, dict):
        raise InputError("heights must be an object", file=file, field=f)
    kw: dict[str, Any] = {}
    for k in ("spray_height", "clearance", "corridor"):
        if k in raw:
            kw[k] = number(raw[k], file=file, row=None, field=f"{f}.{k}", allow_negative=False)
    ground = raw.get("ground")
    if ground is not None:
        if not isinstance(ground, list) or len(ground) != n:
            raise InputError(f"ground must list {n} altitudes", file=file, field=f"{f}.ground")
        kw["ground"] = np.asarray([number(v, file=file, row=None, field=f"{f}.ground[{i}]")
                                   for i, v in enumerate(ground)])
    radius = raw.get("crown_radius")
    if radius is not None:
        if not isinstance(radius, list) or len(radius) != n:
            raise InputError(f"crown_radius must list {n} radii", file=file,
                             field=f"{f}.crown_radius")
        kw["crown_radius"] = np.asarray([
            number(v, file=file, row=None, field=f"{f}.crown_radius[{i}]", allow_negative=False)
            for i, v in enumerate(radius)])
    return HeightModel(**kw)


def _get(d: dict[str, Any], key: str, file: str | None, where: str) -> Any:
    if key not in d:
        raise InputError(f"missing field '{key}'", file=file, field=f"{where}{key}")
    return d[key]


def mission_from_dict(d: Any, file: str | None = None, where: str = "") -> Mission:
    """Build a Mission from its JSON form; errors name the JSON field path."""
    if not isinstance(d, dict):
        raise InputError("expected a JSON object", file=file, field=where.rstrip(".") or None)
    check_counts(d, file, where)
    base_raw = _get(d, "base", file, where)
    if not isinstance(base_raw, list) or len(base_raw) not in (2, 3):
        raise InputError("base must be [x, y] or [x, y, z]", file=file, field=f"{where}base")
    base = [number(v, file=file, row=None, field=f"{where}base[{i}]") for i, v in enumerate(base_raw)]
    raw_targets = _get(d, "targets", file, where)
    if not isinstance(raw_targets, list):
        raise InputError("targets must be a list", file=file, field=f"{where}targets")
    if not raw_targets:
        raise InputError("the target list is empty", file=file, field=f"{where}targets")
    xyz: list[list[float]] = []
    ids: list[str] = []
    per_spray: list[float | None] = []
    per_dose: list[float | None] = []
    for i, t in enumerate(raw_targets):
        f = f"{where}targets[{i}]"
        if isinstance(t, dict):
            xyz.append([number(t.get(c), file=file, row=None, field=f"{f}.{c}") for c in "xyz"])
            ids.append(str(t.get("id", i)))
            q = t.get("dose")
            per_dose.append(None if q is None else
                            number(q, file=file, row=None, field=f"{f}.dose", allow_negative=False))
            s = t.get("spray_time")
            per_spray.append(
                None if s is None
                else number(s, file=file, row=None, field=f"{f}.spray_time", allow_negative=False)
            )
        elif isinstance(t, list) and len(t) in (2, 3):
            vals = [number(v, file=file, row=None, field=f"{f}[{j}]") for j, v in enumerate(t)]
            xyz.append(vals + [0.0] * (3 - len(vals)))
            ids.append(str(i))
            per_spray.append(None)
            per_dose.append(None)
        else:
            raise InputError("a target must be [x, y, z] or {x, y, z}", file=file, field=f)
    if "ids" in d:
        if not isinstance(d["ids"], list) or len(d["ids"]) != len(xyz):
            raise InputError("ids must list one id per target", file=file, field=f"{where}ids")
        ids = [str(v) for v in d["ids"]]
    if len(set(ids)) != len(ids):
        raise InputError("target ids must be unique", file=file, field=f"{where}ids")
    spray_raw = d.get("spray_time", 0.0)
    if isinstance(spray_raw, list):
        if len(spray_raw) != len(xyz):
            raise InputError(f"spray_time must list {len(xyz)} values", file=file,
                             field=f"{where}spray_time")
        spray = [number(v, file=file, row=None, field=f"{where}spray_time[{i}]",
                        allow_negative=False) for i, v in enumerate(spray_raw)]
    else:
        tau = number(spray_raw, file=file, row=None, field=f"{where}spray_time",
                     allow_negative=False)
        spray = [tau if s is None else s for s in per_spray]
    drones_raw = d.get("drones", 1)
    if isinstance(drones_raw, bool) or not isinstance(drones_raw, int):
        raise InputError("drones must be an integer", file=file, field=f"{where}drones")
    if drones_raw < 1:
        raise InputError(f"drones must be >= 1, got {drones_raw}", file=file, field=f"{where}drones")
    speed = number(d.get("speed", 1.0), file=file, row=None, field=f"{where}speed")
    if speed <= 0:
        raise InputError(f"speed must be > 0, got {speed:g}", file=file, field=f"{where}speed")
    end_raw = d.get("endurance")
    endurance = None
    if end_raw is not None:
        endurance = number(end_raw, file=file, row=None, field=f"{where}endurance")
        if endurance <= 0:
            raise InputError(f"endurance must be > 0, got {endurance:g}", file=file,
                             field=f"{where}endurance")
    dose_raw = d.get("dose", 0.0)
    if isinstance(dose_raw, list):
        if len(dose_raw) != len(xyz):
            raise InputError(f"dose must list {len(xyz)} values", file=file, field=f"{where}dose")
        dose = [number(v, file=file, row=None, field=f"{where}dose[{i}]", allow_negative=False)
                for i, v in enumerate(dose_raw)]
    else:
        q = number(dose_raw, file=file, row=None, field=f"{where}dose", allow_negative=False)
        dose = [q if v is None else v for v in per_dose]
    fleet: tuple[Drone, ...] = tuple(Drone(speed=speed, endurance=endurance)
                                     for _ in range(drones_raw))
    if d.get("fleet") is not None:
        try:
            # files written before the vehicle model name no motion: the paper's
            fleet = fleet_from_dict(d["fleet"], file=file, motion="paper")
        except InputError as e:
            sub = e.field or ""
            sub = sub[len("drones"):] if sub.startswith("drones") else f".{sub}" if sub else ""
            raise InputError(e.message, file=file, field=f"{where}fleet{sub}") from None
        if "drones" in d and drones_raw != len(fleet):
            raise InputError(f"drones says {drones_raw} but the fleet lists {len(fleet)}",
                             file=file, field=f"{where}drones")
    name = d.get("name", "")
    geo = _geo_from(d.get("geo"), file, where)
    heights = _heights_from(d.get("heights"), len(xyz), file, where)
    try:
        return Mission(
            base=np.asarray(base),
            targets=np.asarray(xyz),
            spray_time=np.asarray(spray),
            drones=fleet,
            ids=tuple(ids),
            name=str(name) if name else "",
            geo=geo,
            heights=heights,
            dose=np.asarray(dose),
            skipped=skipped_from_list(d.get("skipped"), file, where),
        )
    except InputError as e:
        raise e.located(file) from None


def parse_json(text: str, file: str | None = None) -> Any:
    if json_depth(text) > MAX_JSON_DEPTH:
        raise InputError(f"JSON nested deeper than {MAX_JSON_DEPTH} levels", file=file)
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise InputError(f"not valid JSON: {e.msg}", file=file, row=e.lineno) from None


def parse_mission_json(text: str, file: str | None = None) -> Mission:
    """A mission file, or a plan file (its embedded mission is used)."""
    d = parse_json(text, file)
    if isinstance(d, dict) and str(d.get("format", "")).startswith("sprayplan.plan"):
        return mission_from_dict(d.get("mission"), file, "mission.")
    return mission_from_dict(d, file)
