"""The memetic search's independent starts (Params.starts): the best of all starts goes on."""

from __future__ import annotations

import numpy as np
import pytest

from sprayplan import MaxIterations, demo_mission, solve, validate
from sprayplan._kernels.tours import nearest_neighbour
from sprayplan.solvers import memetic
from sprayplan.solvers.memetic import Params

STARTS = Params(ils_from=50, starts=4, start_share=0.2, starts_from=100, starts_below=200,
                max_moves=1, or_opt=False)


def test_the_first_start_best_wins_over_worse_later_starts(monkeypatch):
    """Later starts begin from random orders, split without a local search, and no ILS
    improves any start: the plan must be the first (nearest-neighbour) start's."""
    mission = demo_mission(n=120, drones=3)
    def seeds(self, initial):
        if not getattr(self, "seeded", False):  # this search's first start
            self.seeded = True
            return [self.educate(nearest_neighbour(self.cost, 0))]
        return [self.educate(self.rng.permutation(self.targets))]

    monkeypatch.setattr(memetic._Search, "seeds", seeds)
    monkeypatch.setattr(memetic._Search, "ils_scaled", lambda self, best, steps: None)
    monkeypatch.setattr(memetic._Search, "tsp_phase", lambda self, best: None)
    res = solve(mission, "memetic", time_limit=1.0, seed=0, params=STARTS)
    validate(res.plan)
    assert res.stats["starts"] == 4
    spans = [v for _t, v in res.history]
    assert len(spans) == 1  # the later, worse starts are no new bests
    assert res.plan.metrics.makespan == pytest.approx(spans[0])


def test_starts_give_a_decreasing_history_ending_at_the_plan():
    mission = demo_mission(n=120, drones=3)
    res = solve(mission, "memetic", time_limit=1.0, seed=1,
                params=Params(ils_from=50, starts=4, start_share=0.2, starts_from=100))
    validate(res.plan)
    assert res.stats["starts"] == 4
    spans = [v for _t, v in res.history]
    assert all(b < a for a, b in zip(spans, spans[1:], strict=False))
    assert res.plan.metrics.makespan == pytest.approx(spans[-1])


@pytest.mark.parametrize("n", [99, 200])
def test_one_start_outside_the_field_range_or_without_a_time_budget(n):
    mission = demo_mission(n=n, drones=3)
    res = solve(mission, "memetic", time_limit=0.5, seed=0, params=STARTS)
    assert res.stats["starts"] == 1
    res = solve(demo_mission(n=120, drones=3), "memetic", stop=MaxIterations(20), seed=0,
                params=STARTS)
    assert res.stats["starts"] == 1


def test_starts_are_checked():
    for bad in ({"starts": 0}, {"starts": 4, "start_share": 0.25}, {"start_share": 0.0}):
        with pytest.raises(ValueError):
            Params(**bad)
    assert np.isclose(Params().starts * Params().start_share, 0.4)
