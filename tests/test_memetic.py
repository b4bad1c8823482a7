"""The memetic solver: optimal on tiny fields, deterministic, valid, within endurance, warm-started."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from sprayplan import (
    DEFAULT_METHOD,
    InfeasibleError,
    MaxIterations,
    Mission,
    NoImprovement,
    Plan,
    demo_mission,
    solve,
    validate,
)
from sprayplan._kernels.split import split_minmax
from sprayplan.routing import neighbour_lists
from sprayplan.solvers.memetic import Params

from .conftest import random_mission


def optimum(mission) -> float:
    cost = mission.cost_matrix()
    limit = min((d.endurance or np.inf) for d in mission.drones)
    best = np.inf
    for perm in itertools.permutations(range(1, mission.n + 1)):
        best = min(best, split_minmax(cost, np.array(perm, dtype=np.int64), mission.m, limit)[0])
    return float(best)


def test_memetic_is_the_default_method():
    assert DEFAULT_METHOD == "memetic"


def test_reaches_the_brute_force_optimum_on_tiny_fields():
    rng = np.random.default_rng(7)
    # iteration-bounded, so deterministic: all 30 hit the optimum
    for case in range(30):
        n, m = int(rng.integers(1, 9)), int(rng.integers(1, 4))
        mission = random_mission(rng, n, m)
        result = solve(mission, "memetic", stop=MaxIterations(60), seed=case)
        validate(result.plan)
        assert result.makespan == pytest.approx(optimum(mission), rel=1e-9), case


def test_same_seed_same_plan_and_other_seeds_still_valid():
    mission = demo_mission(n=60, drones=3, spray_time=2)
    a = solve(mission, "memetic", stop=MaxIterations(40), seed=5)
    b = solve(mission, "memetic", stop=MaxIterations(40), seed=5)
    assert a.plan.routes == b.plan.routes and a.makespan == b.makespan
    c = solve(mission, "memetic", stop=MaxIterations(40), seed=6)
    validate(c.plan)
    assert a.iterations == 40


def test_iterated_local_search_phase_is_valid_repeatable_and_within_endurance():
    # the ILS phase normally runs on large fields only; ils_from=1 turns it on here
    mission = demo_mission(n=60, drones=3, spray_time=2)
    params = Params(ils_from=1, ils_steps=10, ils_ruin=(3, 12))
    free = solve(mission, "memetic", stop=MaxIterations(20), seed=3, params=params)
    again = solve(mission, "memetic", stop=MaxIterations(20), seed=3, params=params)
    assert free.plan.routes == again.plan.routes and free.makespan == again.makespan
    validate(free.plan)
    tight = demo_mission(n=60, drones=3, spray_time=2, endurance=free.makespan * 1.05)
    result = solve(tight, "memetic", stop=MaxIterations(20), seed=3, params=params)
    validate(result.plan)  # checks every sortie against the endurance
    with pytest.raises(ValueError):
        Params(ils_ruin=(5, 2))


def test_beats_or_matches_greedy_and_respects_the_lower_bound():
    mission = demo_mission(n=80, drones=4)
    greedy = solve(mission, "greedy")
    memetic = solve(mission, "memetic", stop=MaxIterations(50), seed=1)
    assert memetic.makespan < greedy.makespan
    assert memetic.plan.lower_bound <= memetic.makespan
    assert memetic.history and memetic.history[-1][1] == pytest.approx(memetic.makespan)


@pytest.mark.parametrize("seed", range(6))
def test_endurance_is_never_exceeded(seed):
    rng = np.random.default_rng(seed)
    n, m = 25, 4
    mission = random_mission(rng, n, m)
    free = solve(mission, "memetic", stop=MaxIterations(20), seed=seed).makespan
    trips = mission.round_trip_time()
    endurance = float(max(trips.max() * 1.01, 0.8 * free))  # tighter than the free optimum
    tight = mission.replace(drones=tuple(d.__class__(speed=d.speed, endurance=endurance)
                                         for d in mission.drones))
    try:
        result = solve(tight, "memetic", stop=MaxIterations(20), seed=seed)
    except InfeasibleError:
        return  # possible: 0.8 x a heuristic makespan may be below the optimum
    validate(result.plan)
    # the endurance binds every sortie (a drone may fly several)
    assert max(t for ts in result.plan.metrics.sortie_times for t in ts) <= endurance * (1 + 1e-9)


def test_short_endurance_means_more_sorties():
    # three targets, each alone fits, but one drone cannot fly them all in one sortie
    mission = Mission.build([0, 0, 0], [[10, 0, 0], [-10, 0, 0], [0, 10, 0]], drones=1,
                            endurance=25, swap_time=3)
    plan = validate(solve(mission, "memetic", stop=MaxIterations(5)).plan)
    assert len(plan.routes[0].sorties) == 3
    assert plan.metrics.makespan == pytest.approx(3 * 20 + 2 * 3)
    two = mission.replace(drones=mission.drones * 3)
    plan = solve(two, "memetic", stop=MaxIterations(5)).plan
    assert sorted(len(r.targets) for r in plan.routes) == [1, 1, 1]


def test_warm_start_never_ends_worse_than_the_initial_plan():
    mission = demo_mission(n=70, drones=3, spray_time=1)
    good = solve(mission, "memetic", stop=MaxIterations(60), seed=2)
    warm = solve(mission, "memetic", stop=MaxIterations(1), seed=9, initial=good.plan)
    validate(warm.plan)
    assert warm.makespan <= good.makespan * (1 + 1e-12)
    # an arbitrary (poor) initial plan is improved
    poor = Plan.from_tours(mission, [list(range(mission.n)), [], []])
    again = solve(mission, "memetic", stop=MaxIterations(1), seed=9, initial=poor)
    assert again.makespan < poor.metrics.makespan
    with pytest.raises(ValueError, match="initial plan"):
        other = demo_mission(n=30, drones=3)
        solve(mission, "memetic", stop=MaxIterations(1),
              initial=Plan.from_tours(other, [list(range(30)), [], []]))


def test_progress_reports_and_no_improvement_stop():
    mission = demo_mission(n=50, drones=3)
    events = []
    result = solve(mission, "memetic", stop=NoImprovement(30), seed=0, progress=events.append)
    assert events and events[-1].best == pytest.approx(result.makespan)
    assert all(e.method == "memetic" for e in events)
    assert result.iterations >= 30


def test_more_drones_than_targets_and_single_target():
    for n, m in ((1, 1), (1, 3), (3, 5)):
        mission = random_mission(np.random.default_rng(n * 10 + m), n, m)
        result = solve(mission, "memetic", stop=MaxIterations(5))
        validate(result.plan)
        assert result.makespan == pytest.approx(optimum(mission), rel=1e-9)


def test_params_are_checked_and_neighbour_lists_are_nearest_first():
    with pytest.raises(ValueError):
        Params(population=0)
    with pytest.raises(ValueError):
        Params(elite=99)
    with pytest.raises(ValueError, match="kick_again_within"):
        Params(kick_again_within=-1.0)
    rng = np.random.default_rng(0)
    cost = random_mission(rng, 30, 2).cost_matrix()
    neigh = neighbour_lists(cost, 6)
    for u in range(1, 31):
        row = cost[u, 1:].copy()
        row[u - 1] = np.inf
        assert list(neigh[u]) == list(np.argsort(row, kind="stable")[:6] + 1)


def test_a_spent_budget_still_returns_a_valid_plan():
    rng = np.random.default_rng(11)
    mission = Mission.build([0, 0, 0], rng.uniform(0, 500, size=(400, 2)), drones=5)
    result = solve(mission, "memetic", time_limit=0.0, seed=1)
    validate(result.plan)
    assert result.iterations == 0 and len(result.history) >= 1


@pytest.mark.parametrize(("params", "budget", "again"), [
    (Params(kick_again=True), None, True),
    (Params(kick_again=False), None, False),
    (Params(kick_again=True), 1000.0, False),  # a long budget: not beyond kick_again_within
    (Params(kick_again=True, kick_again_within=None), 1000.0, True),
    (Params(kick_again=True, kick_again_within=2000.0), 1000.0, True),
])
def test_a_batch_of_kicks_that_improved_is_followed_by_another_with_kick_again(
        params, budget, again, monkeypatch):
    from sprayplan.solvers import memetic
    from sprayplan.stop import FirstOf, MaxRuntime

    kinds: list[str] = []
    real_ils, real_educate = memetic._Search.ils, memetic._Search.educate

    def ils(self, best, steps):
        found = real_ils(self, best, steps)
        kinds.append("better" if found is not None else "kick")
        return found

    def educate(self, giant):
        kinds.append("member")
        return real_educate(self, giant)

    monkeypatch.setattr(memetic._Search, "ils", ils)
    monkeypatch.setattr(memetic._Search, "educate", educate)
    mission = demo_mission(n=40, drones=3, spray_time=2)
    stop = MaxIterations(50) if budget is None else FirstOf(MaxIterations(50), MaxRuntime(budget))
    solve(mission, "memetic", stop=stop, seed=1, params=params)
    after = [b for a, b in itertools.pairwise(kinds[2:]) if a == "better"]  # past the 2 starts
    assert after, "no batch of kicks improved the best"
    assert all(k != "member" for k in after) if again else any(k == "member" for k in after)


class _SpentAfter:
    """A budget spent after ``looks`` looks at it (no clock: the test cannot be flaky)."""

    def __init__(self, looks: int) -> None:
        self.looks = looks

    def __call__(self, best: float) -> bool:
        return self.fraction() >= 1.0

    def fraction(self) -> float:
        self.looks -= 1
        return 1.0 if self.looks < 0 else 0.0


class _SeedsOnly:
    """No budget to look at; stops the loop after the seeds."""

    def __call__(self, best: float) -> bool:
        return True

    def fraction(self) -> None:
        return None


def test_the_seeds_first_local_search_stops_between_parts_once_the_budget_is_spent(monkeypatch):
    from sprayplan.solvers import memetic

    parts: list[int] = []
    resume = memetic.local_search_resume

    def counted(*args):  # type: ignore[no-untyped-def]
        parts.append(args[11])  # max_scans
        return resume(*args)

    monkeypatch.setattr(memetic, "local_search_resume", counted)
    rng = np.random.default_rng(3)
    mission = Mission.build([0, 0, 0], rng.uniform(0, 500, size=(450, 2)), drones=3)
    params = Params()
    # no budget while seeding (no loop after it): the seeds' searches take many parts
    memetic.run(mission, params=params, stop=_SeedsOnly(), seed=0, progress=None,
                initial=None)
    assert len(parts) > 3 and set(parts) == {memetic.LS_SCANS}
    # spent at once: one part, then a valid plan from the partly searched seed
    parts.clear()
    res = memetic.run(mission, params=params, stop=_SpentAfter(0), seed=0, progress=None,
                      initial=None)
    assert len(parts) == 1
    validate(res.plan)
    assert res.iterations == 0


def test_a_stalled_population_restarts_below_ils_from_only():
    mission = random_mission(np.random.default_rng(3), 24, 2)
    runs = {}
    for key, params in (("small", Params(population=5, restart_small=10)),
                        ("off", Params(population=5, restart_small=None)),
                        ("large", Params(population=5, restart_small=10, ils_from=20))):
        result = solve(mission, "memetic", stop=MaxIterations(80), seed=2, params=params)
        validate(result.plan)
        runs[key] = result
    assert runs["small"].stats["restarts"] >= 2  # the optimum of 24 targets comes early
    assert runs["off"].stats["restarts"] == 0
    assert runs["large"].stats["restarts"] == 0  # restart_small is for fields below ils_from
    again = solve(mission, "memetic", stop=MaxIterations(80), seed=2,
                  params=Params(population=5, restart_small=10))
    assert again.plan.routes == runs["small"].plan.routes
    with pytest.raises(ValueError, match="restart_small"):
        Params(restart_small=0)
