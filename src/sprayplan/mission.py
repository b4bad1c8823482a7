"""The immutable problem data: base, targets, spray times and fleet.

Units are metres and seconds. Internally, node 0 is the base and target ``i``
is node ``i + 1``. Users see target ids (``ids``: the survey's own, else "1".."n"),
never the indices.

Leg times follow each drone's ``motion`` (fleet.py): the paper's constant-speed legs, or
the flight controller's (``sprayplan.motion``), where every leg is flown stop to stop,
a leg from the base starts with the take-off and a leg to the base ends with RTL or LAND.
Under the vehicle model t_ij - t_ji is no potential difference, so a closed route can
take different times in its two directions. The solvers' symmetric cost (t + t^T) / 2
sums to the MEAN of the two directions; the plan then flies each sortie in its quicker
direction (``Plan.oriented``), which is never slower than that mean: budgets checked on
the cost are kept by the flown times. Lower bounds use min(t, t^T) (``lower_time_matrix``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, TypeVar

import numpy as np

from . import motion as vehicle_motion
from .errors import InfeasibleError, InputError, Option
from .fleet import Drone
from .geo import GeoRef
from .heights import HeightModel, LegGeometry
from .motion import turns as vehicle_turns
from .skipped import SkippedTree

GEOMETRY_FIELDS = frozenset({"base", "targets", "heights"})  # what the leg times depend on
# cache entries that are leg times alone (per motion class), kept by Mission.replace
LEG_TIME_KEYS = frozenset({"points", "legs", "time", "base legs", "near times"})


def _is_leg_time_key(key: Any) -> bool:
    return (key if isinstance(key, str) else key[0]) in LEG_TIME_KEYS


DENSE_MAX = 3000  # targets; larger fields never build an n x n matrix unless asked to
T = TypeVar("T")


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=np.float64, copy=True)
    a.setflags(write=False)
    return a


def _frozen(a: np.ndarray) -> np.ndarray:
    """``_readonly`` for an array just computed and held by no one else: frozen in place
    when it owns its float64 data (an n x n copy costs a fresh 37 MB at n = 2150)."""
    if a.dtype == np.float64 and a.flags.owndata and a.flags.c_contiguous and a.flags.writeable:
        a.setflags(write=False)
        return a
    return _readonly(a)


def _per_target(value: Any, n: int, field: str, what: str, unit: str) -> np.ndarray:
    """One finite value >= 0 per target (a scalar is broadcast), or an InputError naming it."""
    a = np.asarray(value, dtype=np.float64)
    if a.ndim == 0:
        a = np.full(n, float(a))
    if a.shape != (n,):
        raise InputError(f"{field} must have one value per target ({n})", field=field)
    bad = np.flatnonzero(~np.isfinite(a) | (a < 0))
    if bad.size:
        raise InputError(
            f"target {int(bad[0]) + 1}: {what} must be a finite number >= 0{unit}, got "
            f"{float(a[bad[0]]):g}",
            field=field)
    return a


@dataclass(frozen=True, eq=False)
class Mission:
    """A spraying mission. Build it with :meth:`Mission.build` or the readers in ``sprayplan.io``.

    ``geo`` (optional) places the local frame on Earth: ENU metres around the base, which
    sits at the GeoRef's origin. ``heights`` (optional) is the flight-height model: the
    targets are then crown tops, sprayed from ``spray_height`` above, and legs climb to a
    safe transit altitude (heights.py). Without it, legs are straight 3D segments between
    the target points (the paper's model). ``skipped`` lists the survey's trees left out
    of the targets (not sprayed, still obstacles for the exports; skipped.py).
    """

    base: np.ndarray  # (3,)
    targets: np.ndarray  # (n, 3)
    spray_time: np.ndarray  # (n,) seconds of hover per target
    drones: tuple[Drone, ...]
    ids: tuple[str, ...] = ()  # external labels; default "1".."n"
    name: str = ""
    geo: GeoRef | None = None
    heights: HeightModel | None = None
    dose: np.ndarray = None  # type: ignore[assignment]  # (n,) litres per target; None: all 0
    skipped: tuple[SkippedTree, ...] = ()
    _cache: dict[Any, Any] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )

    def __post_init__(self) -> None:
        base = np.asarray(self.base, dtype=np.float64)
        if base.shape == (2,):
            base = np.append(base, 0.0)
        if base.shape != (3,):
            raise InputError("base must be X,Y or X,Y,Z", field="base")
        if not np.all(np.isfinite(base)):
            raise InputError("base coordinates must be finite numbers", field="base")
        targets = np.asarray(self.targets, dtype=np.float64)
        if targets.ndim != 2 or targets.shape[0] == 0:
            raise InputError("the target list is empty", field="targets")
        if targets.shape[1] == 2:
            targets = np.column_stack([targets, np.zeros(len(targets))])
        if targets.shape[1] != 3:
            raise InputError("targets must have x, y and z", field="targets")
        bad = np.flatnonzero(~np.all(np.isfinite(targets), axis=1))
        if bad.size:
            raise InputError(f"target {int(bad[0]) + 1} has a non-finite coordinate", field="targets")
        n = len(targets)
        spray = _per_target(self.spray_time, n, "spray_time", "spray time", "")
        dose = _per_target(0.0 if self.dose is None else self.dose, n, "dose", "dose", " litres")
        drones = tuple(self.drones)
        if not drones:
            raise InputError("the fleet has no drones (need at least 1)", field="drones")
        if not all(isinstance(d, Drone) for d in drones):
            raise InputError("drones must be Drone objects", field="drones")
        if len({d.motion for d in drones}) > 1:
            raise InputError("all drones of a mission must fly one motion model (paper or "
                             "vehicle)", field="motion")
        ids = tuple(str(i) for i in self.ids) if self.ids else tuple(str(i + 1) for i in range(n))
        if len(ids) != n:
            raise InputError(f"ids must have one entry per target ({n})", field="id")
        if self.geo is not None and not isinstance(self.geo, GeoRef):
            raise InputError("geo must be a GeoRef", field="geo")
        if self.heights is not None:
            if not isinstance(self.heights, HeightModel):
                raise InputError("heights must be a HeightModel", field="heights")
            g = self.heights.ground
            if g is not None and g.shape != (n,):
                raise InputError(f"ground must have one altitude per target ({n})", field="ground")
        object.__setattr__(self, "base", _readonly(base))
        object.__setattr__(self, "targets", _readonly(targets))
        object.__setattr__(self, "spray_time", _readonly(spray))
        object.__setattr__(self, "dose", _readonly(dose))
        object.__setattr__(self, "drones", drones)
        object.__setattr__(self, "ids", ids)
        skipped = tuple(self.skipped)
        if not all(isinstance(t, SkippedTree) for t in skipped):
            raise InputError("skipped must be SkippedTree objects", field="skipped")
        object.__setattr__(self, "skipped", skipped)

    # construction ---------------------------------------------------------
    @classmethod
    def build(
        cls,
        base: Sequence[float] | np.ndarray,
        targets: Sequence[Sequence[float]] | np.ndarray,
        *,
        drones: int | Sequence[Drone] = 1,
        speed: float = 1.0,
        spray_time: float | Sequence[float] | np.ndarray = 0.0,
        endurance: float | None = None,
        ids: Sequence[str] = (),
        name: str = "",
        geo: GeoRef | None = None,
        heights: HeightModel | None = None,
        dose: float | Sequence[float] | np.ndarray | None = None,
        **drone: Any,
    ) -> Mission:
        """A mission with ``drones`` identical quadcopters (or an explicit list of them).

        Extra keyword arguments (``tank``, ``reserve``, ``swap_time``, ``climb_speed``...)
        are Drone fields for the identical quadcopters.
        """
        if isinstance(drones, (int, np.integer)):
            if int(drones) < 1:
                raise InputError(f"the number of drones must be >= 1, got {drones}", field="drones")
            one = Drone(speed=speed, endurance=endurance, **drone)
            fleet: tuple[Drone, ...] = tuple(one for _ in range(int(drones)))
        else:
            fleet = tuple(drones)
        return cls(
            base=np.asarray(base, dtype=np.float64),
            targets=np.asarray(targets, dtype=np.float64),
            spray_time=np.asarray(spray_time, dtype=np.float64),
            drones=fleet,
            ids=tuple(ids),
            name=name,
            geo=geo,
            heights=heights,
            dose=None if dose is None else np.asarray(dose, dtype=np.float64),  # type: ignore[arg-type]
        )

    def replace(self, **changes: Any) -> Mission:
        """A copy with some fields changed (the copy is validated again). While the places
        stay (base, targets, heights), it keeps the leg times already computed: they
        depend only on those and on each drone's motion class."""
        out = dataclasses.replace(self, **changes)
        if not changes.keys() & GEOMETRY_FIELDS:
            out._cache.update({k: v for k, v in self._cache.items() if _is_leg_time_key(k)})
        return out

    # sizes ------------------------------------------------------------------
    @property
    def n(self) -> int:
        """Number of targets."""
        return int(self.targets.shape[0])

    @property
    def m(self) -> int:
        """Number of drones."""
        return len(self.drones)

    @property
    def points(self) -> np.ndarray:
        """Node coordinates, shape (n + 1, 3): the base first, then the targets."""
        return self._cached("points", lambda: _readonly(np.vstack([self.base[None, :],
                                                                   self.targets])))

    def _cached(self, key: Any, make: Callable[[], T]) -> T:
        """The value this mission keeps under ``key``, made on first use (missions are
        immutable, so it never goes stale)."""
        if key not in self._cache:
            self._cache[key] = make()
        value: T = self._cache[key]
        return value

    @property
    def uniform_fleet(self) -> bool:
        """True when every drone flies alike (one time matrix serves all)."""
        first = self.drones[0].motion_key
        return all(d.motion_key == first for d in self.drones)

    @property
    def motion(self) -> str:
        """The fleet's motion model: "paper" or "vehicle" (one for all drones)."""
        return self.drones[0].motion

    @property
    def has_limits(self) -> bool:
        """True when some drone has an endurance or a tank (sorties can be limited)."""
        return any(d.endurance is not None or d.tank is not None for d in self.drones)

    @property
    def has_fleet_model(self) -> bool:
        """True when the mission uses more than the paper's model (speed, endurance): doses,
        tanks, reserves, swap times, vertical speeds, flow rates or presets."""
        return bool(np.any(self.dose > 0)) or not all(d.plain for d in self.drones)

    @property
    def total_dose(self) -> float:
        """Litres the whole mission sprays."""
        return float(np.sum(self.dose))

    def motion_classes(self) -> tuple[list[int], list[int]]:
        """(representative drone of each class, class of each drone): drones with equal
        ``Drone.motion_key`` share one time and cost matrix."""
        reps: list[int] = []
        cls: list[int] = []
        seen: dict[Any, int] = {}
        for k, d in enumerate(self.drones):
            if d.motion_key not in seen:
                seen[d.motion_key] = len(reps)
                reps.append(k)
            cls.append(seen[d.motion_key])
        return reps, cls

    # times ------------------------------------------------------------------
    @property
    def legs(self) -> LegGeometry | None:
        """The leg geometry of the flight-height model (None for straight legs)."""
        if self.heights is None:
            return None
        heights = self.heights
        return self._cached("legs", lambda: LegGeometry(heights, self.base, self.targets))

    @property
    def flight_points(self) -> np.ndarray:
        """Where the drone is at each node, shape (n + 1, 3): the base, then the spray points
        (crown top + spray height with a height model, the targets themselves without)."""
        legs = self.legs
        return self.points if legs is None else legs.nodes

    def leg_time(
        self, drone: int, i: np.ndarray | int | None = None, j: np.ndarray | int | None = None
    ) -> np.ndarray:
        """THE leg-time model: seconds drone ``drone`` takes to fly from node i to node j.

        ``i``, ``j`` are node ids (0 = base, target t = t + 1), broadcast together; both
        None gives the full (n + 1, n + 1) matrix. Without a height model a leg is the
        straight 3D segment, ``Drone.travel_time``. With one, it climbs to the transit
        altitude, flies level and descends (heights.py), ``Drone.path_time``. Under the
        vehicle model (``Drone.motion``) the same geometry is flown stop to stop by
        ``sprayplan.motion.leg_time``; a leg from the base includes the take-off
        (``takeoff_altitude``) and a leg to the base the end phase (RTL or LAND). Solvers
        (via time_matrix), plan metrics, the simulator and exports use this one function;
        the validator recomputes it with its own code.
        """
        d = self.drones[drone]
        if d.flies_vehicle:
            with np.errstate(divide="ignore", invalid="ignore"):  # the profile's empty branches
                return self._vehicle_leg_time(d, i, j)
        legs = self.legs
        if legs is None:
            p = self.points
            if i is None and j is None:
                return d.travel_matrix(p)
            a, b = np.broadcast_arrays(np.asarray(i, dtype=np.int64), np.asarray(j, dtype=np.int64))
            return d.travel_time(p[a], p[b])
        horizontal, climb, descent, _ = legs.legs(
            None if i is None else np.asarray(i), None if j is None else np.asarray(j))
        return d.path_time(horizontal, climb, descent)

    def _leg_shape(
        self, i: np.ndarray | int | None, j: np.ndarray | int | None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(from, to, horizontal, climb, descent, altitude) of legs i -> j; the altitude is
        the transit altitude with a height model and the higher end's otherwise."""
        if i is None and j is None:
            idx = np.arange(self.n + 1)
            a, b = np.broadcast_arrays(idx[:, None], idx[None, :])
        else:
            a, b = np.broadcast_arrays(np.asarray(i, dtype=np.int64),
                                       np.asarray(j, dtype=np.int64))
        legs = self.legs
        if legs is not None:
            horizontal, climb, descent, top = legs.legs(
                None if i is None else np.asarray(i), None if j is None else np.asarray(j))
            return a, b, horizontal, climb, descent, top
        p = self.points
        # the whole matrix by broadcasting (gathering n² points is much slower)
        pa, pb = (p[:, None, :], p[None, :, :]) if i is None and j is None else (p[a], p[b])
        diff = pb - pa
        horizontal = np.sqrt(diff[..., 0] ** 2 + diff[..., 1] ** 2)
        dz = diff[..., 2]
        return (a, b, horizontal, np.maximum(dz, 0.0), np.maximum(-dz, 0.0),
                np.maximum(pa[..., 2], pb[..., 2]))

    def takeoff_altitude(self, drone: int, first: np.ndarray | int) -> np.ndarray:
        """Altitude (ENU z) a vehicle-model sortie whose first target is node ``first``
        takes off to: its first leg's transit altitude (with a height model; else that
        target's altitude), never less than ``Drone.takeoff_height`` above the base."""
        _, _, _, _, _, top = self._leg_shape(np.zeros_like(np.asarray(first)), first)
        return np.maximum(top, self.base[2] + self.drones[drone].takeoff_height)

    def _vehicle_leg_time(
        self, d: Drone, i: np.ndarray | int | None, j: np.ndarray | int | None
    ) -> np.ndarray:
        a, b, horizontal, climb, descent, top = self._leg_shape(i, j)
        p = d.vehicle
        assert p is not None
        z = self.flight_points[:, 2]
        zb = float(self.base[2])
        straight = self.heights is None
        out = np.asarray(vehicle_motion.leg_time(p, d.speed, horizontal, climb, descent,
                                                 straight=straight), dtype=np.float64)
        out = np.array(np.broadcast_to(out, a.shape), dtype=np.float64)
        start = (a == 0) & (b != 0)
        if np.any(start):  # take off to the altitude, then fly the leg from there
            bs = b[start]
            alt = np.maximum(top[start], zb + d.takeoff_height)
            out[start] = np.asarray(vehicle_motion.takeoff_time(p, alt - zb)) + np.asarray(
                vehicle_motion.leg_time(p, d.speed, horizontal[start], np.zeros(bs.shape),
                                        alt - z[bs], straight=straight))
        home = (b == 0) & (a != 0)
        if np.any(home):
            if straight:  # the end phase starts at the last spray point
                out[home] = vehicle_motion.end_time(p, d.end, horizontal[home], z[a[home]] - zb,
                                                    d.speed)
            else:  # climb, fly level to above the base, then the end phase
                alt = np.maximum(top[home], zb + d.takeoff_height)  # as high as the take-off
                out[home] = np.asarray(vehicle_motion.leg_time(
                    p, d.speed, horizontal[home], alt - z[a[home]], np.zeros(alt.shape),
                    straight=False)) + np.asarray(vehicle_motion.end_time(
                        p, d.end, np.zeros(alt.shape), alt - zb, d.speed))
        out[a == b] = 0.0
        return out

    def leg_times(self, drone: int, i: np.ndarray, j: np.ndarray) -> np.ndarray:
        """``time_matrix(drone)[i, j]`` for node pairs: read from the matrix on fields of at
        most ``DENSE_MAX`` targets (or when it is built), computed for the pairs alone on
        larger ones, so no n x n matrix is built for them."""
        i = np.asarray(i, dtype=np.int64)
        j = np.asarray(j, dtype=np.int64)
        key = self.drones[drone].motion_key
        if self.n <= DENSE_MAX or ("time", key) in self._cache:
            return self.time_matrix(drone)[i, j]
        if ("base legs", key) not in self._cache:  # every leg from and to the base, once
            idx = np.arange(self.n + 1)
            zero = np.zeros_like(idx)
            self._cache[("base legs", key)] = _readonly(np.stack(
                [self.leg_time(drone, zero, idx), self.leg_time(drone, idx, zero)]))
        out0, in0 = self._cache[("base legs", key)]
        i, j = np.broadcast_arrays(i, j)
        out = np.empty(i.shape)
        home = j == 0
        start = (i == 0) & ~home
        inner = ~(home | start)
        out[home] = in0[i[home]]
        out[start] = out0[j[start]]
        if np.any(inner):
            out[inner] = self.leg_time(drone, i[inner], j[inner])
        return out

    def turn_extra(self, drone: int, nodes: Sequence[int] | np.ndarray,
                   heading: float | None = None) -> tuple[np.ndarray, float | None]:
        """Seconds each leg of the path ``nodes`` takes beyond its ``leg_time``, and the
        heading after it (degrees from north; None when not known).

        ``leg_time`` charges every stop the mean turn, 90° (a matrix knows no route); along
        a known path the vehicle model charges the real heading change at each stop
        (``sprayplan.motion.turns``, the estimate's convention: a take-off forgets the
        heading, vertical legs keep it, a straight-leg return ends in RTL or LAND, which has
        no turn). ``heading`` is the heading the drone arrives at ``nodes[0]`` with. All
        zeros under the paper's model.
        """
        nodes = np.asarray(nodes, dtype=np.int64)
        k = max(len(nodes) - 1, 0)
        extra = np.zeros(k)
        d = self.drones[drone]
        if k == 0 or not d.flies_vehicle:
            return extra, heading
        p = d.vehicle
        assert p is not None
        a, b = nodes[:-1], nodes[1:]
        dxy = np.diff(self.flight_points[nodes, :2], axis=0)
        cuts = sorted({0, k, *np.flatnonzero(a == 0).tolist()})  # a take-off starts anew
        h = heading
        for lo, hi in zip(cuts[:-1], cuts[1:]):
            turns, h = vehicle_turns.path_turns(dxy[lo:hi, 0], dxy[lo:hi, 1],
                                                None if a[lo] == 0 else h)
            extra[lo:hi] = vehicle_turns.turn_extra(p, turns)
        if self.heights is None:  # RTL / LAND from the last spray point: no stop, no turn
            extra[(b == 0) & (a != 0)] = 0.0
        extra[a == b] = 0.0
        return extra, h

    def route_leg_times(self, drone: int, nodes: Sequence[int] | np.ndarray,
                        heading: float | None = None) -> np.ndarray:
        """THE time of each leg of a known path (node ids, 0 = base): ``leg_times`` plus
        the real turn at each stop (``turn_extra``). Plan metrics, schedules, the
        simulator and the exports' time checks use it; it is what the vehicle flies."""
        nodes = np.asarray(nodes, dtype=np.int64)
        t = np.asarray(self.leg_times(drone, nodes[:-1], nodes[1:]), dtype=np.float64)
        return t + self.turn_extra(drone, nodes, heading)[0]

    def turn_saving(self, drone: int = 0) -> tuple[float, float]:
        """(between targets, target to base): the most a leg can take below ``leg_time``
        along a route (a stop left straight ahead, 0°; the first leg of a sortie has no
        known turn, and a straight-leg return none at all). Lower bounds subtract it."""
        d = self.drones[drone]
        if not d.flies_vehicle:
            return 0.0, 0.0
        assert d.vehicle is not None
        s = vehicle_turns.max_saving(d.vehicle)
        return s, (0.0 if self.heights is None else s)

    def turn_savings(self, drone: int, i: np.ndarray | None = None,
                     j: np.ndarray | None = None) -> np.ndarray:
        """``turn_saving`` per leg i -> j (node ids, broadcast; both None: the full matrix);
        0 where the leg has no turn term."""
        inner, home = self.turn_saving(drone)
        if i is None and j is None:
            idx = np.arange(self.n + 1)
            a, b = np.broadcast_arrays(idx[:, None], idx[None, :])
        else:
            a, b = np.broadcast_arrays(np.asarray(i, dtype=np.int64), np.asarray(j, dtype=np.int64))
        p = self.flight_points
        moving = np.hypot(p[b, 0] - p[a, 0], p[b, 1] - p[a, 1]) > vehicle_turns.HORIZONTAL_EPS
        s = np.where(moving, np.where(b == 0, home, inner), 0.0)
        return np.asarray(np.where(a == 0, 0.0, s))

    def time_matrix(self, drone: int = 0) -> np.ndarray:
        """Flight time in seconds between nodes (0 = base), shape (n + 1, n + 1), no spray time."""
        return self._cached(("time", self.drones[drone].motion_key),
                            lambda: _frozen(self.leg_time(drone)))

    @property
    def hold_time(self) -> np.ndarray:
        """Seconds the drone really hovers at each target, shape (n,): the spray time, or
        under the vehicle model the whole seconds the firmware keeps of it
        (``sprayplan.motion.flown_hold``)."""
        def make() -> np.ndarray:
            tau = self.spray_time
            if self.motion == "vehicle":
                tau = np.asarray(vehicle_motion.flown_hold(tau), dtype=np.float64)
            return _readonly(tau)

        return self._cached("hold", make)

    def rounded_holds(self) -> list[int]:
        """Targets whose spray time the vehicle model flies as a different (whole) hold."""
        if self.motion != "vehicle":
            return []
        return [int(t) for t in np.flatnonzero(vehicle_motion.hold_is_rounded(self.spray_time))]

    @property
    def node_spray_time(self) -> np.ndarray:
        """Hold time per node, shape (n + 1,), with 0 at the base."""
        return self._cached("node_spray",
                            lambda: _readonly(np.concatenate([[0.0], self.hold_time])))

    def cost_matrix(self, drone: int = 0) -> np.ndarray:
        """Symmetric arc cost with spray folded in: t_ij + (tau_i + tau_j) / 2, tau_base = 0.

        A closed route's summed arc cost equals its flight time plus the spray time of
        every target it visits, exactly. With climb/descent speeds legs are not symmetric
        (t_ij - t_ji is a potential difference, see fleet.py); the cost then uses the
        symmetric part (t + t^T) / 2, which gives every closed route the same sum. Under
        the vehicle model that sum is the mean of the route's two directions, and its
        quicker direction (the one flown, ``Plan.oriented``) never takes longer.
        """
        d = self.drones[drone]

        def make() -> np.ndarray:
            tau = self.node_spray_time
            t = self.time_matrix(drone)
            if d.vertical_model or d.flies_vehicle:
                t = 0.5 * (t + t.T)
            c = np.add.outer(tau, tau)  # t + (tau_i + tau_j) / 2, in place (no n x n temporaries)
            c *= 0.5
            c += t
            np.fill_diagonal(c, 0.0)
            c.setflags(write=False)
            return c

        return self._cached(("cost", d.motion_key), make)

    def lower_time_matrix(self, drone: int = 0) -> np.ndarray:
        """A symmetric flight-time matrix whose sum round any closed route never exceeds
        the route's flight time in either direction: the time matrix itself for straight
        paper legs, the symmetric part (t + t^T) / 2 with vertical speeds (exact), and
        min(t, t^T) under the vehicle model. Lower bounds use it."""
        d = self.drones[drone]
        t = np.asarray(self.time_matrix(drone))
        if d.flies_vehicle:  # less the most a known turn can save on each leg
            t = t - self.turn_savings(drone)
            return np.minimum(t, t.T)
        return 0.5 * (t + t.T) if d.vertical_model else t

    def lower_cost_matrix(self, drone: int = 0) -> np.ndarray:
        """``lower_time_matrix`` with the spray folded in as in ``cost_matrix`` (the cost
        matrix itself under the paper's model)."""
        if not self.drones[drone].flies_vehicle:
            return self.cost_matrix(drone)
        tau = self.node_spray_time
        c = self.lower_time_matrix(drone) + 0.5 * (tau[:, None] + tau[None, :])
        np.fill_diagonal(c, 0.0)
        return c

    def round_trip_time(self, drone: int = 0) -> np.ndarray:
        """Working time of a sortie to each single target and back, shape (n,)."""
        idx = np.arange(1, self.n + 1)
        zero = np.zeros_like(idx)
        out = self.leg_times(drone, zero, idx) + self.leg_times(drone, idx, zero) + self.hold_time
        d = self.drones[drone]
        if d.flies_vehicle and self.heights is not None:  # the return turns back: 180°
            assert d.vehicle is not None
            p = self.flight_points
            back = np.hypot(p[1:, 0] - p[0, 0], p[1:, 1] - p[0, 1]) > vehicle_turns.HORIZONTAL_EPS
            out = out + np.where(back, vehicle_turns.turn_extra(d.vehicle, 180.0), 0.0)
        return out

    def round_trip_floor(self, drone: int = 0) -> np.ndarray:
        """A lower bound on the working time of any sortie of ``drone`` that visits each
        target, shape (n,). With straight legs (a metric) it is the single-target round trip;
        with a height model legs may break the triangle inequality, so it is the shortest
        closed walk base -> target -> base over the cost matrix (spray of passed targets included).
        Kept per motion class.
        """
        return self._cached(("round trip floor", self.drones[drone].motion_key),
                            lambda: _readonly(self._round_trip_floor(drone)))

    def _round_trip_floor(self, drone: int) -> np.ndarray:
        vehicle = self.drones[drone].flies_vehicle
        if self.heights is None and not vehicle:
            return self.round_trip_time(drone)
        from scipy.sparse.csgraph import csgraph_from_dense, dijkstra

        c = self.cost_matrix(drone)
        if vehicle:  # directed times (less the turns' savings): a walk out and a walk back
            tau = self.node_spray_time
            c = self.time_matrix(drone) - self.turn_savings(drone) \
                + 0.5 * (tau[:, None] + tau[None, :])
        dist = dijkstra(csgraph_from_dense(c, null_value=np.inf), directed=True, indices=0)
        back = dijkstra(csgraph_from_dense(c.T, null_value=np.inf), directed=True, indices=0)
        return np.asarray(dist[1:] + back[1:])

    # checks -----------------------------------------------------------------
    def label(self, target: int) -> str:
        """How a target is named in messages: by its id."""
        return f"target {self.ids[target]}"

    def check_feasible(self) -> None:
        """Raise InfeasibleError if some target cannot be served by any drone at all: its
        round trip alone exceeds every drone's endurance (less reserve), its dose exceeds
        every tank, or (mixed fleets) no one drone can both reach it and carry its dose.
        The error names the target."""
        n = self.n
        reach = np.zeros(n, dtype=bool)
        carry = np.zeros(n, dtype=bool)
        serve = np.zeros(n, dtype=bool)
        excess = np.full(n, np.inf)  # least round-trip excess over a drone's limit
        for k, d in enumerate(self.drones):
            lim = d.sortie_limit
            if lim is None:
                r = np.ones(n, dtype=bool)
                excess = np.minimum(excess, -np.inf)
            else:
                over = self.round_trip_time(k) - lim
                excess = np.minimum(excess, over)
                r = over <= 1e-9 * max(1.0, lim)
            c = np.ones(n, dtype=bool) if d.tank is None else self.dose <= d.tank * (1 + 1e-12)
            reach |= r
            carry |= c
            serve |= r & c
        if not carry.all():
            bad = np.flatnonzero(~carry)
            i = int(bad[np.argmax(self.dose[bad])])
            tank = max(d.tank or 0.0 for d in self.drones)
            more = f" ({bad.size - 1} more targets also too large)" if bad.size > 1 else ""
            raise InfeasibleError(
                f"infeasible mission: {self.label(i)} needs a {self.dose[i]:g} L dose, more than "
                f"any drone's tank holds (largest {tank:g} L){more}", field=Option("tank"))
        if not reach.all():
            bad = np.flatnonzero(~reach)
            i = int(bad[np.argmax(excess[bad])])
            rt = float(np.min([self.round_trip_time(k)[i] for k in range(self.m)]))
            lim = max(d.sortie_limit or math.inf for d in self.drones)
            what = "endurance" if all(d.reserve == 0 for d in self.drones) else \
                "endurance less reserve"
            more = f" ({bad.size - 1} more targets also out of range)" if bad.size > 1 else ""
            raise InfeasibleError(
                f"infeasible mission: {self.label(i)} at ({', '.join(f'{v:.2f}' for v in self.targets[i])}) "
                f"needs a {rt:.1f} s round trip from the base, more than the {lim:.1f} s "
                f"{what}{more}", field=Option("endurance")
            )
        if not serve.all():
            bad = np.flatnonzero(~serve)
            i = int(bad[0])
            more = f" ({bad.size - 1} more targets alike)" if bad.size > 1 else ""
            raise InfeasibleError(
                f"infeasible mission: no drone can serve {self.label(i)}: the drones that can "
                f"reach it cannot carry its {self.dose[i]:g} L dose, and those that can carry "
                f"it cannot reach it{more}", field=Option("tank"))

    def duplicate_targets(self) -> list[list[int]]:
        """Groups of target indices that share one position."""
        _, inverse, counts = np.unique(self.targets, axis=0, return_inverse=True, return_counts=True)
        inverse = inverse.ravel()
        return [
            [int(i) for i in np.flatnonzero(inverse == g)] for g in np.flatnonzero(counts > 1)
        ]
