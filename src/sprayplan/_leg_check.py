"""The validator's own leg times, from coordinates and the drone's figures.

Nothing here comes from ``Mission.leg_time``, the solvers' matrices, the transit kernels or
the ``sprayplan.motion`` leg functions: the geometry (spray points, the highest crown under
each leg, transit altitudes) and both motion models are recomputed from the mission's raw
data, so a bug in the planner's leg times shows up as a disagreement.

- ``paper``: straight legs (or climb / level / descend legs with a height model) at the
  cruise speed, the vertical parts at the climb and descent speeds when they are set.
- ``vehicle``: ArduCopter's waypoint S-curve flown stop to stop. A straight move of length
  L under speed V, acceleration A, jerk J and snap S accelerates with two raised-cosine jerk
  pulses, cruises, and decelerates as the time reverse of its acceleration; the limits of a
  3D segment are the largest along it that keep each axis within its own. The corners of a
  climb / level / descend leg (and of RTL's climb and return) are blended: the next segment
  starts r seconds before the current one ends, for the largest r on a grid of
  ``CORNER_STEPS`` steps of [0, min(acceleration times)] at which the midpoint of the
  overlap lies within WPNAV_RADIUS of the corner, below both speed limits and within the
  corner and vertical acceleration limits (they hold for every r below a threshold: the
  whole range, or a bisection of ``BISECTIONS`` steps). A limit the overlap meets exactly
  (the vertical acceleration of a long climb equals WPNAV_ACCEL_Z) is decided by rounding
  noise, so each corner is searched twice, with the limits 1e-9 tighter and 1e-9 looser:
  leg times are intervals (lo, hi). The planner takes a transit leg's corners from a table
  the model documents as within ``TABLE_SLACK`` s of the exact value, so such a leg's
  interval is widened by that much per corner. Every leg that moves horizontally adds the
  per-stop delay and the turn delay of its own heading change (``turn``: the angle between
  this leg's ground track and the last one that moved horizontally, from the dot product of
  the two; the first leg after a take-off, whose heading before is unknown, and any leg when
  the route is not given, count 90°; a straight-leg return ends in RTL or LAND, no turn).
  Take-off, RTL (with its cone-limited altitude and loiter), LAND, the landing and the
  whole-second holds follow the model's documented formulas (``sprayplan.motion`` package docstring).
"""

from __future__ import annotations

import math
import weakref
from functools import cached_property
from typing import Any

import numpy as np

BISECTIONS = 22
TIE = 1e-9  # relative margin on the corner limits (see the module docstring)
TABLE_SLACK = 0.1  # s per transit corner: the model's stated accuracy of its corner table
MEAN_TURN = 90.0  # degrees
MIN_LENGTH = 1e-9  # m: shorter moves take no time
HORIZONTAL = 1e-6  # m: a shorter ground track is a vertical leg (no turn)
RTL_CONE_SLOPE = 3.0
RTL_MIN_CLIMB = 2.5


_CACHE: weakref.WeakKeyDictionary[Any, LegTimes] = weakref.WeakKeyDictionary()


# --- geometry -----------------------------------------------------------------------------
class Geometry:
    """Flight nodes (base, then spray points) and the crowns under legs, for one mission."""

    def __init__(self, mission: Any) -> None:
        base = np.asarray(mission.base, dtype=float)
        crowns = np.asarray(mission.targets, dtype=float)
        h = mission.heights
        self.heights = h
        lift = 0.0 if h is None else float(h.spray_height)
        self.nodes = np.vstack([base[None, :], crowns + np.array([0.0, 0.0, lift])])
        self.crowns = crowns

    def shape(self, a: int, b: int) -> tuple[float, float, float, float]:
        """(horizontal, climb, descent, transit altitude) of leg a -> b (node ids)."""
        pa, pb = self.nodes[a], self.nodes[b]
        horizontal = math.hypot(pb[0] - pa[0], pb[1] - pa[1])
        za, zb = float(pa[2]), float(pb[2])
        if self.heights is None or horizontal == 0.0:
            return horizontal, max(zb - za, 0.0), max(za - zb, 0.0), max(za, zb)
        top = max(za, zb, self._highest_crown(a, b) + self.heights.clearance)
        return horizontal, top - za, top - zb, top

    def _highest_crown(self, a: int, b: int) -> float:
        lo, hi = min(a, b), max(a, b)
        p, q = self.nodes[lo, :2], self.nodes[hi, :2]
        d = q - p
        l2 = float(d @ d)
        rel = self.crowns[:, :2] - p
        t = np.clip(rel @ d / l2, 0.0, 1.0) if l2 > 0 else np.zeros(len(rel))
        off = rel - t[:, None] * d
        near = np.einsum("ij,ij->i", off, off) <= self.heights.corridor ** 2
        ends = [self.crowns[k - 1, 2] for k in (a, b) if k > 0]
        tops = self.crowns[near, 2]
        return float(max([*ends, *(tops.tolist())], default=-math.inf))


# --- the paper's model --------------------------------------------------------------------
def paper_leg(drone: Any, horizontal: float, climb: float, descent: float,
              straight: bool) -> float:
    v = float(drone.speed)
    vc, vd = drone.climb_speed, drone.descent_speed
    if vc is None and vd is None:
        if straight:
            return math.sqrt(horizontal ** 2 + (climb - descent) ** 2) / v
        return (horizontal + climb + descent) / v
    return horizontal / v + climb / float(vc or v) + descent / float(vd or v)


# --- the S-curve --------------------------------------------------------------------------
class Move:
    """A rest-to-rest straight move as a list of jerk pieces (kind, duration, jerk)."""

    def __init__(self, length: float, vmax: float, amax: float, jerk: float,
                 snap: float) -> None:
        self.length = length
        self._shape: tuple[float, float, float, float, float] | None = None
        self.t_acc = 0.0
        self.v = 0.0
        self.total = 0.0
        if length <= MIN_LENGTH:
            return
        half = length / 2.0
        tj = jerk * math.pi / (2.0 * snap)
        if min(amax, vmax / (2.0 * tj), half / (4.0 * tj * tj)) >= jerk * tj:
            jm = jerk
            # the largest peak acceleration whose pulse pair fits the speed and half the track
            a_speed = jm * (math.sqrt(tj * tj + 4.0 * vmax / jm) - tj) / 2.0
            a_track = jm * (_root_above(tj, half / jm) - tj)
            am = min(amax, a_speed, a_track)
        else:  # too short (or slow) for the full jerk: a shorter ramp, no constant jerk
            tj = min(tj, (half * math.pi / (8.0 * snap)) ** 0.25,
                     (vmax * math.pi / (4.0 * snap)) ** (1.0 / 3.0),
                     math.sqrt(amax * math.pi / (2.0 * snap)))
            jm = 2.0 * snap * tj / math.pi
            am = jm * tj
        t2 = max(am / jm - tj, 0.0)
        pulse = tj + am / jm
        t4 = max(min(vmax / am - pulse, (math.sqrt(pulse ** 2 + 8.0 * half / am) - 3.0 * pulse)
                     / 2.0), 0.0)
        self.t_acc = 2.0 * pulse + t4
        self.v = am * (pulse + t4)
        cruise = max(length - self.v * self.t_acc, 0.0) / self.v
        self.total = 2.0 * self.t_acc + cruise
        self._shape = (tj, t2, t4, jm, cruise)

    @cached_property
    def pieces(self) -> list[tuple[str, float, float]]:
        """The move's jerk pieces (kind, duration, jerk), built when a state is asked for
        (most legs need only ``total``)."""
        if self._shape is None:
            return []
        tj, t2, t4, jm, cruise = self._shape
        acc = [("rise", tj, jm), ("hold", t2, jm), ("fall", tj, jm), ("hold", t4, 0.0),
               ("rise", tj, -jm), ("hold", t2, -jm), ("fall", tj, -jm)]
        dec = [("rise", tj, -jm), ("hold", t2, -jm), ("fall", tj, -jm), ("hold", t4, 0.0),
               ("rise", tj, jm), ("hold", t2, jm), ("fall", tj, jm)]
        return [*acc, ("hold", cruise, 0.0), *dec]

    def state1(self, t: float) -> tuple[float, float, float]:
        """``state`` at one time, in plain floats."""
        p = v = a = 0.0
        start = 0.0
        for kind, dur, j in self.pieces:
            if dur <= 0:
                continue
            s = min(max(t - start, 0.0), dur)
            start += dur
            if s == 0.0:
                break
            if kind == "hold":
                dp, dv, da = j * s ** 3 / 6.0, j * s ** 2 / 2.0, j * s
            else:
                b = math.pi / dur
                c = 0.5 * j
                sn, cs = math.sin(b * s), math.cos(b * s)
                if kind == "rise":
                    da = c * (s - sn / b)
                    dv = c * (s ** 2 / 2.0 + (cs - 1.0) / b ** 2)
                    dp = c * (s ** 3 / 6.0 + (sn / b - s) / b ** 2)
                else:
                    da = c * (s + sn / b)
                    dv = c * (s ** 2 / 2.0 + (1.0 - cs) / b ** 2)
                    dp = c * (s ** 3 / 6.0 + (s - sn / b) / b ** 2)
            p = p + v * s + a * s ** 2 / 2.0 + dp
            v = v + a * s + dv
            a = a + da
        return p, v, a

    def state(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(position along the move, speed, acceleration) at times ``t``."""
        t = np.asarray(t, dtype=float)
        p = np.zeros_like(t)
        v = np.zeros_like(t)
        a = np.zeros_like(t)
        start = 0.0
        for kind, dur, j in self.pieces:
            if dur <= 0:
                continue
            s = np.clip(t - start, 0.0, dur)
            start += dur
            if kind == "hold":
                dp, dv, da = j * s ** 3 / 6.0, j * s ** 2 / 2.0, j * s
            else:
                b = math.pi / dur
                c = 0.5 * j
                if kind == "rise":  # jerk c (1 - cos(b s))
                    da = c * (s - np.sin(b * s) / b)
                    dv = c * (s ** 2 / 2.0 + (np.cos(b * s) - 1.0) / b ** 2)
                    dp = c * (s ** 3 / 6.0 + (np.sin(b * s) / b - s) / b ** 2)
                else:  # jerk c (1 + cos(b s))
                    da = c * (s + np.sin(b * s) / b)
                    dv = c * (s ** 2 / 2.0 + (1.0 - np.cos(b * s)) / b ** 2)
                    dp = c * (s ** 3 / 6.0 + (s - np.sin(b * s) / b) / b ** 2)
            p = p + v * s + a * s ** 2 / 2.0 + dp
            v = v + a * s + dv
            a = a + da
        return p, v, a


def _root_above(tj: float, c: float) -> float:
    """The x >= tj with x^2 (x - tj) = c (c >= 0), by Newton from above."""
    x = max(tj, 1.0) + c ** (1.0 / 3.0) + tj
    for _ in range(100):
        f = x * x * (x - tj) - c
        step = f / (3.0 * x * x - 2.0 * tj * x)
        x -= step
        if abs(step) <= 1e-15 * x:
            break
    return x


def _axis_limit(horizontal: float, dz: float, lim_xy: float, lim_up: float,
                lim_down: float) -> float:
    n = math.hypot(horizontal, dz)
    if n == 0:
        return 0.0
    out = math.inf
    if horizontal > 0:
        out = lim_xy * n / horizontal
    if dz != 0:
        out = min(out, (lim_up if dz > 0 else lim_down) * n / abs(dz))
    return out


class Vehicle:
    """The vehicle model for one drone: figures read once from its ``VehicleParams``."""

    def __init__(self, drone: Any) -> None:
        p = drone.vehicle
        self.p = p
        self.speed = float(drone.speed) if drone.speed and drone.speed > 0 else p.WPNAV_SPEED
        self.snap = 0.5 * p.WPNAV_JERK * math.pi / (2.0 * max(p.ATC_INPUT_TC, 0.1))
        self.corner_accel = p.WPNAV_ACCEL_C if p.WPNAV_ACCEL_C > 0 else 2.0 * p.WPNAV_ACCEL
        self.end = drone.end
        self.takeoff_height = float(drone.takeoff_height)

    def segment(self, horizontal: float, dz: float, speed: float) -> tuple[Move, float]:
        p = self.p
        length = math.hypot(horizontal, dz)
        if length <= MIN_LENGTH:
            return Move(0.0, 1.0, 1.0, p.WPNAV_JERK, self.snap), 0.0
        vmax = _axis_limit(horizontal, dz, speed, p.WPNAV_SPEED_UP, p.WPNAV_SPEED_DN)
        amax = _axis_limit(horizontal, dz, p.WPNAV_ACCEL, p.WPNAV_ACCEL_Z, p.WPNAV_ACCEL_Z)
        return Move(length, vmax, amax, p.WPNAV_JERK, self.snap), vmax

    def path(self, parts: list[tuple[float, float]], speed: float) -> tuple[float, float]:
        """Rest-to-rest time along straight parts (horizontal, dz), corners blended:
        (lo, hi) over the two ways a tie at a limit can go."""
        lo = hi = 0.0
        prev: tuple[Move, np.ndarray, float] | None = None
        for horizontal, dz in parts:
            n = math.hypot(horizontal, dz)
            if n <= MIN_LENGTH:
                continue
            move, vmax = self.segment(horizontal, dz, speed)
            u = np.array([horizontal / n, 0.0, dz / n])
            lo += move.total
            hi += move.total
            if prev is not None:
                lo -= self._corner(prev, (move, u, vmax), 1.0 + TIE)
                hi -= self._corner(prev, (move, u, vmax), 1.0 - TIE)
            prev = (move, u, vmax)
        return lo, hi

    def _corner(self, one: tuple[Move, np.ndarray, float], two: tuple[Move, np.ndarray, float],
                scale: float) -> float:
        """Seconds saved at the corner, with every limit scaled by ``scale``."""
        m1, u1, v1 = one
        m2, u2, v2 = two

        (x1, _, z1), (x2, _, z2) = (float(c) for c in u1), (float(c) for c in u2)
        radius, vmin = self.p.WPNAV_RADIUS * scale, min(v1, v2) * scale
        corner, vertical = self.corner_accel * scale, self.p.WPNAV_ACCEL_Z * scale

        def ok(r: float) -> bool:
            p1, s1, a1 = m1.state1(m1.total - r / 2.0)
            p2, s2, a2 = m2.state1(r / 2.0)
            d1 = p1 - m1.length
            return (math.hypot(d1 * x1 + p2 * x2, d1 * z1 + p2 * z2) < radius
                    and math.hypot(s1 * x1 + s2 * x2, s1 * z1 + s2 * z2) < vmin
                    and abs(a1 * x1 + a2 * x2) < corner
                    and abs(a1 * z1 + a2 * z2) < vertical)

        hi = min(m1.t_acc, m2.t_acc)
        if ok(hi):
            return hi
        lo = 0.0
        for _ in range(BISECTIONS):
            mid = 0.5 * (lo + hi)
            if ok(mid):
                lo = mid
            else:
                hi = mid
        return lo

    def leg(self, horizontal: float, climb: float, descent: float,
            straight: bool) -> tuple[float, float]:
        """Stop to stop, with the per-stop and turn delays (0 for a leg of no length)."""
        if straight:
            t = self.segment(horizontal, climb - descent, self.speed)[0].total
            lo, hi = t, t
        else:
            lo, hi = self.path([(0.0, climb), (horizontal, 0.0), (0.0, -descent)], self.speed)
            if horizontal > MIN_LENGTH:
                corners = (climb > MIN_LENGTH) + (descent > MIN_LENGTH)
                lo, hi = max(lo - TABLE_SLACK * corners, 0.0), hi + TABLE_SLACK * corners
        p = self.p
        delay = p.SPRAYPLAN_STOP_DELAY + (p.SPRAYPLAN_TURN_DELAY * MEAN_TURN / 180.0
                                          if horizontal > 0 else 0.0)
        return (lo + delay if lo > 0 else 0.0), (hi + delay if hi > 0 else 0.0)

    def takeoff(self, height: float) -> float:
        p = self.p
        climb = p.SPRAYPLAN_TKOFF_SPEED if p.SPRAYPLAN_TKOFF_SPEED > 0 else p.WPNAV_SPEED_UP
        return p.SPRAYPLAN_TKOFF_DELAY + max(height, 0.0) / climb

    def landing(self, height: float) -> float:
        p = self.p
        h = max(height, 0.0)
        low = min(h, p.LAND_ALT_LOW)
        high = h - low
        fast = p.LAND_SPEED_HIGH if p.LAND_SPEED_HIGH > 0 else p.WPNAV_SPEED_DN
        t = 0.0
        if h > 0:
            first = fast if high > 0 else p.LAND_SPEED
            t = high / fast + low / p.LAND_SPEED + first / (2.0 * p.WPNAV_ACCEL_Z)
        return t + p.SPRAYPLAN_LAND_DELAY + p.SPRAYPLAN_DISARM_DELAY

    def finish(self, horizontal: float, height: float) -> tuple[float, float]:
        """From the last departure, ``horizontal`` m from home and ``height`` m above it."""
        p = self.p
        if self.end == "land":
            t = self.segment(horizontal, 0.0, self.speed)[0].total + self.landing(height)
            return t, t
        top = height
        if p.RTL_ALT > 0:
            top = max(p.RTL_ALT, height + p.RTL_CLIMB_MIN)
            top = min(top, max(horizontal * RTL_CONE_SLOPE, height + RTL_MIN_CLIMB))
            top = max(top, height)
        speed = p.RTL_SPEED if p.RTL_SPEED > 0 else p.WPNAV_SPEED
        lo, hi = self.path([(0.0, top - height), (horizontal, 0.0)], speed)
        rest = p.RTL_LOIT_TIME + self.landing(top)
        return lo + rest, hi + rest


# --- one leg as the validator flies it ----------------------------------------------------
class LegTimes:
    """Leg and hold times of one mission, each drone under its own motion model
    (``LegTimes.of`` keeps one per mission, so checking a plan again reuses its legs)."""

    @classmethod
    def of(cls, mission: Any) -> LegTimes:
        got = _CACHE.get(mission)
        if got is None:
            got = _CACHE[mission] = cls(mission)
        return got

    def __init__(self, mission: Any) -> None:
        self.mission = mission
        self.geo = Geometry(mission)
        self.straight = mission.heights is None
        self._vehicles: dict[int, Vehicle] = {}
        self._legs: dict[tuple[Any, int, int], tuple[float, float]] = {}

    def hold(self, drone: Any, tau: float) -> float:
        """Seconds hovered for a spray time: whole seconds, rounded down, under the vehicle
        model (a uint16 in ArduCopter's mission storage)."""
        if drone.motion != "vehicle":
            return tau
        return float(min(max(math.floor(tau + 1e-9), 0), 65535))

    def turn(self, k: int, before: tuple[float, float] | None, a: int, b: int
             ) -> tuple[float, tuple[float, float] | None]:
        """(seconds leg a -> b of drone ``k`` takes beyond its 90° figure, the ground
        direction after it) when the drone arrives at a flying ``before`` (a unit vector
        east, north; None: unknown). A leg from the base starts with a take-off: unknown."""
        drone = self.mission.drones[k]
        pa, pb = self.geo.nodes[a], self.geo.nodes[b]
        ex, ny = float(pb[0] - pa[0]), float(pb[1] - pa[1])
        length = math.sqrt(ex * ex + ny * ny)
        if a == 0:
            before = None
        if length <= HORIZONTAL:
            return 0.0, before
        here = (ex / length, ny / length)
        if drone.motion != "vehicle" or before is None or (self.straight and b == 0):
            return 0.0, here
        cos = max(-1.0, min(1.0, before[0] * here[0] + before[1] * here[1]))
        angle = math.degrees(math.acos(cos))
        return drone.vehicle.SPRAYPLAN_TURN_DELAY * (angle - MEAN_TURN) / 180.0, here

    def leg(self, k: int, a: int, b: int) -> tuple[float, float]:
        """Seconds drone ``k`` takes from node a to node b (0 = the base), as (lo, hi)."""
        key = (self.mission.drones[k], a, b)
        out = self._legs.get(key)
        if out is None:
            out = self._legs[key] = self._leg(k, a, b)
        return out

    def _leg(self, k: int, a: int, b: int) -> tuple[float, float]:
        drone = self.mission.drones[k]
        if a == b:
            return 0.0, 0.0
        horizontal, climb, descent, top = self.geo.shape(a, b)
        if drone.motion != "vehicle":
            t = paper_leg(drone, horizontal, climb, descent, self.straight)
            return t, t
        v = self._vehicles.get(k)
        if v is None:
            v = self._vehicles[k] = Vehicle(drone)
        zb = float(self.geo.nodes[0, 2])
        if a == 0:  # take off, then fly the leg from above the base
            alt = max(top, zb + v.takeoff_height)
            z = float(self.geo.nodes[b, 2])
            up = v.takeoff(alt - zb)
            lo, hi = v.leg(horizontal, 0.0, alt - z, self.straight)
            return up + lo, up + hi
        if b == 0:
            if self.straight:
                return v.finish(horizontal, float(self.geo.nodes[a, 2]) - zb)
            alt = max(top, zb + v.takeoff_height)  # the return is as high as the take-off
            lo, hi = v.leg(horizontal, alt - float(self.geo.nodes[a, 2]), 0.0, False)
            lo2, hi2 = v.finish(0.0, alt - zb)
            return lo + lo2, hi + hi2
        return v.leg(horizontal, climb, descent, self.straight)
