"""Plans on the vehicle motion model: solvers, orientation, budgets, the validator's own leg
times, holds, files, and paper-model plans left exactly as they were."""

from __future__ import annotations

import dataclasses
import itertools
import json
from pathlib import Path

import numpy as np
import pytest

from sprayplan import Mission, Plan, PlanValidationError, check, solve, validate
from sprayplan._leg_check import LegTimes
from sprayplan.cli import main
from sprayplan.errors import InputError
from sprayplan.fleet import Drone, parse_fleet, preset
from sprayplan.heights import HeightModel
from sprayplan.io import plan_from_dict, plan_to_dict, read_plan
from sprayplan.motion import VehicleParams
from sprayplan.solvers import MaxIterations

from . import paper_golden

DATA = Path(__file__).parent / "data"
METHODS = ("greedy", "memetic", "conventional", "hierarchical")


def _field(n: int, seed: int, spread: float = 60.0, relief: float = 6.0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0, spread, size=(n, 3))
    pts[:, 2] = rng.uniform(0, relief, size=n)
    return pts


def _vehicle(**kw) -> Drone:
    return Drone(**{"speed": 5.0, "motion": "vehicle", **kw})


def _best_direction(mission: Mission, k: int, sortie: tuple[int, ...]) -> float:
    p = Plan(mission, ())
    return min(sum(p.sortie_time(k, sortie)), sum(p.sortie_time(k, sortie[::-1])))


def _brute_force(mission: Mission) -> float:
    """Least makespan over every split of the targets among the drones and every order,
    each sortie flown in its better direction (no limits: one sortie per drone)."""
    n, m = mission.n, mission.m
    best = np.inf
    for owner in itertools.product(range(m), repeat=n):
        worst = 0.0
        for k in range(m):
            mine = [t for t in range(n) if owner[t] == k]
            if not mine:
                continue
            worst = max(worst, min(_best_direction(mission, k, o)
                                   for o in itertools.permutations(mine)))
            if worst >= best:
                break
        best = min(best, worst)
    return best


# --- leg times ----------------------------------------------------------------------------
@pytest.mark.parametrize("heights", [False, True])
@pytest.mark.parametrize("end", ["rtl", "land"])
def test_validator_leg_times_agree_with_the_model(heights, end):
    for seed in range(3):
        pts = _field(9, seed)
        d = _vehicle(speed=float(2 + 2 * seed), end=end, takeoff_height=4.0 + seed)
        m = Mission.build([1, 2, 0.5], pts, drones=[d], spray_time=1.0,
                          heights=HeightModel(spray_height=1.5, clearance=3.0, corridor=5.0)
                          if heights else None)
        t = m.time_matrix(0)
        own = LegTimes(m)
        for a in range(m.n + 1):
            for b in range(m.n + 1):
                lo, hi = own.leg(0, a, b)
                assert lo - 1e-8 <= t[a, b] <= hi + 1e-8, (a, b, lo, hi, t[a, b])


@pytest.mark.parametrize("heights", [False, True])
def test_validator_paper_leg_times_agree_with_the_model(heights):
    pts = _field(8, 5)
    for d in (Drone(speed=2.0), Drone(speed=3.0, climb_speed=1.0, descent_speed=0.7)):
        m = Mission.build([0, 0, 0], pts, drones=[d],
                          heights=HeightModel() if heights else None)
        own = LegTimes(m)
        t = m.time_matrix(0)
        mine = np.array([[own.leg(0, a, b)[0] for b in range(9)] for a in range(9)])
        assert np.allclose(mine, t, rtol=1e-12, atol=1e-12)


def test_vehicle_legs_are_slower_than_the_paper_and_start_with_the_take_off():
    pts = _field(6, 2)
    paper = Mission.build([0, 0, 0], pts, drones=[Drone(speed=5.0)])
    veh = paper.replace(drones=(_vehicle(),))
    tp, tv = paper.time_matrix(0), veh.time_matrix(0)
    off = ~np.eye(7, dtype=bool)
    assert np.all(tv[off] > tp[off])
    p = VehicleParams()
    # a take-off costs at least its fixed delay, an end the loiter and the landing delays
    assert np.all(tv[0, 1:] > p.SPRAYPLAN_TKOFF_DELAY)
    assert np.all(tv[1:, 0] > p.RTL_LOIT_TIME + p.SPRAYPLAN_LAND_DELAY)


# --- solvers ------------------------------------------------------------------------------
@pytest.mark.parametrize("method", ["memetic", "conventional", "hierarchical"])
def test_solvers_reach_the_brute_force_optimum_on_a_symmetric_field(method):
    # targets on a circle round the base: every sortie's two directions take the same
    # time, so the solvers' symmetric cost is exact and they must find the optimum
    ang = np.array([0.3, 1.4, 2.2, 3.5, 4.4, 5.6])
    pts = np.column_stack([30 * np.cos(ang), 30 * np.sin(ang), np.full(6, 2.0)])
    m = Mission.build([0, 0, 0], pts, drones=[_vehicle(), _vehicle()], spray_time=2.0)
    got = solve(m, method, stop=MaxIterations(60), seed=0)
    assert got.makespan == pytest.approx(_brute_force(m), rel=1e-9)


@pytest.mark.parametrize("seed", range(3))
def test_memetic_with_orientation_is_within_the_symmetric_cost_of_the_optimum(seed):
    pts = _field(6, 10 + seed, relief=10.0)
    m = Mission.build([0, 0, 0], pts, drones=[_vehicle(end="land"), _vehicle(end="land")],
                      spray_time=1.0)
    best = _brute_force(m)
    got = solve(m, "memetic", stop=MaxIterations(60), seed=0)
    assert got.makespan >= best * (1 - 1e-12)
    # what the solver optimised: the mean of a sortie's two directions
    c = m.cost_matrix(0)
    mean = max(sum(c[a, b] for a, b in zip((0, *[t + 1 for t in s]), (*[t + 1 for t in s], 0),
                                           strict=True))
               for r in got.plan.routes for s in r.sorties)
    assert got.makespan <= mean + 1e-9
    assert got.makespan <= best + (mean - got.makespan) + 0.05 * best


def test_oriented_flies_each_sortie_in_its_quicker_direction():
    pts = _field(10, 3, relief=12.0)
    m = Mission.build([0, 0, 0], pts, drones=[_vehicle(end="land")], spray_time=1.0)
    plan = Plan.from_sorties(m, [[list(range(5)), list(range(5, 10))]])
    better = plan.oriented()
    for s0, s1 in zip(plan.routes[0].sorties, better.routes[0].sorties, strict=True):
        assert set(s0) == set(s1)
        assert sum(plan.sortie_time(0, s1)) == pytest.approx(_best_direction(m, 0, s0))
    assert better.makespan <= plan.makespan
    paper = Plan.from_sorties(m.replace(drones=(Drone(speed=5.0),)), [[[0, 1, 2]]])
    assert paper.oriented() is paper


@pytest.mark.parametrize("heights", [False, True])
@pytest.mark.parametrize("method", METHODS)
def test_every_solver_gives_valid_multi_sortie_vehicle_plans(method, heights):
    pts = _field(16, 4, spread=50.0)
    fleet = [_vehicle(endurance=150.0, reserve=10.0, swap_time=30.0, tank=1.0),
             _vehicle(speed=4.0, endurance=170.0, swap_time=40.0, tank=1.5, end="land")]
    m = Mission.build([0, 0, 0], pts, drones=fleet, spray_time=1.5,
                      dose=np.full(16, 0.2), heights=HeightModel() if heights else None)
    plan = solve(m, method, stop=MaxIterations(20), seed=1).plan
    assert check(plan) == []
    assert sum(len(r.sorties) for r in plan.routes) > 2
    own = LegTimes(m)
    for k, r in enumerate(plan.routes):  # each sortie within its battery, by the flown times
        for s, sortie in enumerate(r.sorties):
            nodes = [0, *[t + 1 for t in sortie], 0]
            hi, course = 0.0, None
            for a, b in zip(nodes[:-1], nodes[1:], strict=True):  # with the real turns
                turn, course = own.turn(k, course, a, b)
                hi += own.leg(k, a, b)[1] + turn
            hold = sum(own.hold(m.drones[k], float(m.spray_time[t])) for t in sortie)
            assert plan.metrics.sortie_times[k][s] <= hi + hold + 1e-9
            assert plan.metrics.sortie_times[k][s] <= m.drones[k].sortie_limit + 1e-9
    assert plan.lower_bound is not None and plan.lower_bound <= plan.makespan + 1e-9


def test_a_broken_leg_time_is_caught_by_the_validator(monkeypatch):
    pts = _field(8, 6)
    for drone in (_vehicle(), Drone(speed=5.0)):
        m = Mission.build([0, 0, 0], pts, drones=[drone, drone], spray_time=2.0,
                          heights=HeightModel())
        plan = solve(m, "greedy").plan
        assert check(plan) == []
        real = Mission.leg_time

        def short(self, drone, i=None, j=None, real=real):  # every leg 3 % quicker
            return 0.97 * real(self, drone, i, j)

        monkeypatch.setattr(Mission, "leg_time", short)
        broken = Plan.from_sorties(dataclasses.replace(m), [list(r.sorties) for r in plan.routes])
        found = check(broken)
        assert any("recomputed" in v for v in found), found
        monkeypatch.setattr(Mission, "leg_time", real)


# --- holds --------------------------------------------------------------------------------
def test_holds_are_the_whole_seconds_flown():
    m = Mission.build([0, 0, 0], [[10, 0, 2], [0, 10, 2], [5, 5, 2]], drones=[_vehicle()],
                      spray_time=[2.5, 0.7, 3.0])
    assert list(m.hold_time) == [2.0, 0.0, 3.0]
    assert m.rounded_holds() == [0, 1]
    plan = solve(m, "greedy").plan
    assert plan.metrics.spray_time[0] == pytest.approx(5.0)
    paper = m.replace(drones=(Drone(speed=5.0),))
    assert list(paper.hold_time) == [2.5, 0.7, 3.0] and paper.rounded_holds() == []


def _csv(path: Path) -> Path:
    path.write_text("id,x,y,z,spray_time\n" + "".join(
        f"t{i},{i * 7 % 30},{i * 11 % 25},{i % 3},{2.5 if i % 4 == 0 else 2}\n"
        for i in range(12)))
    return path


def test_the_cli_warns_once_about_rounded_holds(tmp_path, capsys):
    csv = _csv(tmp_path / "trees.csv")
    code = main(["plan", str(csv), "--base", "0,0,0", "--speed", "3", "--out",
                 str(tmp_path / "o"), "--no-progress", "--method", "greedy"])
    assert code == 0
    err = capsys.readouterr().err
    warned = [line for line in err.splitlines() if "whole seconds" in line]
    assert len(warned) == 1, err
    assert "t0 (2.5 s -> 2 s)" in warned[0] and "t4" in warned[0] and "t1 " not in warned[0]
    plan = json.loads((tmp_path / "o" / "plan.json").read_text())
    assert plan["mission"]["fleet"][0]["motion"] == "vehicle"
    main(["plan", str(csv), "--base", "0,0,0", "--speed", "3", "--motion", "paper",
          "--out", str(tmp_path / "p"), "--no-progress", "--method", "greedy"])
    assert "whole seconds" not in capsys.readouterr().err
    paper = json.loads((tmp_path / "p" / "plan.json").read_text())
    assert "fleet" not in paper["mission"]
    assert paper["metrics"]["makespan"] < plan["metrics"]["makespan"]


# --- files --------------------------------------------------------------------------------
PARAMS_MP = "# Mission Planner\nWPNAV_SPEED,800\nWPNAV_ACCEL,150\nRTL_ALT,2000\nSERVO9_FUNCTION,0\n"
PARAMS_QGC = ("# Onboard parameters for Vehicle 1\n#\n"
              "1\t1\tWPNAV_ACCEL\t300\t9\n1\t1\tLAND_SPEED\t70\t4\n")


def test_param_files_reach_the_drones_and_round_trip_through_plan_json(tmp_path, capsys):
    mp, qgc = tmp_path / "a.param", tmp_path / "b.param"
    mp.write_text(PARAMS_MP)
    qgc.write_text(PARAMS_QGC)
    csv = _csv(tmp_path / "trees.csv")
    out = tmp_path / "o"
    code = main(["plan", str(csv), "--base", "0,0,0", "--preset", "t40", "--drones", "2",
                 "--vehicle-params", str(mp), "--vehicle-params", str(qgc), "--end", "land",
                 "--out", str(out), "--no-progress", "--method", "greedy"])
    assert code == 0, capsys.readouterr().err
    plan = read_plan(out / "plan.json")
    for d in plan.mission.drones:
        p = d.vehicle
        assert (p.WPNAV_SPEED, p.RTL_ALT, p.LAND_SPEED) == pytest.approx((8.0, 20.0, 0.7))
        assert p.WPNAV_ACCEL == pytest.approx(3.0)  # the later file wins
        assert d.end == "land" and d.preset == "t40"
    again = plan_from_dict(json.loads(json.dumps(plan_to_dict(plan))))[0]
    assert again.mission.drones == plan.mission.drones
    assert again.makespan == pytest.approx(plan.makespan, rel=1e-12)


def test_fleet_files_carry_param_files_and_inline_params(tmp_path):
    (tmp_path / "v").mkdir()
    (tmp_path / "v" / "drone.param").write_text(PARAMS_MP)
    fleet = tmp_path / "fleet.yaml"
    fleet.write_text("drones:\n"
                     "  - {preset: t20p, vehicle_params: v/drone.param,"
                     " params: {WPNAV_ACCEL: 200, WPNAV_JERK: 2}, count: 2}\n"
                     "  - {speed: 4, endurance: 500, end: land, takeoff_height: 8}\n")
    drones = parse_fleet(fleet.read_text(), str(fleet))
    assert [d.motion for d in drones] == ["vehicle"] * 3
    assert drones[0].vehicle.WPNAV_SPEED == pytest.approx(8.0)
    assert drones[0].vehicle.WPNAV_ACCEL == pytest.approx(2.0)  # inline wins over the file
    assert drones[0].vehicle.WPNAV_JERK == pytest.approx(2.0)
    assert drones[2].vehicle == VehicleParams() and drones[2].takeoff_height == 8.0
    m = Mission.build([0, 0, 0], _field(6, 1), drones=drones, spray_time=1.0)
    plan = validate(solve(m, "greedy").plan)
    back, reported = plan_from_dict(json.loads(json.dumps(plan_to_dict(plan))))
    assert back.mission.drones == drones
    validate(back, reported)


@pytest.mark.parametrize("text, field", [
    ("drones: [{preset: t40, params: {WPNAV_SPED: 200}}]\n", "drones[0].params.WPNAV_SPED"),
    ("drones: [{preset: t40, params: {WPNAV_ACCEL: -3}}]\n", "drones[0].params.WPNAV_ACCEL"),
    ("drones: [{preset: t40, vehicle_params: missing.param}]\n", None),
    ("drones: [{speed: 3, motion: fast}]\n", "drones[0].motion"),
])
def test_bad_vehicle_figures_are_one_line_errors(tmp_path, text, field):
    fleet = tmp_path / "fleet.yaml"
    fleet.write_text(text)
    with pytest.raises(InputError) as e:
        parse_fleet(text, str(fleet))
    assert "\n" not in str(e.value)
    if field:
        assert e.value.field == field


def test_old_plan_files_without_motion_load_as_paper():
    d = plan_to_dict(solve(Mission.build([0, 0, 0], _field(5, 2), drones=[
        preset("t40", motion="paper")]), "greedy").plan)
    assert "motion" not in d["mission"]["fleet"][0]
    plan, reported = plan_from_dict(json.loads(json.dumps(d)))
    assert plan.mission.motion == "paper"
    validate(plan, reported)


def test_mixed_motion_fleets_are_refused():
    with pytest.raises(InputError, match="one motion model"):
        Mission.build([0, 0, 0], [[1, 1, 0]], drones=[Drone(), _vehicle()])


# --- the paper's model is untouched -------------------------------------------------------
def test_paper_plans_are_unchanged():
    """Same plans, metrics and bounds, to the byte, as the version before the vehicle model
    (tests/data/paper_plans_main.json, written by tests/paper_golden.py on that version)."""
    want = (DATA / "paper_plans_main.json").read_text()
    assert paper_golden.dumps(paper_golden.plans()) == want


def test_validation_failure_names_the_leg_time(monkeypatch):
    m = Mission.build([0, 0, 0], _field(5, 3), drones=[_vehicle()], spray_time=1.0)
    plan = solve(m, "greedy").plan
    monkeypatch.setattr(Mission, "_vehicle_leg_time",
                        lambda self, d, i, j: np.zeros(np.broadcast_shapes(
                            np.shape(i if i is not None else np.zeros((6, 6))),
                            np.shape(j if j is not None else np.zeros((6, 6))))))
    with pytest.raises(PlanValidationError, match="recomputed"):
        validate(Plan.from_sorties(dataclasses.replace(m), [list(r.sorties) for r in plan.routes]))
