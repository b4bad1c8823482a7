"""Every lower bound stays below brute-force optima, and the tree bounds tighten the old ones."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from sprayplan import Mission, demo_mission, lower_bound
from sprayplan._kernels.split import split_minmax
from sprayplan.bounds import bounds, held_karp_bound, m_tree_bound, spanning_tree_bound

from .conftest import random_mission


def brute_force_optimum(mission) -> float:
    """Min-max optimum: every order of the targets, each split exactly (the split is tested
    against brute force in test_split)."""
    cost = mission.cost_matrix()
    limit = min((d.endurance or np.inf) for d in mission.drones)
    best = np.inf
    for perm in itertools.permutations(range(1, mission.n + 1)):
        value, _ = split_minmax(cost, np.array(perm, dtype=np.int64), mission.m, limit)
        best = min(best, value)
    return float(best)


@pytest.mark.parametrize("case", range(40))
def test_every_bound_is_below_the_brute_force_optimum(case):
    rng = np.random.default_rng(1000 + case)
    n, m = int(rng.integers(1, 7)), int(rng.integers(1, 4))
    far = bool(case % 2)  # half the fields lie away from the base, where the m-tree bound bites
    mission = random_mission(rng, n, m, tau=float(rng.uniform(0, 3)) if case % 3 else 0.0)
    if far:
        mission = mission.replace(base=np.array([-40.0, -30.0, 0.0]))
    opt = brute_force_optimum(mission)
    for name, value in bounds(mission).items():
        assert value <= opt * (1 + 1e-9) + 1e-9, (name, value, opt)


def _degenerate_mission(rng: np.random.Generator, case: int):
    """Targets that coincide (several trees at one spot) or lie on one line (through the
    base or not), where zero-length legs and ties trip tree bounds."""
    n, m = int(rng.integers(2, 7)), int(rng.integers(1, 4))
    kind = case % 3
    if kind == 0:  # a few spots, several trees on each
        spots = rng.uniform(-20, 20, size=(int(rng.integers(1, 3)), 3))
        targets = spots[rng.integers(0, len(spots), size=n)]
    else:  # on a line, evenly or at random, possibly through the base, with repeats
        a = rng.uniform(-20, 20, size=3) if kind == 1 else np.zeros(3)
        d = rng.normal(size=3)
        s = np.sort(rng.uniform(0.5, 30, size=n)) if case % 2 else np.arange(1, n + 1) * 4.0
        if rng.random() < 0.5:
            s[-1] = s[0]
        targets = a + s[:, None] * d
    tau = float(rng.uniform(0, 3)) if case % 4 else 0.0
    return Mission.build([0.0, 0.0, 0.0], targets, drones=m, speed=float(rng.uniform(0.5, 3)),
                         spray_time=tau)


@pytest.mark.parametrize("case", range(36))
def test_bounds_stay_below_the_optimum_with_coincident_and_collinear_targets(case):
    mission = _degenerate_mission(np.random.default_rng(7000 + case), case)
    opt = brute_force_optimum(mission)
    for name, value in bounds(mission).items():
        assert value <= opt * (1 + 1e-9) + 1e-9, (name, value, opt)


def test_three_trees_at_one_spot():
    mission = Mission.build([0, 0, 0], [[3, 4, 0]] * 3, drones=1, spray_time=0.5)
    # one sortie out and back (10 s) and three sprays
    assert brute_force_optimum(mission) == pytest.approx(11.5)
    b = bounds(mission)
    assert b["spanning_tree"] == pytest.approx(5 + 1.5)
    assert lower_bound(mission) == pytest.approx(11.5)


def test_tree_bounds_beat_the_spanning_tree_bound_on_the_demo_field():
    for m in (3, 5):
        mission = demo_mission(drones=m, spray_time=3)
        mst = spanning_tree_bound(mission)
        hk = held_karp_bound(mission)
        mt = m_tree_bound(mission)
        assert mst < hk < mt
        assert lower_bound(mission) == pytest.approx(max(bounds(mission).values()))


def test_bounds_are_cached_per_mission_and_deterministic():
    mission = demo_mission(n=40, drones=3)
    first = bounds(mission)
    assert bounds(mission) == first
    assert bounds(mission.replace(name="copy")) == first  # a new object, same data
