"""Live mission control on a loaded ground station: the controller stalled at the worst
moments (the emulator, in its own process, flies on meanwhile), and the battery estimate.

Each stall stands for what a busy machine does to the ground station at 30 times real
speed: a fraction of a wall second is many emulated seconds in which the vehicle's reports
queue up unread.
"""

from __future__ import annotations

import math
import time
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sprayplan import validate
from sprayplan.fleet import Drone
from sprayplan.io import read_mission
from sprayplan.live import Faults
from sprayplan.live import control as lc
from sprayplan.live import emulator as emu_mod
from sprayplan.live.emulator import PacedClock
from sprayplan.live.link import Link
from sprayplan.options import MissionOptions
from sprayplan.plan import Plan
from sprayplan.sim import fleet_view as fv
from sprayplan.sim.check import check_history

from .geo_data import BASE_L93, l93_csv, survey
from .test_live import COLUMNS, _assert_every_tree_once, _fly, _physical

DRONE = Drone(speed=5.0, endurance=250.0, reserve=30.0, swap_time=20.0, motion="vehicle")


@pytest.fixture(scope="module")
def plan(tmp_path_factory: pytest.TempPathFactory) -> Plan:
    """The live tests' field: 12 trees, 3 drones, one sortie of 4 trees each."""
    f = tmp_path_factory.mktemp("faults") / "trees.csv"
    f.write_text(l93_csv(survey(12, seed=7, spacing=4.0)))
    m = read_mission(f, MissionOptions(crs="EPSG:2154", columns=COLUMNS, base=BASE_L93,
                                       fleet=[DRONE] * 3, spray_time=2.0))
    ids = [int(x) for x in np.argsort(np.arctan2(m.targets[:, 1], m.targets[:, 0]))]
    return validate(Plan.from_sorties(m, [[ids[0:4]], [ids[4:8]], [ids[8:12]]]))


def _stall(seconds: float) -> None:
    time.sleep(seconds)


def test_rtl_cut_where_the_acknowledgement_found_the_vehicle(
        plan: Plan, monkeypatch: pytest.MonkeyPatch) -> None:
    """The reports that follow an RTL's acknowledgement (already on the way home) are not
    where the flight in progress was cut: the RTL leg takes the RTL time from that point."""
    orig = Link.set_mode

    def slow(self: Link, mode: int) -> bool:
        ok = orig(self, mode)
        _stall(0.25)  # the vehicle climbs on its RTL while the ground station is busy
        self.pump()
        return ok

    monkeypatch.setattr(Link, "set_mode", slow)
    mc, _, h = _fly(plan, [Faults(), Faults(), Faults(battery_drop=(60.0, 45.0))])
    assert any(e["type"] == "home" for e in mc.log)
    rep = check_history(h, tol=1e-3)  # type: ignore[arg-type]
    assert rep.ok, rep.violations[:3]


def test_rtl_from_a_spray_point_reached_before_the_command(
        plan: Plan, monkeypatch: pytest.MonkeyPatch) -> None:
    """The vehicle reaches a tree's spray point while the RTL command is being sent: the
    spray is aborted there and the RTL starts at that node; the log passes the checker."""
    orig = Link.set_mode
    seen: list[int] = []

    def late(self: Link, mode: int) -> bool:
        if mode == lc.COPTER_MODES["RTL"]:
            deadline = time.monotonic() + 3.0
            while time.monotonic() < deadline:  # stalled until it holds at its next tree
                got = self.pump(wait=0.005)
                if any(m.get_type() == "SERVO_OUTPUT_RAW" and m.servo9_raw >= 1500
                       for _, m in got):  # the sprayer (servo 9) on: at a spray point
                    seen.append(self.drone)
                    break
        return orig(self, mode)

    monkeypatch.setattr(Link, "set_mode", late)
    # no lead: the stall, reading and queueing the reports, runs at the clock's full speed
    mc, vs, h = _fly(plan, [Faults(battery_drop=(30.0, 50.0)), Faults(), Faults()],
                     clock=PacedClock(30.0), upload="splice")
    assert seen and mc.aborted, "the stall did not end at a spray point"
    rep = check_history(h, tol=1e-3)  # type: ignore[arg-type]
    assert rep.ok, rep.violations[:3]
    assert max(_physical(vs).values()) == 1


def _stall_until(links: list[Link], t: float) -> None:
    """Hold the ground station up until the vehicles' time reaches t (their reports read,
    queued unhandled): a stall measured by the vehicles, not by the wall."""
    while max(lk.vehicle_time() for lk in links) < t:
        for lk in links:
            lk.pump(wait=0.002)


def test_a_late_upload_never_doses_a_tree_twice(
        plan: Plan, monkeypatch: pytest.MonkeyPatch) -> None:
    """In-air splice uploads (``upload="splice"``) held up past the take-over points (one
    drone fails; the ground station stalls until 5 s of the vehicles' time after the last
    of them): each upload is withheld at its last item (the vehicle keeps its mission) and
    the drone sent home; no accepted mission changes an item a vehicle flies, no tree that
    one of them sprayed meanwhile is sprayed again by another, the log passes the checker."""
    orig, orig_guard = lc.upload_verified_all, lc.MissionControl._guard
    due: list[float] = []

    def guard(self: lc.MissionControl, st: Any, end: int, when: float, out: Any) -> Any:
        due.append(when)
        return orig_guard(self, st, end, when, out)

    def stalled(jobs: Any, **kw: Any) -> Any:
        links = [link for link, _ in jobs]
        if due and any(link.t.armed for link in links):
            _stall_until(links, max(due) + 5.0)
        return orig(jobs, **kw)

    monkeypatch.setattr(lc, "upload_verified_all", stalled)
    monkeypatch.setattr(lc.MissionControl, "_guard", guard)
    # no lead: the vehicles fly on at the clock's full speed while the ground station stalls
    mc, vs, h = _fly(plan, [Faults(), Faults(), Faults(crash_at=40.0)], clock=PacedClock(30.0),
                     upload="splice")
    withheld = {e["drone"] for e in mc.log if e["type"] == "upload" and "withheld" in
                e["message"]}
    homed = {e["drone"] for e in mc.log if e["type"] == "home"}
    assert due and withheld == homed == {0, 1}, [(e["t"], e["message"]) for e in mc.log]
    assert all(not air or first is None or first > cur
               for v in vs for _, air, cur, first in v.uploads)
    phys = _physical(vs)
    assert max(phys.values()) == 1, phys
    assert not mc.doubled
    rep = check_history(h, tol=1e-3)  # type: ignore[arg-type]
    assert rep.ok and not rep.doubled, rep.violations[:3]


def test_the_paced_clock_runs_a_stall_at_real_speed(monkeypatch: pytest.MonkeyPatch) -> None:
    """Beaten, the paced clock runs ``scale`` times real speed; a stall beyond ``stall``
    wall seconds runs at real speed; with ``lead``, so does a ground station that said it
    is that far behind; it never runs backwards (the wall clock is a fake one)."""
    wall = [100.0]
    monkeypatch.setattr(emu_mod.time, "monotonic", lambda: wall[0])
    clock = PacedClock(30.0, stall=0.02, lead=1.5)
    seen = [clock.now()]
    for _ in range(50):  # both sides beat every 2 ms: full speed
        clock.beat(PacedClock.EMULATOR)
        clock.beat(PacedClock.GCS)
        wall[0] += 0.002
        seen.append(clock.now())
    assert seen[-1] == pytest.approx(30.0 * 0.1)
    wall[0] += 0.298  # neither beats for 0.3 s: 0.02 s at full speed, then real speed
    seen.append(clock.now())
    assert seen[-1] - seen[-2] == pytest.approx(30.0 * 0.018 + 0.28)
    clock.beat(PacedClock.EMULATOR)
    clock.beat(PacedClock.GCS, behind=1.0)  # 0.5 s of lead left: 1/60 s at full speed
    wall[0] += 0.1
    seen.append(clock.now())
    assert seen[-1] - seen[-2] == pytest.approx(30.0 / 60.0 + (0.1 - 1.0 / 60.0))
    assert seen == sorted(seen)


def test_a_battery_drop_acted_on_by_a_stalled_ground_station_lands_above_the_reserve(
        plan: Plan, monkeypatch: pytest.MonkeyPatch) -> None:
    """Campaign scenario 127's breach: a battery drop that leaves an RTL at once 3 s above
    the reserve, and the ground station's process descheduled for 0.25 wall s as it reads
    the drop (at 30 times real speed, unpaced, 7.5 s of flight away from home). Paced, the
    stall costs what it would at real time: home with the reserve left."""
    orig = lc.MissionControl._handle

    def late(self: lc.MissionControl, st: Any, t: float, msg: Any) -> None:
        if msg.get_type() == "STATUSTEXT" and "Battery" in str(msg.text):
            _stall(0.25)
        orig(self, st, t, msg)

    monkeypatch.setattr(lc.MissionControl, "_handle", late)
    mc, vs, _ = _fly(plan, [Faults(), Faults(), Faults(battery_to=(50.0, DRONE.reserve + 3.0))])
    drop = vs[2].after_drop
    assert drop is not None and drop[1] == pytest.approx(DRONE.reserve + 3.0)
    after = [left for t, left in vs[2].landings if t >= drop[0]]
    assert after and after[0] >= DRONE.reserve, (after, [e["message"] for e in mc.log])
    assert max(_physical(vs).values()) == 1


@settings(max_examples=300, deadline=None)
@given(true=st.floats(0.0, 250.0), model=st.floats(0.0, 250.0), age=st.floats(0.0, 5.0))
def test_battery_estimate_is_never_above_the_truth_when_the_model_disagrees(
        true: float, model: float, age: float) -> None:
    """The report (whole percent, rounded down, ``age`` s old) bounds the truth; where the
    model's count is outside those bounds the estimate is at most the truth, else it is
    the model's count (at most one percent above the truth)."""
    e = fv.endurance(DRONE)
    if true + age > e:
        return
    drone = SimpleNamespace(k=0, battery=model, leg_t0=10.0, pct_at=10.0 - age,
                            pct=int(100.0 * (true + age) / e))
    control = SimpleNamespace(mission=SimpleNamespace(drones=[DRONE]))
    have, agrees = lc.MissionControl._battery(control, drone, 10.0)  # type: ignore[arg-type]
    if agrees:
        assert math.isclose(have, model) and have <= true + e / 100.0 + 1e-9
    else:
        assert have <= true + 1e-9


@pytest.mark.parametrize("upload", ["splice", "hold"])
def test_a_drone_silent_but_flying_is_quarantined_not_double_sprayed(plan: Plan,
                                                                      upload: str) -> None:
    """Drone 2's reports are held back for 50 s (a stalled radio) while it flies on and
    sprays: it is declared lost, sent home, and the trees it could still spray before its
    failsafe are given to no one; when its late reports arrive they say what it sprayed.
    No tree is sprayed twice, none lost, and the log passes the checker."""
    mc, vs, h = _fly(plan, [Faults(), Faults(mute=(40.0, 90.0)), Faults()], link_timeout=20.0,
                     upload=upload)
    lost = [e for e in mc.log if e["type"] == "lost"]
    assert lost and lost[0]["drone"] == 1, [e["message"] for e in mc.log]
    assert any(e["type"] == "fail" and "came back" in e["message"] for e in mc.log)
    # it sprayed while silent, and those sprays were counted from its late reports
    late = [x for x, t0, _ in vs[1].sprays if t0 > 40.0]
    assert late and all(mc.sprays[x].drone == 1 for x in late)
    _assert_every_tree_once(plan, mc, vs, h)


def test_a_battery_drop_on_the_ground_waits_for_the_swap(plan: Plan) -> None:
    """Drone 3's battery drops before its launch: it is not started on a battery short of
    its sortie; once the operator (the emulator) swapped it, it flies its trees."""
    mc, vs, h = _fly(plan, [Faults(), Faults(), Faults(battery_drop=(0.5, 60.0))])
    launch = [e for e in mc.log if e["type"] == "launch" and e["drone"] == 2]
    assert launch and launch[0]["t"] >= 0.5 + 0.5 * DRONE.swap_time
    assert not mc.failed
    _assert_every_tree_once(plan, mc, vs, h)


class _Msg:
    """A MAVLink message as the controller reads it (type and fields)."""

    def __init__(self, kind: str, **fields: Any) -> None:
        self._kind = kind
        self.__dict__.update(fields)

    def get_type(self) -> str:
        return self._kind


def _servo(on: bool) -> _Msg:
    ex = lc.ExportOptions()
    pwm = {f"servo{i}_raw": 1100 for i in range(1, 17)}
    pwm[f"servo{ex.servo}_raw"] = ex.pwm_on if on else ex.pwm_off
    return _Msg("SERVO_OUTPUT_RAW", **pwm)


def _bare(plan: Plan) -> tuple[lc.MissionControl, Any]:
    """A controller without links, drone 1 in the air on its planned sortie: messages are
    fed to ``_handle`` by hand."""
    m = plan.mission
    mc = lc.MissionControl.__new__(lc.MissionControl)
    mc.plan, mc.mission, mc.export, mc.feed = plan, m, lc.ExportOptions(), None
    mc.opt = lc.FlyOptions()
    mc.fp = np.asarray(m.flight_points, dtype=np.float64)
    mc.tau = np.asarray(m.hold_time, dtype=np.float64)
    mc.dose = fv.dose(m)
    mc.sprays, mc.doubled, mc.aborted, mc.quarantine = {}, [], [], {}
    mc.log, mc._pending, mc.lags, mc.rtts, mc._low, mc._draining = [], [], [], [], {}, False
    link = SimpleNamespace(age=lambda t: 0.0, t=SimpleNamespace(battery=None))
    st = lc._Drone(0, link, [])  # type: ignore[arg-type]
    st.phase, st.point = "air", mc.fp[0].copy()
    st.upload = lc.base_sortie(m, 0, list(plan.routes[0].sorties[0]), mc.export)
    st.battery, st.tank = fv.endurance(m.drones[0]), fv.tank(m.drones[0])
    mc.drones = [st]
    return mc, st


def _visit(mc: lc.MissionControl, st: Any, i: int, t: float, held: float, *,
           arrive: bool = True, servo: bool = True) -> None:
    """Reports of drone 1 at the i-th tree of its mission: reached (its arrive item unless
    not ``arrive``), the sprayer, its hold item, and ``held`` s later the next item."""
    up = st.upload
    if arrive:
        mc._handle(st, t, _Msg("MISSION_ITEM_REACHED", seq=up.arrive[i]))
    mc._handle(st, t, _servo(servo))
    mc._handle(st, t, _Msg("MISSION_ITEM_REACHED", seq=up.hold[i]))
    mc._handle(st, t + held, _Msg("MISSION_CURRENT", seq=up.off[i]))
    mc._handle(st, t + held, _servo(False))


def test_a_spray_counts_only_from_a_full_hold_with_the_sprayer_on(plan: Plan) -> None:
    """Ground truth from the reports: a tree counts as sprayed when its hold item was
    reached with the sprayer on and held for its hold time. A hold left at once (a
    waypoint passed through, e.g. after a late upload) or with the sprayer off is no
    spray, whatever the sprayer did at the tree before."""
    mc, st = _bare(plan)
    x = st.upload.targets
    tau = float(mc.tau[x[0]])
    _visit(mc, st, 0, 10.0, tau)  # a full hold, sprayer on
    assert list(mc.sprays) == [x[0]]
    _visit(mc, st, 1, 30.0, 0.05)  # passed through
    _visit(mc, st, 2, 50.0, tau, arrive=False, servo=False)  # off, its arrival unreported
    assert list(mc.sprays) == [x[0]] and [a for a, _, _ in mc.aborted] == [x[1], x[2]]
    _visit(mc, st, 3, 70.0, tau - 0.5 * lc.HOLD_TOL, arrive=False)  # within the tolerance
    assert sorted(mc.sprays) == sorted([x[0], x[3]])


def test_the_spray_check_keeps_the_ground_stations_staleness_in_hand(plan: Plan) -> None:
    """At a spray point with a battery that covers the rest of the spray, the RTL from
    there and the reserve with 1 s to spare: with no staleness it finishes the spray;
    when the ground station's reports come 1 s old, an RTL sent at the spray's end would
    act 1 s into the next leg (1 s out, 1 s back): home at once."""
    for lag, home in ((0.0, False), (1.0, True)):
        mc, st = _bare(plan)
        x = st.upload.targets[0]
        mc._handle(st, 10.0, _Msg("MISSION_ITEM_REACHED", seq=st.upload.arrive[0]))
        mc._handle(st, 10.0, _Msg("MISSION_ITEM_REACHED", seq=st.upload.hold[0]))
        d = plan.mission.drones[0]
        have = float(mc.tau[x]) + fv.rtl_time(plan.mission, 0, mc.fp[x + 1]) + d.reserve + 1.0
        sent: list[str] = []
        mc._battery = lambda s, t, h=have: (h, False)  # type: ignore[method-assign]
        mc._home = lambda s, t, why, out=sent: out.append(why)  # type: ignore[method-assign]
        mc.lags = [(10.0, lag)]
        st.pct = 50
        mc._check_battery_spraying(st, 10.0)
        assert bool(sent) == home, (lag, sent)


def test_a_late_report_of_a_sprays_end_counts_in_the_staleness(plan: Plan) -> None:
    """The margin behind campaign scenario 127's breach: the report that a spray is over (MISSION_CURRENT past the
    hold) comes 1 s old (the vehicle sends it with its next telemetry, stamped with the
    hold's end), while every battery report is fresh. An RTL decided on such a report acts
    1 s into the next leg, so at the next tree a battery that covers the rest of the spray,
    the RTL and the reserve with 1 s to spare (short of the 2 s out and back) sends the
    drone home at once instead of finishing the spray."""
    mc, st = _bare(plan)
    ages = {"now": 0.0}
    st.link.age = lambda t: ages["now"]
    x = st.upload.targets
    ages["now"] = 1.0
    _visit(mc, st, 0, 10.0, float(mc.tau[x[0]]))  # its end reported 1 s late
    ages["now"] = 0.0
    mc.lags.append((12.5, 0.0))  # a fresh battery report since
    assert list(mc.sprays) == [x[0]]
    mc._handle(st, 30.0, _Msg("MISSION_ITEM_REACHED", seq=st.upload.arrive[1]))
    mc._handle(st, 30.0, _Msg("MISSION_ITEM_REACHED", seq=st.upload.hold[1]))
    d = plan.mission.drones[0]
    have = float(mc.tau[x[1]]) + fv.rtl_time(plan.mission, 0, mc.fp[x[1] + 1]) + d.reserve + 1.0
    sent: list[str] = []
    mc._battery = lambda s, t, h=have: (h, False)  # type: ignore[method-assign]
    mc._home = lambda s, t, why, out=sent: out.append(why)  # type: ignore[method-assign]
    st.pct = 50
    mc._check_battery_spraying(st, 30.0)
    assert sent, "it finished the spray on a margin the late reports had used up"


def test_no_upload_waits_on_a_link_going_down(plan: Plan) -> None:
    """Drone 2's link goes down at 35 s, drone 3 crashes at 39 s, before drone 2 is taken
    for lost (5 s): the re-plan uploads nothing to drone 2, whose reports trail the others'
    (an upload to it waited out its step timeout, 60 s of the vehicles' time at real speed
    under the lead pacing, while drone 1's reports went unhandled); it is lost next.
    Flown to 60 s."""
    mc, _, _ = _fly(plan, [Faults(), Faults(link_lost_at=35.0), Faults(crash_at=39.0)],
                     link_timeout=5.0, upload="splice", max_time=60)
    msgs = [e["message"] for e in mc.log]
    assert not any("could not be uploaded" in s or "within 60 s" in s for s in msgs), msgs
    assert any(e["type"] == "lost" and e["drone"] == 1 for e in mc.log), msgs
    assert max(mc.latencies) < 5.0, mc.latencies
    assert max(a for _, a in mc.lags) < 10.0
