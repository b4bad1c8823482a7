"""Every method returns a valid plan on multi-sortie missions, incl. legs that break the
triangle inequality (height model) and the field survey where the split once lost targets."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from sprayplan import Mission, solve
from sprayplan.errors import InfeasibleError
from sprayplan.fleet import PRESETS, Drone, preset
from sprayplan.heights import HeightModel
from sprayplan.io import read_mission
from sprayplan.options import MissionOptions
from sprayplan.solvers import METHODS, MaxIterations
from sprayplan.solvers.greedy import nearest_neighbour_order
from sprayplan.sorties import fleet_arrays, split_tour
from sprayplan.sorties.repair import fit_true_times
from sprayplan.validate import validate

DATA = Path(__file__).parent / "data"
SURVEY = DATA / "chablais3_trees110_l93.csv"


def _survey(drones: int, **fields: float) -> Mission:
    """The Chablais survey as ``sprayplan plan ... --preset t40 --dose 0.5`` reads it."""
    return read_mission(SURVEY, MissionOptions(crs="EPSG:2154",
                        columns="id=tree_no,x=x_l93,y=y_l93,ground_alt=ground_z_m,height=height_m",
                        base=[974336, 6581661, 1359], preset="t40", dose=0.5, drones=drones,
                        **fields))


SURVEY_CASES = [
    dict(drones=1),
    dict(drones=2, spray_time=3.0, climb_speed=2.0, descent_speed=1.5),
]


def _matrix_work(plan) -> list[float]:
    """Each drone's working time on the matrices' leg times (a 90° turn at every stop)."""
    m = plan.mission
    out = []
    for r in plan.routes:
        t = m.drones[r.drone].swap_time * max(len(r.sorties) - 1, 0)
        for s in r.sorties:
            nodes = np.array([0, *(x + 1 for x in s), 0])
            t += float(m.leg_times(r.drone, nodes[:-1], nodes[1:]).sum()
                       + m.hold_time[list(s)].sum())
        out.append(t)
    return out


def _survey_case(case: dict[str, float]) -> Mission:
    case = dict(case)
    drones = int(case.pop("drones"))
    spray = case.pop("spray_time", None)
    mission = _survey(drones, **case)
    if spray is not None:
        mission = mission.replace(spray_time=np.full(mission.n, spray))
    return mission


@pytest.mark.parametrize("case", SURVEY_CASES)
def test_the_multi_sortie_split_covers_every_target_of_the_survey(case):
    mission = _survey_case(case)
    fa = fleet_arrays(mission)
    assert fa.slack.max() > 0  # the height model breaks the triangle inequality here
    rng = np.random.default_rng(0)
    nn = nearest_neighbour_order(np.asarray(mission.cost_matrix(0)))
    orders = [np.roll(nn, s) for s in range(0, mission.n, 3)]
    orders += [rng.permutation(mission.n) for _ in range(20)]
    for order in orders:
        value, sorties = split_tour(mission, order, fa)
        assert np.isfinite(value)
        flown = sorted(t for ss in sorties for s in ss for t in s)
        assert flown == list(range(mission.n))
        # the makespan reported is that of the sorties returned
        from sprayplan.plan import Plan

        plan = Plan.from_sorties(mission, sorties)
        if mission.drones[0].flies_vehicle:
            # the split prices a sortie at the mean of its two directions on the matrices
            # (the symmetric cost, 90° at every stop); in its quicker direction it is never
            # longer there; the real turns are then checked by the final repair
            validate(fit_true_times(plan.oriented()))
            one = _matrix_work(plan.oriented())
            assert max(one) <= value * (1 + 1e-9)
            both = Plan.from_sorties(mission, [[s[::-1] for s in ss] for ss in sorties])
            mean = [0.5 * (a + b) for a, b in zip(_matrix_work(plan), _matrix_work(both))]
            assert max(mean) == pytest.approx(value, rel=1e-6)
        else:
            validate(plan)
            assert plan.metrics.makespan == pytest.approx(value, rel=1e-6)


@pytest.mark.parametrize("case", SURVEY_CASES)
def test_the_default_solver_plans_the_survey(case):
    mission = _survey_case(case)
    for seed in range(2):
        result = solve(mission, stop=MaxIterations(30), seed=seed)
        validate(result.plan)
        assert result.plan.lower_bound is not None
        assert result.plan.metrics.makespan >= result.plan.lower_bound * (1 - 1e-9)


def _drone(draw: st.DrawFn, far: float) -> Drone:
    """A preset (its endurance cut so that a few trees fill a sortie) or a custom drone."""
    if draw(st.booleans()):
        d = preset(draw(st.sampled_from(sorted(PRESETS))))
        endurance = far / d.speed * draw(st.floats(1.3, 4.0)) + 20.0
        return Drone(speed=d.speed, endurance=endurance, reserve=min(d.reserve, 5.0),
                     tank=d.tank, swap_time=d.swap_time, climb_speed=d.climb_speed,
                     descent_speed=d.descent_speed, name=d.name)
    speed = draw(st.floats(1.0, 8.0))
    vertical = draw(st.booleans())
    return Drone(
        speed=speed,
        climb_speed=draw(st.floats(0.5, 3.0)) if vertical else None,
        descent_speed=draw(st.floats(0.5, 3.0)) if vertical else None,
        endurance=far / speed * draw(st.floats(1.3, 4.0)) + (40.0 if vertical else 0.0),
        reserve=draw(st.floats(0.0, 5.0)),
        tank=draw(st.one_of(st.none(), st.floats(2.0, 12.0))),
        swap_time=draw(st.floats(0.0, 60.0)),
    )


@st.composite
def multi_sortie_missions(draw: st.DrawFn) -> Mission:
    n = draw(st.integers(3, 14))
    rng = np.random.default_rng(draw(st.integers(0, 2**31 - 1)))
    span = draw(st.floats(20.0, 150.0))
    xy = rng.uniform(-span, span, size=(n, 2))
    if draw(st.booleans()):  # a few trees at one spot or in a row
        xy[1] = xy[0]
        xy[2] = (xy[0] + xy[1 % n]) / 2
    ground = rng.uniform(0.0, 12.0, size=n)
    crown = rng.uniform(3.0, 25.0, size=n)
    heights = HeightModel(clearance=draw(st.floats(0.0, 8.0))) if draw(st.booleans()) else None
    targets = np.column_stack([xy, ground + crown])
    spray = rng.uniform(0.0, 6.0, size=n)
    dose = rng.uniform(0.5, 4.0, size=n)
    probe = Mission.build([0.0, 0.0, 0.0], targets, spray_time=spray, heights=heights)
    far = float(probe.round_trip_time(0).max())
    m = draw(st.integers(1, 3))
    first = _drone(draw, far)
    drones = [first if not draw(st.booleans()) else _drone(draw, far) for _ in range(m)]
    return Mission.build([0.0, 0.0, 0.0], targets, drones=drones, spray_time=spray,
                         dose=dose, heights=heights)


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(multi_sortie_missions(), st.integers(0, 3))
def test_every_method_plans_multi_sortie_missions_validly(mission, seed):
    try:
        mission.check_feasible()
    except InfeasibleError:
        assume(False)
    for method in sorted(METHODS):
        result = solve(mission, method, stop=MaxIterations(4), seed=seed)
        plan = validate(result.plan)
        assert sorted(t for r in plan.routes for s in r.sorties for t in s) == \
            list(range(mission.n))
