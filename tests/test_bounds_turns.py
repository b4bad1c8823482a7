"""The bounds against brute-force optima timed as the vehicle flies: every sortie in its
best order with its real turns (``Mission.route_leg_times``), not the matrices' 90°."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sprayplan import solve
from sprayplan.bounds import bounds, lower_bound
from sprayplan.fleet import Drone
from sprayplan.heights import HeightModel
from sprayplan.large.bound import sortie_bound, turn_table
from sprayplan.large.bound_mixed import mixed_bound
from sprayplan.large.costs import neighbours
from sprayplan.mission import Mission
from sprayplan.motion import turns as vehicle_turns
from sprayplan.solvers import MaxIterations
from sprayplan.validate import validate

from .test_large import _optimum


def true_sortie_times(mis: Mission, drone: int = 0) -> dict[frozenset, float]:
    """Least flown working time of every feasible sortie of ``drone`` (all orders, real
    turns)."""
    d = mis.drones[drone]
    hold = mis.hold_time
    out: dict[frozenset, float] = {}
    for size in range(1, mis.n + 1):
        for group in itertools.combinations(range(mis.n), size):
            if d.tank is not None and float(mis.dose[list(group)].sum()) > d.tank:
                continue
            best = min(float(mis.route_leg_times(drone, [0, *(i + 1 for i in p), 0]).sum())
                       for p in itertools.permutations(group))
            w = best + float(hold[list(group)].sum())
            if d.sortie_limit is None or w <= d.sortie_limit:
                out[frozenset(group)] = w
    return out


def grid_field(n: int, seed: int, m: int, *, jitter: float, gap: float, spread: float,
               heights: bool = False, endurance: float | None = None) -> Mission:
    """Vehicle-model trees in rows of three (straight-ahead stops are possible, so the
    turn term matters), ``spread`` m from the base."""
    rng = np.random.default_rng(seed)
    i = np.arange(n)
    pts = np.column_stack([(i % 3) * gap + rng.normal(0, jitter, n),
                           spread + (i // 3) * 2.0 * gap + rng.normal(0, jitter, n),
                           rng.uniform(0, 2, n)])
    d = Drone(speed=5.0, endurance=endurance or float(rng.uniform(50, 140)) + spread / 2,
              tank=float(rng.uniform(1.0, 2.5)), swap_time=float(rng.uniform(0, 20)),
              motion="vehicle")
    return Mission.build([0, 0, 0], pts, drones=[d] * m, spray_time=rng.uniform(0, 4, n),
                         dose=rng.uniform(0.2, 0.8, n),
                         heights=HeightModel() if heights else None)


def test_turn_table_matches_the_route_turns():
    """Each entry is the turn term ``route_leg_times`` charges that leg on a path
    p -> i -> s (and base -> i -> s)."""
    mis = grid_field(9, 3, 1, jitter=0.4, gap=3.0, spread=10.0)
    near, _ = neighbours(mis, 4)
    pair, base = turn_table(mis, 0, near)
    for i in range(mis.n):
        for a in range(near.shape[1]):
            s = int(near[i, a]) + 1
            leg = mis.route_leg_times(0, [0, i + 1, s])[1] - mis.leg_times(0, [i + 1], [s])[0]
            assert base[i, a] == pytest.approx(leg, abs=1e-9)
            for b in range(near.shape[1]):
                p = int(near[i, b]) + 1
                if p == s:
                    assert pair[i, b, a] == math.inf
                    continue
                # p -> i -> s after a take-off to p: the leg i -> s carries the turn at i
                got = mis.route_leg_times(0, [0, p, i + 1, s])[2] - mis.leg_times(0, [i + 1], [s])[0]
                assert pair[i, b, a] == pytest.approx(got, abs=1e-9)
    # never below the most a turn can save, and 0 straight ahead saves all of it
    save = vehicle_turns.max_saving(mis.drones[0].vehicle)
    assert pair[np.isfinite(pair)].min() >= -save - 1e-12


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("heights", [False, True])
def test_bounds_never_exceed_the_true_time_optimum(seed, heights):
    """Every bound, with the turns a route really flies, on rows where stops go straight."""
    rng = np.random.default_rng(seed)
    n = 5 + seed % 2
    for draw in itertools.count(700 + 50 * seed):  # the first feasible draw
        mis = grid_field(n, draw, 1 + seed % 2, jitter=0.05 * (seed % 3), gap=3.0,
                         spread=float(rng.uniform(0, 40)), heights=heights)
        try:
            mis.check_feasible()
            break
        except Exception:
            continue
    opt = _optimum(mis, true_sortie_times(mis))
    if not math.isfinite(opt):
        pytest.skip("no plan")
    for k in (1, 2, 4):
        assert 0 < sortie_bound(mis, k=k)["makespan"] <= opt * (1 + 1e-9)
    for name, value in bounds(mis).items():
        assert value <= opt * (1 + 1e-9), (name, value, opt)


@settings(max_examples=30, deadline=None)
@given(n=st.integers(2, 6), seed=st.integers(0, 10**6), m=st.integers(1, 2),
       jitter=st.sampled_from([0.0, 0.01, 0.3, 2.0]), gap=st.floats(0.5, 6.0),
       spread=st.floats(0.0, 50.0), k=st.integers(1, 5))
def test_sortie_bound_stays_below_the_true_time_optimum(n, seed, m, jitter, gap, spread, k):
    mis = grid_field(n, seed, m, jitter=jitter, gap=gap, spread=spread)
    try:
        mis.check_feasible()
    except Exception:
        return
    opt = _optimum(mis, true_sortie_times(mis))
    if not math.isfinite(opt):
        return
    got = sortie_bound(mis, k=k)
    assert 0 < got["makespan"] <= opt * (1 + 1e-9)


def test_turn_terms_tighten_the_bound_on_bent_rows():
    """Trees on a zigzag (every stop a sharp turn): the bound with the turns each stop's
    neighbours allow is above the one that lets every leg save a straight-ahead turn."""
    n = 12
    x = np.arange(n) * 3.0
    pts = np.column_stack([x, 20.0 + 3.0 * (np.arange(n) % 2), np.zeros(n)])
    d = Drone(speed=5.0, endurance=300.0, tank=3.0, swap_time=10.0, motion="vehicle")
    mis = Mission.build([0, 0, 0], pts, drones=[d] * 2, spray_time=np.full(n, 2.0),
                        dose=np.full(n, 0.5))
    got = sortie_bound(mis, k=2)
    import sprayplan.large.bound as bound_mod

    save = vehicle_turns.max_saving(d.vehicle)

    def straight_ahead(mission, drone, near):  # every stop saves the most: the old bound
        pair, base = orig(mission, drone, near)
        return np.where(np.isfinite(pair), -save, pair), np.full(base.shape, -save)

    flat = dataclasses.replace(mis)  # a copy with an empty cache
    orig = bound_mod.turn_table
    try:
        bound_mod.turn_table = straight_ahead
        loose = bound_mod.sortie_bound(flat, k=2)
    finally:
        bound_mod.turn_table = orig
    assert got["makespan"] > loose["makespan"]


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 10**6), n=st.integers(8, 40), m=st.integers(1, 3),
       heights=st.booleans())
def test_bound_is_below_every_plan_the_solver_gives(seed, n, m, heights):
    """Validated plans of the solver (timed with their real turns) never beat the bound."""
    mis = grid_field(n, seed, m, jitter=0.2, gap=3.0, spread=20.0, heights=heights,
                     endurance=160.0)
    try:
        mis.check_feasible()
    except Exception:
        return
    res = solve(mis, method="memetic", stop=MaxIterations(30), seed=seed % 7)
    validate(res.plan)
    assert lower_bound(mis) <= res.plan.metrics.makespan * (1 + 1e-9)


def true_fleet_optimum(mis: Mission) -> float:
    """Least makespan of a (mixed) fleet over every assignment of targets to drones, each
    drone's set cut into its best sorties (real turns) with a swap between each two."""
    n, m = mis.n, mis.m
    own: list[dict[frozenset, float]] = []
    for k in range(m):
        sortie = true_sortie_times(mis, k)
        swap = mis.drones[k].swap_time
        best: dict[frozenset, float] = {frozenset(): 0.0}
        for size in range(1, n + 1):
            for c in itertools.combinations(range(n), size):
                s = frozenset(c)
                low = min(s)
                best[s] = min((w + (best[s - part] + swap if s - part else 0.0)
                               for part, w in sortie.items() if low in part and part <= s),
                              default=math.inf)
        own.append(best)
    return min(max(own[k][frozenset(i for i in range(n) if who[i] == k)] for k in range(m))
               for who in itertools.product(range(m), repeat=n))


@pytest.mark.parametrize("seed", range(8))
def test_mixed_bounds_never_exceed_the_true_time_optimum(seed):
    """Two vehicle-model types (speed, battery, tank and swap differ) on rows of trees:
    the assignment programme and every other mixed bound stay below the optimum."""
    rng = np.random.default_rng(900 + seed)
    for draw in itertools.count():
        n = 4 + seed % 2
        base = grid_field(n, 40 * seed + draw, 1, jitter=0.1, gap=3.0,
                          spread=float(rng.uniform(0, 30)), endurance=float(rng.uniform(80, 150)))
        a = base.drones[0]
        b = Drone(speed=a.speed * float(rng.uniform(0.5, 0.9)),
                  endurance=a.endurance * float(rng.uniform(0.7, 1.2)),
                  tank=a.tank * float(rng.uniform(0.5, 1.0)),
                  swap_time=float(rng.uniform(0, 20)), motion="vehicle")
        mis = base.replace(drones=(a, b) if seed % 2 else (a, a, b))
        try:
            mis.check_feasible()
            break
        except Exception:
            continue
    opt = true_fleet_optimum(mis)
    assert math.isfinite(opt)
    got = mixed_bound(mis)
    assert "assignment" in got
    for name, value in got.items():
        assert value <= opt * (1 + 1e-9), (name, value, opt)


def test_assignment_bound_weighs_a_slow_type():
    """When one type is much slower the assignment programme sends the work to the
    faster one, and says the fleet is slower than four fast drones (the strongest-drone
    bound)."""
    rng = np.random.default_rng(5)
    pts = np.column_stack([rng.uniform(0, 60, 40), rng.uniform(80, 140, 40), np.zeros(40)])
    fast = Drone(speed=6.0, endurance=300.0, tank=4.0, swap_time=30.0, motion="vehicle")
    slow = Drone(speed=1.5, endurance=300.0, tank=4.0, swap_time=30.0, motion="vehicle")
    mis = Mission.build([0, 0, 0], pts, drones=[fast, fast, slow, slow],
                        spray_time=np.full(40, 3.0), dose=np.full(40, 0.5))
    got = mixed_bound(mis)
    assert got["assignment"] > got["sorties"] * 1.05


def test_sorties_needed_on_a_field_the_sparse_path_plans(monkeypatch):
    """Its bounds are the sparse sorties bound alone: the work bound is that bound's least
    total work, below the brute-force optimum's, and the sorties count follows from it."""
    import sprayplan.large as large
    from sprayplan.bounds import sorties_needed, total_work_bound

    monkeypatch.setattr(large, "LARGE_N", 3)
    mis = grid_field(6, 11, 1, jitter=0.1, gap=3.0, spread=20.0, endurance=110.0)
    mis = mis.replace(drones=(dataclasses.replace(mis.drones[0], swap_time=0.0),))
    mis.check_feasible()
    values = bounds(mis)
    assert list(values) == ["large_sorties"]
    work = total_work_bound(values, mis)
    least = _optimum(mis, true_sortie_times(mis))  # one drone, no swaps: the least work
    assert float(mis.hold_time.sum()) < work <= least * (1 + 1e-9)
    assert sorties_needed(mis) >= 2  # the holds alone fit one sortie: the legs do not
