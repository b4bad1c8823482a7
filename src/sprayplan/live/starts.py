"""A flying drone's start for the in-flight re-planner (``sim.replan.Start``), in either
upload mode: the trees it was to spray, and where, when and with what battery and tank it
is done with the part of its mission it keeps."""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..sim import fleet_view as fv
from ..sim.replan import Start

if TYPE_CHECKING:
    from .control import MissionControl, _Drone


def planned_trees(mc: MissionControl, st: _Drone) -> list[int]:
    """The unsprayed trees drone st was going to spray: its mission's, then its queue's."""
    out = [x for x in (st.upload.targets if st.upload else ()) if x not in mc.sprays]
    return out + [x for s in st.queue for x in s if x not in mc.sprays]


def kept_start(mc: MissionControl, st: _Drone, t: float, kept: list[int], done: float,
               planned: list[int], busy: set[int], *, low: bool = False) -> Start:
    """The start, at a re-plan at t, of drone st that keeps ``kept`` (its mission's targets
    up to the take-over tree, whose spray is over at ``done``); those not yet sprayed join
    ``busy``. ``low``: it flies home after them for a swap (it starts full at the base)."""
    m = mc.mission
    d = m.drones[st.k]
    e, c = fv.endurance(d), fv.tank(d)
    fresh = [x for x in kept if x not in mc.sprays]
    busy.update(fresh)
    rest = [x for x in planned if x not in busy]
    if low:  # home after the last kept tree (the real turn there), then a swap
        ready = done + float(mc._legs(st.k, kept)[-1]) + fv.swap_time(d)
        return Start(st.k, ready, 0, mc.fp[0].copy(), e, c, 1.0, rest, ready)
    b = st.battery - (done - st.leg_t0)
    now, agrees = mc._battery(st, t)
    if not agrees:
        # plan on the report's lower bound less one percent, its resolution: the battery
        # check's later lower bounds then never call this plan short
        b = min(b, now - (done - t) - e / 100.0)
    tank = st.tank - float(sum(mc.dose[x] for x in fresh))
    node = kept[-1] + 1
    heading = m.turn_extra(st.k, [0, *(x + 1 for x in kept)])[1]
    return Start(st.k, done, node, mc.fp[node].copy(), b, tank, 1.0, rest, done,
                 heading=heading)
