"""Trees whose own spray column is unsafe, found before planning, and leaving them out.

The exported path above a sprayed tree is a vertical column: the descent from the transit
altitude to the spray point (``spray_height`` above the crown top), the hold there, and the
climb back. Every transit over a tree is at least ``crown_margin`` above each crown within
``crown_radius + crown_margin`` of its ground track (export/items.py raises it so), so
every column reaches above the crowns that could be too close to it, and from there up
it only gets further from them. Whether a column passes closer than the margin to another
tree's crown is therefore a property of the tree alone (the crowns, the margin and the
spray height), whatever the route: its distance to a crown is that of the column from the
spray point up to above the highest crown, measured with the clearance check's own
geometry (clearance.py: the same frame, the same solid cylinders, the same distance). No
transit altitude can make such a tree safe to spray from above; ``--unsafe-trees skip``
leaves it out before planning (:func:`skip_unsafe`), and it stays an obstacle for the
exports (``Mission.skipped``).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace

import numpy as np
from scipy.spatial import cKDTree

from ..errors import InputError, Option, mention
from ..mission import Mission
from ..options import MissionOptions
from ..plan import Plan
from ..skipped import SkippedTree
from . import items as mi
from .clearance import _Frame, crown_cylinders, segment_cylinder_distance

log = logging.getLogger("sprayplan")


@dataclass(frozen=True)
class UnsafeColumn:
    """A target whose spray column passes ``distance`` metres from the crown of ``blocker``
    (an index into :func:`items.field_crowns`: a target, or a tree already left out)."""

    target: int
    blocker: int
    distance: float
    reason: str


def unsafe_options(o: MissionOptions) -> mi.ExportOptions:
    """The export options that decide which columns are unsafe, from mission options."""
    given = {k: v for k in ("crown_radius", "crown_margin") if (v := getattr(o, k)) is not None}
    return mi.ExportOptions(**given)


def unsafe_columns(mission: Mission, options: mi.ExportOptions) -> list[UnsafeColumn]:
    """Every target whose spray column passes closer than ``options.crown_margin`` to
    another tree's crown (the nearest such crown for each), in target order."""
    if mission.geo is None or mission.heights is None:
        raise InputError(f"{mention('unsafe_trees')} skip needs a geo survey (trees placed on "
                         "Earth with their crown heights): this mission has no spray columns "
                         "to check", field=Option("unsafe_trees"))
    mi.check_exportable(Plan.from_sorties(mission, []), options)
    geo, h = mission.geo, mission.heights
    assert geo is not None and h is not None
    crowns = mi.field_crowns(mission, options)
    frame = _Frame(geo)
    tops, bottom = crown_cylinders(geo, frame, crowns)
    margin = options.crown_margin
    # the spray points, as the exports place them: above the crown top's latitude/longitude
    spray = geo.to_geodetic(mission.targets + np.array([0.0, 0.0, h.spray_height]))[:, 2]
    high = float(np.max(tops[:, 2])) + max(margin, h.clearance)
    tree = cKDTree(tops[:, :2])
    near = tree.query_ball_point(tops[: mission.n, :2], r=float(np.max(crowns.radius)) + margin)
    ti = np.array([i for i, js in enumerate(near) for j in js if j != i], dtype=np.int64)
    tj = np.array([j for i, js in enumerate(near) for j in js if j != i], dtype=np.int64)
    if not ti.size:
        return []
    p0 = np.column_stack([tops[ti, :2], spray[ti]])
    p1 = np.column_stack([tops[ti, :2], np.full(len(ti), max(high, float(np.max(spray))))])
    d = segment_cylinder_distance(p0, p1, tops[tj, :2], crowns.radius[tj], bottom[tj],
                                  tops[tj, 2])
    bad = d < margin - 1e-9  # the clearance check's own test
    out: dict[int, UnsafeColumn] = {}
    for i, j, dist in zip(ti[bad].tolist(), tj[bad].tolist(), d[bad].tolist()):
        if i in out and out[i].distance <= dist:
            continue
        out[i] = UnsafeColumn(i, j, dist, (
            f"its spray column passes {dist:.2f} m from the crown of tree {crowns.ids[j]} "
            f"(radius {crowns.radius[j]:g} m, top {tops[j, 2]:.2f} m AMSL, "
            f"{crowns.tops[j, 2] - crowns.tops[i, 2]:.2f} m higher)"))
    return [out[i] for i in sorted(out)]


def skip_unsafe(mission: Mission, options: mi.ExportOptions) -> Mission:
    """The mission without the targets whose spray column is unsafe (:func:`unsafe_columns`),
    each listed in ``Mission.skipped`` with the reason (one warning names them all).

    Raises
    ------
    InputError
        When the mission has no geo reference or height model, or the margin exceeds the
        spray height (as for the exports).
    """
    unsafe = unsafe_columns(mission, options)
    if not unsafe:
        return mission
    h = mission.heights
    assert h is not None
    crowns = mi.field_crowns(mission, options)
    # the tallest crown's column is at least the spray height above every other crown
    assert len(unsafe) < mission.n
    gone = {u.target for u in unsafe}
    keep = np.array([i for i in range(mission.n) if i not in gone], dtype=np.int64)
    radius = h.crown_radius
    skipped = tuple(SkippedTree(
        mission.ids[u.target], u.reason, tuple(mission.targets[u.target]),
        None if h.ground is None else float(h.ground[u.target]),
        None if radius is None else float(radius[u.target])) for u in unsafe)
    heights = replace(h, ground=None if h.ground is None else h.ground[keep],
                      crown_radius=None if radius is None else radius[keep])
    out = mission.replace(targets=mission.targets[keep], spray_time=mission.spray_time[keep],
                          dose=mission.dose[keep], ids=tuple(mission.ids[i] for i in keep),
                          heights=heights, skipped=(*mission.skipped, *skipped))
    listed = ", ".join(f"{mission.ids[u.target]} (beside {crowns.ids[u.blocker]})"
                       for u in unsafe)
    log.warning("%d of %d trees left out as unsafe to spray: their spray column passes "
                "closer than %g m to a taller crown (crown radius %g m where the survey gives "
                "none): %s", len(unsafe), mission.n, options.crown_margin,
                options.crown_radius, listed)
    return out

