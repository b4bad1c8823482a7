"""The paper's two methods: brute-force optima on tiny instances, determinism, endurance."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from sprayplan import MaxIterations, Mission, demo_mission, solve, validate
from sprayplan.solvers import conventional, hierarchical
from sprayplan.solvers.hierarchical import fan, sectors_of, theta_of

from .conftest import random_mission

FAST_CONV = conventional.Params(generations=400)
FAST_HIER = dict(generations=400, stall=100)


# ---------------------------------------------------------------------------
# brute force: every assignment of targets to drones, every order (Held-Karp)
# ---------------------------------------------------------------------------


def subset_tsp(cost: np.ndarray, n: int) -> np.ndarray:
    """Optimal closed tour from the base (node 0) through each subset of targets (bitmask)."""
    full = 1 << n
    inf = math.inf
    # h[S][j]: shortest path base -> all of S, ending at target j in S
    h = np.full((full, n), inf)
    for j in range(n):
        h[1 << j, j] = cost[0, j + 1]
    for s in range(1, full):
        for j in range(n):
            if not s >> j & 1 or h[s, j] == inf:
                continue
            for k in range(n):
                if s >> k & 1:
                    continue
                t = s | 1 << k
                v = h[s, j] + cost[j + 1, k + 1]
                if v < h[t, k]:
                    h[t, k] = v
    tsp = np.zeros(full)
    for s in range(1, full):
        tsp[s] = min(h[s, j] + cost[j + 1, 0] for j in range(n) if s >> j & 1)
    return tsp


def brute_minmax(mission: Mission) -> float:
    """Optimal makespan over all assignments into <= m single-sortie routes and all orders."""
    n, m = mission.n, mission.m
    cost = mission.cost_matrix()
    limit = conventional.endurance_limit(mission)
    tsp = subset_tsp(cost, n)
    tsp[tsp > limit * (1 + 1e-12)] = math.inf
    full = (1 << n) - 1
    g = tsp.copy()  # one drone
    for _ in range(m - 1):
        new = g.copy()
        for s in range(1, full + 1):
            sub = s
            while sub:
                v = max(g[s ^ sub], tsp[sub])
                if v < new[s]:
                    new[s] = v
                sub = (sub - 1) & s
        g = new
    return float(g[full])


def brute_sectors(mission: Mission) -> float:
    """Optimal makespan over every sector split (cut points in angular order), exact tours."""
    fn = fan(mission)
    cost = mission.cost_matrix()
    tsp = subset_tsp(cost, mission.n)
    limit = conventional.endurance_limit(mission)
    cuts = fn.cuts.tolist()
    best = math.inf
    for inner in itertools.combinations_with_replacement(cuts, mission.m - 1):
        bounds = [0, *inner, mission.n]
        worst = 0.0
        for a, b in itertools.pairwise(bounds):
            mask = sum(1 << int(t) for t in fn.order[a:b])
            t = tsp[mask]
            worst = max(worst, math.inf if t > limit * (1 + 1e-12) else t)
        best = min(best, worst)
    return best


def tiny_instances(count: int, seed: int, nmax: int = 8):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        n, m = int(rng.integers(3, nmax + 1)), int(rng.integers(2, 4))
        yield random_mission(rng, n, m)


def test_brute_force_helpers_agree_with_each_other():
    for mission in tiny_instances(10, 1, nmax=6):
        assert brute_minmax(mission) <= brute_sectors(mission) + 1e-9


# ---------------------------------------------------------------------------
# optimality on tiny instances
# ---------------------------------------------------------------------------


def test_conventional_reaches_the_brute_force_optimum_on_40_tiny_instances():
    # generation-bounded, so deterministic: all 40 hit the optimum
    for i, mission in enumerate(tiny_instances(40, 7)):
        result = solve(mission, "conventional", params=FAST_CONV, seed=3)
        validate(result.plan)
        assert result.makespan == pytest.approx(brute_minmax(mission), rel=1e-9), i


def test_hierarchical_exact_reaches_the_sector_optimum_on_40_tiny_instances():
    # generation-bounded, so deterministic: all 40 hit the sector optimum
    for i, mission in enumerate(tiny_instances(40, 8)):
        result = solve(mission, "hierarchical", seed=5,
                       params=hierarchical.Params(outer="exact", **FAST_HIER))
        validate(result.plan)
        assert result.makespan == pytest.approx(brute_sectors(mission), rel=1e-9), i
        # sectors are a restriction: never better than the global optimum
        assert result.makespan >= brute_minmax(mission) * (1 - 1e-9), i


@pytest.mark.parametrize("outer", ["slsqp", "cobyla", "nelder-mead"])
def test_nlp_outer_loops_never_end_worse_than_their_equal_angle_start(outer):
    moved = 0
    for mission in tiny_instances(15, 9, nmax=10):
        params = hierarchical.Params(outer=outer, **FAST_HIER)
        result = solve(mission, "hierarchical", seed=5, params=params)
        validate(result.plan)
        probe = hierarchical.Outer(mission, params, 5, None, None)
        start = probe.evaluate(sectors_of(probe.fn, np.full(mission.m, probe.fn.span / mission.m)))
        assert result.makespan <= start + 1e-9
        assert result.makespan >= brute_sectors(mission) - 1e-9
        moved += result.makespan < start - 1e-9
    if outer == "nelder-mead":
        assert moved > 0  # the derivative-free simplex search does leave the start


@pytest.mark.parametrize("outer", ["slsqp", "cobyla", "nelder-mead"])
def test_exact_cut_search_is_never_worse_than_the_nlp_outer_loop(outer):
    rng = np.random.default_rng(11)
    for _ in range(12):
        mission = random_mission(rng, int(rng.integers(3, 12)), int(rng.integers(2, 5)))
        seed = int(rng.integers(100))
        nlp = solve(mission, "hierarchical", seed=seed,
                    params=hierarchical.Params(outer=outer, **FAST_HIER))
        exact = solve(mission, "hierarchical", seed=seed,
                      params=hierarchical.Params(outer="exact", **FAST_HIER))
        assert exact.makespan <= nlp.makespan + 1e-9


def test_bisection_lies_between_the_exact_dp_and_the_equal_angle_start():
    rng = np.random.default_rng(21)
    for _ in range(8):
        mission = random_mission(rng, int(rng.integers(6, 16)), int(rng.integers(2, 5)))
        res = {}
        for search in ("dp", "bisect"):
            params = hierarchical.Params(outer="exact", exact_search=search, **FAST_HIER)
            res[search] = solve(mission, "hierarchical", params=params, seed=1)
            validate(res[search].plan)
        probe = hierarchical.Outer(mission, params, 1, None, None)
        start = probe.evaluate(sectors_of(probe.fn, np.full(mission.m, probe.fn.span / mission.m)))
        assert res["dp"].makespan <= res["bisect"].makespan + 1e-9
        assert res["bisect"].makespan <= start + 1e-9


# ---------------------------------------------------------------------------
# determinism, validity, endurance
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("method,params", [
    ("conventional", conventional.Params(generations=300)),
    ("hierarchical", hierarchical.Params(**FAST_HIER)),
    ("hierarchical", hierarchical.Params(outer="exact", exact_search="bisect", **FAST_HIER)),
    ("hierarchical", hierarchical.Params(outer="cobyla", objective="spread", **FAST_HIER)),
])
def test_same_seed_same_plan(method, params):
    mission = demo_mission(n=40, drones=3, spray_time=1.0)
    a = solve(mission, method, params=params, seed=4)
    b = solve(mission, method, params=params, seed=4)
    validate(a.plan)
    assert a.plan.tours == b.plan.tours
    assert all(len(t) > 0 for t in a.plan.tours)


def test_conventional_stops_on_an_iteration_bound_deterministically():
    mission = demo_mission(n=30, drones=2)
    params = conventional.Params(generations=None, chunk=50)
    a = solve(mission, "conventional", params=params, stop=MaxIterations(120), seed=2)
    b = solve(mission, "conventional", params=params, stop=MaxIterations(120), seed=2)
    assert a.plan.tours == b.plan.tours
    assert a.iterations == 121


def test_conventional_keeps_every_route_within_the_endurance():
    rng = np.random.default_rng(3)
    for _ in range(10):
        mission = random_mission(rng, 8, 3)
        free = solve(mission, "conventional", params=FAST_CONV, seed=1)
        limit = 1.02 * brute_minmax(mission)
        tight = mission.replace(drones=tuple(d.__class__(speed=d.speed, endurance=limit)
                                             for d in mission.drones))
        result = solve(tight, "conventional", params=FAST_CONV, seed=1)
        validate(result.plan)
        assert result.makespan <= limit * (1 + 1e-9)
        assert free.makespan >= brute_minmax(mission) - 1e-9


def _polar(r: float, deg: float) -> list[float]:
    return [r * math.cos(math.radians(deg)), r * math.sin(math.radians(deg)), 0.0]


def test_hierarchical_treats_over_endurance_sectors_as_infeasible():
    # equal angles put the targets at 100, 170 and 175 degrees in one sector whose tour
    # (29.4 s) is over the 27 s endurance; {10, 100} + {170, 175} (max 25.1 s) fits
    targets = [_polar(3, 10), _polar(5, 100), _polar(12, 170), _polar(12, 175)]
    limit = 27.0
    mission = Mission.build([0, 0, 0], targets, drones=2, endurance=limit)
    fn = fan(mission)
    tsp = subset_tsp(mission.cost_matrix(), 4)
    equal = sectors_of(fn, np.full(2, fn.span / 2))
    assert max(tsp[sum(1 << int(t) for t in fn.order[a:b])] for a, b in equal) > limit
    for outer in ("cobyla", "nelder-mead", "exact"):
        result = solve(mission, "hierarchical", params=hierarchical.Params(outer=outer), seed=0)
        validate(result.plan)
        assert result.makespan == pytest.approx(brute_sectors(mission))
    # the gradient NLP cannot leave the infeasible start: the sectors' tours are then flown
    # in several sorties each, every sortie within the endurance
    for m in (2, 1):
        result = solve(mission.replace(drones=mission.drones[:m]), "hierarchical",
                       params=hierarchical.Params(outer="slsqp"), seed=0)
        plan = validate(result.plan)
        assert result.stats["phase"] == "relaxed tours split into sorties"
        assert sum(len(r.sorties) for r in plan.routes) > m
        assert max(t for ts in plan.metrics.sortie_times for t in ts) <= limit


def test_fan_angles_sectors_and_theta_round_trip():
    mission = demo_mission(n=60, drones=4)
    fn = fan(mission)
    assert 0 < fn.span <= math.pi + 1e-9  # the base is at the field's edge
    assert np.all(np.diff(fn.alpha) >= 0)
    assert sorted(fn.order.tolist()) == list(range(60))
    theta = np.array([0.3, 0.1, 0.4, 0.2]) * fn.span
    sec = sectors_of(fn, theta)
    assert sec[0][0] == 0 and sec[-1][1] == 60
    assert all(a <= b for a, b in sec) and all(s[1] == t[0] for s, t in itertools.pairwise(sec))
    back = theta_of(fn, sec)
    assert back.sum() == pytest.approx(fn.span)
    assert sectors_of(fn, back) == sec
    # a base inside the ring of targets sees almost the full circle
    ring = [[math.cos(a), math.sin(a), 0] for a in np.linspace(0, 2 * math.pi, 12, endpoint=False)]
    fr = fan(Mission.build([0, 0, 0], ring, drones=2))
    assert fr.span == pytest.approx(2 * math.pi * 11 / 12)


def test_paper_methods_report_progress_throttled():
    events = []
    mission = demo_mission(n=50, drones=3)
    solve(mission, "conventional", params=conventional.Params(generations=2000, chunk=100),
          progress=events.append, seed=0)
    assert events and events[-1].method == "conventional"
    assert all(b.best <= a.best for a, b in itertools.pairwise(events))
    assert len(events) <= 25


def test_params_are_checked():
    with pytest.raises(ValueError):
        conventional.Params(population=81)
    with pytest.raises(ValueError):
        hierarchical.Params(outer="exact", objective="spread")
    with pytest.raises(ValueError):
        hierarchical.Params(outer="fmincon")


@pytest.mark.parametrize("method,params", [
    ("conventional", conventional.Params(generations=None)),
    ("hierarchical", hierarchical.Params(outer="exact")),
    ("hierarchical", hierarchical.Params(outer="nelder-mead")),
])
def test_a_time_limit_cuts_the_search_but_still_gives_a_valid_plan(method, params):
    mission = demo_mission(n=60, drones=3)
    result = solve(mission, method, params=params, time_limit=0.0, seed=0)
    validate(result.plan)
    assert len(result.plan.tours) == 3


def test_one_drone_gets_one_tour_through_everything():
    mission = demo_mission(n=12, drones=1)
    for method in ("conventional", "hierarchical"):
        result = solve(mission, method, seed=0)
        validate(result.plan)
        assert sorted(result.plan.tours[0]) == list(range(12))


def test_exact_bisection_honours_the_endurance():
    mission = demo_mission(n=60, drones=3)
    params = hierarchical.Params(outer="exact", exact_search="bisect", **FAST_HIER)
    free = solve(mission, "hierarchical", params=params, seed=2)
    limit = 1.02 * free.makespan
    tight = demo_mission(n=60, drones=3, endurance=limit)
    result = solve(tight, "hierarchical", params=params, seed=2)
    validate(result.plan)
    assert result.makespan <= limit
    assert all(t <= limit for t in result.stats["sector_times"])


def test_conventional_never_returns_worse_than_an_initial_plan():
    mission = demo_mission(n=50, drones=3)
    start = solve(mission, "greedy").plan
    for gens in (0, 100):
        result = solve(mission, "conventional", params=conventional.Params(generations=gens),
                       initial=start, seed=1)
        assert result.makespan <= start.makespan + 1e-9
        if gens == 0:
            assert result.plan.tours == start.tours
