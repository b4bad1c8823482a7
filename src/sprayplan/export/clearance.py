"""The independent clearance check of exported missions: no leg flown too close to a crown or
to the ground.

It works from the exported items alone, as the vehicle will read them, and not from the
planner's leg shapes or its corridor of trees: each item's latitude, longitude and altitude
(in its frame) give a point in a local frame (east, north from the base; altitude AMSL,
which is what the autopilot interpolates along a leg). The legs are the straight segments
flown between consecutive positions: the take-off climb above the base, every NAV_WAYPOINT
to the next, and the final descent to the base (RTL or NAV_LAND from above the base). In the
terrain frame a leg holds its height above the ground, so it is sampled along its track.

- **Crowns.** Each tree (those left out of the mission, ``Mission.skipped``, too: they still
  stand) is a solid vertical cylinder: its crown radius around the stem, from
  the ground under it (from minus infinity when the survey gives no ground) up to the crown
  top. The distance from a segment to a cylinder is a convex function along the segment
  (a norm of non-negative convex terms), minimised by golden-section search; every pair
  whose horizontal distance could be under the margin is measured.
- **Ground.** Every leg except the take-off and the final descent at the base is sampled
  at most 1 m apart (half a cell with a DEM) and must stay ``crown_margin`` above the ground:
  the DEM, or the surveyed ground altitudes interpolated between the stems.

A violation refuses the export (InfeasibleError) naming drone, sortie, legs, items and tree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InfeasibleError, InputError, Option, mention
from ..geo import GeoRef
from ..mission import Mission
from ..plan import Plan
from . import items as mi
from .terrain import Dem, OffTheMap, SurveyGround

GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0


@dataclass(frozen=True)
class Leg:
    """One straight piece of a flown leg, in the check's frame (east, north, altitude AMSL)."""

    start: np.ndarray  # (3,)
    end: np.ndarray  # (3,)
    number: int  # the leg, from 1 (1 = the take-off climb)
    items: tuple[int, int]  # mission item sequence numbers (home = 0) it flies between
    what: str  # "take-off", "climb", "descent", "level", "return"
    ground_check: bool


@dataclass(frozen=True)
class Violation:
    """Consecutive legs of one sortie too close to one obstacle."""

    drone: int
    sortie: int
    legs: tuple[Leg, ...]
    distance: float
    obstacle: str  # "the crown of tree T7 (...)" or "the ground (...)"

    def __str__(self) -> str:
        first, last = self.legs[0], self.legs[-1]
        kinds = ", ".join(dict.fromkeys(lg.what for lg in self.legs))
        legs = (f"leg {first.number}" if first.number == last.number else
                f"legs {first.number}-{last.number}")
        return (f"drone {self.drone + 1} sortie {self.sortie + 1} {legs} (mission items "
                f"{first.items[0]} -> {last.items[1]}, {kinds}) "
                f"{'passes' if len(self.legs) == 1 else 'pass'} {self.distance:.2f} m from "
                f"{self.obstacle}")


def segment_cylinder_distance(p0: np.ndarray, p1: np.ndarray, centre: np.ndarray,
                              radius: np.ndarray, bottom: np.ndarray, top: np.ndarray,
                              iterations: int = 60) -> np.ndarray:
    """Least distance from segments p0 -> p1 (k, 3) to solid vertical cylinders (k): axis at
    ``centre`` (k, 2), ``radius``, from ``bottom`` to ``top`` (bottom may be -inf)."""

    def dist(t: np.ndarray) -> np.ndarray:
        p = p0 + t[:, None] * (p1 - p0)
        rho = np.hypot(p[:, 0] - centre[:, 0], p[:, 1] - centre[:, 1])
        dh = np.maximum(rho - radius, 0.0)
        dz = np.maximum(np.maximum(p[:, 2] - top, bottom - p[:, 2]), 0.0)
        return np.hypot(dh, dz)

    k = len(p0)
    lo, hi = np.zeros(k), np.ones(k)
    x1, x2 = hi - GOLDEN * (hi - lo), lo + GOLDEN * (hi - lo)
    f1, f2 = dist(x1), dist(x2)
    for _ in range(iterations):
        left = f1 <= f2  # a minimum lies in [lo, x2], else in [x1, hi]
        hi = np.where(left, x2, hi)
        lo = np.where(left, lo, x1)
        new = np.where(left, hi - GOLDEN * (hi - lo), lo + GOLDEN * (hi - lo))
        f_new = dist(new)
        x1, x2 = np.where(left, new, x2), np.where(left, x1, new)
        f1, f2 = np.where(left, f_new, f2), np.where(left, f1, f_new)
    return np.minimum.reduce([f1, f2, dist(np.zeros(k)), dist(np.ones(k))])


def point_segment_distance_2d(p0: np.ndarray, p1: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Horizontal distance from each segment p0 -> p1 (s, >=2) to each point q (n, >=2): (s, n)."""
    a, b = p0[:, None, :2], p1[:, None, :2]
    d = b - a
    length2 = np.sum(d * d, axis=-1)
    rel = q[None, :, :2] - a
    t = np.where(length2 > 0, np.sum(rel * d, axis=-1) / np.where(length2 > 0, length2, 1.0), 0.0)
    t = np.clip(t, 0.0, 1.0)
    return np.asarray(np.linalg.norm(rel - t[..., None] * d, axis=-1))


class _Frame:
    """(lat, lon, alt AMSL) to the check's (east, north, alt AMSL) around the base."""

    def __init__(self, geo: GeoRef) -> None:
        self.geo = geo

    def __call__(self, lat: np.ndarray, lon: np.ndarray, alt: np.ndarray) -> np.ndarray:
        en = self.geo.to_enu(np.asarray(lat), np.asarray(lon), np.full(np.shape(lat), self.geo.alt))
        return np.column_stack([en[..., 0], en[..., 1], np.asarray(alt, dtype=np.float64)])


def ground_model(plan: Plan, options: mi.ExportOptions) -> Dem | SurveyGround | None:
    """The DEM, else the survey's ground altitudes (with the base), else None."""
    if options.dem is not None:
        return options.dem
    m = plan.mission
    geo, h = m.geo, m.heights
    assert geo is not None and h is not None
    if h.ground is None:
        return None
    stems = geo.to_geodetic(np.column_stack([m.targets[:, :2], h.ground]))
    lat = np.concatenate([[geo.lat], stems[:, 0]])
    lon = np.concatenate([[geo.lon], stems[:, 1]])
    alt = np.concatenate([[geo.alt], stems[:, 2]])
    return SurveyGround(lat, lon, alt)


def flown_legs(sm: mi.SortieMission, options: mi.ExportOptions, frame: _Frame,
               ground: Dem | SurveyGround | None, step: float = 1.0) -> list[Leg]:
    """The straight pieces the vehicle flies for one exported sortie, from its items."""
    lat0, lon0, alt0 = sm.home
    # positions the vehicle holds, in order: (lat, lon, altitude in frame, frame, item seq)
    stops: list[tuple[float, float, float, int, int]] = [(lat0, lon0, 0.0, mi.FRAME_GLOBAL_RELATIVE_ALT, 0)]
    end_seq = len(sm.items)
    for seq, it in enumerate(sm.items, start=1):
        if it.command == mi.NAV_TAKEOFF:
            stops.append((lat0, lon0, it.alt, it.frame, seq))
        elif it.command == mi.NAV_WAYPOINT:
            stops.append((it.lat, it.lon, it.alt, it.frame, seq))
        elif it.command in (mi.NAV_RETURN_TO_LAUNCH, mi.NAV_LAND):
            end_seq = seq
            break
    # RTL and NAV_LAND both come down at the base (the last waypoint stands above it)
    stops.append((lat0, lon0, 0.0, mi.FRAME_GLOBAL_RELATIVE_ALT, end_seq))
    lat = np.array([s[0] for s in stops])
    lon = np.array([s[1] for s in stops])
    terrain = np.array([s[3] == mi.FRAME_GLOBAL_TERRAIN_ALT for s in stops])
    under = np.zeros(len(stops))
    if terrain.any():
        if ground is None:
            raise InputError("the terrain frame needs a ground model", field=Option("frame"))
        under[terrain] = ground.amsl(lat[terrain], lon[terrain])
    amsl = np.array([s[2] + (alt0 if s[3] == mi.FRAME_GLOBAL_RELATIVE_ALT else 0.0)
                     for s in stops]) + under
    pts = frame(lat, lon, amsl)
    out: list[Leg] = []
    n_legs = len(stops) - 1
    for k in range(n_legs):
        a, b = pts[k], pts[k + 1]
        dz = b[2] - a[2]
        flat = math.hypot(b[0] - a[0], b[1] - a[1])
        what = ("take-off" if k == 0 else "return" if k == n_legs - 1 else
                "hold" if flat < 1e-6 and abs(dz) < 1e-6 else
                "level" if abs(dz) < 1e-6 * max(flat, 1.0) else "climb" if dz > 0 else "descent")
        seqs = (stops[k][4], stops[k + 1][4])
        check_ground = 0 < k < n_legs - 1
        if terrain[k] and terrain[k + 1] and flat > step and ground is not None:
            # the vehicle keeps its height above the ground, interpolated along the track
            t = np.linspace(0.0, 1.0, math.ceil(flat / step) + 1)
            la = lat[k] + t * (lat[k + 1] - lat[k])
            lo = lon[k] + t * (lon[k + 1] - lon[k])
            h = (stops[k][2] + t * (stops[k + 1][2] - stops[k][2])) + ground.amsl(la, lo)
            piece = frame(la, lo, h)
            for j in range(len(t) - 1):
                out.append(Leg(piece[j], piece[j + 1], k + 1, seqs, what, check_ground))
        else:
            out.append(Leg(a, b, k + 1, seqs, what, check_ground))
    return out


def _crown_violations(legs: list[Leg], stems: np.ndarray, radius: np.ndarray, bottom: np.ndarray,
                      top: np.ndarray, margin: float, ids: tuple[str, ...]
                      ) -> list[tuple[Leg, float, str]]:
    out: list[tuple[Leg, float, str]] = []
    if not legs or not len(stems):
        return out
    p0 = np.array([lg.start for lg in legs])
    p1 = np.array([lg.end for lg in legs])
    chunk = max(1, 2_000_000 // max(len(stems), 1))
    for s0 in range(0, len(legs), chunk):
        h = point_segment_distance_2d(p0[s0:s0 + chunk], p1[s0:s0 + chunk], stems)
        si, ti = np.nonzero(h < radius[None, :] + margin)
        if not si.size:
            continue
        si = si + s0
        d = segment_cylinder_distance(p0[si], p1[si], stems[ti], radius[ti], bottom[ti], top[ti])
        for k in np.flatnonzero(d < margin - 1e-9):
            t = int(ti[k])
            out.append((legs[int(si[k])], float(d[k]),
                        f"the crown of tree {ids[t]} (radius {radius[t]:g} m, top "
                        f"{top[t]:.2f} m AMSL)"))
    return out


def _ground_violations(legs: list[Leg], ground: Dem | SurveyGround, frame: _Frame, margin: float,
                       step: float) -> list[tuple[Leg, float, str]]:
    out: list[tuple[Leg, float, str]] = []
    geo = frame.geo
    for lg in legs:
        if not lg.ground_check:
            continue
        length = float(np.linalg.norm(lg.end[:2] - lg.start[:2]))
        t = np.linspace(0.0, 1.0, math.ceil(length / step) + 1)
        p = lg.start[None, :] + t[:, None] * (lg.end - lg.start)[None, :]
        lla = geo.to_geodetic(np.column_stack([p[:, 0], p[:, 1], np.zeros(len(t))]))
        try:
            z = ground.amsl(lla[:, 0], lla[:, 1])
        except OffTheMap as e:
            raise InputError(f"{e.message}, under leg {lg.number} (mission items "
                             f"{lg.items[0]} -> {lg.items[1]})", file=e.file, field=Option("dem")) from None
        gap = p[:, 2] - z
        k = int(np.argmin(gap))
        if gap[k] < margin - 1e-9:
            src = f"the DEM {ground.file}" if isinstance(ground, Dem) else "the surveyed ground"
            out.append((lg, float(gap[k]),
                        f"the ground ({src}: {z[k]:.2f} m AMSL at lat {lla[k, 0]:.7f}, "
                        f"lon {lla[k, 1]:.7f})"))
    return out


def crown_violations(mission: Mission, legs: list[Leg], frame: _Frame,
                     options: mi.ExportOptions) -> list[tuple[Leg, float, str]]:
    """Every leg closer than ``crown_margin`` to a tree: a solid cylinder of its crown radius
    from the ground (the survey's, else far below) to its crown top; (leg, distance, what)."""
    geo = mission.geo
    assert geo is not None and mission.heights is not None
    c = mi.field_crowns(mission, options)
    stems, bottom = crown_cylinders(geo, frame, c)
    return _crown_violations(legs, stems[:, :2], c.radius, bottom, stems[:, 2],
                             options.crown_margin, c.ids)


def crown_cylinders(geo: GeoRef, frame: _Frame, crowns: mi.Crowns) -> tuple[np.ndarray, np.ndarray]:
    """The crowns in the check's frame: (k, 3) crown tops and (k,) the ground under each
    (-inf where the survey gives none)."""
    lla = geo.to_geodetic(crowns.tops)
    tops = frame(lla[:, 0], lla[:, 1], lla[:, 2])
    bottom = np.full(len(tops), -np.inf)
    if crowns.ground is not None:
        known = ~np.isnan(crowns.ground)
        under = np.column_stack([crowns.tops[known, :2], crowns.ground[known]])
        bottom[known] = geo.to_geodetic(under)[:, 2]
    return tops, bottom


def sortie_violations(plan: Plan, sm: mi.SortieMission, options: mi.ExportOptions,
                      ground: Dem | SurveyGround | None = None) -> list[Violation]:
    """Every leg of one exported sortie closer than ``crown_margin`` to a crown or the ground."""
    m = plan.mission
    geo, h = m.geo, m.heights
    assert geo is not None and h is not None
    frame = _Frame(geo)
    step = 1.0
    if isinstance(ground, Dem):
        px = ground.pixel * (111_000.0 if ground.crs.is_geographic else 1.0)
        step = max(min(step, px / 2.0), 0.05)
    legs = flown_legs(sm, options, frame, ground, step)
    found = crown_violations(m, legs, frame, options)
    if ground is not None:
        found += _ground_violations(legs, ground, frame, options.crown_margin, step)
    worst: dict[tuple[int, str], tuple[Leg, float, str]] = {}
    for lg, dist, what in found:  # one per leg and obstacle (a sampled leg has pieces)
        key = (lg.number, what)
        if key not in worst or dist < worst[key][1]:
            worst[key] = (lg, dist, what)
    out: list[Violation] = []
    for lg, dist, what in sorted(worst.values(), key=lambda v: (v[2], v[0].number)):
        prev = out[-1] if out else None
        if prev is not None and prev.obstacle == what and prev.legs[-1].number + 1 == lg.number:
            out[-1] = Violation(sm.drone, sm.sortie, (*prev.legs, lg), min(prev.distance, dist),
                                what)
        else:
            out.append(Violation(sm.drone, sm.sortie, (lg,), dist, what))
    return sorted(out, key=lambda v: v.legs[0].number)


def check_clearance(plan: Plan, missions: list[mi.SortieMission], options: mi.ExportOptions) -> None:
    """Raise InfeasibleError when any exported leg passes closer than the margin to a crown or
    to the ground."""
    ground = ground_model(plan, options)
    bad: list[Violation] = []
    for sm in missions:
        bad += sortie_violations(plan, sm, options, ground)
    if not bad:
        return
    shown = "; ".join(str(v) for v in bad[:3])
    more = f" (and {len(bad) - 3} more)" if len(bad) > 3 else ""
    from .unsafe import unsafe_columns

    m = plan.mission
    columns = unsafe_columns(m, options)
    trees = ", ".join(m.ids[u.target] for u in columns[:10]) + (
        f" and {len(columns) - 10} more" if len(columns) > 10 else "")
    crowns = ("each tree's crown size (crown_radius or crown_diameter column), or a smaller "
              f"--crown-radius (default {mi.DEFAULT_CROWN_RADIUS:g} m) if the crowns are narrower")
    fix = (f"The spray columns of {len(columns)} tree(s) ({trees}) pass beside a taller crown, "
           f"which no transit altitude can clear: plan with {mention('unsafe_trees')} skip "
           f"to leave them out (they stay obstacles), or give {crowns}" if columns else
           f"Give {crowns}")
    raise InfeasibleError(
        f"unsafe to fly, not exported: {len(bad)} place(s) closer than the "
        f"{options.crown_margin:g} m margin to a crown or the ground: {shown}{more}. {fix}")
