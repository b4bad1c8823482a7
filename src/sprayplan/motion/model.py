"""The vehicle time model: leg, take-off, hold and end-of-sortie times, vectorised over numpy arrays.

Every function takes a :class:`~sprayplan.motion.params.VehicleParams` and arrays (or scalars)
that broadcast together, and returns float arrays of seconds. See the package docstring for the
whole API and what each time covers.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._kernels import frozen, legs
from .params import VehicleParams
from .profile import Array, Limits, _corner_table, path_time, segment_phases, transit_time

# ArduCopter's RTL constants (mode_rtl.cpp): shallowest cone slope used, climb kept near home, m
RTL_MIN_CONE_SLOPE = 0.5
RTL_ABS_MIN_CLIMB = 2.5
# a hold is a uint16 of whole seconds in ArduCopter's mission storage
MAX_HOLD_S = 65535


def limits(params: VehicleParams, speed: float | None = None) -> Limits:
    """The waypoint controller's limits for a mission flown at horizontal ``speed`` (m/s)."""
    return Limits(
        speed_xy=params.WPNAV_SPEED if speed is None else float(speed),
        speed_up=params.WPNAV_SPEED_UP, speed_down=params.WPNAV_SPEED_DN,
        accel_xy=params.WPNAV_ACCEL, accel_z=params.WPNAV_ACCEL_Z, jerk=params.WPNAV_JERK,
        snap=params.snap, accel_corner=params.accel_corner, radius=params.WPNAV_RADIUS)


def _speed(params: VehicleParams, speed: ArrayLike | None) -> Array:
    v = np.asarray(params.WPNAV_SPEED if speed is None else speed, dtype=float)
    return np.asarray(np.where(v > 0, v, params.WPNAV_SPEED))


def move_time(params: VehicleParams, speed: ArrayLike | None, horizontal: ArrayLike, climb: ArrayLike,
              descent: ArrayLike, *, straight: bool) -> Array:
    """S-curve time of a rest-to-rest move, without the per-stop delay (see :func:`leg_time`)."""
    lim = limits(params)
    v = _speed(params, speed)
    h = np.asarray(horizontal, dtype=float)
    up = np.asarray(climb, dtype=float)
    dn = np.asarray(descent, dtype=float)
    if straight:
        hh, dz = np.broadcast_arrays(h, up - dn)
        return segment_phases(hh, dz, lim, v).total
    h, up, dn, v = np.broadcast_arrays(h, up, dn, v)
    out = np.empty(h.shape)
    for speed_k in np.unique(v):
        sel = v == speed_k
        out[sel] = transit_time(h[sel], up[sel], dn[sel], lim, float(speed_k))
    return out


# the heading change assumed when the route around a stop is not known (a uniform random turn)
MEAN_TURN_DEG = 90.0


def stop_delay(params: VehicleParams, horizontal: ArrayLike, turn: ArrayLike | None = None) -> Array:
    """The time a leg takes beyond its S-curve, s: ``SPRAYPLAN_STOP_DELAY`` plus
    ``SPRAYPLAN_TURN_DELAY`` × turn / 180° for a leg that moves horizontally.

    ``turn`` is the heading change at the leg's start in degrees (0-180; ArduCopter turns to face
    the next waypoint); None assumes :data:`MEAN_TURN_DEG`.
    """
    h = np.asarray(horizontal, dtype=float)
    tr = np.clip(np.asarray(MEAN_TURN_DEG if turn is None else turn, dtype=float), 0.0, 180.0)
    return np.asarray(params.SPRAYPLAN_STOP_DELAY + np.where(h > 0, params.SPRAYPLAN_TURN_DELAY * tr / 180.0,
                                                             0.0))


def leg_time(params: VehicleParams, speed: ArrayLike | None, horizontal: ArrayLike, climb: ArrayLike,
             descent: ArrayLike, *, straight: bool, turn: ArrayLike | None = None) -> Array:
    """Stop-to-stop flight time of legs, s (no hold).

    Parameters
    ----------
    params : VehicleParams
    speed : array_like or None
        Horizontal mission speed (DO_CHANGE_SPEED), m/s; None or <= 0 means ``WPNAV_SPEED``.
    horizontal, climb, descent : array_like
        Horizontal distance, climb and descent (>= 0), m.
    straight : bool
        True: one straight 3D segment with height change ``climb - descent``. False: the transit
        shape, a vertical climb, a level segment and a vertical descent, corners blended (the
        corner savings come from a cached table of exact values, within 0.1 s of
        :func:`~sprayplan.motion.profile.path_time`).
    turn : array_like or None
        Heading change at the leg's start, degrees (0-180). None (the default, for cost matrices
        where the route around a stop is not yet known) assumes 90°.

    Returns
    -------
    ndarray
        Departure (at rest) to arrival (waypoint reached, at rest), including
        :func:`stop_delay` for every leg of non-zero length; 0 for a zero-length leg.

    Notes
    -----
    Evaluated leg by leg by the ``_kernels.legs`` kernel; :func:`reference_leg_time` is its
    numpy twin (the same profile.py formulas, vectorised).
    """
    v = _speed(params, speed)
    tr = np.asarray(MEAN_TURN_DEG if turn is None else turn, dtype=float)
    parts = [np.asarray(x, dtype=float) for x in (horizontal, climb, descent)]
    shape = np.broadcast_shapes(*(a.shape for a in (*parts, v, tr)))
    if math.prod(shape) == 0:
        return np.zeros(shape)
    h, up, dn, vf, tf = (_flat(a, shape) for a in (*parts, v, tr))
    lim = limits(params)
    klim = np.array([lim.speed_up, lim.speed_down, lim.accel_xy, lim.accel_z, lim.jerk, lim.snap,
                     params.SPRAYPLAN_STOP_DELAY, params.SPRAYPLAN_TURN_DELAY])
    if straight:
        return np.asarray(legs.straight_leg_times(h, up, dn, vf, tf, klim).reshape(shape))
    if vf.size == 1:
        return _transit_legs(params, lim, klim, float(vf[0]), h, up, dn, tf).reshape(shape)
    out = np.empty(vf.size)
    for speed_k in np.unique(vf):
        sel = np.flatnonzero(vf == speed_k)
        out[sel] = _transit_legs(params, lim, klim, float(speed_k), *(_pick(a, sel) for a in
                                                                     (h, up, dn, tf)))
    return out.reshape(shape)


def _flat(a: Array, shape: tuple[int, ...]) -> Array:
    # one value shared by every leg stays one value (the kernels read it for all); always
    # a read-only view (``frozen``: the kernels compile once, whatever the inputs' flags)
    if a.size == 1:
        return frozen(a.reshape(1))
    return frozen(np.ascontiguousarray(np.broadcast_to(a, shape)).reshape(-1))


def _pick(a: Array, sel: NDArray[np.int64]) -> Array:
    return a if a.size == 1 else frozen(a[sel])


def _transit_legs(params: VehicleParams, lim: Limits, klim: Array, speed: float, h: Array,
                  up: Array, dn: Array, turn: Array) -> Array:
    # the kernel with the corner tables of this speed; a climb straight into a descent is
    # flown through by path_time, as transit_time does
    zu, hu, tu = _corner_table(lim, speed, True)
    zd, hd, td = _corner_table(lim, speed, False)
    out, rev = legs.transit_leg_times(h, up, dn, speed, turn, klim, zu, hu, tu, zd, hd, td)
    if rev.size:
        out[rev] = reference_leg_time(params, speed, *(_pick(a, rev) for a in (h, up, dn)),
                                      straight=False, turn=_pick(turn, rev))
    return np.asarray(out)


def reference_leg_time(params: VehicleParams, speed: ArrayLike | None, horizontal: ArrayLike,
                       climb: ArrayLike, descent: ArrayLike, *, straight: bool,
                       turn: ArrayLike | None = None) -> Array:
    """The numpy twin of :func:`leg_time` (same arguments and result): :func:`move_time`
    plus :func:`stop_delay`, whole arrays at a time."""
    t = move_time(params, speed, horizontal, climb, descent, straight=straight)
    return np.asarray(np.where(t > 0, t + stop_delay(params, horizontal, turn), 0.0))


def takeoff_time(params: VehicleParams, altitude: ArrayLike) -> Array:
    """Arming (AUTO) to NAV_TAKEOFF complete at ``altitude`` m above home, s.

    ``SPRAYPLAN_TKOFF_DELAY`` (spool-up, lift-off, settling) plus the climb at
    ``SPRAYPLAN_TKOFF_SPEED`` (0: ``WPNAV_SPEED_UP``).
    """
    h = np.maximum(np.asarray(altitude, dtype=float), 0.0)
    return np.asarray(params.SPRAYPLAN_TKOFF_DELAY + h / params.takeoff_speed)


def descent_time(params: VehicleParams, altitude: ArrayLike) -> Array:
    """Landing from ``altitude`` m above home to disarmed, s.

    ``LAND_SPEED_HIGH`` (or ``WPNAV_SPEED_DN``) down to ``LAND_ALT_LOW``, ``LAND_SPEED`` below it,
    the time to reach the first speed at ``WPNAV_ACCEL_Z``, then the landing detection
    (``SPRAYPLAN_LAND_DELAY``) and ``SPRAYPLAN_DISARM_DELAY``.
    """
    h = np.maximum(np.asarray(altitude, dtype=float), 0.0)
    low = np.minimum(h, params.LAND_ALT_LOW)
    high = h - low
    v_hi = params.land_speed_high
    v0 = np.where(high > 0, v_hi, params.LAND_SPEED)
    t = high / v_hi + low / params.LAND_SPEED + v0 / (2.0 * params.WPNAV_ACCEL_Z)
    return np.asarray(np.where(h > 0, t, 0.0) + params.SPRAYPLAN_LAND_DELAY
                      + params.SPRAYPLAN_DISARM_DELAY)


def rtl_altitude(params: VehicleParams, horizontal_home: ArrayLike, altitude: ArrayLike) -> Array:
    """The altitude RTL returns at, m: RTL_ALT (cone-limited near home), never below the current one."""
    d = np.asarray(horizontal_home, dtype=float)
    h = np.asarray(altitude, dtype=float)
    if params.RTL_ALT <= 0:
        return np.asarray(np.broadcast_to(h, np.broadcast_shapes(d.shape, h.shape)).astype(float))
    target = np.maximum(params.RTL_ALT, h + params.RTL_CLIMB_MIN)
    slope = params.RTL_CONE_SLOPE
    if slope >= RTL_MIN_CONE_SLOPE:
        target = np.minimum(target, np.maximum(d * slope, h + RTL_ABS_MIN_CLIMB))
    return np.asarray(np.maximum(target, h))



def end_time(params: VehicleParams, kind: str, horizontal_home: ArrayLike, altitude: ArrayLike,
             speed: ArrayLike | None = None) -> Array:
    """Last departure (at rest, ``altitude`` m above home, ``horizontal_home`` m from it) to disarm, s.

    ``kind`` "rtl": climb to :func:`rtl_altitude`, fly home at ``RTL_SPEED`` (or ``WPNAV_SPEED``)
    with the corner blended, loiter ``RTL_LOIT_TIME``, land. ``kind`` "land" (NAV_LAND at home):
    fly home level at the mission ``speed``, then land. Landing: :func:`descent_time`.
    """
    d = np.asarray(horizontal_home, dtype=float)
    h = np.asarray(altitude, dtype=float)
    if kind == "rtl":
        top = rtl_altitude(params, d, h)
        fly = path_time([(0.0, top - h), (d, 0.0)], limits(params), params.rtl_speed)
        return np.asarray(fly + params.RTL_LOIT_TIME + descent_time(params, top))
    if kind == "land":
        dd, zero = np.broadcast_arrays(d, 0.0 * h)
        fly = segment_phases(dd, zero, limits(params), _speed(params, speed)).total
        return np.asarray(fly + descent_time(params, h))
    raise ValueError(f"unknown end kind {kind!r} (expected 'rtl' or 'land')")


def flown_hold(tau: ArrayLike) -> Array:
    """The hold ArduCopter executes for a commanded hold ``tau`` (s): whole seconds, rounded down.

    ArduCopter stores a waypoint's hold as a uint16 of seconds, so 2.5 s flies as 2 s and anything
    under 1 s as no hold. The loop adds about 3 ms that is not modelled.
    """
    t = np.asarray(tau, dtype=float)
    return np.asarray(np.clip(np.floor(t + 1e-9), 0.0, MAX_HOLD_S))


def hold_is_rounded(tau: ArrayLike) -> Array:
    """True where ``tau`` is not flown as given (not a whole number of seconds within 1 ms)."""
    t = np.asarray(tau, dtype=float)
    return np.asarray(np.abs(flown_hold(t) - t) > 1e-3)
