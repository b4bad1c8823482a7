"""The flight-height model: the transit kernel against its twin, legs, and the one leg-time model."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.distance import cdist

from sprayplan import Drone, Mission, solve, validate
from sprayplan._kernels import reference_transit, transit
from sprayplan.bounds import lower_bound
from sprayplan.errors import InputError
from sprayplan.heights import HeightModel
from sprayplan.io import mission_from_dict, mission_to_dict

from .conftest import frozen


def orchard(rng: np.random.Generator, n: int, span: float = 40.0, *, drones: int = 2,
            speed: float = 3.0, model: HeightModel | None = None) -> Mission:
    xy = rng.uniform(0, span, size=(n, 2))
    ground = 0.2 * xy[:, 0] + rng.uniform(-0.5, 0.5, n)
    crowns = np.column_stack([xy, ground + rng.uniform(2, 12, n)])
    model = model or HeightModel(ground=ground)
    return Mission.build(base=[-5.0, span / 2, 0.0], targets=crowns, drones=drones, speed=speed,
                         spray_time=rng.uniform(1, 4, n), heights=model)


@pytest.mark.parametrize("seed", range(6))
def test_transit_kernel_matches_its_twin(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 40))
    tree_xy = rng.uniform(0, rng.uniform(1, 60), size=(n, 2))
    if seed % 2:  # trees on a lattice: legs along rows and exactly through stems
        tree_xy = np.round(tree_xy / 4) * 4
    tops = rng.uniform(0, 20, n)
    nodes = np.vstack([[[-3.0, 5.0]], tree_xy])  # node 0 the base, node k tree k - 1
    nodes, tree_xy, tops = (frozen(a) for a in (nodes, tree_xy, tops))  # as LegGeometry's
    radius = float(rng.choice([0.0, 0.5, 3.0, 10.0]))
    grid = transit.grid_index(tree_xy, tops, radius)
    fast = transit.leg_obstacle_matrix(nodes, tree_xy, tops, radius, *grid)
    slow = reference_transit.leg_obstacle_matrix(nodes, tree_xy, tops, radius)
    np.testing.assert_array_equal(fast, slow)
    ia, ib = (np.ascontiguousarray(x) for x in np.nonzero(np.ones_like(fast, dtype=bool)))
    pairs = transit.leg_obstacles(ia, ib, nodes, tree_xy, tops, radius, *grid)
    np.testing.assert_array_equal(pairs, fast[ia, ib])
    # every leg that ends at a tree is at least as high as that tree
    assert np.all(fast[:, 1:] >= tops[None, :])


def test_a_mixed_fleet_computes_the_crowns_under_its_legs_once(
        rng: np.random.Generator, monkeypatch: pytest.MonkeyPatch) -> None:
    m = orchard(rng, 25)
    m = m.replace(drones=(Drone(speed=3.0), Drone(speed=5.0)))
    calls: list[int] = []
    full = transit.leg_obstacle_matrix

    def counted(*args: object) -> np.ndarray:
        calls.append(1)
        return full(*args)  # type: ignore[arg-type]

    monkeypatch.setattr(transit, "leg_obstacle_matrix", counted)
    slow, fast = m.time_matrix(0), m.time_matrix(1)
    assert len(calls) == 1
    assert np.all(fast[1:, 1:] <= slow[1:, 1:]) and not np.array_equal(fast, slow)
    # the times agree with legs timed one by one (the per-leg path, not the shared matrix)
    i, j = np.nonzero(np.ones_like(fast, dtype=bool))
    np.testing.assert_allclose(m.leg_time(1, i, j), fast[i, j], rtol=1e-12)


def test_leg_shape_by_hand() -> None:
    # base, a low tree, a tall tree between it and a third tree 20 m further east
    crowns = np.array([[10.0, 0.0, 3.0], [20.0, 1.0, 15.0], [30.0, 0.0, 4.0]])
    model = HeightModel(spray_height=2.0, clearance=5.0, corridor=2.0)
    m = Mission.build(base=[0, 0, 0], targets=crowns, drones=1, speed=2.0, heights=model)
    assert m.legs is not None
    h, up, down, top = m.legs.legs(np.array([1]), np.array([3]))
    # the tall tree (1 m off the track, corridor 2 m) sets the transit altitude: 15 + 5
    assert top[0] == 20.0 and h[0] == 20.0 and up[0] == 20.0 - 5.0 and down[0] == 20.0 - 6.0
    assert float(m.leg_time(0, 1, 3)) == (20.0 + 15.0 + 14.0) / 2.0
    # with a narrower corridor the tall tree is not under the leg
    m2 = m.replace(heights=HeightModel(spray_height=2.0, clearance=5.0, corridor=0.5))
    assert float(m2.leg_time(0, 1, 3)) == (20.0 + (9.0 - 5.0) + (9.0 - 6.0)) / 2.0
    # the flown polyline has the same length as the modelled leg
    path = m.legs.path(1, 3)
    assert np.allclose(path, [[10, 0, 5], [10, 0, 20], [30, 0, 20], [30, 0, 6]])


def brute_leg_times(m: Mission, k: int = 0) -> np.ndarray:
    """Drone k's leg times from the crowns by brute force: every tree against every leg,
    its stem's distance to the leg's ground track by the cross product, the transit
    altitude max(z_a, z_b, highest crown under the leg + clearance)."""
    model = m.heights
    assert model is not None
    d = m.drones[k]
    crowns = np.asarray(m.targets, dtype=float)
    spray = crowns + np.array([0.0, 0.0, model.spray_height])
    nodes = np.vstack([np.asarray(m.base, dtype=float), spray])
    up_speed, down_speed = d.climb_speed or d.speed, d.descent_speed or d.speed
    out = np.zeros((len(nodes), len(nodes)))
    for a, pa in enumerate(nodes):
        for b, pb in enumerate(nodes):
            track = pb[:2] - pa[:2]
            h = math.hypot(*track)
            if h == 0.0:
                up, down = max(pb[2] - pa[2], 0.0), max(pa[2] - pb[2], 0.0)
            else:
                top = max(pa[2], pb[2])
                for x, y, z in crowns:
                    q = np.array([x, y]) - pa[:2]
                    along = float(q @ track) / h
                    if along < 0.0:
                        dist = math.hypot(*q)
                    elif along > h:
                        dist = math.hypot(x - pb[0], y - pb[1])
                    else:
                        dist = abs(track[0] * q[1] - track[1] * q[0]) / h
                    if dist <= model.corridor:
                        top = max(top, z + model.clearance)
                up, down = top - pa[2], top - pb[2]
            out[a, b] = h / d.speed + up / up_speed + down / down_speed
    return out


@given(seed=st.integers(0, 10_000), n=st.integers(1, 20), vertical=st.booleans())
@settings(max_examples=25, deadline=None)
def test_one_leg_time_model(seed: int, n: int, vertical: bool) -> None:
    """The leg times are those computed from the crowns by brute force; the flown paths
    and the validator agree with them."""
    rng = np.random.default_rng(seed)
    m = orchard(rng, n)
    if vertical:
        m = m.replace(drones=(Drone(speed=3.0, climb_speed=1.5, descent_speed=2.0),) * 2)
    t = m.time_matrix(0)
    np.testing.assert_allclose(t, brute_leg_times(m), rtol=1e-12, atol=1e-12)
    if not vertical:
        assert np.array_equal(t, t.T)
    assert np.all(np.diag(t) == 0)
    i, j = rng.integers(0, n + 1, size=2)
    legs = m.legs
    assert legs is not None
    path = legs.path(int(i), int(j))
    length = float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)))
    if not vertical:
        assert length / m.drones[0].speed == pytest.approx(t[i, j], rel=1e-12, abs=1e-12)
    assert np.array_equal(path[0], m.flight_points[i]) and np.array_equal(path[-1], m.flight_points[j])
    # no leg is shorter than the straight line between its spray points
    p = m.flight_points
    straight = np.linalg.norm(p[:, None] - p[None], axis=-1) / m.drones[0].speed
    assert np.all(t >= straight - 1e-9)
    # every plan is valid, and its makespan is above the (shortest-walk) lower bound
    plan = solve(m, "greedy", seed=0).plan
    validate(plan)
    assert plan.metrics.makespan >= lower_bound(m) - 1e-9


def test_round_trip_floor_sees_a_detour() -> None:
    # a very tall tree right between the base and the target: going round via the side
    # tree is quicker, so the lower bound must not use the direct round trip
    crowns = np.array([[20.0, 0.0, 80.0], [40.0, 0.0, 2.0], [20.0, 15.0, 2.0]])
    model = HeightModel(spray_height=1.0, clearance=2.0, corridor=3.0)
    m = Mission.build(base=[0, 0, 0], targets=crowns, drones=3, speed=1.0, heights=model)
    direct = m.round_trip_time(0)[1]
    floor = m.round_trip_floor(0)[1]
    assert floor < direct
    c = m.cost_matrix(0)
    assert floor == pytest.approx(c[0, 3] + c[3, 2] + c[2, 3] + c[3, 0])
    plan = solve(m, "greedy", seed=0).plan
    validate(plan)


def test_missions_without_heights_are_unchanged(rng: np.random.Generator) -> None:
    targets = rng.uniform(0, 30, size=(12, 3))
    m = Mission.build(base=[0, 0, 0], targets=targets, drones=2, speed=1.5)
    p = m.points
    np.testing.assert_allclose(m.time_matrix(0), cdist(p, p) / 1.5, rtol=1e-12, atol=1e-12)
    assert np.array_equal(m.flight_points, p)
    np.testing.assert_array_equal(m.round_trip_floor(0), m.round_trip_time(0))


def test_height_model_round_trips_through_mission_json(rng: np.random.Generator) -> None:
    m = orchard(rng, 15)
    back = mission_from_dict(mission_to_dict(m))
    assert back.heights is not None and m.heights is not None
    assert back.heights.to_dict() == m.heights.to_dict()
    np.testing.assert_array_equal(back.time_matrix(0), m.time_matrix(0))


@pytest.mark.parametrize("kw", [{"spray_height": -1}, {"clearance": float("nan")},
                                {"corridor": "3"}])
def test_bad_height_parameters(kw: dict[str, object]) -> None:
    with pytest.raises(InputError):
        HeightModel(**kw)  # type: ignore[arg-type]
