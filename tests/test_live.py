"""Live mission control against the MAVLink vehicle emulator over UDP on 127.0.0.1.

The emulator runs 30 times faster than real time; every event is timed by its clock, so
the flight log is checked by the simulator's own history checker. The emulator's record of
what it physically sprayed (a completed hold with the sprayer on) is compared with what
the ground station believed.
"""

from __future__ import annotations

import json
import socket
import threading
import time
from collections import Counter
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from sprayplan import validate
from sprayplan.cli import main
from sprayplan.errors import InputError
from sprayplan.export import clearance as cl
from sprayplan.export.items import ExportOptions, sortie_mission
from sprayplan.fleet import Drone
from sprayplan.io import read_mission, write_plan_json
from sprayplan.live import EmulatorProcess, Faults, FlyOptions, MissionControl, ScaledClock, VehicleRecord
from sprayplan.live import sorties as ls
from sprayplan.live.cli import parse_vehicles_file
from sprayplan.live.emulator import PacedClock
from sprayplan.mission import Mission
from sprayplan.options import MissionOptions
from sprayplan.plan import Plan
from sprayplan.sim.check import check_history
from sprayplan.sim.output import timeline_dict

from .geo_data import BASE_L93, l93_csv, survey

SCALE = 30.0
# vehicle seconds the ground station may fall behind its reports before the emulated time
# (and the reports, streamed in it) slow to real speed: a loaded machine
LEAD = 2.0
COLUMNS = "id=tree_no,x=x_l93,y=y_l93,ground_alt=ground_z_m,height=height_m"


@pytest.fixture(scope="module")
def mission(tmp_path_factory: pytest.TempPathFactory) -> Mission:
    f = tmp_path_factory.mktemp("live") / "trees.csv"
    f.write_text(l93_csv(survey(12, seed=7, spacing=4.0)))
    fleet = [Drone(speed=5.0, endurance=250.0, reserve=30.0, swap_time=20.0, motion="vehicle")
             for _ in range(3)]
    return read_mission(f, MissionOptions(crs="EPSG:2154", columns=COLUMNS, base=BASE_L93, fleet=fleet,
                        spray_time=2.0))


@pytest.fixture(scope="module")
def plan(mission: Mission) -> Plan:
    order = np.argsort(np.arctan2(mission.targets[:, 1], mission.targets[:, 0]))
    ids = [int(x) for x in order]
    return validate(Plan.from_sorties(mission, [[ids[0:4]], [ids[4:8]], [ids[8:12]]]))


def _ports(n: int) -> list[int]:
    out = []
    for _ in range(n):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        out.append(s.getsockname()[1])
        s.close()
    return out


def _at(clock: ScaledClock, t: float, fn: Callable[[str], None], arg: str,
        done: threading.Event) -> None:
    while not done.is_set() and clock.now() < t:
        time.sleep(0.002)
    if not done.is_set():
        fn(arg)


def _fly(plan: Plan, faults: list[Faults], operator: list[tuple[float, str]] = (),
         clock: ScaledClock | None = None,
         **opts: object) -> tuple[MissionControl, list[VehicleRecord], object]:
    """Fly ``plan`` on the emulator at SCALE, paced (emulator.PacedClock, with LEAD) unless
    ``clock`` is given; ``operator``: (emulated time, command)."""
    m = plan.mission
    clock = PacedClock(SCALE, lead=LEAD) if clock is None else clock
    ports = _ports(m.m)
    emu = EmulatorProcess(m, ports, clock, faults).start()
    mc = MissionControl(plan, {k: f"udp:127.0.0.1:{p}" for k, p in enumerate(ports)},
                        options=FlyOptions(**{"auto": True, "max_time": 3000, "link_timeout": 30.0, **opts}), clock=clock)  # type: ignore[arg-type]
    done = threading.Event()
    timers = [threading.Thread(target=_at, args=(clock, t, mc.commands.put, c, done),
                               daemon=True) for t, c in operator]
    for tm in timers:
        tm.start()
    try:
        h = mc.run()
    finally:
        done.set()
        mc.close()
        vs = emu.stop()
    return mc, vs, h


def _physical(vs: list[VehicleRecord]) -> Counter[int]:
    return Counter(x for v in vs for x, _, _ in v.sprays)


def _assert_every_tree_once(plan: Plan, mc: MissionControl, vs: list[VehicleRecord],
                            h: object) -> None:
    n = plan.mission.n
    phys = _physical(vs)
    assert sorted(phys) == list(range(n)) and max(phys.values()) == 1, phys
    assert sorted(mc.sprays) == list(range(n)) and not mc.doubled
    # times come in whole milliseconds (time_boot_ms): a duration is good to 1 ms each end
    rep = check_history(h, tol=2e-3)  # type: ignore[arg-type]
    assert rep.ok, rep.violations[:5]
    assert not rep.lost and not rep.doubled
    for v in vs:  # no landing below the reserve, by the emulator's own battery
        for _, left in v.landings:
            assert left >= plan.mission.drones[v.drone].reserve
    _assert_uploads_keep_the_active_item(vs)


def _assert_uploads_keep_the_active_item(vs: list[VehicleRecord]) -> int:
    """A mission accepted in the air changed no item up to the one the vehicle was flying
    (so it only replaced what comes after: as if uploaded between items); returns how many
    were accepted in the air."""
    airborne = 0
    for v in vs:
        for t, air, cur, first in v.uploads:
            if air:
                airborne += 1
                assert first is None or first > cur, (v.drone, t, cur, first)
    return airborne


def test_no_fault_flies_the_plan_as_planned(plan: Plan) -> None:
    mc, vs, h = _fly(plan, [Faults(), Faults(), Faults()])
    _assert_every_tree_once(plan, mc, vs, h)
    assert not mc.replans
    # each drone sprayed exactly its planned trees, in order
    for r, v in zip(plan.routes, vs, strict=True):
        assert [x for x, _, _ in v.sprays] == list(r.sorties[0])


def test_refused_readback_then_crash_two_failures(plan: Plan) -> None:
    """Drone 1's mission reads back different (never armed, left out); drone 2 crashes in
    the air: drone 3 sprays the rest."""
    mc, vs, h = _fly(plan, [Faults(corrupt_readback=True), Faults(crash_at=45.0), Faults()])
    assert not vs[0].armed_ever and set(mc.failed) == {0, 1}
    msgs = [e["message"] for e in h.events]  # type: ignore[attr-defined]
    assert any("read back differs" in s for s in msgs)
    assert not [x for x, _, t1 in vs[1].sprays if t1 > 45.0]
    kinds = [e["type"] for e in h.events]  # type: ignore[attr-defined]
    assert kinds.count("replan") >= 2
    _assert_every_tree_once(plan, mc, vs, h)
    assert _assert_uploads_keep_the_active_item(vs) >= 1  # drone 3 took over in the air


def test_two_failures_lost_link_and_operator_leave_one_drone(plan: Plan) -> None:
    """Drone 1 loses its link, the operator takes drone 2 out: drone 3 does the rest, over
    more than one sortie (a swap, then the next sortie uploaded)."""
    # no lead (see LEAD): with it this flight ran at real speed for tens of seconds
    mc, vs, h = _fly(plan, [Faults(link_lost_at=35.0), Faults(), Faults()],
                     operator=[(60.0, "fail drone 2")], clock=PacedClock(SCALE))
    assert set(mc.failed) == {0, 1}
    _assert_every_tree_once(plan, mc, vs, h)
    assert len(vs[2].landings) >= 2  # drone 3 flew home and out again
    d = timeline_dict(h)  # type: ignore[arg-type]
    assert d["format"] == "sprayplan.timeline/1"


def test_battery_drop_sends_the_drone_home_and_replans(mission: Mission) -> None:
    """Drone 3, on a long sortie, loses 22 % of its battery: it finishes the legs it is
    committed to, goes home for a fresh battery, and the others share its trees."""
    order = np.argsort(np.arctan2(mission.targets[:, 1], mission.targets[:, 0]))
    ids = [int(x) for x in order]
    plan = validate(Plan.from_sorties(mission, [[ids[0:3]], [ids[3:6]], [ids[6:12]]]))
    mc, vs, h = _fly(plan, [Faults(), Faults(), Faults(battery_drop=(50.0, 22.0))])
    low = [e for e in h.events if e["type"] == "battery" and e["drone"] == 2]  # type: ignore[attr-defined]
    assert low and "it goes home after" in low[0]["message"]
    # it came home early: some of its six trees were sprayed by the others
    assert len(vs[2].sprays) < 6 or len(vs[2].landings) >= 2
    _assert_every_tree_once(plan, mc, vs, h)


def test_refused_upload_and_no_fix_never_arm(plan: Plan) -> None:
    mc, vs, h = _fly(plan, [Faults(), Faults(refuse_uploads=99), Faults(no_fix=True)])
    assert not vs[1].armed_ever and not mc.drones[1].armed_ever and not vs[2].armed_ever
    assert set(mc.failed) == {1, 2}
    msgs = [e["message"] for e in h.events]  # type: ignore[attr-defined]
    assert any("upload refused (MAV_MISSION_DENIED)" in s for s in msgs)
    assert any("no absolute position" in s for s in msgs)
    _assert_every_tree_once(plan, mc, vs, h)


# the pieces -------------------------------------------------------------------------------
def test_batched_ground_check_matches_the_exporters(plan: Plan) -> None:
    m = plan.mission
    opt = ExportOptions(crown_margin=1.0)
    sm = sortie_mission(plan, 0, 0, opt)
    frame = cl._Frame(m.geo)  # type: ignore[arg-type]
    ground = cl.ground_model(plan, opt)
    legs = cl.flown_legs(sm, opt, frame, ground)
    rng = np.random.default_rng(3)
    # legs pushed down by random amounts, some into the ground
    moved = [cl.Leg(lg.start - [0, 0, rng.uniform(0, 40)], lg.end - [0, 0, rng.uniform(0, 40)],
                    lg.number, lg.items, lg.what, lg.ground_check) for lg in legs]
    theirs = cl._ground_violations(moved, ground, frame, 1.0, 1.0)  # type: ignore[arg-type]
    ours = ls._ground_violations(moved, ground, frame, 1.0)
    assert theirs, "the case must have violations"
    assert [lg.number for lg, _, _ in theirs] == [lg.number for lg, _, _ in ours]
    assert np.allclose([d for _, d, _ in theirs], [d for _, d, _ in ours])


def test_vehicles_file_forms() -> None:
    assert parse_vehicles_file("1 udp:127.0.0.1:14550\n# c\n2=tcp:127.0.0.1:5770\n", "v") == {
        1: "udp:127.0.0.1:14550", 2: "tcp:127.0.0.1:5770"}
    assert parse_vehicles_file('{"vehicles": {"2": "udp:127.0.0.1:1"}}', "v") == {
        2: "udp:127.0.0.1:1"}
    with pytest.raises(InputError, match="row 1"):
        parse_vehicles_file("one udp:x\n", "v.txt")
    with pytest.raises(InputError):
        parse_vehicles_file('{"vehicles": {"0": "udp:x"}}', "v.json")


def test_cli_needs_a_connection_per_drone(plan: Plan, tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    f = write_plan_json(plan, tmp_path / "plan.json")
    assert main(["fly", str(f), "--vehicle", "1=udp:127.0.0.1:20001"]) == 2
    err = capsys.readouterr().err
    assert "no connection for drone(s) 2, 3" in err and "Traceback" not in err
    conns = [f"{k}=udp:127.0.0.1:{20001 + k}" for k in (1, 2, 3)]
    args = ["fly", str(f), *(x for c in conns for x in ("--vehicle", c))]
    assert main([*args, "--gcs-failsafe", "-1"]) == 2
    err = capsys.readouterr().err
    assert "gcs failsafe must be >= 0" in err and "Traceback" not in err


def test_cli_flies_against_the_emulator(plan: Plan, tmp_path: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    f = write_plan_json(plan, tmp_path / "plan.json")
    m = plan.mission
    clock = ScaledClock(SCALE)
    ports = _ports(m.m)
    faults = [Faults(crash_at=50.0 if k == 0 else None) for k in range(m.m)]
    args = ["fly", str(f), "--auto", "--time-scale", str(SCALE), "--out", str(tmp_path),
            "--link-timeout", "30", "--gcs-failsafe", "3"]
    for k, p in enumerate(ports):
        args += ["--vehicle", f"{k + 1}=udp:127.0.0.1:{p}"]
    with EmulatorProcess(m, ports, clock, faults):
        code = main(args)
    out = capsys.readouterr().out
    assert code == 0, out
    log = json.loads((tmp_path / "flight-log.json").read_text())
    assert log["format"] == "sprayplan.timeline/1"
    assert log["check"]["lost"] == [] and log["check"]["doubled"] == []
    assert sorted(s["target"] for s in log["sprays"]) == list(range(m.n))
    assert "12/12 sprayed" in out
    # the live feed the map page follows: the mission first, the verdict last, positions,
    # every tree sprayed once, the re-plan after the crash
    feed = [json.loads(x) for x in (tmp_path / "live.jsonl").read_text().splitlines()]
    assert feed[0]["type"] == "start" and feed[0]["drones"] == m.m and len(feed[0]["targets"]) == m.n
    assert feed[-1]["type"] == "end" and feed[-1]["ok"] is True
    kinds = Counter(e["type"] for e in feed)
    assert kinds["position"] >= 3 * m.m and kinds["replan"] >= 1
    assert sorted(e["target"] for e in feed if e["type"] == "spray") == list(range(m.n))
    assert any(e["type"] == "event" and e["kind"] == "fail" and e["drone"] == 0 for e in feed)



def test_an_upload_rewriting_the_active_item_is_caught() -> None:
    from types import SimpleNamespace

    from sprayplan.live.emulator import _first_change

    def item(z: float) -> SimpleNamespace:
        return SimpleNamespace(frame=3, command=16, param1=0.0, param2=0.0, param3=0.0,
                               param4=0.0, x=1, y=2, z=z)

    old = [item(0.0), item(5.0), item(6.0), item(7.0)]
    assert _first_change(old, [item(99.0), *old[1:]]) is None  # home is the vehicle's
    assert _first_change(old, [*old[:3], item(8.0)]) == 3
    assert _first_change(old, [*old, item(9.0)]) == 4
    assert _first_change(old, old[:2]) == 2
    ok = VehicleRecord(0, [], [], True, [(1.0, True, 2, 3), (2.0, False, 0, 1)])
    assert _assert_uploads_keep_the_active_item([ok]) == 1
    with pytest.raises(AssertionError):
        _assert_uploads_keep_the_active_item([VehicleRecord(0, [], [], True,
                                                            [(1.0, True, 3, 3)])])


def test_a_replanned_mission_failing_the_clearance_check_is_never_uploaded(
        plan: Plan, monkeypatch: pytest.MonkeyPatch) -> None:
    """The re-planned missions go through the exporter's clearance check: here every one of
    them fails it (for a drone in the air the crowns are taken as 50 m wide, which no leg
    clears), so none is uploaded in the air; the drones finish their sorties as uploaded and
    what they leave is flown from the base."""
    from sprayplan.live import control, holdup

    real = control.base_sortie

    def strict(mission: Mission, drone: int, targets: list[int], options: ExportOptions):
        airborne = mc_box and mc_box[0].drones[drone].phase in ("air", "hold")
        if airborne:
            options = ExportOptions(crown_radius=50.0, crown_margin=options.crown_margin)
        return real(mission, drone, targets, options)

    mc_box: list[MissionControl] = []
    monkeypatch.setattr(control, "base_sortie", strict)
    monkeypatch.setattr(holdup, "base_sortie", strict)
    real_init = MissionControl.__init__

    def init(self: MissionControl, *a: object, **k: object) -> None:
        real_init(self, *a, **k)  # type: ignore[arg-type]
        mc_box.append(self)

    monkeypatch.setattr(MissionControl, "__init__", init)
    mc, vs, h = _fly(plan, [Faults(), Faults(crash_at=45.0), Faults()])
    msgs = [e["message"] for e in h.events if e["type"] == "clearance"]  # type: ignore[attr-defined]
    assert msgs and all("unsafe to fly, not uploaded" in s for s in msgs)
    assert not any(air for v in vs for _, air, _, _ in v.uploads)
    _assert_every_tree_once(plan, mc, vs, h)
