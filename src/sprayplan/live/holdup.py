"""Re-planning in flight by hold, upload, resume (``FlyOptions.upload = "hold"``, the default).

A new mission goes to a vehicle only while it holds: every drone in the air that still has
a tree ahead is first stopped (BRAKE: the flight controller decelerates along its leg and
holds where it comes to rest; a drone spraying a tree is stopped when that spray is over),
then the unsprayed trees are re-planned from where the drones will go on, the new missions
are uploaded and read back, all vehicles at once, and only then is each drone set to the
item it was flying to (MAV_CMD_DO_SET_MISSION_CURRENT) and resumed (AUTO). A drone always
goes on along the leg it was stopped on (the same items in the new mission, so the same
clearance-checked path) and the new mission replaces what comes after that leg's tree.

A drone whose new mission is refused or reads back different is never resumed: it is sent
home (RTL) from where it holds and its trees go to the others; so is one whose battery no
longer covers its leg's tree, the way home and the reserve when the RTL from the hold is
the shorter way (a low-battery decision the re-plan came late for). The record gets the leg
cut where the drone came to rest (its last report before it resumes), a ``hold`` segment,
and a leg from that point at rest to the tree (the checker times it from rest, as the
emulator flies it).
"""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InfeasibleError
from ..mission import Mission
from ..sim import fleet_view as fv
from ..sim.check import AIR_POINT_EPS
from ..sim.engine import ReplanRecord
from ..sim.replan import Start, replan
from ._mav import ML
from .emulator import COPTER_MODES
from .link import LinkError, command_all
from .sorties import Upload, base_sortie
from .starts import kept_start, planned_trees

if TYPE_CHECKING:
    from .control import MissionControl, _Drone

REST_SPEED = 0.05  # m/s: a vehicle reporting less is at rest
HOLD_VEHICLE_TIMEOUT = 15.0  # vehicle seconds a stop, or a step of an upload, may take
STOP_S = 3.0  # vehicle seconds of a stop from cruise to rest, and the resume
UPLOAD_WALL = 0.2  # wall seconds the uploads and read-backs of a hold take, about


def leg_index(st: _Drone) -> int | None:
    """Index in its mission's targets of the tree whose leg it flies (or will fly once the
    spray in progress is over); None when only the flight home is left."""
    up = st.upload
    if up is None:
        return None
    i = st.next_idx
    if st.hold is not None or st.arrived is not None:
        x = st.hold[0] if st.hold is not None else st.arrived[0]  # type: ignore[index]
        i = up.targets.index(x) + 1
    return i if i < len(up.targets) else None


def rest_leg_time(mission: Mission, k: int, a: int | None, p: np.ndarray, b: int) -> float:
    """Seconds drone k takes from rest at ``p``, a point in the air on its leg from node
    ``a`` to node ``b``, on to ``b``: the flight controller flies the corners left of that
    leg (``Mission.legs``: the climb above ``a``, the level part, the descent to ``b``), each
    in its ``travel_time``; off that shape (or ``a`` None), the straight flight from ``p``."""
    d = mission.drones[k]
    fp = np.asarray(mission.flight_points, dtype=np.float64)
    shapes = mission.legs
    if a is None or shapes is None or a == b:
        return float(d.travel_time(p, fp[b]))
    pts = shapes.path(a, b)
    on = None
    for q in range(1, len(pts)):  # the last part of the leg the point is on
        u, w = pts[q - 1], pts[q] - pts[q - 1]
        lam = float(np.clip(np.dot(p - u, w) / max(float(np.dot(w, w)), 1e-18), 0.0, 1.0))
        if np.linalg.norm(u + lam * w - p) <= AIR_POINT_EPS:
            on = q
    if on is None:
        return float(d.travel_time(p, fp[b]))
    way = [np.asarray(p, dtype=np.float64), *pts[on:-1], fp[b]]
    return float(sum(float(d.travel_time(way[q - 1], way[q])) for q in range(1, len(way))))


def from_here(mc: MissionControl, st: _Drone, b: int) -> float:
    """Seconds drone st, at rest at its point in the air, takes to node ``b``: along the
    rest of its leg when ``b`` is the node that leg flies to (``rest_leg_time``)."""
    up, i = st.upload, st.next_idx
    a = None
    if up is not None and i < len(up.targets) and up.targets[i] + 1 == b:
        a = up.targets[i - 1] + 1 if i else 0
    return rest_leg_time(mc.mission, st.k, a, st.point, b)


def taking_off(st: _Drone) -> bool:
    """On the leg from the base to its first tree: it is not stopped for an upload (a stop
    in the climb above the base is no point its take-off resumes from as planned)."""
    return st.phase == "air" and st.node == 0 and st.next_idx == 0 and st.hold is None \
        and st.arrived is None


def hold_allowance(mc: MissionControl) -> float:
    """Vehicle seconds a hold is expected to last: the longest of the recent ones; before
    any, a stop and the re-plan's budget and the uploads' wall time at the clock's speed
    (at 30 times real speed a tenth of a wall second is 3 s of flight)."""
    first = STOP_S + (mc.opt.budget + UPLOAD_WALL) * mc.clock.scale
    return max(mc._holds[-8:], default=first)


def _at_rest(msg: object) -> bool:
    v = [float(getattr(msg, f)) / 100.0 for f in ("vx", "vy", "vz")]
    return math.sqrt(sum(x * x for x in v)) < REST_SPEED


def stop_all(mc: MissionControl, drones: list[_Drone]) -> list[_Drone]:
    """BRAKE each drone (one spraying once its spray is over) and wait until it reports rest;
    its leg is cut where it stopped and it enters the ``hold`` phase. Returns those holding."""
    brake = COPTER_MODES["BRAKE"]
    waiting = {st.k: st for st in drones}
    sent: dict[int, float] = {}  # drone -> wall time the BRAKE went
    mode_at: dict[int, float] = {}  # drone -> vehicle time its BRAKE was acknowledged
    t_start = {st.k: st.link.vehicle_time() for st in drones}
    held: list[_Drone] = []
    c0 = mc.clock.now()
    mc._draining = True  # no battery decisions while it stops: the re-plan takes them
    try:
        while waiting:
            for st in list(waiting.values()):
                if st.k not in sent and st.hold is None and st.arrived is None:
                    st.link.send_command(ML.MAV_CMD_DO_SET_MODE,
                                         ML.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, brake)
                    sent[st.k] = time.perf_counter()
                elif st.k in sent and st.k not in mode_at \
                        and time.perf_counter() - sent[st.k] > 0.3:
                    st.link.send_command(ML.MAV_CMD_DO_SET_MODE,
                                         ML.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, brake,
                                         confirmation=1)
                    sent[st.k] = time.perf_counter()
            first = True
            for o in mc.drones:  # every link read (its reports queued), so none looks silent
                if o.alive and o.k not in waiting:
                    try:
                        o.link.pump()
                    except (OSError, ConnectionError):
                        pass
            for st in list(waiting.values()):
                try:
                    st.link.pump(wait=0.002 if first else 0.0)
                except (OSError, ConnectionError) as e:
                    mc.fail(st.k, f"link error: {e}")
                first = False
                while st.link.events and st.alive and st.k in waiting:
                    t, msg = st.link.events.popleft()
                    kind = msg.get_type()
                    if kind == "COMMAND_ACK" and int(msg.command) == ML.MAV_CMD_DO_SET_MODE \
                            and st.k in sent and st.k not in mode_at:
                        if int(msg.result) != ML.MAV_RESULT_ACCEPTED:
                            mc._home(st, t, "refused BRAKE")
                            break
                        mode_at[st.k] = t
                        mc.mode_rtts.append(time.perf_counter() - sent[st.k])
                    mc._handle(st, t, msg)
                    if kind == "GLOBAL_POSITION_INT" and st.k in mode_at and t >= mode_at[st.k] \
                            and _at_rest(msg) and st.phase == "air":
                        mc._cut(st, t)  # the leg (or a spray the stop cut) ends here
                        st.phase = "hold"
                        held.append(st)
                        waiting.pop(st.k)
                if not st.alive or st.phase != "air":
                    waiting.pop(st.k, None)
                    continue
                late_v = st.link.vehicle_time() - t_start[st.k] > HOLD_VEHICLE_TIMEOUT
                # silence by the other vehicles' clocks (all links were just read, so a
                # loaded ground station takes no one for silent) and by ours since it was
                # last heard (each link's clock has its own offset, kept while it is armed:
                # under load they may differ); by ours alone when no other is heard
                others = [o.link.vehicle_time() for o in mc.drones
                          if o.alive and o is not st and o.link.t.heard is not None]
                heard = st.link.t.heard
                since = mc.clock.now() - (c0 if heard is None else max(heard, c0))
                gap = min(max(others) - st.link.vehicle_time(), since) if others else \
                    mc.clock.now() - c0
                silent = gap > min(mc.opt.link_timeout, HOLD_VEHICLE_TIMEOUT) and (
                    bool(others) or gap / mc.clock.scale > 1.0)
                if st.k in waiting and (late_v or silent):
                    waiting.pop(st.k, None)
                    if late_v:
                        mc._home(st, st.link.vehicle_time(), "no stop (BRAKE) within "
                                 f"{HOLD_VEHICLE_TIMEOUT:g} s")
                    else:
                        mc._drain(st)
                        mc._lose(st, f"silent for {gap:.1f} s while it was to stop")
    finally:
        mc._draining = False
    return [st for st in held if st.alive and st.phase == "hold"]


def rest_point(mc: MissionControl, st: _Drone) -> None:
    """The point a drone stopped in the air holds: the last position it reported before it
    resumes. The report that counted as rest (slower than ``REST_SPEED``) may have come a
    moment before the vehicle was still, so the stopped leg is made to end here: the leg it
    resumes starts where it really did."""
    last = st.segments[-1] if st.segments else None
    if st.node is not None or st.lla is None or last is None or last.kind != "fly" \
            or last.node1 is not None or _moved(last.p1, st.point):
        return  # at a node (its point is the node's), or no stopped leg to end there
    p = mc._position(st)
    if _moved(p, st.point, REST_SPEED * 1.0):
        return  # more than a second at rest speed: not the end of its stop; the stop's point
    last.p1, st.point = p.copy(), p.copy()


def _moved(a: np.ndarray, b: np.ndarray, within: float = 1e-9) -> bool:
    return bool(np.linalg.norm(np.asarray(a, dtype=np.float64) - b) > within)


def resume_all(mc: MissionControl, jobs: list[tuple[_Drone, Upload]]) -> None:
    """Set each holding drone's current item (the one it flies to) and resume AUTO; the hold
    is recorded up to the acknowledgement. A drone that refuses is sent home."""
    if not jobs:
        return
    cur = [int(st.link.t.current or 1) for st, _ in jobs]
    # each within the hold's bound (the others hold meanwhile, their batteries draining)
    res = command_all([(st.link, ML.MAV_CMD_DO_SET_MISSION_CURRENT, [float(c)])
                       for (st, _), c in zip(jobs, cur, strict=True)],
                      timeout=HOLD_VEHICLE_TIMEOUT)
    go = []
    for (st, up), r in zip(jobs, res, strict=True):
        if r != ML.MAV_RESULT_ACCEPTED:
            mc._home(st, st.link.vehicle_time(), "refused (or did not acknowledge) its current item")
        else:
            go.append((st, up))
    res = command_all([(st.link, ML.MAV_CMD_DO_SET_MODE,
                        [float(ML.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(COPTER_MODES["AUTO"])])
                       for st, _ in go], timeout=HOLD_VEHICLE_TIMEOUT)
    for (st, up), r in zip(go, res, strict=True):
        if r != ML.MAV_RESULT_ACCEPTED:
            mc._home(st, st.link.vehicle_time(), "refused (or did not acknowledge) AUTO")
            continue
        t = st.link.reply_time
        # what it sent before the acknowledgement's time is of the hold; from that time on
        # (the item it resumes on may be reported reached at once) of the flight resumed
        mc._drain(st, until=t - 1e-6)
        if not st.alive or st.phase != "hold":
            mc.note(t, "resume", st.k, f"drone {st.k + 1} not resumed: it is {st.phase}")
            continue
        rest_point(mc, st)
        t0 = st.leg_t0
        mc._seg(st, "hold", t0, max(t, t0), st.point, st.point, st.node, st.node)
        mc._holds.append(max(0.0, t - t0))
        st.phase, st.leg_t0, st.upload, st.since = "air", max(t, t0), up, max(t, t0)
        mc.note(t, "resume", st.k, f"drone {st.k + 1} resumed (AUTO) at item {st.link.t.current}"
                f" after holding {t - t0:.1f} s")


def home_now(mc: MissionControl, st: _Drone, t: float, kept: list[int], done: float
             ) -> str | None:
    """Why drone st, holding at t, should fly home from there (RTL) rather than resume: its
    battery (``MissionControl._battery``) does not cover the tree of its leg, done at
    ``done``, the flight home from it (as flown) and the reserve, and the RTL from where it
    holds is the shorter way home. None: it resumes."""
    d = mc.mission.drones[st.k]
    have, _ = mc._battery(st, t)
    on = (done - t) + float(mc._legs(st.k, kept)[-1])
    if have >= on + fv.reserve(d):
        return None
    rtl = fv.rtl_time(mc.mission, st.k, st.point)
    if rtl >= on:
        return None  # no shorter way home: it finishes that tree, then flies home
    return (f"battery {have:.0f} s is below the {on + fv.reserve(d):.0f} s that "
            f"{mc.mission.label(kept[-1])}, the flight home from it and the reserve need; "
            f"home from where it holds ({rtl:.0f} s)")


def still_covered(mc: MissionControl, jobs: list[tuple[_Drone, Upload]], forced: set[int]
                  ) -> list[tuple[_Drone, Upload]]:
    """The holding drones to resume: each one's reports since the re-plan read (a battery
    drop while it held, reported during the uploads), those whose battery no longer covers
    the tree of their leg, the flight home from it and the reserve (``home_now``, with the
    resume's own round trips allowed) sent home from where they hold instead."""
    out = []
    for st, up in jobs:
        mc._drain(st)  # holding: its reports update the record, no decision acts on them
        if not st.alive or st.phase != "hold":
            continue
        i = st.next_idx
        if i >= len(up.targets):
            out.append((st, up))
            continue
        x = up.targets[i]
        t = st.link.vehicle_time()
        done = t + STOP_S + mc.staleness() + from_here(mc, st, x + 1) + float(mc.tau[x])
        short = home_now(mc, st, t, list(up.targets[:i + 1]), done)
        if short is None:
            out.append((st, up))
            continue
        mc._low.pop(st.k, None)
        mc._home(st, t, short + " (its battery reported while it held)")
        forced.add(st.k)
        mc._pending.append(f"drone {st.k + 1} low battery")
    return out


def replan_hold(mc: MissionControl, why: str, forced: set[int], wall0: float) -> bool:
    """One re-plan by hold, upload, resume (see the module doc). False: try again."""
    m = mc.mission
    for st in mc.drones:
        mc._drain(st)
    t = max(st.link.vehicle_time() for st in mc.drones)
    stop: list[_Drone] = []
    for st in mc.drones:
        if not st.alive or st.phase != "air" or st.k in forced:
            continue  # (a lost drone is out of the plan: never stopped)
        heard = st.link.t.heard
        if heard is None or (mc.clock.now() - heard) / mc.clock.scale > 1.0:
            forced.add(st.k)  # no upload to a drone out of touch: it keeps its mission
            continue
        if taking_off(st):
            forced.add(st.k)  # it keeps its sortie (low on battery it was sent home)
            continue
        if leg_index(st) is not None:
            stop.append(st)
    held = stop_all(mc, stop)
    for st in mc.drones:  # what the others reported meanwhile
        mc._drain(st)
    t = max([t] + [st.link.vehicle_time() for st in mc.drones])
    allow = hold_allowance(mc)
    starts: list[Start] = []
    keep: dict[int, list[int]] = {}
    lows: set[int] = set()
    busy: set[int] = set().union(*mc.quarantine.values())
    for st in mc.drones:
        if not st.alive or st.phase == "lost":
            continue
        planned = planned_trees(mc, st)
        if st.phase == "hold" and st.upload is not None:
            up = st.upload
            i = st.next_idx
            if i >= len(up.targets) or up.targets[i] in mc.sprays:
                why_home = "nothing left ahead" if i >= len(up.targets) else \
                    f"{m.label(up.targets[i])}, the tree it flies to, was sprayed by drone " \
                    f"{mc.sprays[up.targets[i]].drone + 1} meanwhile"
                mc._home(st, st.link.vehicle_time(), why_home)
                forced.add(st.k)
                if st.alive:  # full at the base after its RTL and a swap
                    starts.append(mc._base_start(st, t, planned, busy))
                continue
            x = up.targets[i]
            t_go = t + allow
            done = t_go + from_here(mc, st, x + 1) + float(mc.tau[x])
            kept = list(up.targets[:i + 1])
            short = home_now(mc, st, t, kept, done)
            if short is not None:  # (a low-battery decision taken late: it flew on since)
                mc._low.pop(st.k, None)
                mc._home(st, st.link.vehicle_time(), short)
                forced.add(st.k)
                if st.alive:
                    starts.append(mc._base_start(st, t, planned, busy))
                continue
            keep[st.k] = kept
            low = mc._low.pop(st.k, None) is not None  # low battery: home after that tree
            if low:
                lows.add(st.k)
            starts.append(kept_start(mc, st, t, kept, done, planned, busy, low=low))
            continue
        starts.append(mc._base_start(st, t, planned, busy))
    pool = [x for x in range(m.n) if x not in mc.sprays and x not in busy]
    res = replan(m, t, starts, pool, budget=mc.opt.budget, rounds=mc.opt.rounds,
                 seed=mc.opt.seed * 1_000_003 + len(mc.replans))
    ok = True
    uploads: list[tuple[_Drone, Upload]] = []
    resume: list[tuple[_Drone, Upload]] = []
    for s, dp in zip(starts, res.plans, strict=True):
        st = mc.drones[s.drone]
        st.queue = [list(q) for q in dp.sorties]
        if st.k not in keep or not st.alive or st.upload is None or st.phase != "hold":
            continue
        kept, old = keep[st.k], st.upload
        more = [] if st.k in lows else list(dp.first)
        if st.k in lows:
            st.queue = [list(q) for q in ([dp.first] if dp.first else []) + dp.sorties]
        try:
            up = base_sortie(m, st.k, kept + more, mc.export)
        except InfeasibleError as e:
            mc.note(t, "clearance", st.k, f"drone {st.k + 1}: {e}; it finishes its sortie as "
                    "it is")
            resume.append((st, old))
            forced.add(st.k)
            ok = False
            continue
        end = old.arrive[len(kept) - 1]
        if up.items[:end + 1] != old.items[:end + 1]:
            mc.note(t, "upload", st.k, f"drone {st.k + 1}: the new mission would change the "
                    "leg it holds on; it finishes its sortie as it is")
            resume.append((st, old))
            forced.add(st.k)
            ok = False
            continue
        if up.items == old.items:
            resume.append((st, old))
        else:
            uploads.append((st, up))
    verified = mc._upload_all(uploads, t, retries=1, timeout=HOLD_VEHICLE_TIMEOUT)
    for (st, up), good in zip(uploads, verified, strict=True):
        if good:
            resume.append((st, up))
            mc._took.append(max(0.0, st.link.reply_time - t))
        else:
            # never resumed on a mission not verified: home from where it holds, out
            mc.fail(st.k, "its new mission could not be uploaded and verified while it held",
                    listening=True)
            ok = False
    resume = still_covered(mc, resume, forced)
    try:
        resume_all(mc, resume)
    except LinkError as e:  # pragma: no cover - command_all does not raise
        mc.note(t, "resume", None, str(e))
    latency = time.perf_counter() - wall0
    mc.latencies.append(latency)
    positions = {s.drone: [float(v) for v in s.point] for s in starts}
    mc.replans.append(ReplanRecord(t, latency, res.makespan, len(pool), res.unserved,
                                   res.rounds, res.moves, res.plans, positions))
    mc.unserved = list(res.unserved)
    msg = (f"re-plan ({why}): {len(pool)} trees for {len(starts)} drones, completion "
           f"{res.makespan:.1f} s; {len(held)} held, {len(uploads)} uploads; decision, "
           f"hold, uploads and resume {latency * 1000:.0f} ms")
    if res.unserved:
        msg += f"; {len(res.unserved)} trees no drone left can reach: unserved"
    mc.note(t, "replan", None, msg, latency=latency, makespan=res.makespan)
    if mc.feed is not None:
        mc.feed.write({"type": "replan", "t": t, "unserved": list(res.unserved),
                       "plans": [{"drone": p.drone, "first": p.first, "sorties": p.sorties}
                                 for p in res.plans]})
    return ok
