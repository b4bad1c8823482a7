"""The in-flight re-planner decides and reports on the times the drones fly (the real turn
at every stop), not on the matrices' 90° figures: no re-planned sortie breaks its battery by
them, and each drone's predicted finish is the simulated one."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sprayplan import solve
from sprayplan.fleet import Drone
from sprayplan.heights import HeightModel
from sprayplan.mission import Mission
from sprayplan.sim import Event, Start, check_history, replan, simulate
from sprayplan.sim.replan import _Problem, upper_times
from sprayplan.solvers import MaxIterations
from sprayplan.sorties.split import split_drone


def _zigzag(k: int) -> np.ndarray:
    """Stops 1 m apart east and 6 m apart north: every turn is close to 180°."""
    return np.array([(float(i), 8.0 + 6.0 * (i % 2)) for i in range(k)])


def _mission(xy, m: int = 1, heights: bool = True, **drone) -> Mission:
    xy = np.asarray(xy, dtype=float)
    d = Drone(**{"speed": 5.0, "motion": "vehicle", **drone})
    return Mission.build([0, 0, 0], np.column_stack([xy, np.full(len(xy), 2.5)]),
                         drones=[d] * m, spray_time=2.0,
                         heights=HeightModel() if heights else None)


def _flown(mission: Mission, k: int, nodes: list[int], heading: float | None) -> float:
    """Working seconds of one sortie path as flown (flight with real turns + holds)."""
    legs = mission.route_leg_times(k, nodes, heading)
    return float(legs.sum() + mission.node_spray_time[np.asarray(nodes[1:])].sum())


def _check_plan(mission: Mission, s: Start, dp) -> float:
    """Every sortie of ``dp`` within the battery by flown times; returns its flown finish."""
    d = mission.drones[s.drone]
    usable = (d.endurance - d.reserve) / s.factor
    t = s.ready
    if s.airborne:
        w0 = _flown(mission, s.drone, [s.node, *(x + 1 for x in dp.first), 0], s.heading)
        if dp.first:
            assert w0 <= (s.battery - d.reserve) / s.factor * (1 + 1e-9) + 1e-9
        t += w0
    for i, so in enumerate(dp.sorties):
        w = _flown(mission, s.drone, [0, *(x + 1 for x in so), 0], None)
        assert w <= usable * (1 + 1e-9) + 1e-9
        t += w + (d.swap_time if s.airborne or i > 0 else 0.0)
    return t


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), n=st.integers(4, 14), m=st.integers(1, 3),
       heights=st.booleans(), slack=st.floats(1.05, 3.0))
def test_no_re_planned_sortie_breaks_the_battery_by_flown_times(seed, n, m, heights, slack):
    rng = np.random.default_rng(seed)
    xy = _zigzag(n) + rng.uniform(-0.4, 0.4, size=(n, 2))
    probe = _mission(xy, heights=heights)
    trip = float(probe.round_trip_time(0).max()) + 0.5 * 0.85
    mission = _mission(xy, m, heights, endurance=trip * slack + 5.0, reserve=5.0,
                       swap_time=15.0)
    d = mission.drones[0]
    starts = []
    order = rng.permutation(n).tolist()
    for k in range(m):
        seq = order[k::m]
        if rng.random() < 0.6:  # in the air at a target, facing some way, battery part used
            node = int(rng.integers(1, n + 1))
            battery = d.reserve + float(rng.uniform(0.2, 1.0)) * (d.endurance - d.reserve)
            starts.append(Start(k, 3.0, node, mission.flight_points[node], battery, math.inf,
                                float(rng.choice([1.0, 1.3])), seq, 3.0,
                                heading=float(rng.uniform(-180, 180))))
        else:
            starts.append(Start(k, 3.0, 0, np.asarray(mission.base), d.endurance, math.inf,
                                1.0, seq, 3.0))
    res = replan(mission, 3.0, starts, list(range(n)), budget=30.0, rounds=5, seed=seed)
    assert sorted([*(x for p in res.plans for x in p.targets), *res.unserved]) == list(range(n))
    for s, dp in zip(starts, res.plans, strict=True):
        finish = _check_plan(mission, s, dp)
        if dp.targets or s.airborne:
            assert dp.finish == pytest.approx(finish, rel=1e-12, abs=1e-9)
    assert res.makespan == pytest.approx(max(p.finish for p in res.plans), rel=1e-12)


def test_upper_times_bound_every_flown_leg():
    rng = np.random.default_rng(3)
    xy = rng.uniform(0, 30, size=(9, 2))
    for heights in (True, False):
        mission = _mission(xy, heights=heights)
        nodes = np.arange(mission.n + 1)
        up = upper_times(mission, 0, nodes)
        for x in range(1, mission.n + 1):  # a single-target sortie's bound is its flown time
            legs = mission.route_leg_times(0, [0, x, 0], None)
            assert legs.sum() == pytest.approx(up[0, x] + up[x, 0], rel=1e-12)
        for _ in range(50):
            path = [0, *(rng.permutation(mission.n)[:5] + 1), 0]
            legs = mission.route_leg_times(0, path, None)
            assert np.all(legs <= up[path[:-1], path[1:]] + 1e-12)
            # and from a node in the air with any heading
            legs = mission.route_leg_times(0, path[1:], float(rng.uniform(-180, 180)))
            assert np.all(legs <= up[path[1:-1], path[2:]] + 1e-12)


def test_after_a_failure_each_drone_lands_when_the_re_plan_said():
    xy = _zigzag(24)
    free = _mission(xy)
    trip = float(free.round_trip_time(0).max())
    mission = _mission(xy, 3, endurance=trip * 2.0, swap_time=20.0)
    plan = solve(mission, "memetic", stop=MaxIterations(5), seed=0).plan
    h = simulate(plan, [Event(0.25 * plan.makespan, "fail", 0)], budget=30.0, rounds=8)
    rep = check_history(h)
    assert rep.violations == [] and rep.lost == [] and rep.doubled == []
    assert len(h.replans) == 1
    rec = h.replans[0]
    gap = 0.0
    for dp in rec.plans:
        landed = h.segments[dp.drone][-1].t1
        assert landed == pytest.approx(dp.finish, rel=1e-12, abs=1e-9)
        # what the matrices' 90° figures would have said of the sorties flown after it
        for so in dp.sorties:
            nodes = np.asarray([0, *(x + 1 for x in so), 0])
            ninety = float(mission.leg_times(dp.drone, nodes[:-1], nodes[1:]).sum())
            gap += abs(float(mission.route_leg_times(dp.drone, nodes).sum()) - ninety)
    assert gap > 1.0
    assert h.completion == pytest.approx(rec.makespan, rel=1e-12)


def test_a_cut_the_90_degree_figures_fit_and_the_real_turns_break_is_made_again():
    xy = _zigzag(10)
    free = _mission(xy)
    order = list(range(free.n))
    nodes = [0, *(x + 1 for x in order), 0]
    ninety = float(free.leg_times(0, np.asarray(nodes[:-1]), np.asarray(nodes[1:])).sum())
    real = float(free.route_leg_times(0, nodes).sum())
    hold = float(free.hold_time.sum())
    assert real > ninety + 1.0
    lim = hold + 0.5 * (ninety + real)  # the 90° figures fit one sortie, the real turns do not
    mission = _mission(xy, endurance=lim, swap_time=30.0)
    tm = mission.time_matrix(0)
    _, _, old = split_drone(tm, mission.hold_time, np.zeros(mission.n), order, tm[0], 0.0,
                            False, 0.0, math.inf, lim, math.inf, 30.0)
    assert old == [order]
    s = Start(0, 0.0, 0, np.asarray(mission.base), lim, math.inf, 1.0, order, 0.0)
    prob = _Problem(mission, 0.0, [s], order, np.ones((1, mission.n + 1), dtype=bool), [False])
    dp = prob.split([[prob.p + 1, *(x + 1 for x in order), 0]], [False])[0]
    assert len(dp.sorties) == 2 and dp.targets == order  # cut again, the order kept
    assert dp.finish == pytest.approx(_check_plan(mission, s, dp), rel=1e-12)
    # the whole re-plan may reorder instead; its sorties fit all the same
    res = replan(mission, 0.0, [s], order, budget=30.0, rounds=0, seed=0)
    assert res.plans[0].finish == pytest.approx(_check_plan(mission, s, res.plans[0]),
                                                rel=1e-12)


@pytest.mark.parametrize("heights", [False, True])
def test_home_first_is_decided_on_the_flown_times_of_the_turn_from_its_heading(heights):
    """An airborne drone at a tree, its battery short of the trip to the next tree and home
    as flown with a 180° turn there but enough for it with none (and more than the 90°
    figures): facing away it cannot serve that tree and flies home first; facing it, it
    can."""
    xy = np.array([(0.0, 10.0), (0.0, 16.0)])
    mission = _mission(xy, heights=heights, endurance=400.0, reserve=5.0)
    nodes = [1, 2, 0]
    hold = float(mission.node_spray_time[2])
    ninety = float(mission.leg_times(0, np.asarray(nodes[:-1]), np.asarray(nodes[1:])).sum())
    away = float(mission.route_leg_times(0, nodes, 180.0).sum())  # it flew south into T1
    toward = float(mission.route_leg_times(0, nodes, 0.0).sum())
    mid = 0.5 * (ninety + away)
    assert toward < mid < away and ninety < mid  # the 90° figures would call both fits
    for heading, home_first in ((180.0, True), (0.0, False)):
        s = Start(0, 0.0, 1, mission.flight_points[1], 5.0 + hold + mid, math.inf, 1.0,
                  [1], 0.0, heading=heading)
        res = replan(mission, 0.0, [s], [1], budget=5.0, rounds=0, seed=0)
        assert res.plans[0].home_first is home_first
        if home_first:  # nothing it could fly: the tree waits for the next sortie
            assert res.plans[0].first == []
