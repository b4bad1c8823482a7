"""The flight-height model: spray above each crown, transit above the crowns under each leg.

With a :class:`HeightModel` a mission's targets are the trees' crown tops (ENU metres) and:

- the drone sprays tree i from its **spray point**, the crown top plus ``spray_height``;
- a leg a -> b (spray points, or the base) is flown as: climb vertically at a to the
  **transit altitude** T_ab, fly level to above b, descend vertically to b, where

      T_ab = max(z_a, z_b, H_ab + clearance)

  and H_ab is the highest crown top among the trees whose stems lie within ``corridor``
  metres (horizontally) of the leg's ground track, the two end trees included;
- so the leg has a horizontal part d_ab = |(x, y)_b - (x, y)_a|, a climb T_ab - z_a and a
  descent T_ab - z_b. When d_ab = 0 (two trees at one spot) it is just the vertical move.

The leg time is ``Drone.path_time(horizontal, climb, descent)`` (fleet.py), or under the
vehicle model the same shape flown stop to stop (``sprayplan.motion.leg_time``). Every
leg-time computation in sprayplan (time matrices, plan metrics, exports) goes through
``Mission.leg_time``, which uses this model when the mission has one; the validator
recomputes the geometry itself (``_leg_check.py``).

Such legs need not obey the triangle inequality (flying round a tall tree can be quicker
than over it); bounds that assume it use shortest paths instead (``Mission.round_trip_floor``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._kernels import frozen, transit
from .errors import InputError

DEFAULT_SPRAY_HEIGHT = 2.5
DEFAULT_CLEARANCE = 5.0
DEFAULT_CORRIDOR = 3.0


@dataclass(frozen=True, eq=False)
class HeightModel:
    """spray_height: metres above the crown top at which the drone sprays (default 2.5).
    clearance: transit height above the highest crown under a leg (default 5).
    corridor: horizontal half-width of a leg, metres: trees whose stems are this close to
        the leg's ground track count as under it (default 3, about a crown radius plus a margin).
    ground: optional ground altitude under each target (ENU z, metres), for exports with
        altitudes above terrain; it does not change leg times.
    crown_radius: optional crown radius of each target (metres), from the survey; the
        exports' clearance check uses it (a default radius where it is None).
    """

    spray_height: float = DEFAULT_SPRAY_HEIGHT
    clearance: float = DEFAULT_CLEARANCE
    corridor: float = DEFAULT_CORRIDOR
    ground: np.ndarray | None = None
    crown_radius: np.ndarray | None = None

    def __post_init__(self) -> None:
        for name in ("spray_height", "clearance", "corridor"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                    or v < 0:
                raise InputError(f"{name.replace('_', ' ')} must be a finite number >= 0, got {v!r}",
                                 field=name)
            object.__setattr__(self, name, float(v))
        if self.ground is not None:
            g = np.array(self.ground, dtype=np.float64, copy=True)
            if g.ndim != 1 or not np.all(np.isfinite(g)):
                raise InputError("ground must be one finite altitude per target", field="ground")
            g.setflags(write=False)
            object.__setattr__(self, "ground", g)
        if self.crown_radius is not None:
            r = np.array(self.crown_radius, dtype=np.float64, copy=True)
            if r.ndim != 1 or not np.all(np.isfinite(r)) or np.any(r < 0):
                raise InputError("crown_radius must be one finite radius >= 0 per target",
                                 field="crown_radius")
            r.setflags(write=False)
            object.__setattr__(self, "crown_radius", r)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "spray_height": self.spray_height,
            "clearance": self.clearance,
            "corridor": self.corridor,
            "ground": None if self.ground is None else [float(v) for v in self.ground],
        }
        if self.crown_radius is not None:
            out["crown_radius"] = [float(v) for v in self.crown_radius]
        return out


class LegGeometry:
    """Leg shapes for one mission's nodes: base (node 0) and spray points (nodes 1..n)."""

    def __init__(self, model: HeightModel, base: np.ndarray, crowns: np.ndarray) -> None:
        self.model = model
        spray = crowns + np.array([0.0, 0.0, model.spray_height])
        self.nodes = np.ascontiguousarray(np.vstack([base[None, :], spray]))
        # read-only, whatever the inputs' flags: the kernels compile once (``frozen``)
        self.node_xy = frozen(np.array(self.nodes[:, :2], order="C"))
        self.tree_xy = frozen(np.array(crowns[:, :2], order="C"))
        self.tree_top = frozen(np.array(crowns[:, 2], order="C"))
        self.grid = transit.grid_index(self.tree_xy, self.tree_top, model.corridor)
        self._matrix: np.ndarray | None = None

    def obstacles(self, i: np.ndarray | None, j: np.ndarray | None) -> np.ndarray:
        """Highest crown under legs i -> j (node ids, broadcast); None, None: all pairs
        (computed once: each drone type's time matrix needs it)."""
        m = self.model
        if i is None and j is None:
            if self._matrix is None:
                out = transit.leg_obstacle_matrix(self.node_xy, self.tree_xy, self.tree_top,
                                                  m.corridor, *self.grid)
                out.setflags(write=False)
                self._matrix = out
            return self._matrix
        a, b = np.broadcast_arrays(np.asarray(i, dtype=np.int64), np.asarray(j, dtype=np.int64))
        out = transit.leg_obstacles(np.ascontiguousarray(a.ravel()), np.ascontiguousarray(b.ravel()),
                                    self.node_xy, self.tree_xy, self.tree_top, m.corridor,
                                    *self.grid)
        return out.reshape(a.shape)

    def legs(
        self, i: np.ndarray | None, j: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(horizontal, climb, descent, transit altitude) of legs i -> j (None, None: all)."""
        if i is None and j is None:  # by broadcasting (gathering n² nodes is much slower)
            pa, pb = self.nodes[:, None, :], self.nodes[None, :, :]
        else:
            a, b = np.broadcast_arrays(np.asarray(i, dtype=np.int64), np.asarray(j, dtype=np.int64))
            pa, pb = self.nodes[a], self.nodes[b]
        dx = pb[..., 0] - pa[..., 0]
        dy = pb[..., 1] - pa[..., 1]
        horizontal = np.sqrt(dx * dx + dy * dy)
        za, zb = pa[..., 2], pb[..., 2]
        top = np.maximum(np.maximum(za, zb), self.obstacles(i, j) + self.model.clearance)
        flat = horizontal == 0.0
        climb = np.where(flat, np.maximum(zb - za, 0.0), top - za)
        descent = np.where(flat, np.maximum(za - zb, 0.0), top - zb)
        top = np.where(flat, np.maximum(za, zb), top)
        return horizontal, climb, descent, top

    def path(self, i: int, j: int) -> np.ndarray:
        """The 3D polyline flown on leg i -> j (ENU), from node i to node j, no repeated points."""
        _, _, _, top = self.legs(np.asarray(i), np.asarray(j))
        t = float(top)
        a, b = self.nodes[i], self.nodes[j]
        pts = [a, np.array([a[0], a[1], t]), np.array([b[0], b[1], t]), b]
        out = [pts[0]]
        for p in pts[1:]:
            if not np.array_equal(p, out[-1]):
                out.append(p)
        return np.array(out)
