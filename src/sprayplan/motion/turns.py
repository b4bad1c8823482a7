"""Heading changes along a known route, and what they change in the leg times.

ArduCopter turns to face the next waypoint at every stop. A leg's time (``leg_time``) charges
``SPRAYPLAN_TURN_DELAY`` × turn / 180° for that turn; cost matrices, which know no route,
charge the mean turn, 90°. Once the route is known the turn at each stop is known too, and
the leg takes ``SPRAYPLAN_TURN_DELAY`` × (turn − 90°) / 180° more (or less) than the matrix
says. The convention is :func:`sprayplan.motion.estimate.estimate`'s (the one fitted on the
SITL flights): the heading is that of the last leg that moved horizontally (purely vertical
legs neither turn nor change it); the first horizontal leg after a take-off has no known
heading before it and keeps the 90° figure.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .model import MEAN_TURN_DEG
from .params import VehicleParams

HORIZONTAL_EPS = 1e-6  # m: a shorter horizontal move is vertical (as the estimate reads it)


def headings(dx: ArrayLike, dy: ArrayLike) -> np.ndarray:
    """Headings of moves (east ``dx``, north ``dy``), degrees from north."""
    return np.degrees(np.arctan2(np.asarray(dx, dtype=float), np.asarray(dy, dtype=float)))


def turn_between(old: ArrayLike, new: ArrayLike) -> np.ndarray:
    """Heading change from ``old`` to ``new`` (degrees), in [0, 180]."""
    d = np.asarray(new, dtype=float) - np.asarray(old, dtype=float)
    return np.abs((d + 180.0) % 360.0 - 180.0)


def path_turns(dx: ArrayLike, dy: ArrayLike, heading: float | None = None
               ) -> tuple[np.ndarray, float | None]:
    """The turn at the start of each move of a path flown without take-off in between.

    Parameters
    ----------
    dx, dy : array_like
        East and north components of each move, m.
    heading : float or None
        Heading before the first move, degrees from north; None when not known (just
        taken off).

    Returns
    -------
    (ndarray, float or None)
        Per move, its turn in degrees, NaN where none is known (a vertical move, or the first
        horizontal one when ``heading`` is None); and the heading after the path.
    """
    dx = np.asarray(dx, dtype=float)
    dy = np.asarray(dy, dtype=float)
    moving = np.hypot(dx, dy) > HORIZONTAL_EPS
    own = headings(dx, dy)
    idx = np.arange(len(dx))
    last = np.maximum.accumulate(np.where(moving, idx, -1))  # last moving leg up to q
    before = np.concatenate([[-1], last[:-1]]) if len(dx) else last
    prev = np.where(before >= 0, own[np.maximum(before, 0)],
                    np.nan if heading is None else float(heading))
    turns = np.where(moving, turn_between(prev, own), np.nan)
    out = heading if not np.any(moving) else float(own[last[-1]])
    return turns, out


def turn_extra(params: VehicleParams, turn: ArrayLike) -> np.ndarray:
    """Seconds a leg whose start turns ``turn`` degrees takes beyond its matrix time (which
    assumes :data:`MEAN_TURN_DEG`); 0 where ``turn`` is NaN (not known)."""
    tr = np.asarray(turn, dtype=float)
    known = np.isfinite(tr)
    extra = params.SPRAYPLAN_TURN_DELAY * (np.clip(np.where(known, tr, MEAN_TURN_DEG), 0.0, 180.0)
                                           - MEAN_TURN_DEG) / 180.0
    return np.asarray(np.where(known, extra, 0.0))


def max_saving(params: VehicleParams) -> float:
    """The most a leg can take below its matrix time: a straight-ahead start (0°), s."""
    return float(params.SPRAYPLAN_TURN_DELAY * MEAN_TURN_DEG / 180.0)
