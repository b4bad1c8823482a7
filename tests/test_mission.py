from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sprayplan import Drone, InfeasibleError, InputError, Mission


def test_time_matrix_is_3d_distance_over_speed():
    m = Mission.build([0, 0, 0], [[3, 4, 0], [3, 4, 12]], drones=2, speed=2.0)
    t = m.time_matrix()
    assert t.shape == (3, 3)
    assert t[0, 1] == pytest.approx(2.5)
    assert t[0, 2] == pytest.approx(6.5)
    assert t[1, 2] == pytest.approx(6.0)
    np.testing.assert_allclose(t, t.T)


def test_matrices_are_read_only():
    m = Mission.build([0, 0], [[1, 1, 1]])
    with pytest.raises(ValueError):
        m.time_matrix()[0, 1] = 5.0
    with pytest.raises(ValueError):
        m.targets[0, 0] = 5.0


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 7), st.integers(0, 2**31 - 1))
def test_cost_matrix_folds_spray_time_exactly(n, seed):
    rng = np.random.default_rng(seed)
    m = Mission.build(rng.normal(size=3), rng.normal(size=(n, 3)) * 10,
                      spray_time=rng.uniform(0, 5, n), speed=float(rng.uniform(0.3, 4)))
    tour = [0, *list(rng.permutation(n) + 1), 0]
    c, t = m.cost_matrix(), m.time_matrix()
    folded = sum(c[a, b] for a, b in zip(tour, tour[1:]))
    plain = sum(t[a, b] for a, b in zip(tour, tour[1:])) + m.spray_time.sum()
    assert folded == pytest.approx(plain, rel=1e-12, abs=1e-12)
    # C_ij = c_ij + tau_j (eq. 1) gives the same closed-route total
    eq1 = sum(t[a, b] + (m.node_spray_time[b]) for a, b in zip(tour, tour[1:]))
    assert folded == pytest.approx(eq1, rel=1e-12, abs=1e-12)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(targets=np.zeros((0, 3))), "targets"),
        (dict(targets=[[0, 0, math.nan]]), "targets"),
        (dict(targets=[[0, 0, math.inf]]), "targets"),
        (dict(spray_time=-1.0), "spray_time"),
        (dict(drones=0), "drones"),
        (dict(speed=0.0), "speed"),
        (dict(speed=-2.0), "speed"),
        (dict(endurance=0.0), "endurance"),
    ],
)
def test_bad_missions_are_rejected_with_the_field(kwargs, field):
    args = dict(base=[0, 0, 0], targets=[[1, 2, 3]])
    args.update(kwargs)
    with pytest.raises(InputError) as e:
        Mission.build(**args)
    assert e.value.field == field


def test_feasibility_names_the_out_of_range_tree():
    m = Mission.build([0, 0, 0], [[1, 0, 0], [50, 0, 0]], ids=["a", "far"], endurance=60,
                      spray_time=1)
    with pytest.raises(InfeasibleError, match="target far"):
        m.check_feasible()
    Mission.build([0, 0, 0], [[1, 0, 0], [29, 0, 0]], endurance=60, spray_time=1).check_feasible()


def test_duplicates_are_grouped():
    m = Mission.build([0, 0], [[1, 1, 0], [2, 2, 0], [1, 1, 0]])
    assert m.duplicate_targets() == [[0, 2]]


def test_replace_validates_again():
    m = Mission.build([0, 0], [[1, 1, 0]])
    with pytest.raises(InputError):
        m.replace(drones=())
    assert m.replace(drones=(Drone(), Drone())).m == 2


def test_replace_keeps_leg_times_only_while_the_places_stay():
    from sprayplan.fleet import preset

    rng = np.random.default_rng(3)
    pts = rng.uniform(0, 60, (12, 3))
    m = Mission.build([0, 0, 0], pts, drones=2, spray_time=2.0)
    m = m.replace(drones=(preset("t40"),) * 2)
    t = m.time_matrix()
    # a relaxed fleet (no battery, same motion class) reuses the matrix; costs are rebuilt
    relaxed = m.replace(drones=tuple(dataclasses.replace(d, endurance=None, tank=None)
                                     for d in m.drones), spray_time=np.full(12, 5.0))
    assert relaxed.time_matrix() is t
    assert relaxed.cost_matrix()[1, 2] == pytest.approx(t[1, 2] / 2 + t[2, 1] / 2 + 5.0)
    moved = m.replace(targets=pts + 1.0)
    assert moved.time_matrix() is not t
    fresh = Mission.build([0, 0, 0], pts + 1.0, drones=2, spray_time=2.0)
    fresh = fresh.replace(drones=(preset("t40"),) * 2)
    np.testing.assert_array_equal(moved.time_matrix(), fresh.time_matrix())
