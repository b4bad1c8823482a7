"""Small helpers on cost matrices and routes that the methods, the sorties phase and the
re-planner share: granular neighbour lists, the targets' bearings from the base and the mean
direction of a group of them, and the tightest sortie limit of a fleet."""

from __future__ import annotations

import math

import numpy as np

from .mission import Mission

BLOCK = 200_000


def neighbour_lists(cost: np.ndarray, k: int) -> np.ndarray:
    """For every node, its k cheapest target neighbours (row 0 unused), built in row blocks
    of at most ``BLOCK`` entries (small blocks reuse their memory; a fresh large one costs
    more than the selection on a shared machine)."""
    size = cost.shape[0]
    k = max(0, min(k, size - 2))
    out = np.zeros((size, k), dtype=np.int64)
    if k == 0:
        return out
    block = max(1, BLOCK // size)
    for a in range(1, size, block):
        b = min(size, a + block)
        rows = np.array(cost[a:b, 1:], dtype=np.float64)
        rows[np.arange(b - a), np.arange(a - 1, b - 1)] = np.inf  # not itself
        part = np.argpartition(rows, k - 1, axis=1)[:, :k]
        vals = np.take_along_axis(rows, part, axis=1)
        idx = np.argsort(vals, axis=1, kind="stable")
        out[a:b] = np.take_along_axis(part, idx, axis=1) + 1
    return out


def bearings(mission: Mission) -> np.ndarray:
    """The direction (radians in (-pi, pi], counter-clockwise from east) of every target
    seen from the base, in the horizontal plane."""
    xy = mission.targets[:, :2] - mission.base[None, :2]
    return np.arctan2(xy[:, 1], xy[:, 0])


def mean_angle(angles: np.ndarray) -> float:
    """The mean direction (radians) of a group of bearings: atan2 of the mean sine and cosine."""
    return math.atan2(float(np.sin(angles).mean()), float(np.cos(angles).mean()))


def endurance_limit(mission: Mission) -> float:
    """The tightest sortie endurance (less reserve) of the fleet (inf if some drone is
    unlimited). The one limit every route of a single-sortie plan must keep, when any
    route may fly with any drone (a uniform fleet)."""
    limits = [d.sortie_limit for d in mission.drones]
    if any(x is None for x in limits):
        return float("inf")
    return float(min(x for x in limits if x is not None))
