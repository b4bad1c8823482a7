"""The mission items ``sprayplan fly`` uploads: the exporter's, each through the clearance
check first.

A sortie is exactly the exporter's (``export.items.sortie_mission``), checked for the
vehicle's capacity and by the export's clearance check (crowns and ground) before it is
uploaded; a re-planned sortie is the exporter's sortie over the trees the drone keeps and
its new ones, so every leg it flies has been checked. Each item's role (the arrive, hold and
sprayer-off items of each tree) is kept so that progress reports can be read as trees
sprayed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InfeasibleError
from ..export import clearance as cl
from ..export import items as mi
from ..mission import Mission
from ..plan import Plan
from .link import to_mission_int


@dataclass(frozen=True)
class Upload:
    """A mission ready to upload: MISSION_ITEM_INT fields (item 0 is home), the targets in
    order, and for each target the sequence numbers of its arrive, hold and sprayer-off items."""

    drone: int
    items: tuple[dict[str, object], ...]
    targets: tuple[int, ...]
    arrive: tuple[int, ...]
    hold: tuple[int, ...]
    off: tuple[int, ...]
    open_start: bool


def _one_sortie_plan(mission: Mission, drone: int, targets: list[int]) -> Plan:
    sorties: list[list[list[int]]] = [[] for _ in range(mission.m)]
    sorties[drone] = [list(targets)]
    return Plan.from_sorties(mission, sorties)


def _spray_on(it: mi.Item, options: mi.ExportOptions) -> bool:
    if it.command == mi.DO_SET_SERVO:
        return int(it.params[0]) == options.servo and int(it.params[1]) == options.pwm_on
    return it.command == mi.DO_SPRAYER and it.params[0] == 1.0


def _upload(drone: int, home: tuple[float, float, float], items: list[mi.Item],
            targets: tuple[int, ...], options: mi.ExportOptions, open_start: bool) -> Upload:
    home_item = mi.Item(mi.NAV_WAYPOINT, mi.FRAME_GLOBAL, (0.0, 0.0, 0.0, 0.0), *home)
    seqd = [to_mission_int(0, home_item)] + [to_mission_int(s, it)
                                             for s, it in enumerate(items, start=1)]
    arrive: list[int] = []
    hold: list[int] = []
    off: list[int] = []
    for s, it in enumerate(items, start=1):
        if _spray_on(it, options):
            arrive.append(max(q for q in range(1, s) if items[q - 1].command < 100))
            hold.append(next(q for q in range(s + 1, len(items) + 1) if items[q - 1].command < 100))
            off.append(hold[-1] + 1)
    if len(arrive) != len(targets):
        raise InfeasibleError(f"drone {drone + 1}: the mission has {len(arrive)} spray patterns "
                              f"for {len(targets)} trees")
    return Upload(drone, tuple(seqd), targets, tuple(arrive), tuple(hold), tuple(off), open_start)


def base_sortie(mission: Mission, drone: int, targets: list[int],
                options: mi.ExportOptions) -> Upload:
    """A sortie from the base: the exporter's items, capacity and clearance checked."""
    plan = _one_sortie_plan(mission, drone, targets)
    sm = mi.sortie_mission(plan, drone, 0, options)
    mi.check_capacity([sm], options)
    if options.dem is not None:
        cl.check_clearance(plan, [sm], options)
    else:
        bad = violations(plan, sm, options, open_start=False)
        if bad:
            raise InfeasibleError(f"drone {drone + 1}: unsafe to fly, not uploaded: "
                                  f"{len(bad)} leg(s) closer than {options.crown_margin:g} m "
                                  f"to a crown or the ground: {bad[0]}")
    return _upload(drone, sm.home, list(sm.items), sm.targets, options, False)


_GROUND: dict[int, tuple[Mission, object]] = {}


def _ground(plan: Plan, options: mi.ExportOptions) -> object:
    """The export's ground model, built once per mission."""
    key = id(plan.mission)
    hit = _GROUND.get(key)
    if hit is None or hit[0] is not plan.mission or options.dem is not None:
        hit = (plan.mission, cl.ground_model(plan, options))
        _GROUND[key] = hit
    return hit[1]


def prepare(plan: Plan, options: mi.ExportOptions) -> None:
    """Build the clearance check's ground model for ``plan``'s mission ahead of use."""
    if options.dem is None and plan.mission.geo is not None and plan.mission.heights is not None:
        _ground(plan, options)


def _ground_violations(legs: list[cl.Leg], ground: object, frame: cl._Frame, margin: float,
                       step: float = 1.0) -> list[tuple[cl.Leg, float, str]]:
    """clearance._ground_violations with one ground look-up for all legs (it makes one per
    leg, ~20 ms each with the surveyed ground): every checked leg sampled at most ``step``
    metres apart must stay ``margin`` above the ground."""
    todo = [lg for lg in legs if lg.ground_check]
    if not todo:
        return []
    pts, owner = [], []
    for i, lg in enumerate(todo):
        length = float(np.linalg.norm(lg.end[:2] - lg.start[:2]))
        t = np.linspace(0.0, 1.0, int(np.ceil(length / step)) + 1)
        pts.append(lg.start[None, :] + t[:, None] * (lg.end - lg.start)[None, :])
        owner.append(np.full(len(t), i))
    p = np.vstack(pts)
    who = np.concatenate(owner)
    geo = frame.geo
    lla = geo.to_geodetic(np.column_stack([p[:, 0], p[:, 1], np.zeros(len(p))]))
    z = ground.amsl(lla[:, 0], lla[:, 1])  # type: ignore[attr-defined]
    gap = p[:, 2] - z
    out: list[tuple[cl.Leg, float, str]] = []
    for i, lg in enumerate(todo):
        g = gap[who == i]
        k = int(np.argmin(g))
        if g[k] < margin - 1e-9:
            out.append((lg, float(g[k]), f"the ground ({z[who == i][k]:.2f} m AMSL)"))
    return out


def violations(plan: Plan, sm: mi.SortieMission, options: mi.ExportOptions,
               open_start: bool) -> list[str]:
    """The export's clearance check of one sortie's items (its flown legs against every crown
    and the ground). ``open_start``: the first waypoint is where the drone hovers, so the
    exporter's take-off leg from the base (which it does not fly) is left out."""
    m = plan.mission
    geo, h = m.geo, m.heights
    assert geo is not None and h is not None
    frame = cl._Frame(geo)
    ground = _ground(plan, options)
    legs = [lg for lg in cl.flown_legs(sm, options, frame, ground)  # type: ignore[arg-type]
            if lg.number > 1 or not open_start]
    found = cl.crown_violations(m, legs, frame, options)
    if ground is not None:
        found += _ground_violations(legs, ground, frame, options.crown_margin)
    return [f"leg {lg.number} (items {lg.items[0]}-{lg.items[1]}) {d:.2f} m from {what}"
            for lg, d, what in found]
