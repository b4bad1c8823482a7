from __future__ import annotations

import numpy as np
import pytest

from sprayplan import InfeasibleError, Mission, solve, validate

from .conftest import brute_force_split, random_mission


def test_greedy_equals_the_optimal_split_of_its_order_on_50_tiny_instances():
    rng = np.random.default_rng(2026)
    for _ in range(50):
        n, m = int(rng.integers(1, 9)), int(rng.integers(1, 4))
        mission = random_mission(rng, n, m)
        result = solve(mission, "greedy", seed=0)
        validate(result.plan)
        order = [t + 1 for t in result.stats["order"]]
        assert sorted(order) == list(range(1, n + 1))
        best = brute_force_split(mission.cost_matrix(), order, m)
        assert result.plan.metrics.makespan == pytest.approx(best, rel=1e-9)
        assert result.plan.lower_bound is not None
        assert result.plan.lower_bound <= result.plan.metrics.makespan + 1e-9


def test_greedy_respects_endurance_with_more_sorties():
    # endurance is per sortie: one drone flies the two trees in two sorties
    m = Mission.build([0, 0, 0], [[10, 0, 0], [-10, 0, 0]], drones=1, endurance=30,
                      swap_time=5)
    plan = solve(m, "greedy").plan
    assert [len(s) for s in plan.routes[0].sorties] == [1, 1]
    assert plan.metrics.makespan == pytest.approx(20 + 5 + 20)
    m2 = m.replace(drones=m.drones * 2)
    plan = solve(m2, "greedy").plan
    assert sorted(len(r.targets) for r in plan.routes) == [1, 1]


def test_out_of_range_tree_is_infeasible_before_solving():
    m = Mission.build([0, 0, 0], [[10, 0, 0], [100, 0, 0]], drones=3, endurance=60)
    with pytest.raises(InfeasibleError, match="target 2 "):  # ids from 1
        solve(m, "greedy")
