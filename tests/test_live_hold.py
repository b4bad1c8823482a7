"""Re-plans in flight by hold, upload, resume (``upload="hold"``): no mission ever reaches a
vehicle flying in AUTO, against the emulator over UDP on 127.0.0.1."""

from __future__ import annotations

import threading
from typing import Any

import numpy as np
import pytest

from sprayplan import validate
from sprayplan.fleet import Drone
from sprayplan.io import read_mission
from sprayplan.live import Faults, FlyOptions, ScaledClock, holdup
from sprayplan.live.emulator import COPTER_MODES
from sprayplan.options import MissionOptions
from sprayplan.plan import Plan

from .geo_data import BASE_L93, l93_csv, survey
from .test_live import COLUMNS, SCALE, _assert_every_tree_once, _fly

DRONE = Drone(speed=5.0, endurance=250.0, reserve=30.0, swap_time=20.0, motion="vehicle")
AUTO, BRAKE, RTL = COPTER_MODES["AUTO"], COPTER_MODES["BRAKE"], COPTER_MODES["RTL"]


@pytest.fixture(scope="module")
def plan(tmp_path_factory: pytest.TempPathFactory) -> Plan:
    f = tmp_path_factory.mktemp("hold") / "trees.csv"
    f.write_text(l93_csv(survey(12, seed=7, spacing=4.0)))
    m = read_mission(f, MissionOptions(crs="EPSG:2154", columns=COLUMNS, base=BASE_L93,
                                       fleet=[DRONE] * 3, spray_time=2.0))
    ids = [int(x) for x in np.argsort(np.arctan2(m.targets[:, 1], m.targets[:, 0]))]
    return validate(Plan.from_sorties(m, [[ids[0:4]], [ids[4:8]], [ids[8:12]]]))


def test_a_replan_during_a_leg_holds_uploads_and_resumes(
        plan: Plan, monkeypatch: pytest.MonkeyPatch) -> None:
    """Drone 2 is failed mid-sortie (by the operator, 45 s into its sortie: a fault's time
    is the emulator's from its start, and the ground checks before the launches take a
    varying time under load): the others are stopped (BRAKE), get their new missions
    while they hold, then resume (AUTO). The emulators refuse any upload in AUTO in the air
    (none came), and the log, with its hold segments, passes the history checker."""
    _fail_after_launch(monkeypatch, 1, 45.0)
    strict = [Faults(strict_uploads=True), Faults(strict_uploads=True),
              Faults(strict_uploads=True)]
    mc, vs, h = _fly(plan, strict, upload="hold")
    assert all(not v.auto_uploads for v in vs)
    airborne = [u for v in vs for u in v.uploads if u[1]]
    assert airborne, _story(mc)
    for v in vs:  # each upload in the air came between a BRAKE and the next AUTO
        for t, air, _, _ in v.uploads:
            if air:
                before = [mode for tm, mode in v.modes if tm <= t]
                assert before and before[-1] == BRAKE, (v.drone, t, v.modes)
    holds = [s for segs in h.segments for s in segs if s.kind == "hold"]  # type: ignore[attr-defined]
    assert holds and all(s.t1 >= s.t0 for s in holds)
    assert any(e["type"] == "resume" for e in mc.log)
    _assert_every_tree_once(plan, mc, vs, h)


def test_a_refused_upload_while_holding_never_resumes(plan: Plan) -> None:
    """Drone 1's upload is refused while it holds (the operator took drone 3 out): it is
    never resumed on an unverified mission but sent home (RTL) from where it holds, and
    drone 2 sprays the rest."""
    mc, vs, h = _fly(plan, [Faults(refuse_in_air=99), Faults(), Faults()],
                     operator=[(50.0, "fail 3")], upload="hold")
    v = vs[0]
    assert v.holds, "drone 1 was never stopped"
    after = [mode for t, mode in v.modes if t >= v.holds[0][0]]
    assert after[0] == BRAKE and AUTO not in after and RTL in after, v.modes
    assert 0 in mc.failed
    assert any("while it held" in e["message"] for e in mc.log)
    rep_sprays = {x for x, _, t1 in v.sprays if t1 > v.holds[0][0]}
    assert not rep_sprays  # nothing sprayed on the way home
    _assert_every_tree_once(plan, mc, vs, h)


def test_two_failures_with_holds_spray_every_tree_once(plan: Plan) -> None:
    """A crash and a battery drop: every tree sprayed exactly once, no upload in AUTO."""
    mc, vs, h = _fly(plan, [Faults(strict_uploads=True, battery_drop=(40.0, 30.0)),
                            Faults(strict_uploads=True, crash_at=60.0),
                            Faults(strict_uploads=True)], upload="hold")
    assert all(not v.auto_uploads for v in vs)
    assert any(e["type"] in ("battery", "home") and e["drone"] == 0 for e in mc.log)
    assert mc.replans
    _assert_every_tree_once(plan, mc, vs, h)


def _low_decision(plan: Plan, have: float) -> str:
    """What ``_low_hold`` decides for drone 1 holding at its first tree's spray point with
    ``have`` seconds of battery: "after" (home after the next tree) or "rtl" (home now)."""
    from types import SimpleNamespace

    from sprayplan.live.control import MissionControl, _Drone

    m = plan.mission
    mc = MissionControl.__new__(MissionControl)
    mc.mission, mc.feed, mc.log, mc._holds, mc._low, mc._pending = m, None, [], [], {}, []
    mc.opt, mc.clock = FlyOptions(upload="hold"), ScaledClock(1.0)
    mc.tau = np.asarray(m.hold_time, dtype=np.float64)
    mc.fp = np.asarray(m.flight_points, dtype=np.float64)
    calls: list[str] = []
    mc._home = lambda st, t, why: calls.append("rtl")  # type: ignore[method-assign]
    targets = tuple(plan.routes[0].sorties[0])
    st = _Drone(0, None, [])  # type: ignore[arg-type]
    st.upload = SimpleNamespace(targets=targets)  # type: ignore[assignment]
    st.phase, st.hold, st.node = "air", (targets[0], 3, 10.0), targets[0] + 1
    mc._low_hold(st, 10.0, have, "low")
    return "after" if 0 in mc._low else calls[0]


def test_low_battery_in_hold_mode_is_decided_on_the_flown_times(plan: Plan) -> None:
    """Home after the next tree only when the battery covers, as flown (the real turns at
    the two stops), the spray, the leg to that tree, its spray, a hold, the way home and the
    reserve; the matrices' 90° figures would decide otherwise between the two."""
    m = plan.mission
    a, b = plan.routes[0].sorties[0][:2]
    tau = m.hold_time
    nodes = [0, a + 1, b + 1, 0]
    flown = m.route_leg_times(0, nodes)[1:]  # T_a -> T_b, T_b -> base, turning as flown
    ninety = m.leg_times(0, np.asarray(nodes[1:-1]), np.asarray(nodes[2:]))
    allow = holdup.STOP_S + FlyOptions().budget + holdup.UPLOAD_WALL  # before any hold, x1
    fixed = float(tau[a] + tau[b]) + allow + DRONE.reserve  # sprays, the hold, the reserve
    true_need, ninety_need = fixed + float(flown.sum()), fixed + float(ninety.sum())
    eps = 0.25 * abs(true_need - ninety_need)
    assert eps > 0.01  # the two disagree between true_need - eps and true_need + eps
    assert _low_decision(plan, true_need + eps) == "after"
    assert _low_decision(plan, true_need - eps) == "rtl"


def test_a_crash_near_the_ground_away_from_the_base_is_no_landing(plan: Plan) -> None:
    """Drone 3 is disarmed far from the base, under ``landed_alt`` (set above any height
    it flies): that is a crash, not a landing; its trees go to the others."""
    from sprayplan.live.control import FlyOptions

    assert FlyOptions().landed_alt == 1.0
    mc, vs, h = _fly(plan, [Faults(), Faults(), Faults(crash_at=40.0)], landed_alt=100.0)
    assert 2 in mc.failed and not any(e["type"] == "landed" and e["drone"] == 2
                                      and e["t"] < 60.0 for e in mc.log)
    assert any(e["type"] == "fail" and "from the base" in e["message"] for e in mc.log)
    _assert_every_tree_once(plan, mc, vs, h)


def _fail_after_launch(monkeypatch: pytest.MonkeyPatch, k: int, after: float) -> None:
    """The operator fails drone k ``after`` vehicle seconds into its sortie (fault times
    are the emulator's from its start: how long the ground checks take varies with load)."""
    from sprayplan.live.control import MissionControl

    orig = MissionControl._launch

    def launch(self: MissionControl, st: Any, now: float) -> None:
        orig(self, st, now)
        if st.k == k:
            threading.Timer(after / SCALE, self.commands.put, args=(f"fail {k + 1}",)).start()

    monkeypatch.setattr(MissionControl, "_launch", launch)


def test_the_hold_point_is_where_the_vehicle_came_to_rest(
        plan: Plan, monkeypatch: pytest.MonkeyPatch) -> None:
    """A report slow enough to count as rest may still come while the vehicle brakes (a
    real one's velocity is noisy; here the threshold is raised to make it likely): the leg
    resumed after the hold starts where the vehicle held, as its reports during the hold
    give it, so its time is the one it flew (the checker recomputes it from that point)."""
    monkeypatch.setattr(holdup, "REST_SPEED", 1.5)
    _fail_after_launch(monkeypatch, 1, 45.0)
    mc, vs, h = _fly(plan, [Faults(), Faults(), Faults()], upload="hold")
    assert any(e["type"] == "resume" for e in mc.log), _story(mc)
    _assert_every_tree_once(plan, mc, vs, h)


def _story(mc: Any) -> list[str]:
    return [f"{e['t']:.1f} {e['message']}" for e in mc.log
            if e["type"] in ("fail", "home", "lost", "replan", "resume", "launch")]


def test_a_drone_holding_short_of_battery_flies_home_from_where_it_holds(plan: Plan) -> None:
    """Held on its leg to a tree (a low-battery decision taken late finds it there): it
    resumes only when its battery covers that tree, the flight home from it and the
    reserve; else it flies home from the hold (RTL) when that way is the shorter one."""
    from sprayplan.live.control import MissionControl, _Drone
    from sprayplan.live.holdup import home_now
    from sprayplan.sim import fleet_view as fv

    m = plan.mission
    mc = MissionControl.__new__(MissionControl)
    mc.mission = m
    mc.fp = fp = np.asarray(m.flight_points, dtype=np.float64)
    tau = np.asarray(m.hold_time, dtype=np.float64)
    a, b = plan.routes[0].sorties[0][:2]
    st = _Drone(0, None, [])  # type: ignore[arg-type]
    seen = set()
    for lam in (0.1, 0.5, 0.9):  # stopped along the leg from tree a to tree b
        st.point = fp[a + 1] + lam * (fp[b + 1] - fp[a + 1])
        done = 10.0 + float(DRONE.travel_time(st.point, fp[b + 1])) + float(tau[b])
        on = done - 10.0 + float(m.route_leg_times(0, [0, a + 1, b + 1, 0])[-1])
        rtl = fv.rtl_time(m, 0, st.point)
        for have in (on + DRONE.reserve + 0.5, on + DRONE.reserve - 0.5):
            mc._battery = lambda st, t, have=have: (have, False)  # type: ignore[method-assign]
            why = home_now(mc, st, 10.0, [a, b], done)
            home = have < on + DRONE.reserve and rtl < on
            assert (why is not None) == home, (lam, have, on, rtl)
            seen.add(home)
    assert seen == {True, False}


def test_the_first_hold_is_allowed_the_replan_at_the_clock_speed() -> None:
    """Before any hold, a hold is expected to last a stop plus the re-plan's budget and the
    uploads' wall time at the clock's speed: at 30 times real speed a few wall tenths of a
    second are seconds of flight, which a low-battery decision must count."""
    from sprayplan.live.control import MissionControl

    mc = MissionControl.__new__(MissionControl)
    mc.opt, mc._holds = FlyOptions(upload="hold"), []
    allow = []
    for scale in (1.0, 30.0):
        mc.clock = ScaledClock(scale)
        allow.append(holdup.hold_allowance(mc))
    assert allow[0] >= holdup.STOP_S
    assert allow[1] >= holdup.STOP_S + (FlyOptions().budget + holdup.UPLOAD_WALL) * 30.0
    mc._holds = [4.0, 12.5]  # then the longest of the recent holds
    assert holdup.hold_allowance(mc) == 12.5


def test_a_link_whose_clock_runs_behind_is_not_taken_for_silent_while_it_stops(
        plan: Plan, monkeypatch: pytest.MonkeyPatch) -> None:
    """Each link's vehicle time has its own offset, fixed when it was first read (a loaded
    ground station reads the links at different moments): drone 2's runs 8 s behind the
    others'. Heard all along, it is not lost while it is stopped for a re-plan."""
    from sprayplan.live.link import Link

    orig = Link._stamp

    def stamp(self: Link, msg: Any) -> float:
        t = orig(self, msg)
        if getattr(msg, "time_boot_ms", None) is not None and self.sysid == 2:
            self._vt = t = t - 8.0
        return t

    monkeypatch.setattr(Link, "_stamp", stamp)
    _fail_after_launch(monkeypatch, 2, 45.0)
    mc, vs, _ = _fly(plan, [Faults(), Faults(), Faults()], upload="hold")
    assert any(v.holds for v in vs) and any(e["type"] == "resume" for e in mc.log), _story(mc)
    assert not any(e["type"] == "lost" for e in mc.log), \
        [e["message"] for e in mc.log if e["type"] == "lost"]
    assert 1 not in mc.failed


def test_a_battery_reported_low_while_holding_sends_home_not_resumes(plan: Plan) -> None:
    """Right before the resume, the reports a holding drone sent during the uploads are
    read: with a battery that covers its leg's tree, the flight home from it and the
    reserve (with the resume's round trips) it is resumed; found short of that (a drop
    while it held), it is sent home from where it holds, never resumed, and its trees go
    back to a re-plan."""
    from types import SimpleNamespace

    from sprayplan.export.items import ExportOptions
    from sprayplan.live.control import MissionControl, _Drone
    from sprayplan.live.sorties import base_sortie
    from sprayplan.sim import fleet_view as fv

    m = plan.mission
    a, b = plan.routes[0].sorties[0][:2]
    fp = np.asarray(m.flight_points, dtype=np.float64)
    point = fp[a + 1] + 0.5 * (fp[b + 1] - fp[a + 1])
    on = float(DRONE.travel_time(point, fp[b + 1])) + float(m.hold_time[b]) \
        + float(m.route_leg_times(0, [0, a + 1, b + 1, 0])[-1])
    assert fv.rtl_time(m, 0, point) < on  # the RTL from the hold is the shorter way home
    outcome = {}
    for have in (on + holdup.STOP_S + DRONE.reserve + 1.0, on + DRONE.reserve - 1.0):
        mc = MissionControl.__new__(MissionControl)
        mc.mission, mc.fp, mc.tau = m, fp, np.asarray(m.hold_time, dtype=np.float64)
        mc.lags, mc.rtts, mc._low, mc._pending = [], [], {}, []
        drained, homed = [], []
        mc._drain = lambda st, out=drained: out.append(st.k)  # type: ignore[method-assign]
        mc._battery = lambda st, t, h=have: (h, False)  # type: ignore[method-assign]
        mc._home = lambda st, t, why, out=homed: out.append(why)  # type: ignore[method-assign]
        st = _Drone(0, SimpleNamespace(vehicle_time=lambda: 10.0), [])  # type: ignore[arg-type]
        st.phase, st.point, st.next_idx = "hold", point, 1
        up = base_sortie(m, 0, list(plan.routes[0].sorties[0]), ExportOptions())
        forced: set[int] = set()
        go = holdup.still_covered(mc, [(st, up)], forced)
        assert drained == [0]
        outcome[have > on + DRONE.reserve] = (bool(go), bool(homed), forced, mc._pending)
    assert outcome[True] == (True, False, set(), [])
    assert outcome[False] == (False, True, {0}, ["drone 1 low battery"])


STEP = 0.05  # s: the hand-driven emulator's time step


class _Quiet:
    """A link that sends nowhere (the emulated vehicle is driven by hand)."""

    def __getattr__(self, name: str) -> Any:
        return lambda *args: None


def _stop_and_go(plan: Plan, frac: float) -> list[tuple[float, float, float, float, float]]:
    """Drone 1 on the emulator by hand: on each leg to a tree, stopped (BRAKE) ``frac`` of
    the leg's time into it, held 5 s, resumed (AUTO), stopped again 0.2 s later, held,
    resumed. Per leg: (seconds from the second stop's rest to the tree, that leg's shape
    (``Mission.legs``) flown from there, each part in its ``travel_time``, the straight
    flight from there; seconds from the first resume to the second rest, the straight
    flight between the two rest points). Times good to the items' float32 altitudes."""
    from types import SimpleNamespace

    from sprayplan.export.items import ExportOptions
    from sprayplan.live.emulator import EmulatedVehicle
    from sprayplan.live.sorties import base_sortie

    m = plan.mission
    fp = np.asarray(m.flight_points, dtype=np.float64)
    targets = list(plan.routes[0].sorties[0])
    up = base_sortie(m, 0, targets, ExportOptions())
    v = EmulatedVehicle(m, 0, 9, ScaledClock(1.0))
    v.conn.close()
    v.conn = SimpleNamespace(mav=_Quiet())
    v.items = [SimpleNamespace(**{**it, "z": float(np.float32(it["z"]))})  # as sent
               for it in up.items]
    reached: dict[int, float] = {}
    orig = v._reached
    v._reached = lambda t, seq: (  # type: ignore[method-assign]
        reached.setdefault(seq, t), orig(t, seq))
    v.armed = True
    v.set_mode(0.0, AUTO)
    t, legs = 0.0, []
    braked: set[int] = set()

    def rest_after(t: float) -> tuple[float, np.ndarray]:
        v.set_mode(t, BRAKE)
        while v.braking is not None:
            t += STEP
            v._advance_to(t)
        assert v.leg is None  # at rest, where it reports itself
        lat, lon, alt = v.geo.to_geodetic(v.pos)
        rest = np.asarray(v.geo.to_enu(round(float(lat * 1e7)) / 1e7,
                                       round(float(lon * 1e7)) / 1e7,
                                       round(float(alt * 1000)) / 1000.0), dtype=np.float64)
        assert np.array_equal(rest, v.pos)  # it holds the very point it reports
        t += 5.0
        v._advance_to(t)
        v.set_mode(t, AUTO)
        return t, rest

    while t < 600.0 and not v.landed and len(legs) < len(targets) - 1:
        t += STEP
        v._advance_to(t)
        lg = v.leg
        if lg is None or lg.seqs[-1] not in up.arrive or lg.seqs[-1] in braked \
                or lg.seqs[-1] == up.arrive[0]:  # (the take-off leg is never stopped)
            continue
        if t < lg.t[0] + frac * (lg.t[-1] - lg.t[0]):
            continue
        seq = int(lg.seqs[-1])
        x = up.targets[up.arrive.index(seq)]
        a = up.targets[up.arrive.index(seq) - 1] + 1
        braked.add(seq)
        t, first = rest_after(t)
        t0 = t
        t += 0.2
        v._advance_to(t)
        t, second = rest_after(t)
        stopped = t - 5.0 - t0
        r = len(v.leg.p) - 1  # type: ignore[union-attr]
        way = [second, *m.legs.path(a, x + 1)[-r:]]  # type: ignore[union-attr]
        way[-1] = fp[x + 1]
        want = sum(float(DRONE.travel_time(way[q - 1], way[q])) for q in range(1, len(way)))
        t1 = t
        while seq not in reached:
            t += STEP
            v._advance_to(t)
        # the ground station's estimate of that flight (its battery and re-plan decisions)
        assert holdup.rest_leg_time(m, 0, a, second, x + 1) == pytest.approx(want, abs=1e-6)
        legs.append((reached[seq] - t1, want, float(DRONE.travel_time(second, fp[x + 1])),
                     stopped, float(DRONE.travel_time(first, second))))
    assert len(legs) == len(targets) - 1, legs
    return legs


def test_a_leg_resumed_from_a_stop_flies_the_rest_of_its_shape(plan: Plan) -> None:
    """Stopped (BRAKE) on a leg to a tree, then resumed (AUTO), the emulator flies the
    corners left of that leg (the climb above the tree just left, the level part, the
    descent) from rest where it holds (the point it reports), each in its ``travel_time``:
    the time the history checker gives a leg from a hold, to the tree's node (its mission
    item is 1e-7 degrees, up to 7 mm, off it: a millisecond at 5 m/s, the checker's whole
    tolerance on a short leg). It once flew them in the straight line's time from the hold
    point, so a second stop soon after the resume (hold-mode campaign scenario 139) found it
    further from its first rest than any flight from rest gets in that time."""
    climbs = 0
    for frac in (0.1, 0.6):  # in the climb above the tree left; on the level part
        for got, want, line, stopped, between in _stop_and_go(plan, frac):
            assert got == pytest.approx(want, abs=1e-4)
            assert between <= stopped + 1e-9
            climbs += want > line + 0.5
    assert climbs  # a stop where the straight line would be much quicker


@pytest.mark.parametrize("upload", ["splice", "hold"])
def test_a_retried_re_plan_counts_each_stall_once(
        upload: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """A re-plan whose first attempt fails is tried again; each attempt's latency is timed
    from its own start, so a 1 s stall in the first attempt is in the statistics once (it
    was also counted in the second's, timed from the first's start)."""
    from types import SimpleNamespace

    from sprayplan.live import control
    from sprayplan.live.control import MissionControl

    wall = [0.0]
    monkeypatch.setattr(control, "time", SimpleNamespace(perf_counter=lambda: wall[0]))

    def attempt(mc: MissionControl, why: str, forced: set[int], wall0: float) -> bool:
        wall[0] += 1.0  # each attempt takes a second (the first: a stalled upload)
        mc.latencies.append(wall[0] - wall0)  # as both attempt kinds time themselves
        return len(mc.latencies) == 2  # the first failed

    monkeypatch.setattr(control, "replan_hold", attempt)
    monkeypatch.setattr(MissionControl, "_replan_once", attempt)
    mc = MissionControl.__new__(MissionControl)
    mc.opt, mc._pending, mc.latencies = FlyOptions(upload=upload), ["drone 2 failed"], []
    mc.replan("drone 2 failed")
    assert mc.latencies == [1.0, 1.0] and sum(mc.latencies) == wall[0]
    assert not mc._replanning and not mc._pending


def test_a_stop_short_of_a_corner_flies_on_by_it_and_passes_the_checker(plan: Plan) -> None:
    """Hold-mode campaign scenario 83: the BRAKE came 2 cm before the corner where a leg's
    level part meets the descent to its tree (closer than ``BRAKE_SHORT``: it stops where it
    is), its corner's item not yet reached. Resumed, the emulator flies on to that corner
    and down, from rest, each part in its ``travel_time``: a valid flight, the level part's
    reading of a point that also lies, to a report's resolution (``AIR_POINT_EPS``), on the
    descent. The history checker took the descent's reading alone (the straight line down
    from the hold point, 4 ms quicker) and rejected the flight."""
    from types import SimpleNamespace

    from sprayplan.export.items import ExportOptions
    from sprayplan.live.emulator import BRAKE_SHORT, EmulatedVehicle
    from sprayplan.live.sorties import base_sortie
    from sprayplan.sim import check_history, simulate

    from .test_check_reported import _stopped_in_the_climb

    m = plan.mission
    fp = np.asarray(m.flight_points, dtype=np.float64)
    up = base_sortie(m, 0, list(plan.routes[0].sorties[0]), ExportOptions())
    v = EmulatedVehicle(m, 0, 9, ScaledClock(1.0))
    v.conn.close()
    v.conn = SimpleNamespace(mav=_Quiet())
    v.items = [SimpleNamespace(**{**it, "z": float(np.float32(it["z"]))}) for it in up.items]
    reached: dict[int, float] = {}
    orig = v._reached
    v._reached = lambda t, seq: (reached.setdefault(seq, t), orig(t, seq))  # type: ignore[method-assign]
    v.armed = True
    v.set_mode(0.0, AUTO)
    t = 0.0
    while not (v.leg is not None and v.leg.seqs[-1] in up.arrive[1:]):  # the first leg between trees
        t += STEP
        v._advance_to(t)
    lg = v.leg
    seq = int(lg.seqs[-1])  # type: ignore[arg-type]
    a, b = up.targets[0] + 1, up.targets[1] + 1
    shape = m.legs.path(a, b)  # type: ignore[union-attr]
    assert len(lg.p) == 4 and len(shape) == 4  # a climb, the level part, the descent
    speed = np.linalg.norm(lg.p[2] - lg.p[1]) / (lg.t[2] - lg.t[1])
    t = lg.t[2] - 0.02 / speed  # 2 cm short of the corner above the tree
    v._advance_to(t)
    assert np.linalg.norm(lg.p[2] - v.pos) < BRAKE_SHORT
    v.set_mode(t, BRAKE)
    assert v.leg is None and v.braking is None  # at rest where it was
    rest = v.pos.copy()
    corner = shape[2]
    assert 0.01 < np.linalg.norm(rest - corner) < 0.03
    t += 1.0
    v._advance_to(t)
    v.set_mode(t, AUTO)
    t0 = t
    while seq not in reached:
        t += STEP
        v._advance_to(t)
    got = reached[seq] - t0
    d = m.drones[0]
    by_corner = float(d.travel_time(rest, corner) + d.travel_time(corner, fp[b]))
    assert got == pytest.approx(by_corner, abs=1e-4)  # on to the corner, then down
    assert got > float(d.travel_time(rest, fp[b])) + 0.002  # not the straight line down

    h = simulate(plan)
    first = next(s for s in h.segments[0] if s.kind == "fly" and s.node0 and s.node1)
    assert (first.node0, first.node1) == (a, b)
    rep = check_history(_stopped_in_the_climb(h, 0, [got], lambda _: rest)[0], tol=1e-3)
    assert [x for x in rep.violations if "drone 0 segment" in x] == []
