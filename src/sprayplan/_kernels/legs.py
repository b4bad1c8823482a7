"""Stop-to-stop leg times of the vehicle model, one pass per leg.

The S-curve of ``sprayplan.motion.profile`` written per leg, expression for expression:
``rest_to_rest`` is ``phases(...).total``, ``segment`` is ``segment_phases(...).total``,
``transit_leg_times`` is ``transit_time`` (the corner savings bilinear in the same
cached tables, passed in) and both leg functions add ``motion.model.stop_delay`` as
``leg_time`` does. The numpy code there is the twin (``motion.model.reference_leg_time``).

Inputs of the leg functions are flat float arrays of one length or of length 1 (read
at index 0 for every leg). ``lim`` holds the limits as
``[speed_up, speed_down, accel_xy, accel_z, jerk, snap, stop_delay, turn_delay]``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

MIN_LENGTH = 1e-9  # m; as profile.MIN_LENGTH


@njit(cache=True)
def kinematic_limit(d_horiz: float, dz: float, max_xy: float, max_up: float,
                    max_down: float) -> float:
    """``profile.kinematic_limit`` for one direction."""
    h = abs(d_horiz)
    n = math.hypot(h, dz)
    if not n > 0.0:
        return 0.0
    mz = max_up if dz > 0.0 else max_down
    uh = h / n
    uz = abs(dz) / n
    lim_h = max_xy / uh if uh > 0.0 else math.inf
    lim_z = mz / uz if uz > 0.0 else math.inf
    return min(lim_h, lim_z)


@njit(cache=True)
def ramp(jerk: float, snap: float) -> tuple[float, float, float]:
    """(tj0, q0, r0) of the jerk and snap limits: the full jerk ramp's duration and the
    parts of ``profile._cubic_root(tj0, c)`` that do not depend on ``c``."""
    tj0 = jerk * np.pi / (2.0 * snap)
    p = -(tj0 * tj0) / 3.0
    return tj0, -2.0 * tj0 ** 3.0 / 27.0, p ** 3.0 / 27.0


@njit(cache=True)
def _cubic_root(tj: float, q0: float, r0: float, c: float) -> float:
    # profile._cubic_root(tj, c), with (q0, r0) = ramp(...)[1:]
    q = q0 - c
    disc = max(q * q / 4.0 + r0, 0.0)
    s = math.sqrt(disc)
    y = np.cbrt(-q / 2.0 + s) + np.cbrt(-q / 2.0 - s)
    return y + tj / 3.0


@njit(cache=True)
def rest_to_rest(length: float, vmax: float, amax: float, jerk: float, snap: float) -> float:
    """``profile.phases(...).total``: duration of a rest-to-rest move, s (0 at most MIN_LENGTH)."""
    tj0, q0, r0 = ramp(jerk, snap)
    return _rest_to_rest(length, vmax, amax, jerk, snap, tj0, q0, r0)


@njit(cache=True)
def _rest_to_rest(length: float, vmax: float, amax: float, jerk: float, snap: float, tj0: float,
                  q0: float, r0: float) -> float:
    if length <= MIN_LENGTH:
        return 0.0
    L, V, A, J, S = length, vmax, amax, jerk, snap
    half = 0.5 * L
    full = min(min(A, V / (2.0 * tj0)), half / (4.0 * (tj0 * tj0))) >= J * tj0
    if full:
        am_v = J * (-tj0 + math.sqrt(tj0 * tj0 + 4.0 * V / J)) / 2.0
        am_l = J * (_cubic_root(tj0, q0, r0, half / J) - tj0)
        tj = tj0
        jm = J
        am = min(min(A, am_v), am_l)
    else:
        tj = min(min(min(tj0, (half * np.pi / (8.0 * S)) ** 0.25),
                     (V * np.pi / (4.0 * S)) ** (1.0 / 3.0)), math.sqrt(A * np.pi / (2.0 * S)))
        jm = 2.0 * S * tj / np.pi
        am = jm * tj
    tp = tj + am / jm
    t4_v = V / am - tp
    t4_l = (-3.0 * tp + math.sqrt(tp * tp + 8.0 * half / am)) / 2.0
    t4 = max(min(t4_v, t4_l), 0.0)
    if not math.isfinite(t4):
        t4 = 0.0
    t_acc = 2.0 * tp + t4
    v = am * (tp + t4)
    t_cruise = max(L - v * t_acc, 0.0) / v if v > 0.0 else 0.0
    return 2.0 * t_acc + t_cruise


@njit(cache=True)
def segment(d_horiz: float, dz: float, speed_xy: float, lim: np.ndarray,
            rp: tuple[float, float, float]) -> float:
    """``profile.segment_phases(...).total`` of one straight 3D segment (dz > 0 climbs);
    ``rp`` is ``ramp(lim[4], lim[5])``."""
    length = math.hypot(d_horiz, dz)
    if not length > MIN_LENGTH:
        return 0.0
    v = kinematic_limit(d_horiz, dz, speed_xy, lim[0], lim[1])
    a = kinematic_limit(d_horiz, dz, lim[2], lim[3], lim[3])
    return _rest_to_rest(length, v, a, lim[4], lim[5], rp[0], rp[1], rp[2])


@njit(cache=True)
def _stop(t: float, horizontal: float, turn: float, lim: np.ndarray) -> float:
    # leg_time: the S-curve plus stop_delay for a leg that takes any time
    if not t > 0.0:
        return 0.0
    tr = min(max(turn, 0.0), 180.0)
    return t + (lim[6] + (lim[7] * tr / 180.0 if horizontal > 0.0 else 0.0))


@njit(cache=True)
def _step(a: np.ndarray) -> int:
    # 1 for an array of legs, 0 for one value shared by all
    return 1 if a.shape[0] > 1 else 0


@njit(cache=True)
def straight_leg_times(h: np.ndarray, up: np.ndarray, dn: np.ndarray, speed: np.ndarray,
                       turn: np.ndarray, lim: np.ndarray) -> np.ndarray:
    """``leg_time(..., straight=True)`` of every leg: one segment rising ``up - dn``."""
    n = max(h.shape[0], up.shape[0], dn.shape[0], speed.shape[0], turn.shape[0])
    sh, su, sd, sv, st = _step(h), _step(up), _step(dn), _step(speed), _step(turn)
    out = np.empty(n)
    rp = ramp(lim[4], lim[5])
    for k in range(n):
        hk = h[k * sh]
        t = segment(hk, up[k * su] - dn[k * sd], speed[k * sv], lim, rp)
        out[k] = _stop(t, hk, turn[k * st], lim)
    return out


@njit(cache=True)
def _bracket(grid: np.ndarray, x: float) -> int:
    # np.clip(np.searchsorted(grid, x, side="right") - 1, 0, len(grid) - 2)
    lo, hi = 0, grid.shape[0]
    while lo < hi:
        mid = (lo + hi) // 2
        if grid[mid] <= x:
            lo = mid + 1
        else:
            hi = mid
    return min(max(lo - 1, 0), grid.shape[0] - 2)


@njit(cache=True)
def interp2(zg: np.ndarray, hg: np.ndarray, table: np.ndarray, z: float, h: float) -> float:
    """``profile._interp2`` at one point: bilinear on the grid, clamped to its edges."""
    z = min(max(z, zg[0]), zg[-1])
    h = min(max(h, hg[0]), hg[-1])
    i = _bracket(zg, z)
    j = _bracket(hg, h)
    fz = (z - zg[i]) / (zg[i + 1] - zg[i])
    fh = (h - hg[j]) / (hg[j + 1] - hg[j])
    t00, t01 = table[i, j], table[i, j + 1]
    t10, t11 = table[i + 1, j], table[i + 1, j + 1]
    return (1 - fz) * ((1 - fh) * t00 + fh * t01) + fz * ((1 - fh) * t10 + fh * t11)


@njit(cache=True)
def transit_leg_times(h: np.ndarray, up: np.ndarray, dn: np.ndarray, speed: float,
                      turn: np.ndarray, lim: np.ndarray, zg_up: np.ndarray, hg_up: np.ndarray,
                      tab_up: np.ndarray, zg_dn: np.ndarray, hg_dn: np.ndarray,
                      tab_dn: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``leg_time(..., straight=False)`` of every leg at one horizontal ``speed``: climb,
    level, descent, each corner's saving from its table (``profile._corner_table``).

    Returns the times and the indices of the legs that climb straight into a descent (no
    level part): their times are left at 0 for the caller (``profile.path_time``)."""
    n = max(h.shape[0], up.shape[0], dn.shape[0], turn.shape[0])
    sh, su, sd, st = _step(h), _step(up), _step(dn), _step(turn)
    out = np.empty(n)
    rev = np.empty(n, dtype=np.int64)
    nrev = 0
    rp = ramp(lim[4], lim[5])
    for k in range(n):
        hk, uk, dk = h[k * sh], up[k * su], dn[k * sd]
        if hk <= MIN_LENGTH and uk > MIN_LENGTH and dk > MIN_LENGTH:
            out[k] = 0.0
            rev[nrev] = k
            nrev += 1
            continue
        # segment() along an axis: hypot(0, x) = |x| and the limits are the axis' own
        total = (_rest_to_rest(abs(uk), lim[0] if uk > 0.0 else lim[1], lim[3], lim[4], lim[5],
                               *rp)
                 + _rest_to_rest(abs(hk), speed, lim[2], lim[4], lim[5], *rp)
                 + _rest_to_rest(abs(dk), lim[0] if -dk > 0.0 else lim[1], lim[3], lim[4], lim[5],
                                 *rp))
        if uk > MIN_LENGTH and hk > MIN_LENGTH:
            total = total - interp2(zg_up, hg_up, tab_up, uk, hk)
        if dk > MIN_LENGTH and hk > MIN_LENGTH:
            total = total - interp2(zg_dn, hg_dn, tab_dn, dk, hk)
        out[k] = _stop(total, hk, turn[k * st], lim)
    return out, rev[:nrev]
