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
    mc, vs, h = _fly(plan, [Faults(battery_drop=(30.0, 50.0)), Faults(), Faults()],
                     upload="splice")
    assert seen and mc.aborted, "the stall did not end at a spray point"
    rep = check_history(h, tol=1e-3)  # type: ignore[arg-type]
    assert rep.ok, rep.violations[:3]
    assert max(_physical(vs).values()) == 1


def _stall_vehicles(links: list[Link], seconds: float) -> None:
    """Hold the ground station up while the vehicles fly ``seconds`` of their own time (read
    in their reports, queued unhandled): a stall measured by the vehicles, not the wall."""
    t0 = max(lk.vehicle_time() for lk in links)
    while max(lk.vehicle_time() for lk in links) < t0 + seconds:
        for lk in links:
            lk.pump(wait=0.002)


def test_a_late_upload_never_doses_a_tree_twice(
        plan: Plan, monkeypatch: pytest.MonkeyPatch) -> None:
    """In-air splice uploads (``upload="splice"``) held up for longer than the take-over
    margin (one drone fails, the ground station stalls for 54 s of the vehicles' time: past
    a take-over point and one tree): each upload is withheld at its last item (the vehicle
    keeps its mission) and the drone sent home; no tree that one of them sprayed meanwhile
    is sprayed again by another, and the log passes the checker."""
    orig = lc.upload_verified_all

    def stalled(jobs: Any, **kw: Any) -> Any:
        links = [link for link, _ in jobs]
        if any(link.t.armed for link in links):
            _stall_vehicles(links, 54.0)
        return orig(jobs, **kw)

    monkeypatch.setattr(lc, "upload_verified_all", stalled)
    mc, vs, h = _fly(plan, [Faults(), Faults(), Faults(crash_at=40.0)], upload="splice")
    withheld = [e for e in mc.log if e["type"] == "home" and "withheld" in e["message"]]
    assert withheld, [e["message"] for e in mc.log]
    assert all(not up[1] or up[3] is None or up[3] > 1 for v in vs for up in v.uploads)
    phys = _physical(vs)
    assert max(phys.values()) == 1, phys
    assert not mc.doubled
    rep = check_history(h, tol=1e-3)  # type: ignore[arg-type]
    assert rep.ok and not rep.doubled, rep.violations[:3]


def test_the_paced_clock_runs_a_stall_at_real_speed() -> None:
    """Beaten, the paced clock runs ``scale`` times real speed; a stall beyond ``stall``
    wall seconds runs at real speed; it never runs backwards."""
    clock = PacedClock(30.0, stall=0.02)
    for side in (PacedClock.GCS, PacedClock.EMULATOR):
        clock.beat(side)
    w0, c0 = time.monotonic(), clock.now()
    while time.monotonic() - w0 < 0.1:  # both sides beat: full speed
        clock.beat(PacedClock.EMULATOR)
        clock.beat(PacedClock.GCS)
        wb = time.monotonic()
        time.sleep(0.002)
    c1 = clock.now()
    assert c1 - c0 == pytest.approx(30.0 * (wb - w0), abs=0.1)
    time.sleep(0.3)  # the ground station stalls (and the emulator: neither beats)
    w2, c2 = time.monotonic(), clock.now()
    # up to the stall allowance after the last beat at full speed, then real speed
    assert c2 - c0 == pytest.approx(30.0 * (wb + 0.02 - w0) + (w2 - wb - 0.02), abs=0.1)
    clock.beat()
    assert clock.now() >= c2
    assert clock.withheld() == pytest.approx(29.0 * (w2 - wb - 0.02), abs=0.1)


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
