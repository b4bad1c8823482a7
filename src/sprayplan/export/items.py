"""Mission items per sortie, in a neutral form the QGC and MAVLink writers share.

A sortie's items are:

1. NAV_TAKEOFF above the base, to the first leg's transit altitude, and never lower than
   ``takeoff_clearance`` (default 10 m) above the base;
2. DO_CHANGE_SPEED to the drone's cruise speed (the plan's times assume it);
3. a NAV_WAYPOINT at every corner of every leg, none left out even where two coincide:
   the climb above the point just left (the base or the tree just sprayed), the end of the
   level flight at the transit altitude above the next point, and the next spray point.
   The legs touching the base fly at least ``takeoff_clearance`` above it too. A level part
   that would pass within ``crown_margin`` of a crown (``crown_radius`` wide, from the survey
   or the default; the trees left out of the mission count too) is raised to ``clearance``
   above that crown, with a warning of the time it adds;
4. for each tree, the spray pattern that switches a pump on ArduPilot, where a DO command
   runs when the preceding NAV item completes: NAV_WAYPOINT at the spray point with hold 0;
   the sprayer on (DO_SET_SERVO servo, pwm_on, or DO_SPRAYER 1); NAV_WAYPOINT at the same
   point with hold = the spray time; the sprayer off;
5. on ArduPilot, when the drone has climb / descent speeds, DO_CHANGE_SPEED with speed type
   2 (climb) before the first climb and 3 (descent) before the first descent: ArduCopter
   keeps them (WPNAV_SPEED_UP / WPNAV_SPEED_DN) for the rest of the mission. PX4 reads only
   param2 of DO_CHANGE_SPEED, as the horizontal cruise speed, whatever the speed type, so
   none are written for it (its vertical speeds are MPC_Z_V_AUTO_UP / MPC_Z_V_AUTO_DN);
6. the climb back to the transit altitude and the level flight to above the base, then
   NAV_RETURN_TO_LAUNCH or NAV_LAND at the base.

Altitudes are in the chosen frame: ``relative`` to the home (base) altitude (MAVLink frame
GLOBAL_RELATIVE_ALT, the default), ``amsl`` (GLOBAL) or ``terrain`` (GLOBAL_TERRAIN_ALT,
above the ground under each waypoint: the DEM's when one is given, otherwise the survey's
ground altitude under the tree).

Every sortie is then checked against the firmware's mission capacity (``MAX_ITEMS``) and by
the independent clearance check (clearance.py) before anything is written.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InfeasibleError, InputError, Option, mention
from ..mission import Mission
from ..plan import Plan
from .terrain import Dem, OffTheMap

# MAVLink numbers (common.xml)
NAV_WAYPOINT = 16
NAV_RETURN_TO_LAUNCH = 20
NAV_LAND = 21
NAV_TAKEOFF = 22
DO_CHANGE_SPEED = 178
DO_SET_SERVO = 183
DO_SPRAYER = 216
SPEED_TYPE_GROUND, SPEED_TYPE_CLIMB, SPEED_TYPE_DESCENT = 1, 2, 3  # DO_CHANGE_SPEED param1
FRAME_GLOBAL = 0
FRAME_MISSION = 2
FRAME_GLOBAL_RELATIVE_ALT = 3
FRAME_GLOBAL_TERRAIN_ALT = 10
FRAMES = {"relative": FRAME_GLOBAL_RELATIVE_ALT, "amsl": FRAME_GLOBAL,
          "terrain": FRAME_GLOBAL_TERRAIN_ALT}
AUTOPILOTS = {"ardupilot": 3, "px4": 12}  # MAV_AUTOPILOT
MAV_TYPE_QUADROTOR = 2

# Mission items a vehicle stores, counted as uploaded (ArduPilot counts home as item 0).
# ArduCopter: (mission storage - 4) / 15 bytes per command (AP_Mission::num_commands_max);
#   StorageManager's copter layout on a 16 KB-storage board such as a Pixhawk gives 718
#   (libraries/StorageManager/StorageManager.cpp). BRD_SD_MISSION moves missions to the SD
#   card and raises this: give --max-items then.
# PX4: NUM_MISSIONS_SUPPORTED = 500 in the dataman on NuttX boards (PX4-Autopilot PR #18827,
#   from v1.13; 2000 before). SITL allows 65534.
MAX_ITEMS = {"ardupilot": 718, "px4": 500}
DEFAULT_TAKEOFF_CLEARANCE = 10.0
DEFAULT_CROWN_RADIUS = 2.0
DEFAULT_CROWN_MARGIN = 1.0

log = logging.getLogger("sprayplan")


@dataclass(frozen=True)
class ExportOptions:
    """How exported missions switch the sprayer and give altitudes (defaults in brackets).

    frame: "relative" to home [default], "amsl" or "terrain".
    sprayer: "servo" (DO_SET_SERVO) [default] or "sprayer" (DO_SPRAYER, ArduPilot's sprayer).
    servo: servo output number [9, AUX1 on a Pixhawk]; pwm_on [1900] / pwm_off [1100] in us.
    end: "rtl" (return to launch) [default] or "land" (NAV_LAND at the base).
    firmware: "ardupilot" [default] or "px4" (the .plan's firmwareType).
    set_speed: add DO_CHANGE_SPEED to the drone's cruise speed after takeoff, and (ArduPilot)
        to its climb / descent speeds where they are set [True].
    takeoff_clearance: take off to at least this height above the base, and fly the legs
        from and to the base at least this high, metres [10].
    crown_radius: crown radius of the trees the survey gives none for, metres [2].
    crown_margin: the least distance from any exported leg to a crown or to the ground,
        metres [1]; at most the spray height.
    max_items: the vehicle's mission capacity, items as uploaded [MAX_ITEMS per firmware].
    dem: the ground between the trees (terrain.Dem, from --dem) [None: the survey's ground].
    """

    frame: str = "relative"
    sprayer: str = "servo"
    servo: int = 9
    pwm_on: int = 1900
    pwm_off: int = 1100
    end: str = "rtl"
    firmware: str = "ardupilot"
    set_speed: bool = True
    takeoff_clearance: float = DEFAULT_TAKEOFF_CLEARANCE
    crown_radius: float = DEFAULT_CROWN_RADIUS
    crown_margin: float = DEFAULT_CROWN_MARGIN
    max_items: int | None = None
    dem: Dem | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        choices = {"frame": tuple(FRAMES), "sprayer": ("servo", "sprayer"), "end": ("rtl", "land"),
                   "firmware": tuple(AUTOPILOTS)}
        for name, allowed in choices.items():
            if getattr(self, name) not in allowed:
                raise InputError(f"{name} must be one of {', '.join(allowed)}, got "
                                 f"{getattr(self, name)!r}", field=Option(name))
        if not 1 <= int(self.servo) <= 32:
            raise InputError(f"servo must be 1..32, got {self.servo}", field=Option("servo"))
        for name in ("pwm_on", "pwm_off"):
            if not 500 <= int(getattr(self, name)) <= 2500:
                raise InputError(f"{name} must be a PWM width in 500..2500 us, got "
                                 f"{getattr(self, name)}", field=Option(name))
        if int(self.pwm_on) == int(self.pwm_off):
            raise InputError(f"pwm_on and pwm_off are both {self.pwm_on} us: the sprayer would "
                             "never switch", field=Option("pwm_on"))
        for name in ("takeoff_clearance", "crown_radius", "crown_margin"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                    or v < 0:
                raise InputError(f"{name.replace('_', ' ')} must be a finite number >= 0, got {v!r}",
                                 field=Option(name))
            object.__setattr__(self, name, float(v))
        if self.max_items is not None and (isinstance(self.max_items, bool)
                                           or int(self.max_items) != self.max_items
                                           or self.max_items < 3):
            raise InputError(f"max items must be a whole number >= 3, got {self.max_items!r}",
                             field=Option("max_items"))

    @property
    def capacity(self) -> int:
        """Mission items the vehicle stores, as uploaded (with home on ArduPilot)."""
        return int(self.max_items) if self.max_items is not None else MAX_ITEMS[self.firmware]


@dataclass(frozen=True)
class Item:
    """One MISSION_ITEM: command, frame, param1-4, latitude, longitude, altitude (in frame)."""

    command: int
    frame: int
    params: tuple[float, float, float, float]
    lat: float = 0.0
    lon: float = 0.0
    alt: float = 0.0


@dataclass(frozen=True)
class SortieMission:
    """Everything one flight-software mission needs."""

    drone: int
    sortie: int
    home: tuple[float, float, float]  # lat, lon, alt AMSL
    items: tuple[Item, ...]
    path: np.ndarray  # (k, 3) lat, lon, alt AMSL of the flown polyline, base to base
    targets: tuple[int, ...]
    speed: float
    extra_flight: float = 0.0  # seconds the exported path adds to the plan's flight time

    @property
    def name(self) -> str:
        return f"drone {self.drone + 1} sortie {self.sortie + 1}"


def check_exportable(plan: Plan, options: ExportOptions) -> None:
    m = plan.mission
    if m.geo is None:
        raise InputError("exports for flight software need a geo-referenced mission (a lat/lon "
                         "survey, or x/y with --crs); this one is in local metres")
    if m.heights is None:
        raise InputError("exports for flight software need the flight-height model "
                         "(missions read from geo surveys have one)")
    if options.frame == "terrain" and m.heights.ground is None and options.dem is None:
        raise InputError("the terrain altitude frame needs the ground altitude under each tree "
                         f"(ground_alt and height columns) or a terrain model ({mention('dem')}); use "
                         f"{mention('frame')} relative or amsl", field=Option("frame"))
    if options.crown_margin > m.heights.spray_height:
        raise InputError(f"the crown margin ({options.crown_margin:g} m) cannot exceed the spray "
                         f"height ({m.heights.spray_height:g} m): every spray point would be too "
                         "close to its own crown", field=Option("crown_margin"))
    r = m.heights.crown_radius
    if r is not None and r.shape != (m.n,):
        raise InputError(f"crown_radius must have one radius per target ({m.n})",
                         field="crown_radius")


def crown_radii(mission: Mission, options: ExportOptions) -> np.ndarray:
    """Each tree's crown radius: the survey's, else the default."""
    h = mission.heights
    if h is not None and h.crown_radius is not None:
        return np.asarray(h.crown_radius, dtype=np.float64)
    return np.full(mission.n, options.crown_radius)


@dataclass(frozen=True)
class Crowns:
    """Every crown on the field: the targets' (first, in target order), then those of the
    trees left out of the mission (``Mission.skipped``), which still stand."""

    tops: np.ndarray  # (k, 3) crown tops, ENU
    radius: np.ndarray  # (k,)
    ground: np.ndarray | None  # (k,) ground under each stem, ENU z (NaN: not known)
    ids: tuple[str, ...]


def field_crowns(mission: Mission, options: ExportOptions) -> Crowns:
    """The targets' crowns and the skipped trees' (radius: the survey's, else the default)."""
    h = mission.heights
    skipped = mission.skipped
    tops = np.vstack([mission.targets, *([t.crown] for t in skipped)])
    radius = np.concatenate([crown_radii(mission, options),
                             [options.crown_radius if t.crown_radius is None else t.crown_radius
                              for t in skipped]])
    ground = None
    if h is not None and h.ground is not None:
        ground = np.concatenate([h.ground, [np.nan if t.ground is None else t.ground
                                            for t in skipped]])
    return Crowns(tops, radius, ground, (*mission.ids, *(t.id for t in skipped)))


def check_dem(mission: Mission, dem: Dem) -> None:
    """Refuse a DEM that puts the ground above a crown top, or does not cover the trees."""
    geo = mission.geo
    assert geo is not None
    crowns = geo.to_geodetic(mission.targets)
    try:
        ground = dem.amsl(crowns[:, 0], crowns[:, 1])
    except OffTheMap as e:
        raise InputError(f"{e.message}: it must cover every tree and the base", file=dem.file,
                         field=Option("dem")) from None
    above = np.flatnonzero(ground > crowns[:, 2])
    if above.size:
        k = int(above[0])
        raise InputError(f"the ground ({ground[k]:.2f} m) lies above the crown top "
                         f"({crowns[k, 2]:.2f} m) of tree {mission.ids[k]}: the DEM and the "
                         "survey disagree (check their vertical datums)", file=dem.file,
                         field=Option("dem"))
    base = float(dem.amsl(np.array([geo.lat]), np.array([geo.lon]))[0])
    if base > geo.alt + 1.0:
        log.warning("the DEM puts the ground at the base %.2f m above the base altitude %.2f m",
                    base - geo.alt, geo.alt)


def planned_lift(mission: Mission, drone: int) -> float:
    """How high above the base the plan's legs from and to the base fly at least, m: the
    vehicle model's take-off height (its times include that climb); 0 under the paper's."""
    d = mission.drones[drone]
    return float(d.takeoff_height) if d.flies_vehicle else 0.0


def _corners(mission: Mission, nodes: list[int], options: ExportOptions,
             crowns: Crowns, lift: float = 0.0) -> tuple[list[tuple[np.ndarray, int]], float]:
    """ENU corners of the exported path, each with the node it stands above, and the metres
    of climb and descent that the take-off clearance and raised transits add to the plan's
    (whose legs from and to the base fly at least ``lift`` above it, as the export does)."""
    legs, model = mission.legs, mission.heights
    assert legs is not None and model is not None
    stems = crowns.tops[:, :2]
    tops = crowns.tops[:, 2]
    reach = crowns.radius + options.crown_margin
    above_crown = tops + max(model.clearance, options.crown_margin)
    corners: list[tuple[np.ndarray, int]] = [(legs.nodes[0], 0)]
    extra = 0.0
    for a, b in zip(nodes[:-1], nodes[1:]):
        pa, pb = legs.nodes[a], legs.nodes[b]
        _, _, _, top_arr = legs.legs(np.asarray(a), np.asarray(b))
        planned = float(top_arr)
        if a != 0 and b != 0 and np.all(pa[:2] == pb[:2]):  # one stem: straight up or down,
            planned = max(float(pa[2]), float(pb[2]))  # as the plan's leg (no transit climb)
        if a == 0 or b == 0:
            planned = max(planned, float(legs.nodes[0][2]) + lift)
        top = planned
        if a == 0 or b == 0:
            top = max(top, float(legs.nodes[0][2]) + options.takeoff_clearance)
        # crowns reaching within the margin of the level part's ground track
        d = pb[:2] - pa[:2]
        length2 = float(d @ d)
        near = np.zeros(len(stems), dtype=bool)
        if length2 > 0:  # a vertical move (two trees at one spot) has no level part to raise
            t = np.clip(((stems - pa[:2]) @ d) / length2, 0.0, 1.0)
            near = np.hypot(*(stems - (pa[:2] + t[:, None] * d)).T) < reach
        if np.any(near):
            need = float(np.max(above_crown[near]))
            if need > top:
                k = int(np.flatnonzero(near)[np.argmax(above_crown[near])])
                ends = ["the base" if v == 0 else f"tree {mission.ids[v - 1]}" for v in (a, b)]
                log.warning("the transit from %s to %s is raised %.2f m to clear the crown of "
                            "tree %s", *ends, need - top, crowns.ids[k])
                top = need
        extra += 2.0 * (top - planned)
        corners += [(np.array([pa[0], pa[1], top]), a), (np.array([pb[0], pb[1], top]), b),
                    (pb, b)]
    return corners, extra


def sortie_mission(plan: Plan, drone: int, sortie: int, options: ExportOptions) -> SortieMission:
    """The items and the flown path of one sortie."""
    check_exportable(plan, options)
    m = plan.mission
    geo, model = m.geo, m.heights
    assert geo is not None and model is not None
    d = m.drones[drone]
    targets = plan.routes[drone].sorties[sortie]
    nodes = [0, *(t + 1 for t in targets), 0]
    corners, extra_m = _corners(m, nodes, options, field_crowns(m, options),
                                planned_lift(m, drone))
    enu = np.array([c[0] for c in corners])
    lla = geo.to_geodetic(enu)
    # a corner straight above a node has the node's own latitude and longitude
    node_lla = geo.to_geodetic(np.vstack([[0.0, 0.0, 0.0], m.targets]))
    node_lla[0] = (geo.lat, geo.lon, geo.alt)
    # trees on one stem share one latitude and longitude (the local vertical is not quite
    # the geodetic one: their different heights would move them apart by micrometres, a
    # horizontal leg, and a turn, to the vehicle)
    _, first, same = np.unique(m.targets[:, :2], axis=0, return_index=True, return_inverse=True)
    node_lla[1:, :2] = node_lla[1:, :2][first[same.ravel()]]
    for q, (_, k) in enumerate(corners):
        lla[q, :2] = node_lla[k, :2]
    lla[0] = lla[-1] = node_lla[0]
    # the level part of each leg holds one altitude, as the autopilot flies it
    lla[2::3, 2] = lla[1::3, 2]
    ground_alt = np.full(len(corners), geo.alt)
    if options.frame == "terrain":
        if options.dem is not None:
            ground_alt = options.dem.amsl(lla[:, 0], lla[:, 1])
        else:
            assert model.ground is not None
            ground_enu = np.concatenate([[0.0], model.ground])
            under = np.array([[p[0], p[1], ground_enu[k]] for p, k in corners])
            ground_alt = geo.to_geodetic(under)[:, 2]
        ground_alt[0] = ground_alt[-1] = geo.alt

    frame = FRAMES[options.frame]

    def alt_of(q: int) -> float:
        if options.frame == "relative":
            return float(lla[q, 2] - geo.alt)
        if options.frame == "amsl":
            return float(lla[q, 2])
        return float(lla[q, 2] - ground_alt[q])

    def nav(q: int, hold: float = 0.0) -> Item:
        return Item(NAV_WAYPOINT, frame, (float(hold), 0.0, 0.0, 0.0),
                    float(lla[q, 0]), float(lla[q, 1]), alt_of(q))

    def spray(on: bool) -> Item:
        if options.sprayer == "servo":
            return Item(DO_SET_SERVO, FRAME_MISSION,
                        (float(options.servo), float(options.pwm_on if on else options.pwm_off),
                         0.0, 0.0))
        return Item(DO_SPRAYER, FRAME_MISSION, (1.0 if on else 0.0, 0.0, 0.0, 0.0))

    def change_speed(kind: int, v: float) -> Item:
        return Item(DO_CHANGE_SPEED, FRAME_MISSION, (float(kind), float(v), -1.0, 0.0))

    vertical = {SPEED_TYPE_CLIMB: d.climb_speed, SPEED_TYPE_DESCENT: d.descent_speed}
    if not options.set_speed or options.firmware != "ardupilot":
        vertical = {}
    pending = {k for k, v in vertical.items() if v is not None}

    def before_vertical(q_from: int, q_to: int) -> list[Item]:
        """DO_CHANGE_SPEED before the first climb and the first descent."""
        dz = float(enu[q_to][2] - enu[q_from][2])
        kind = SPEED_TYPE_CLIMB if dz > 0 else SPEED_TYPE_DESCENT if dz < 0 else None
        if kind is None or kind not in pending:
            return []
        pending.discard(kind)
        v = vertical[kind]
        assert v is not None
        return [change_speed(kind, v)]

    # corner 1 is the climb above the base: the takeoff goes there, and a waypoint too
    items: list[Item] = [Item(NAV_TAKEOFF, frame, (0.0, 0.0, 0.0, 0.0), geo.lat, geo.lon,
                              alt_of(1))]
    if options.set_speed:
        items.append(change_speed(SPEED_TYPE_GROUND, d.speed))
    items.append(nav(1))
    last = len(corners) - 1
    for leg, t in enumerate(targets):
        q0 = 3 * leg  # the leg's start; then its climb, level end, and the spray point
        if leg > 0:
            items += [*before_vertical(q0, q0 + 1), nav(q0 + 1)]
        items += [*before_vertical(q0 + 1, q0 + 2), nav(q0 + 2)]
        qs = q0 + 3
        items += before_vertical(q0 + 2, qs)
        items += [nav(qs), spray(True), nav(qs, hold=float(m.spray_time[t])), spray(False)]
    # the way home: climb above the last tree, fly to above the base
    items += [*before_vertical(last - 3, last - 2), nav(last - 2), nav(last - 1)]
    if options.end == "rtl":
        items.append(Item(NAV_RETURN_TO_LAUNCH, FRAME_MISSION, (0.0, 0.0, 0.0, 0.0)))
    else:
        items.append(Item(NAV_LAND, frame, (0.0, 0.0, 0.0, 0.0), geo.lat, geo.lon,
                          alt_of(last) if options.frame != "relative" else 0.0))
    return SortieMission(drone=drone, sortie=sortie, home=(geo.lat, geo.lon, geo.alt),
                         items=tuple(items), path=lla, targets=tuple(targets), speed=d.speed,
                         extra_flight=float(d.path_time(np.zeros(1), np.full(1, extra_m / 2),
                                                        np.full(1, extra_m / 2))[0]))


def check_capacity(missions: list[SortieMission], options: ExportOptions) -> None:
    """Refuse sorties with more items than the vehicle stores."""
    cap = options.capacity
    home = 1 if options.firmware == "ardupilot" else 0
    over = [(len(sm.items) + home, sm) for sm in missions if len(sm.items) + home > cap]
    if not over:
        return
    count, worst = max(over, key=lambda x: x[0])
    per_tree = count / max(len(worst.targets), 1)
    fits = max(int((cap - home - 8) / per_tree), 1)
    where = ("ArduCopter stores on a board with 16 KB of mission storage such as a Pixhawk; "
             "with BRD_SD_MISSION on an SD card give " + mention("max_items")
             if options.firmware == "ardupilot" and options.max_items is None else
             "PX4 stores (dataman, NuttX boards)" if options.max_items is None else
             mention("max_items") + " allows")
    raise InfeasibleError(
        f"{len(over)} sortie(s) too long for the vehicle's mission memory: {worst.name} has "
        f"{count} mission items{' (with home)' if home else ''}, more than the {cap} that {where}. "
        f"Plan sorties of at most about {fits} trees each (an endurance or tank limit per "
        f"sortie, or more drones): this one has {len(worst.targets)}")


def plan_missions(plan: Plan, options: ExportOptions) -> list[SortieMission]:
    """Every sortie of every drone, in drone then sortie order, each checked: the vehicle's
    mission capacity, then the independent clearance check against crowns and the ground."""
    from .clearance import check_clearance

    check_exportable(plan, options)
    if options.dem is not None:
        check_dem(plan.mission, options.dem)
    missions = [sortie_mission(plan, r.drone, s, options)
                for r in plan.routes for s in range(len(r.sorties))]
    check_capacity(missions, options)
    check_clearance(plan, missions, options)
    m = plan.mission
    higher = [k for k in range(m.m) if m.drones[k].flies_vehicle and plan.routes[k].sorties
              and options.takeoff_clearance > planned_lift(m, k) + 1e-9]
    if higher:
        k = higher[0]
        log.warning("the take-off clearance (%g m) is above the plan's take-off height (%g m): "
                    "the exported sorties climb higher than the plan's times include (plan with "
                    "takeoff_height set to the clearance)",
                    options.takeoff_clearance, planned_lift(m, k))
    longer = max(missions, key=lambda sm: sm.extra_flight, default=None)
    if longer is not None and longer.extra_flight > 0:
        log.info("the exported paths fly up to %.1f s longer than the plan (%s: the take-off "
                 "clearance and raised transits)", longer.extra_flight, longer.name)
    return missions
