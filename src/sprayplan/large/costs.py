"""Leg costs without a dense matrix: neighbour lists from a k-d tree, costs cached per list.

The numbers are THE ``Mission.leg_time`` model's, evaluated for the (i, j) pairs asked
for and folded exactly as ``Mission.cost_matrix`` folds them, so a sparse cost equals the
dense matrix's entry bit for bit (tests/test_large.py checks it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from ..mission import Mission


def pair_times(mission: Mission, drone: int, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Flight seconds of legs i -> j (node ids, 0 = base), as ``mission.time_matrix``'s entries."""
    i = np.asarray(i, dtype=np.int64)
    j = np.asarray(j, dtype=np.int64)
    return np.asarray(mission.leg_time(drone, i, j), dtype=np.float64)


def pair_costs(mission: Mission, drone: int, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """``mission.cost_matrix(drone)[i, j]`` for node pairs, computed only for those pairs."""
    i = np.asarray(i, dtype=np.int64)
    j = np.asarray(j, dtype=np.int64)
    d = mission.drones[drone]
    t = pair_times(mission, drone, i, j)
    if d.vertical_model or d.flies_vehicle:
        t = 0.5 * (t + pair_times(mission, drone, j, i))
    tau = mission.node_spray_time
    c = t + 0.5 * (tau[i] + tau[j])
    return np.where(i == j, 0.0, c)


def pair_lower_times(mission: Mission, drone: int, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """``mission.lower_time_matrix(drone)[i, j]`` for node pairs."""
    d = mission.drones[drone]
    t = pair_times(mission, drone, i, j)
    if d.flies_vehicle:  # less what a known turn can save, as lower_time_matrix
        return np.minimum(t - mission.turn_savings(drone, i, j),
                          pair_times(mission, drone, j, i) - mission.turn_savings(drone, j, i))
    if d.vertical_model:
        return 0.5 * (t + pair_times(mission, drone, j, i))
    return t


def top_speed(mission: Mission, drone: int) -> float:
    """A speed no leg of ``drone`` beats (m/s): every leg of length L (between flight
    points) takes at least L / top_speed. Paper legs fly horizontally at the cruise speed
    and vertically at the climb / descent speeds; the vehicle model keeps the flight
    controller's horizontal and vertical limits, so its 3D speed is at most their hypot."""
    d = mission.drones[drone]
    if not d.flies_vehicle:
        return float(max(d.speed, d.climb_speed or d.speed, d.descent_speed or d.speed))
    p = d.vehicle
    assert p is not None
    horizontal = max(d.speed, p.WPNAV_SPEED, p.RTL_SPEED)
    vertical = max(p.WPNAV_SPEED_UP, p.WPNAV_SPEED_DN, p.LAND_SPEED, p.LAND_SPEED_HIGH,
                   p.SPRAYPLAN_TKOFF_SPEED, d.climb_speed or 0.0, d.descent_speed or 0.0)
    return float(math.hypot(horizontal, vertical))


@dataclass(frozen=True)
class SparseCosts:
    """One motion class's costs on a sparse graph of targets (target ids 0..n-1).

    ``near[i]`` are the k nearest other targets of target i (by the 3D distance between
    flight points), ``cost[i, q]`` the symmetric cost of the leg i <-> near[i, q] as in
    ``Mission.cost_matrix``, ``base[i]`` that of the leg base <-> i, ``radius[i]`` the
    distance to near[i, -1] (every target outside the list is at least that far)."""

    mission: Mission
    drone: int
    near: np.ndarray  # (n, k) int64
    cost: np.ndarray  # (n, k) float64
    base: np.ndarray  # (n,) float64
    radius: np.ndarray  # (n,) float64

    @property
    def k(self) -> int:
        return int(self.near.shape[1])

    def legs(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Costs of legs between target ids a and b (arrays), from the model."""
        return pair_costs(self.mission, self.drone, np.asarray(a) + 1, np.asarray(b) + 1)


def neighbours(mission: Mission, k: int) -> tuple[np.ndarray, np.ndarray]:
    """(k nearest other targets of each target, distance to the k-th), by a k-d tree on
    the flight points; duplicates of a position are neighbours like any other."""
    pts = np.asarray(mission.flight_points[1:], dtype=np.float64)
    n = len(pts)
    k = max(1, min(k, n - 1))
    dist, idx = cKDTree(pts).query(pts, k=k + 1)
    idx = np.asarray(idx, dtype=np.int64).reshape(n, k + 1)
    dist = np.asarray(dist, dtype=np.float64).reshape(n, k + 1)
    # drop each target itself (not always column 0 among duplicates)
    other = idx != np.arange(n)[:, None]
    keep = np.argsort(~other, axis=1, kind="stable")[:, :k]
    out = np.take_along_axis(idx, keep, axis=1)
    rad = dist[:, -1].copy()
    return out, rad


def neighbour_times(mission: Mission, drone: int, k: int
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(near, radius, t(i -> near), t(near -> i)) for targets i, cached per motion class:
    the costs and the bound share them."""
    key = ("near times", mission.drones[drone].motion_key, k)
    got: Any = mission._cache.get(key)
    if got is None:
        near, rad = neighbours(mission, k)
        rows = np.repeat(np.arange(1, mission.n + 1, dtype=np.int64), near.shape[1])
        cols = near.ravel() + 1
        fwd = pair_times(mission, drone, rows, cols).reshape(near.shape)
        back = pair_times(mission, drone, cols, rows).reshape(near.shape)
        got = (near, rad, fwd, back)
        for a in got:
            a.setflags(write=False)
        mission._cache[key] = got
    return tuple(got)


def sparse_costs(mission: Mission, drone: int = 0, k: int = 16) -> SparseCosts:
    """The neighbour lists and their cached costs for ``drone``'s motion class."""
    key = ("sparse", mission.drones[drone].motion_key, k)
    cached = mission._cache.get(key)
    if cached is not None:
        return cached
    near, rad, fwd, back = neighbour_times(mission, drone, k)
    n = mission.n
    d = mission.drones[drone]
    t = 0.5 * (fwd + back) if d.vertical_model or d.flies_vehicle else fwd
    tau = mission.node_spray_time
    cost = t + 0.5 * (tau[1:, None] + tau[near + 1])  # as pair_costs (no target is its own)
    idx = np.arange(1, n + 1)
    base = 0.5 * (mission.leg_times(drone, np.zeros(n, dtype=np.int64), idx)
                  + mission.leg_times(drone, idx, np.zeros(n, dtype=np.int64))) \
        if d.vertical_model or d.flies_vehicle else mission.leg_times(drone, np.zeros(n, dtype=np.int64), idx)
    base = base + 0.5 * tau[idx]
    for a in (cost, base):
        a.setflags(write=False)
    out = SparseCosts(mission, drone, near, np.ascontiguousarray(cost), base, rad)
    mission._cache[key] = out
    return out
