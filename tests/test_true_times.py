"""Route-aware times: every time a plan gives is one the exported mission flies.

Plans time each stop with its real heading change (``Mission.route_leg_times``); the
estimate of the exported mission file (``motion.estimate``, fitted on SITL flights) agrees
leg by leg; the validator recomputes the turns with its own geometry; sorties whose real time
breaks the battery are cut (``sorties.repair``); lower bounds stay below every real route.
"""

from __future__ import annotations

import itertools
import logging

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sprayplan import solve
from sprayplan._leg_check import LegTimes
from sprayplan.bounds import lower_bound
from sprayplan.errors import PlanValidationError
from sprayplan.export import ExportOptions, plan_missions, sortie_mission, waypoint_loader, wpl_text
from sprayplan.fleet import Drone
from sprayplan.geo import GeoRef
from sprayplan.heights import HeightModel
from sprayplan.io import plan_from_dict, plan_to_dict
from sprayplan.mission import Mission
from sprayplan.motion.estimate import estimate
from sprayplan.motion.missions import parse_wpl
from sprayplan.plan import Plan
from sprayplan.solvers import MaxIterations
from sprayplan.sorties.repair import _fits, cut, fit_true_times
from sprayplan.validate import check, validate

GEO = GeoRef(44.1201, 4.8402, 42.0)


def _mission(xy, crowns=None, heights=True, **drone) -> Mission:
    xy = np.asarray(xy, dtype=float)
    z = np.full(len(xy), 2.5) if crowns is None else np.asarray(crowns, dtype=float)
    d = Drone(**{"speed": 5.0, "motion": "vehicle", **drone})
    return Mission.build([0, 0, 0], np.column_stack([xy, z]), drones=[d], spray_time=2.0,
                         heights=HeightModel() if heights else None, geo=GEO)


def _zigzag(k: int = 8) -> np.ndarray:
    """Stops 1 m apart east and 6 m apart north: every turn is close to 180°."""
    return np.array([(float(i), 8.0 + 6.0 * (i % 2)) for i in range(k)])


class NinetyDegrees(Plan):
    """A plan that times every stop with the matrices' 90° turn (what plans did before)."""

    def sortie_legs(self, drone, sortie):
        nodes = np.concatenate([[0], np.asarray(sortie, dtype=np.int64) + 1, [0]])
        return self.mission.leg_times(drone, nodes[:-1], nodes[1:])


# --- the plan's times are the flown times ----------------------------------------------------
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cells=st.lists(st.tuples(st.integers(-8, 8), st.integers(1, 10)), min_size=2,
                      max_size=6, unique=True),
       crowns=st.lists(st.floats(1.0, 4.0), min_size=6, max_size=6))
def test_route_times_are_the_estimate_of_the_exported_mission(cells, crowns):
    xy = 5.0 * np.asarray(cells, dtype=float)
    m = _mission(xy, crowns[:len(xy)])
    plan = Plan.from_sorties(m, [[list(range(m.n))]])
    sm = sortie_mission(plan, 0, 0, ExportOptions())
    assert sm.extra_flight == 0.0  # the export flies the plan's take-off height
    est = estimate(parse_wpl(wpl_text(waypoint_loader(sm))), m.drones[0].vehicle)
    legs = plan.sortie_legs(0, plan.routes[0].sorties[0])
    assert len(est.legs) == len(legs)
    flown = np.array(est.legs)
    flown[0] += est.takeoff
    flown[-1] += est.end
    # the corner table the planner reads is within 0.1 s per transit corner
    assert np.all(np.abs(legs - flown) <= 0.2 + 1e-6), (legs, flown)
    assert sum(plan.sortie_time(0, plan.routes[0].sorties[0])) == pytest.approx(est.total,
                                                                                abs=0.2 * m.n)


def test_turns_are_what_the_90_degree_figures_missed_on_a_zig_zag():
    m = _mission(_zigzag())
    plan = Plan.from_sorties(m, [[list(range(m.n))]])
    est = estimate(parse_wpl(wpl_text(waypoint_loader(sortie_mission(plan, 0, 0,
                                                                      ExportOptions())))),
                   m.drones[0].vehicle)
    mean = sum(NinetyDegrees(m, plan.routes).sortie_time(0, plan.routes[0].sorties[0]))
    real = sum(plan.sortie_time(0, plan.routes[0].sorties[0]))
    turn = m.drones[0].vehicle.SPRAYPLAN_TURN_DELAY
    assert real - mean > 0.3 * turn * (m.n - 1)  # nearly 180° at every stop but the first
    assert abs(real - est.total) < 0.05 * abs(real - mean)


@settings(max_examples=30, deadline=None)
@given(pts=st.lists(st.tuples(st.floats(-50, 50), st.floats(-50, 50)), min_size=1, max_size=8),
       heights=st.booleans(), heading=st.one_of(st.none(), st.floats(-180, 180)))
def test_validator_turns_agree_with_the_model(pts, heights, heading):
    m = _mission(pts, heights=heights)
    own = LegTimes(m)
    nodes = [0, *range(1, m.n + 1), 0]
    extra, _ = m.turn_extra(0, nodes)
    course = None
    for q, (a, b) in enumerate(zip(nodes[:-1], nodes[1:], strict=True)):
        mine, course = own.turn(0, course, a, b)
        assert mine == pytest.approx(extra[q], abs=1e-6)
    # a heading given before a path from a target counts at its first stop
    if m.n >= 2:
        ex, _ = m.turn_extra(0, [1, 2], heading)
        if heading is not None:
            before = (np.sin(np.radians(heading)), np.cos(np.radians(heading)))
            assert own.turn(0, before, 1, 2)[0] == pytest.approx(ex[0], abs=1e-6)
        else:
            assert ex[0] == 0.0


# --- the validator ---------------------------------------------------------------------------
def test_the_validator_rejects_a_plan_timed_with_90_degree_turns():
    m = _mission(_zigzag())
    good = Plan.from_sorties(m, [[list(range(m.n))]])
    assert check(good) == []
    bad = NinetyDegrees(m, good.routes)
    problems = check(bad)
    assert any("makespan" in p for p in problems) and any("schedule says" in p for p in problems)
    # a file whose figures are the 90° ones is refused too
    doc = plan_to_dict(bad)
    plan, reported = plan_from_dict(doc)
    with pytest.raises(PlanValidationError, match="reported makespan"):
        validate(plan, reported)


def test_old_vehicle_plan_files_still_load_with_their_times_recomputed(caplog):
    m = _mission(_zigzag())
    doc = plan_to_dict(NinetyDegrees(m, Plan.from_sorties(m, [[list(range(m.n))]]).routes))
    doc["format"] = "sprayplan.plan/1"
    with caplog.at_level(logging.INFO, logger="sprayplan"):
        plan, reported = plan_from_dict(doc)
    validate(plan, reported)
    assert "version 1" in caplog.text
    assert plan.makespan > doc["metrics"]["makespan"] + 1.0


# --- repair ----------------------------------------------------------------------------------
def _brute_cut(plan: Plan, sortie: tuple[int, ...]) -> tuple[int, float] | None:
    best = None
    n = len(sortie)
    for mask in range(1 << (n - 1)):
        cuts = [0, *[i + 1 for i in range(n - 1) if mask >> i & 1], n]
        pieces = [sortie[a:b] for a, b in zip(cuts[:-1], cuts[1:], strict=True)]
        fits = [_fits(plan, 0, p) for p in pieces]
        if all(f[0] for f in fits):
            cand = (len(pieces), sum(f[1] for f in fits))
            if best is None or cand < best:
                best = cand
    return best


@pytest.mark.parametrize("seed", range(4))
def test_cut_is_the_fewest_then_quickest_fitting_split(seed):
    rng = np.random.default_rng(seed)
    xy = rng.uniform(-25, 25, size=(6, 2)) + np.array([0.0, 30.0])
    free = _mission(xy)
    order = tuple(int(t) for t in rng.permutation(6))
    whole = sum(Plan(free, ()).sortie_time(0, order))
    trip = float(free.round_trip_time(0).max())
    for share in (0.35, 0.55, 0.8):
        m = _mission(xy, endurance=max(trip, share * whole) * (1 + 1e-9))
        plan = Plan.from_sorties(m, [[order]])
        pieces = cut(plan, 0, order)
        fits = [_fits(plan, 0, p) for p in pieces]
        assert all(f[0] for f in fits)
        assert sorted(t for p in pieces for t in p) == sorted(order)
        want = _brute_cut(plan, order)
        assert want is not None
        assert len(pieces) == want[0]
        assert sum(f[1] for f in fits) == pytest.approx(want[1], rel=1e-12)


def test_a_zig_zag_sortie_over_the_battery_by_its_real_turns_is_cut():
    free = _mission(_zigzag(10))
    order = tuple(range(free.n))
    plan = Plan.from_sorties(free, [[order]])
    mean = sum(NinetyDegrees(free, plan.routes).sortie_time(0, order))
    real = sum(plan.sortie_time(0, order))
    assert real > mean + 1.0
    # a battery the 90° figures fit and the real turns break
    m = _mission(_zigzag(10), endurance=0.5 * (mean + real), swap_time=30.0)
    over = Plan.from_sorties(m, [[order]])
    assert any("over the" in p for p in check(over))
    fixed = validate(fit_true_times(over))
    assert len(fixed.routes[0].sorties) == 2
    assert all(t <= m.drones[0].sortie_limit for t in fixed.metrics.sortie_times[0])
    assert fixed.info["true_time_cuts"] == 1
    # a plan that fits is left alone
    assert fit_true_times(fixed) is fixed


def test_a_cut_piece_goes_to_the_drone_that_finishes_first():
    xy = _zigzag(10)
    d = Drone(speed=5.0, motion="vehicle")
    probe = Mission.build([0, 0, 0], np.column_stack([xy, np.full(10, 2.5)]), drones=[d],
                          spray_time=2.0, heights=HeightModel())
    order = tuple(range(10))
    p0 = Plan.from_sorties(probe, [[order]])
    lim = 0.5 * (sum(NinetyDegrees(probe, p0.routes).sortie_time(0, order))
                 + sum(p0.sortie_time(0, order)))
    d = Drone(speed=5.0, motion="vehicle", endurance=lim, swap_time=30.0)
    m = probe.replace(drones=(d, d))
    fixed = validate(fit_true_times(Plan.from_sorties(m, [[order], []])))
    assert len(fixed.routes[0].sorties) == 1 and len(fixed.routes[1].sorties) == 1


def test_solve_keeps_every_sortie_within_the_battery_by_real_times():
    xy = _zigzag(12)
    free = _mission(xy)
    d = free.drones[0]
    trip = float(free.round_trip_time(0).max())
    m = free.replace(drones=(Drone(speed=5.0, motion="vehicle", endurance=trip * 2.2,
                                   swap_time=20.0),) * 2)
    assert d.flies_vehicle
    for method in ("greedy", "memetic"):
        plan = solve(m, method, stop=MaxIterations(5), seed=0).plan
        for k, times in enumerate(plan.metrics.sortie_times):
            assert all(t <= m.drones[k].sortie_limit * (1 + 1e-9) for t in times)


# --- lower bounds and exports ----------------------------------------------------------------
@pytest.mark.parametrize("heights", [False, True])
def test_lower_bound_is_below_the_best_real_route_on_a_row(heights):
    """Along a row every turn is 0°, so real routes beat the 90° matrices: the bound, which
    allows for that, stays below the brute-force optimum of the real times."""
    xy = np.array([(0.0, 10.0 + 3.0 * i) for i in range(6)])
    m = _mission(xy, heights=heights)
    best = min(sum(Plan(m, ()).sortie_time(0, p)) for p in itertools.permutations(range(m.n)))
    mean = min(sum(NinetyDegrees(m, ()).sortie_time(0, p))
               for p in itertools.permutations(range(m.n)))
    assert best < mean - 1.0
    assert lower_bound(m) <= best + 1e-9


def test_default_exports_fly_the_plan_and_a_higher_clearance_warns(caplog):
    m = _mission(_zigzag(4))
    plan = validate(Plan.from_sorties(m, [[[0, 1, 2, 3]]]))
    with caplog.at_level(logging.WARNING, logger="sprayplan"):
        missions = plan_missions(plan, ExportOptions())
    assert missions[0].extra_flight == 0.0 and "clearance" not in caplog.text
    with caplog.at_level(logging.WARNING, logger="sprayplan"):
        missions = plan_missions(plan, ExportOptions(takeoff_clearance=15.0))
    assert missions[0].extra_flight > 0 and "take-off clearance (15 m)" in caplog.text


def test_a_vertical_leg_keeps_the_heading_as_the_estimate_does():
    """Two trees on one stem position: the leg between them is purely vertical (no turn), and
    the next stop turns from the heading flown before it."""
    xy = [(0.0, 10.0), (0.0, 10.0), (6.0, 10.0), (6.0, 22.0)]
    m = _mission(xy, [2.0, 3.5, 2.5, 3.0])
    plan = validate(Plan.from_sorties(m, [[[0, 1, 2, 3]]]))
    sortie = plan.routes[0].sorties[0]
    extra, _ = m.turn_extra(0, [0, 1, 2, 3, 4, 0])
    assert extra[1] == 0.0  # the vertical leg
    turn = m.drones[0].vehicle.SPRAYPLAN_TURN_DELAY
    assert extra[2] == pytest.approx(turn * (90.0 - 90.0) / 180.0)  # north, then east: 90°
    assert extra[3] == pytest.approx(turn * (90.0 - 90.0) / 180.0)  # east, then north
    own = LegTimes(m)
    course = None
    for q, (a, b) in enumerate(zip([0, 1, 2, 3, 4], [1, 2, 3, 4, 0], strict=True)):
        mine, course = own.turn(0, course, a, b)
        assert mine == pytest.approx(extra[q], abs=1e-9)
    est = estimate(parse_wpl(wpl_text(waypoint_loader(sortie_mission(plan, 0, 0,
                                                                      ExportOptions())))),
                   m.drones[0].vehicle)
    legs = plan.sortie_legs(0, sortie)
    flown = np.array(est.legs)
    flown[0] += est.takeoff
    flown[-1] += est.end
    assert np.all(np.abs(legs - flown) <= 0.2 + 1e-6), (legs, flown)
    # the leg home turns back south-west from north: 180° - atan(6 / 22)
    back = 180.0 - np.degrees(np.arctan2(6.0, 22.0))
    assert extra[4] == pytest.approx(turn * (back - 90.0) / 180.0, abs=1e-9)
