"""Drones: how long they take to fly a leg, what one sortie may hold, and real-machine presets.

The leg-time model (``Drone.travel_time`` for straight legs, ``Drone.path_time`` for the
climb-level-descend legs of the flight-height model) is:

- without climb/descent speeds (the paper's model): a straight 3D leg at the cruise
  speed, |b - a| / v; with a height model, (horizontal + climb + descent) / v.
- with a climb speed v_c and/or a descent speed v_d (the other defaults to the cruise
  speed v): the horizontal part at v, the vertical part at its own rate:

      t = h / v + vertical(dz),  vertical(dz) = dz / v_c when climbing (dz > 0),
                                                |dz| / v_d when descending,

  (a height-model leg adds climb / v_c + descent / v_d). Written as

      vertical(dz) = |dz| (1/v_c + 1/v_d) / 2  +  dz (1/v_c - 1/v_d) / 2,

  a leg's time is a symmetric part plus a potential difference phi(z_j) - phi(z_i) with
  phi(z) = z (1/v_c - 1/v_d) / 2. Around any closed sortie the potential terms cancel,
  so a sortie takes the same time in either direction, and ``Mission.cost_matrix`` (the
  symmetric matrix every solver uses) is the symmetric part (t + t^T) / 2: a closed
  sortie's summed cost is still exactly its working time.

Under ``motion="vehicle"`` the paper's model gives way to the flight controller's
(``sprayplan.motion``): every leg is flown stop to stop on the controller's speed,
acceleration and jerk limits (``Drone.vehicle``, ArduPilot parameter names), a sortie
adds the take-off before its first leg and the end (RTL or LAND, ``Drone.end``) after its
last, and a hold lasts the whole seconds the firmware keeps. ``Mission.leg_time`` applies it.

A sortie is limited by the battery (``endurance`` minus ``reserve`` seconds of flight
plus hover) and by the tank (``tank`` litres of the targets' doses). Between two sorties
of a drone the crew swaps the battery and refills the tank: ``swap_time`` seconds.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.distance import cdist

from .errors import InputError
from .motion import PARAM_NAMES, VehicleParams, read_vehicle_params
from .motion.params import params_from_values

MOTIONS = ("paper", "vehicle")
ENDS = ("rtl", "land")
DEFAULT_TAKEOFF_HEIGHT = 10.0  # as the exports' take-off clearance


def _finite(x: object) -> bool:
    if isinstance(x, bool):
        return False
    try:
        return math.isfinite(float(x))  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return False


@dataclass(frozen=True)
class Drone:
    """One quadcopter.

    speed: cruise speed V_fly in m/s.
    endurance: flight plus hover time one battery gives per sortie, in seconds (the
        paper's T_lim); ``None`` means unlimited.
    name: a label shown in summaries and exports.
    climb_speed, descent_speed: vertical rates in m/s (None: the leg is flown as in the
        paper, see the module doc).
    reserve: seconds of the endurance kept back on every sortie (needs an endurance).
    tank: spray tank capacity in litres (None: unlimited).
    swap_time: seconds on the ground between two sorties (battery swap and refill).
    flow_rate: pump flow in litres per minute, to derive spray times from doses (optional).
    preset: the name of the preset this drone was built from, if any (recorded in plans).
    motion: "paper" (constant-speed straight legs, the paper's model) or "vehicle" (the
        flight controller's stop-to-stop profile, take-off, end phase and whole-second holds).
    vehicle: the flight controller's figures for ``motion="vehicle"`` (ArduPilot names;
        None: ArduCopter's defaults).
    end: how a vehicle-model sortie ends: "rtl" (climb to RTL_ALT, fly home, loiter,
        land) or "land" (fly home at the mission speed and land).
    takeoff_height: a vehicle-model sortie takes off to its first leg's transit altitude,
        but never less than this many metres above the base (default 10, the exports'
        take-off clearance); with a height model it also returns at least this high.
    """

    speed: float = 1.0
    endurance: float | None = None
    name: str = ""
    climb_speed: float | None = None
    descent_speed: float | None = None
    reserve: float = 0.0
    tank: float | None = None
    swap_time: float = 0.0
    flow_rate: float | None = None
    preset: str = ""
    motion: str = "paper"
    vehicle: VehicleParams | None = None
    end: str = "rtl"
    takeoff_height: float = DEFAULT_TAKEOFF_HEIGHT

    def __post_init__(self) -> None:
        if self.motion not in MOTIONS:
            raise InputError(f"motion must be one of {', '.join(MOTIONS)}, got {self.motion!r}",
                             field="motion")
        if self.end not in ENDS:
            raise InputError(f"end must be one of {', '.join(ENDS)}, got {self.end!r}",
                             field="end")
        if self.vehicle is not None and not isinstance(self.vehicle, VehicleParams):
            raise InputError("vehicle must be VehicleParams", field="vehicle")
        if self.motion == "vehicle" and self.vehicle is None:
            object.__setattr__(self, "vehicle", VehicleParams())
        elif self.motion == "paper":
            object.__setattr__(self, "vehicle", None)  # the paper's model uses none of them
        for f in ("speed", "climb_speed", "descent_speed", "endurance", "tank", "flow_rate"):
            v = getattr(self, f)
            if v is None and f != "speed":
                continue
            if not _finite(v) or float(v) <= 0:
                more = "" if f == "speed" else " (or omitted)"
                raise InputError(f"{f.replace('_', ' ')} must be a finite number > 0{more}, "
                                 f"got {v!r}", field=f)
            object.__setattr__(self, f, float(v))
        for f in ("reserve", "swap_time", "takeoff_height"):
            v = getattr(self, f)
            if not _finite(v) or float(v) < 0:
                raise InputError(f"{f.replace('_', ' ')} must be a finite number >= 0, got {v!r}",
                                 field=f)
            object.__setattr__(self, f, float(v))
        if self.reserve > 0:
            if self.endurance is None:
                raise InputError("a reserve needs an endurance to be kept back from",
                                 field="reserve")
            if self.reserve >= self.endurance:
                raise InputError(f"reserve {self.reserve:g} s must be less than the endurance "
                                 f"{self.endurance:g} s", field="reserve")

    # limits -------------------------------------------------------------------
    @property
    def sortie_limit(self) -> float | None:
        """Working time one sortie may take: endurance minus reserve (None: unlimited)."""
        return None if self.endurance is None else self.endurance - self.reserve

    @property
    def vertical_model(self) -> bool:
        """True when climb or descent speed is set (vertical moves at their own rates)."""
        return self.climb_speed is not None or self.descent_speed is not None

    @property
    def motion_key(self) -> tuple[Any, ...]:
        """What the leg times depend on; drones with equal ``motion_key`` share time matrices."""
        if self.motion == "paper":
            return (self.speed, self.climb_speed, self.descent_speed)
        return (self.speed, self.climb_speed, self.descent_speed, self.motion, self.vehicle,
                self.end, self.takeoff_height)

    @property
    def flies_vehicle(self) -> bool:
        """True under the flight controller's model (``motion == "vehicle"``)."""
        return self.motion == "vehicle"

    @property
    def plain(self) -> bool:
        """True for the paper's drone: only speed, endurance (and name) set."""
        return self == Drone(speed=self.speed, endurance=self.endurance, name=self.name)

    # leg times ----------------------------------------------------------------
    def vertical_time(self, dz: np.ndarray) -> np.ndarray:
        """Seconds for a vertical move of dz metres (up > 0) at the climb/descent rates."""
        dz = np.asarray(dz, dtype=np.float64)
        vc = self.climb_speed or self.speed
        vd = self.descent_speed or self.speed
        return np.where(dz > 0, dz / vc, -dz / vd)

    def travel_time(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Seconds to fly the leg from points ``a`` to ``b`` (arrays of shape (..., 3)).

        Without vertical speeds: the straight 3D segment at the cruise speed, |b - a| / speed.
        With them: horizontal distance / speed + ``vertical_time(z_b - z_a)``.
        """
        diff = np.asarray(b, dtype=np.float64) - np.asarray(a, dtype=np.float64)
        if not self.vertical_model:
            return np.sqrt(np.sum(diff * diff, axis=-1)) / self.speed
        h = np.sqrt(diff[..., 0] ** 2 + diff[..., 1] ** 2)
        return h / self.speed + self.vertical_time(diff[..., 2])

    def travel_matrix(self, points: np.ndarray) -> np.ndarray:
        """``travel_time`` from every one of ``points`` (N, 3) to every other, shape (N, N):
        equal to ``travel_time(points[:, None], points[None])`` bit for bit, without its
        (N, N, 3) temporaries (scipy's ``cdist`` sums the squares in the same order)."""
        p = np.ascontiguousarray(points, dtype=np.float64)
        if not self.vertical_model:
            out: np.ndarray = cdist(p, p)
            out /= self.speed  # in place: no second n x n array
            return out
        h = cdist(p[:, :2], p[:, :2])
        return h / self.speed + self.vertical_time(p[None, :, 2] - p[:, None, 2])

    def path_time(self, horizontal: np.ndarray, climb: np.ndarray, descent: np.ndarray) -> np.ndarray:
        """Seconds to fly a leg made of a vertical climb, a level part and a vertical descent
        (metres each, arrays broadcast together). Without vertical speeds all at the cruise
        speed, (horizontal + (climb + descent)) / speed; with them
        horizontal / speed + climb / climb_speed + descent / descent_speed.
        Used by the flight-height model (heights.py).
        """
        h = np.asarray(horizontal, dtype=np.float64)
        c = np.asarray(climb, dtype=np.float64)
        d = np.asarray(descent, dtype=np.float64)
        if not self.vertical_model:
            return (h + (c + d)) / self.speed
        return h / self.speed + c / (self.climb_speed or self.speed) \
            + d / (self.descent_speed or self.speed)

    # serialisation --------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The JSON form: every field that differs from the default (speed always); a
        vehicle-model drone writes all its ``params`` (so a plan file is self-contained)."""
        out: dict[str, Any] = {"speed": self.speed}
        default = Drone()
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "vehicle":
                if v is not None:
                    out["params"] = params_to_dict(v)
            elif f.name != "speed" and v != getattr(default, f.name):
                out[f.name] = v
        return out


DRONE_FIELDS = tuple(f.name for f in fields(Drone))


# ----------------------------------------------------------------------------------
# Presets. Each figure notes where it comes from; a figure that is not a manufacturer's
# is marked as sprayplan's assumption. Endurance is the hover time with a FULL tank (the
# conservative end: a sortie starts full and gets lighter as it sprays).
# ----------------------------------------------------------------------------------

@dataclass(frozen=True)
class Preset:
    drone: Drone
    description: str
    sources: tuple[str, ...]


_DJI_T40 = "https://www.dji.com/support/product/t40"
_OPEN_DRONE_LIST = ("https://raw.githubusercontent.com/dronetag/opendronelist/"
                    "047e9965f978525b68f798d6d6be47586cec68be/list.csv")
_T40_T20P_MANUAL = "https://manualsfile.com/product/k3a4pgln6ks.html"

def _agras(key: str, name: str, *, endurance: float, tank: float, sources: tuple[str, ...],
           description: str | None = None) -> Preset:
    """A DJI Agras preset: its own endurance and tank; the figures every model shares. The
    description (None: its figures) is what people choose it by."""
    drone = Drone(
        name=name, preset=key, endurance=endurance, tank=tank,
        # the speed DJI quotes the T40's 11 m spray width at: "flight speed 7 m/s" (T40
        # specs); it flies faster in transit, sprayplan plans at this working speed.
        # Assumption: the same for the T20P (the T40/T20P manual describes both aircraft as
        # having similar functions and operations)
        speed=7.0,
        # assumption: a swap takes a minute or more; not a DJI figure
        swap_time=60.0,
        # assumption: flown like an ArduCopter at its default limits (WPNAV_ACCEL,
        # WPNAV_JERK, WPNAV_SPEED_UP/DN, LAND_SPEED, RTL_*); not DJI figures
        motion="vehicle",
    )
    if description is None:
        description = (f"{name}: {tank:g} L tank, {endurance / 60:g} min hover at full load, "
                       f"{drone.speed:g} m/s working speed")
    return Preset(drone, description, sources)


PRESETS: dict[str, Preset] = {p.drone.preset: p for p in (
    _agras(
        "t40", "DJI Agras T40",
        # "Hovering and spraying with full payload: 7 min (@30000 mAh & takeoff weight
        # 90 kg)"; without payload 18 min (DJI T40 specs)
        endurance=7 * 60.0,
        # "Operation Box Capacity: Full load 40 L" (DJI T40 specs)
        tank=40.0,
        sources=(_DJI_T40,),
    ),
    _agras(
        "t20p", "DJI Agras T20P",
        # 7 min endurance at 58 kg maximum takeoff weight (32 kg empty), per the open
        # drone list; DJI's T20P sheet gives 7 min hovering with full spraying payload
        endurance=7 * 60.0,
        # 20 L spray tank: the T20P is type DJI-3WWDZ-20A (T40/T20P flight manual),
        # DJI's 20-litre class
        tank=20.0,
        sources=(_OPEN_DRONE_LIST, _T40_T20P_MANUAL),
    ),
    _agras(
        "t40-empty", "DJI Agras T40 (light load)",
        # "Hovering without payload: 18 min (@30000 mAh & takeoff weight 50 kg)": an
        # optimistic bound for light doses, where the tank is nearly empty all sortie
        endurance=18 * 60.0,
        tank=40.0,
        description="DJI Agras T40 with the no-payload hover time (18 min): an optimistic limit",
        sources=(_DJI_T40,),
    ),
)}


def preset(key: str, /, **changes: Any) -> Drone:
    """The preset drone ``key`` (case-insensitive), with some fields changed."""
    given = key
    key = str(key).strip().lower()
    if key not in PRESETS:
        known = ", ".join(sorted(PRESETS))
        raise InputError(f"unknown drone preset {given!r} (known: {known})", field="preset")
    return replace(PRESETS[key].drone, **changes) if changes else PRESETS[key].drone


MAX_FLEET = 10_000  # drones a fleet file may ask for (checked before any is built)
_JSON_KEYS = (*(k for k in DRONE_FIELDS if k != "vehicle"), "params", "vehicle_params", "count")


def vehicle_params(base: VehicleParams | None, changes: Mapping[str, Any], *,
                   file: str | None = None, where: str = "params.") -> VehicleParams:
    """``base`` (None: ArduCopter's defaults) with some parameters changed, given in
    ArduPilot's file units as a ``.param`` file holds them (cm/s, cm/s², ms), e.g.
    ``{"WPNAV_ACCEL": 250}``. A name the model does not use is an error."""
    values: dict[str, float] = {}
    for k, v in changes.items():
        name = str(k).strip().upper()
        if name not in PARAM_NAMES:
            raise InputError(f"unknown vehicle parameter '{k}' (known: "
                             f"{', '.join(PARAM_NAMES)})", file=file, field=f"{where}{k}")
        if isinstance(v, bool) or not _finite(v):
            raise InputError(f"expected a number, got {v!r}", file=file, field=f"{where}{k}")
        values[name] = float(v)
    try:
        return params_from_values(values, base, file)
    except InputError as e:
        raise InputError(e.message, file=file, field=f"{where}{e.field or ''}") from None


def params_to_dict(params: VehicleParams) -> dict[str, float]:
    """The parameters in ArduPilot's file units, by name (the inverse of ``vehicle_params``)."""
    return {k: float(f"{v:.12g}") for k, v in params.to_file_units().items()}


def drone_from_dict(d: Any, *, file: str | None = None, where: str = "") -> Drone:
    """A Drone from its JSON/YAML form: a preset name and/or fields, e.g.
    ``{"preset": "t40", "swap_time": 90}`` or ``{"speed": 5, "endurance": 600, "tank": 20}``.

    Vehicle-model figures: ``motion`` ("paper" or "vehicle"), ``end`` ("rtl" or "land"),
    ``takeoff_height``, ``vehicle_params`` (a ``.param`` file, relative to ``file``) and
    ``params`` (inline ArduPilot parameters, e.g. ``{"WPNAV_ACCEL": 250}``; they win over
    the file's)."""
    if isinstance(d, str):
        d = {"preset": d}
    if not isinstance(d, dict):
        raise InputError("a drone must be an object (or a preset name)", file=file,
                         field=where.rstrip(".") or None)
    unknown = sorted(set(d) - set(_JSON_KEYS))
    if unknown:
        raise InputError(f"unknown drone field '{unknown[0]}' (known: {', '.join(_JSON_KEYS)})",
                         file=file, field=f"{where}{unknown[0]}")
    kw: dict[str, Any] = {}
    for k, v in d.items():
        if k in ("count", "preset", "params", "vehicle_params"):
            continue
        if k in ("name", "motion", "end"):
            kw[k] = str(v)
            continue
        if v is None:
            kw[k] = None
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise InputError(f"expected a number, got {v!r}", file=file, field=f"{where}{k}")
        kw[k] = float(v)
    try:
        base = preset(str(d["preset"])) if d.get("preset") else None
    except InputError as e:
        raise InputError(e.message, file=file, field=f"{where}preset") from None
    params = base.vehicle if base is not None else None
    if d.get("vehicle_params"):
        rel = Path(str(d["vehicle_params"]))
        path = rel if rel.is_absolute() or file is None else Path(file).parent / rel
        try:
            params = read_vehicle_params([path], params)
        except InputError as e:
            raise InputError(e.message, file=e.file or file, row=e.row,
                             field=e.field if e.file and e.file != file
                             else f"{where}vehicle_params") from None
    if d.get("params") is not None:
        if not isinstance(d["params"], dict):
            raise InputError("params must be an object of ArduPilot parameters", file=file,
                             field=f"{where}params")
        params = vehicle_params(params, d["params"], file=file, where=f"{where}params.")
    if params is not None:
        kw["vehicle"] = params
        kw.setdefault("motion", "vehicle")
    try:
        if base is not None:
            return replace(base, **kw)
        return Drone(**kw)
    except InputError as e:
        field = "preset" if e.field == "preset" else (e.field or "")
        raise InputError(e.message, file=file, field=f"{where}{field}") from None


def fleet_from_dict(d: Any, *, file: str | None = None,
                    motion: str | None = None) -> tuple[Drone, ...]:
    """A fleet from ``{"drones": [drone, ...]}`` or a bare list; each entry may carry a
    ``count`` to repeat it, and ``defaults`` (an object) fills fields every drone leaves out.
    ``motion`` (if given) is the motion model of the drones that do not name one."""
    defaults: dict[str, Any] = {}
    if isinstance(d, dict):
        if "drones" not in d:
            raise InputError("a fleet file needs a 'drones' list", file=file, field="drones")
        raw_defaults = d.get("defaults") or {}
        if not isinstance(raw_defaults, dict):
            raise InputError("defaults must be an object", file=file, field="defaults")
        defaults = dict(raw_defaults)
        d = d["drones"]
    if not isinstance(d, list):
        raise InputError("the fleet must be a list of drones", file=file, field="drones")
    out: list[Drone] = []
    for i, raw in enumerate(d):
        where = f"drones[{i}]."
        entry = {"preset": raw} if isinstance(raw, str) else raw
        if isinstance(entry, dict):
            entry = {**defaults, **entry}
        count = entry.get("count", 1) if isinstance(entry, dict) else 1
        if isinstance(count, bool) or not isinstance(count, int) or count < 1:
            raise InputError(f"count must be an integer >= 1, got {count!r}", file=file,
                             field=f"{where}count")
        if motion is not None and isinstance(entry, dict) and "motion" not in entry:
            entry = {**entry, "motion": motion}
        if len(out) + count > MAX_FLEET:
            raise InputError(f"the fleet would have {len(out) + count} drones; at most "
                             f"{MAX_FLEET} are allowed", file=file, field=f"{where}count")
        drone = drone_from_dict(entry, file=file, where=where)
        out.extend([drone] * count)
    if not out:
        raise InputError("the fleet has no drones (need at least 1)", file=file, field="drones")
    return tuple(out)


def parse_fleet(text: str, file: str | None = None) -> tuple[Drone, ...]:
    """A fleet file's text: JSON, or YAML (needs PyYAML) when the file ends in .yaml/.yml."""
    from .structured import load_data

    data = load_data(text, file, "YAML fleet files")
    return fleet_from_dict(data, file=file, motion="vehicle")


def derive_spray_time(dose: np.ndarray, flow_rate: float) -> np.ndarray:
    """Spray seconds per target from doses (litres) and a pump flow (litres per minute)."""
    if not _finite(flow_rate) or flow_rate <= 0:
        raise InputError(f"flow rate must be a finite number > 0, got {flow_rate!r}",
                         field="flow_rate")
    return np.asarray(dose, dtype=np.float64) * 60.0 / float(flow_rate)
