"""The time-limited path of solve: the bound's ascents stop on a slow clock with a bound
that stays valid, skipped ascents keep the best bound, the finish reserve follows the pace."""

from __future__ import annotations

import time

import numpy as np
import pytest

from sprayplan import bounds as B
from sprayplan import routing
from sprayplan.pace import Pace, PacedDeadline, small_pages
from sprayplan.solvers import finish_reserve

from .conftest import random_mission
from .test_bounds import brute_force_optimum


class SlowClock:
    """A clock that moves ``tick`` seconds each time it is read (an ascent step that takes
    that long)."""

    def __init__(self, tick: float) -> None:
        self.now = 1000.0
        self.tick = tick
        self.reads = 0

    def __call__(self) -> float:
        self.now += self.tick
        self.reads += 1
        return self.now


def _counting(monkeypatch: pytest.MonkeyPatch) -> list[float]:
    """Every value the ascents evaluate, in order."""
    seen: list[float] = []
    inner = B.mtree_value

    def count(*args: object) -> float:
        value = float(inner(*args))  # type: ignore[arg-type]
        seen.append(value)
        return value

    monkeypatch.setattr(B, "mtree_value", count)
    return seen


def test_the_ascent_stops_at_its_deadline_on_a_slow_clock(monkeypatch):
    mission = random_mission(np.random.default_rng(5), 40, 3)
    cost = np.asarray(mission.cost_matrix())
    slow = SlowClock(1.0)
    monkeypatch.setattr(B, "clock", slow)
    seen = _counting(monkeypatch)
    value = B.subgradient_ascent(cost, 3, True, 300, 1e6, None, deadline=slow.now + 2.5)
    assert len(seen) == 3  # step 0, then two reads before the deadline, the third past it
    assert value == max(seen)
    full = B.subgradient_ascent(cost, 3, True, 300, 1e6)
    assert value <= full


def test_bounds_with_a_deadline_stop_on_a_slow_clock_and_are_recomputed_without(monkeypatch):
    mission = random_mission(np.random.default_rng(6), 30, 2).replace(base=np.array([-40.0, -30, 0]))
    slow = SlowClock(1.0)
    monkeypatch.setattr(B, "clock", slow)
    seen = _counting(monkeypatch)
    cut = B.bounds(mission, deadline=slow.now + 6.0)
    assert 2 <= len(seen) <= 8  # both ascents, a few steps each, not 2 x 300
    monkeypatch.undo()
    full = B.bounds(mission)  # the cut-short result is not taken for a full one
    assert set(cut) == set(full)
    for name, value in cut.items():
        assert value <= full[name] * (1 + 1e-12), name


@pytest.mark.parametrize("case", range(16))
@pytest.mark.parametrize("tick", [0.6, 3.0])
def test_a_partial_ascent_bound_stays_below_the_brute_force_optimum(monkeypatch, case, tick):
    rng = np.random.default_rng(2000 + case)
    n, m = int(rng.integers(2, 7)), int(rng.integers(1, 4))
    mission = random_mission(rng, n, m, tau=float(rng.uniform(0, 3)))
    if case % 2:
        mission = mission.replace(base=np.array([-40.0, -30.0, 0.0]))
    slow = SlowClock(tick)
    monkeypatch.setattr(B, "clock", slow)
    partial = B.lower_bound(mission, deadline=slow.now + 4.0)
    assert partial <= brute_force_optimum(mission) * (1 + 1e-9) + 1e-9


@pytest.mark.parametrize("case", range(12))
def test_skipped_ascents_leave_the_best_bound_as_it_was(case):
    """Without limits an ascent capped below the cheap bounds by a real plan's cost is
    skipped; the best bound is the best of all four computed in full."""
    rng = np.random.default_rng(3000 + case)
    n, m = int(rng.integers(5, 40)), int(rng.integers(1, 12))
    mission = random_mission(rng, n, m)
    if case % 3 == 0:
        mission = mission.replace(base=np.array([-60.0, -50.0, 0.0]))
    every = [B.farthest_round_trip(mission), B.spanning_tree_bound(mission),
             B.held_karp_bound(mission), B.m_tree_bound(mission)]
    assert B.lower_bound(mission) == max(every)


@pytest.mark.parametrize("case", range(12))
def test_the_cap_is_the_cost_of_real_routes_and_above_the_m_tree(case):
    rng = np.random.default_rng(4000 + case)
    n, m = int(rng.integers(2, 30)), int(rng.integers(1, 8))
    mission = random_mission(rng, n, m)
    cost = np.asarray(mission.cost_matrix())
    k = min(m, n)
    tour = B._nn_tour(cost)
    cap = B.routes_cost(cost, k, tour)
    # the same routes, cut where the cheapest detours are, costed leg by leg
    nodes = tour[1]
    detour = cost[nodes[1:-2], 0] + cost[0, nodes[2:-1]] - cost[nodes[1:-2], nodes[2:-1]]
    cuts = set((np.argsort(detour, kind="stable")[: k - 1] + 1).tolist())
    walk = [0]
    for q, node in enumerate(nodes[1:-1].tolist(), start=1):
        walk.append(node)
        if q in cuts:
            walk.append(0)
    walk.append(0)
    assert walk.count(0) == k + 1
    assert cap == pytest.approx(sum(cost[a, b] for a, b in zip(walk[:-1], walk[1:])), rel=1e-9)
    assert B.m_tree_bound(mission) * k <= cap * (1 + 1e-9)


def test_neighbour_lists_do_not_depend_on_the_block_size(monkeypatch):
    rng = np.random.default_rng(7)
    cost = rng.uniform(0, 10, size=(120, 120))
    whole = routing.neighbour_lists(cost, 9)
    monkeypatch.setattr(routing, "BLOCK", 300)  # two rows a block
    assert np.array_equal(routing.neighbour_lists(cost, 9), whole)
    rows = cost[1:, 1:].copy()
    np.fill_diagonal(rows, np.inf)
    assert np.array_equal(whole[1:], np.argsort(rows, axis=1, kind="stable")[:, :9] + 1)


def test_the_finish_reserve_follows_the_pace():
    mission = random_mission(np.random.default_rng(8), 50, 2)
    assert finish_reserve(mission, 6.0) == pytest.approx(6.0 * finish_reserve(mission, 1.0))
    pace = Pace()
    assert pace.slowdown() == 1.0  # no CPU time yet: no evidence of a slow machine
    end = time.process_time() + 0.005
    while time.process_time() < end:
        pass
    time.sleep(0.06)  # wall time without CPU time: a process that gets a small share
    assert pace.slowdown() >= 4.0


class FixedPace(Pace):
    def __init__(self, slowdown: float) -> None:
        super().__init__()
        self.value = slowdown

    def slowdown(self) -> float:
        return self.value


def test_the_paced_deadline_keeps_back_the_finish_at_the_current_pace():
    pace = FixedPace(5.0)
    stop = PacedDeadline(time.perf_counter() + 1.0, 0.1, pace)
    assert 0.4 < stop.remaining() <= 0.5  # 1 s less 0.1 CPU s at 5 wall s per CPU s
    assert not stop(0.0) and 0.0 <= (stop.fraction() or 0.0) < 0.2
    pace.value = 12.0  # the share of a core shrinks: the search must stop now
    assert stop(0.0) and stop.remaining() == 0.0 and stop.fraction() == 1.0


def test_small_pages_turns_the_hint_off_and_back():
    from numpy._core import multiarray

    before = multiarray._get_madvise_hugepage()
    with small_pages():
        assert multiarray._get_madvise_hugepage() is False
    assert multiarray._get_madvise_hugepage() == before
