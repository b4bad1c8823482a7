"""Mission options: what a person sets beside the mission file, and the one place for the
rules that turn them into a Mission.

The command line (flags) and the web app (form and JSON fields) both build a
:class:`MissionOptions`; ``sprayplan.io.read_mission(source, options)`` reads a file with
them, :func:`refit` applies them to a stored mission, :func:`apply` to a built one.

The rules:

- a file's own figures yield to the options; per-target spray times in a target file win
  over ``spray_time``, which fills the rest;
- the fleet: ``fleet`` (a list of drones) or ``drones`` copies of ``preset``; with either,
  ``speed`` and ``endurance`` override their figures, like ``reserve``, ``tank``,
  ``swap_time``, ``climb_speed`` and ``descent_speed`` (set on every drone); without, a
  new drone count copies the first drone, which keeps its other figures;
- ``unlimited`` names drone figures cleared on every drone (no tank, no endurance limit);
- doses: per-target doses in the file win over ``dose``; spray times given nowhere are
  derived from the doses and ``flow_rate`` (L/min, or the slowest pump of a fleet whose
  drones all have one);
- then the motion model (``motion``, ``vehicle_params`` files, the sortie ``end``).
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .errors import InputError, Option, mention
from .fleet import MAX_FLEET, MOTIONS, Drone, derive_spray_time
from .fleet import preset as preset_drone
from .heights import HeightModel
from .mission import Mission

# drone figures the options set on every drone (speed and endurance too with a whole fleet)
DRONE_OPTIONS = ("reserve", "tank", "swap_time", "climb_speed", "descent_speed")
AT_LEAST_ZERO = ("spray_time", "reserve", "swap_time", "dose")
ABOVE_ZERO = ("speed", "endurance", "tank", "climb_speed", "descent_speed", "flow_rate")
CHECKED = ("speed", "spray_time", "endurance", "reserve", "swap_time", "dose", "tank",
           "climb_speed", "descent_speed", "flow_rate")


@dataclass(frozen=True)
class MissionOptions:
    """Options that override or complete a mission file; None keeps the file's value (or
    the default: 1 drone at 1 m/s, no spraying, no limits).

    Attributes
    ----------
    base : the base X,Y[,Z] (m), or LAT,LON[,ALT] / X,Y[,Z] in the survey's CRS for a geo
        survey (a missing altitude is then the nearest tree's ground).
    crs, base_crs, columns : a geo survey's CRS, the base's CRS and the column mapping
        ("x=x_l93,ground_alt=ground_z_m" or a dict); see io/geo_targets.py.
    heights : the flight-height model (default for geo surveys: ``HeightModel()``).
    drones, speed, spray_time, endurance : the fleet's size and figures.
    fleet, preset : the drones themselves, or a preset for every drone (not both).
    reserve, tank, swap_time, climb_speed, descent_speed : figures set on every drone.
    unlimited : drone figures cleared on every drone (``{"tank", "endurance"}``).
    dose, flow_rate : litres per target, and the pump's L/min.
    motion, vehicle_params, end : the leg-time model, ArduPilot ``.param`` files (later
        ones win) and the vehicle model's sortie end ("rtl" or "land").
    unsafe_trees : "refuse" (None, the default: the exports refuse a plan that sprays a
        tree whose spray column passes too close to a taller crown) or "skip" (a geo
        survey's such trees are left out before planning: ``Mission.skipped``).
    crown_radius, crown_margin : what decides "too close" there, as the exports' clearance
        check (the crown radius of trees the survey gives none for, default 2 m; the
        least distance, default 1 m).
    """

    base: tuple[float, ...] | None = None
    crs: object = None
    base_crs: object = None
    columns: Mapping[str, str] | str | None = None
    heights: HeightModel | None = None
    drones: int | None = None
    speed: float | None = None
    spray_time: float | None = None
    endurance: float | None = None
    fleet: tuple[Drone, ...] | None = None
    preset: str | None = None
    reserve: float | None = None
    tank: float | None = None
    swap_time: float | None = None
    climb_speed: float | None = None
    descent_speed: float | None = None
    unlimited: frozenset[str] = frozenset()
    dose: float | None = None
    flow_rate: float | None = None
    motion: str | None = None
    vehicle_params: tuple[str | os.PathLike[str], ...] = ()
    end: str | None = None
    unsafe_trees: str | None = None
    crown_radius: float | None = None
    crown_margin: float | None = None

    def __post_init__(self) -> None:
        if self.base is not None:
            object.__setattr__(self, "base", tuple(float(v) for v in self.base))
        if self.fleet is not None:
            object.__setattr__(self, "fleet", tuple(self.fleet))
        object.__setattr__(self, "unlimited", frozenset(self.unlimited))
        object.__setattr__(self, "vehicle_params", tuple(self.vehicle_params))
        if self.drones is not None and self.drones < 1:
            raise InputError(f"the number of drones must be >= 1, got {self.drones}",
                             field=Option("drones"))
        if self.drones is not None and self.drones > MAX_FLEET:
            raise InputError(f"at most {MAX_FLEET} drones, got {self.drones}",
                             field=Option("drones"))
        for name in CHECKED:
            v = getattr(self, name)
            if v is None:
                continue
            if not math.isfinite(v):
                raise InputError(f"{name.replace('_', ' ')} must be a finite number, got {v:g}",
                                 field=Option(name))
            if name in AT_LEAST_ZERO and v < 0:
                raise InputError(f"{name.replace('_', ' ')} must be >= 0, got {v:g}",
                                 field=Option(name))
            if name in ABOVE_ZERO and v <= 0:
                raise InputError(f"{name.replace('_', ' ')} must be > 0, got {v:g}",
                                 field=Option(name))
        if self.fleet is not None and self.drones is not None:
            raise InputError(f"{mention('drones')} and {mention('fleet')} both set the fleet; "
                             "give one", field=Option("drones"))
        if self.fleet is not None and self.preset:
            raise InputError(f"{mention('preset')} and {mention('fleet')} both set the fleet; "
                             "give one", field=Option("preset"))
        if self.unsafe_trees is not None and self.unsafe_trees not in ("refuse", "skip"):
            raise InputError(f"unsafe trees must be refuse or skip, got {self.unsafe_trees!r}",
                             field=Option("unsafe_trees"))
        if self.motion is not None and self.motion not in MOTIONS:
            raise InputError(f"motion must be one of {', '.join(MOTIONS)}, got {self.motion!r}",
                             field=Option("motion"))

    @property
    def whole_fleet(self) -> bool:
        """Whether the options give the drones themselves (a fleet or a preset): their
        ``speed`` and ``endurance`` are then figures set on every drone."""
        return self.fleet is not None or bool(self.preset)

    def drone_fields(self) -> dict[str, float]:
        """The figures set on every drone."""
        names = [*DRONE_OPTIONS, *(("speed", "endurance") if self.whole_fleet else ())]
        return {n: getattr(self, n) for n in names if getattr(self, n) is not None}

    def replace(self, **changes: object) -> MissionOptions:
        return dataclasses.replace(self, **changes)  # type: ignore[arg-type]


OPTION_NAMES = frozenset(f.name for f in dataclasses.fields(MissionOptions))
"""The options' names: a CLI flag's dest and a web field of the same name set them."""


def override(mission: Mission, o: MissionOptions) -> Mission:
    """A mission file's own figures overridden: the base, every spray time, and (without a
    whole fleet) the drone count (a new count copies the first drone) and every drone's
    speed and endurance."""
    changes: dict[str, object] = {}
    if o.base is not None:
        changes["base"] = np.asarray(o.base, dtype=np.float64)
    if o.spray_time is not None:
        changes["spray_time"] = np.full(mission.n, float(o.spray_time))
    count = None if o.whole_fleet else o.drones
    speed = None if o.whole_fleet else o.speed
    endurance = None if o.whole_fleet else o.endurance
    if count is not None or speed is not None or endurance is not None:
        m = mission.m if count is None else count
        fleet = mission.drones if m == mission.m else tuple(mission.drones[0] for _ in range(m))
        set_ = {k: v for k, v in (("speed", speed), ("endurance", endurance)) if v is not None}
        changes["drones"] = tuple(dataclasses.replace(d, **set_) for d in fleet)  # type: ignore[arg-type]
    return mission.replace(**changes) if changes else mission


def fit(mission: Mission, o: MissionOptions, *, spray_given: bool,
        file_dose: np.ndarray | None = None) -> Mission:
    """The fleet (fleet or preset, figures on every drone, ``unlimited``) then the doses;
    ``spray_given``: the spray times were given (so doses do not replace them)."""
    mission = apply_fleet(mission, fleet=o.fleet, preset=o.preset or None, drones=o.drones,
                          fields=o.drone_fields())
    if o.unlimited:
        cleared = dict.fromkeys(sorted(o.unlimited))
        mission = mission.replace(drones=tuple(dataclasses.replace(d, **cleared)  # type: ignore[arg-type]
                                               for d in mission.drones))
    return apply_doses(mission, dose=o.dose, flow_rate=o.flow_rate, spray_given=spray_given,
                       file_dose=file_dose)


def apply(mission: Mission, o: MissionOptions, *, spray_given: bool | None = None) -> Mission:
    """A built mission (the demo field's) with the options: :func:`fit` then the motion
    model. The spray times count as given when ``spray_time`` is (or ``spray_given``)."""
    given = o.spray_time is not None if spray_given is None else spray_given
    return apply_motion(fit(mission, o, spray_given=given), o)


def refit(mission: Mission, o: MissionOptions) -> Mission:
    """A stored mission with the options, as when its file is read with them
    (:func:`override` then :func:`apply`); its spray times count as given unless a dose
    or a flow rate is."""
    given = o.spray_time is not None or (o.dose is None and o.flow_rate is None)
    return apply(override(mission, o), o, spray_given=given)


def apply_fleet(
    mission: Mission,
    *,
    fleet: Sequence[Drone] | None = None,
    preset: str | None = None,
    drones: int | None = None,
    fields: Mapping[str, float | None] | None = None,
) -> Mission:
    """The mission with its fleet replaced or changed:

    - ``fleet``: these drones (``drones``, if given, must match their number);
    - else ``preset``: ``drones`` (default: the mission's number) copies of the preset;
    - ``fields`` (Drone field -> value, e.g. {"reserve": 30, "tank": 20}) set on every drone.
    """
    changes = {k: v for k, v in (fields or {}).items() if v is not None}
    if fleet is not None:
        if preset is not None:
            raise InputError("give a fleet file or a preset, not both", field=Option("preset"))
        if drones is not None and drones != len(fleet):
            raise InputError(f"{mention('drones')} {drones} but the fleet file lists "
                             f"{len(fleet)} drones", field=Option("drones"))
        new = tuple(fleet)
    elif preset is not None:
        m = mission.m if drones is None else drones
        new = tuple(preset_drone(preset) for _ in range(m))
    else:
        new = mission.drones
    if changes:
        new = tuple(dataclasses.replace(d, **changes) for d in new)  # type: ignore[arg-type]
    if not new:
        raise InputError("the fleet has no drones (need at least 1)", field="drones")
    return mission if new == mission.drones else mission.replace(drones=new)


def apply_doses(
    mission: Mission,
    *,
    dose: float | None = None,
    flow_rate: float | None = None,
    spray_given: bool = False,
    file_dose: np.ndarray | None = None,
) -> Mission:
    """Set doses (per-target ``file_dose`` entries win over ``dose``, which fills the rest
    and replaces the mission's), and derive spray times from them at ``flow_rate`` L/min
    (or the slowest pump of a fleet whose drones all have one) unless ``spray_given``."""
    changes: dict[str, object] = {}
    q = np.array(mission.dose, dtype=np.float64)
    if dose is not None:
        if dose < 0:
            raise InputError(f"dose must be >= 0 litres, got {dose:g}", field=Option("dose"))
        q = np.full(mission.n, float(dose))
    if file_dose is not None:
        given = ~np.isnan(file_dose)
        q[given] = file_dose[given]
    if dose is not None or file_dose is not None:
        changes["dose"] = q
    rate = flow_rate
    if rate is None and all(d.flow_rate is not None for d in mission.drones):
        rate = min(d.flow_rate for d in mission.drones if d.flow_rate is not None)
    if rate is not None and not spray_given and np.any(q > 0):
        changes["spray_time"] = derive_spray_time(q, rate)
    elif flow_rate is not None and spray_given:
        raise InputError("give spray times or a flow rate to derive them from, not both",
                         field=Option("flow_rate"))
    return mission.replace(**changes) if changes else mission


def apply_motion(mission: Mission, o: MissionOptions) -> Mission:
    """The mission with every drone set to fly ``o.motion`` ("paper" or "vehicle"), its
    vehicle figures updated from ``o.vehicle_params`` and its sortie ``o.end`` under the
    vehicle model."""
    if not (o.motion or o.vehicle_params or o.end):
        return mission
    from .motion.params import read_vehicle_params

    if o.vehicle_params and (o.motion or mission.motion) == "paper":
        raise InputError(f"vehicle parameter files need {mention('motion')} vehicle",
                         field=Option("vehicle_params"))
    new = []
    for d in mission.drones:
        changes: dict[str, object] = {}
        if o.motion is not None:
            changes["motion"] = o.motion
        if (o.motion or d.motion) == "vehicle":
            if o.vehicle_params:
                changes["vehicle"] = read_vehicle_params(list(o.vehicle_params), d.vehicle)
            if o.end is not None:
                changes["end"] = o.end
        new.append(dataclasses.replace(d, **changes) if changes else d)  # type: ignore[arg-type]
    fleet = tuple(new)
    return mission if fleet == mission.drones else mission.replace(drones=fleet)
