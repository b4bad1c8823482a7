"""Target moves between the drones of a mixed fleet (large/type_moves.py): a piece's
terms time it as flown on each type, every target stays served once, each sortie keeps
the battery and tank of the drone that flies it, the busiest drone never gets longer,
and a fleet of full sorties with unequal sortie counts is evened out."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sprayplan.fleet import Drone
from sprayplan.large.costs import sparse_costs
from sprayplan.large.mixed import drone_types, search
from sprayplan.large.type_moves import all_terms, type_moves
from sprayplan.mission import Mission
from sprayplan.solvers import MaxIterations
from sprayplan.validate import validate

from .test_large_mixed import _best_split, _flown_mean, field, fleet


def _setup(mis: Mission):  # type: ignore[no-untyped-def]
    kinds = drone_types(mis)
    costs = [sparse_costs(mis, kd.rep, 16) for kd in kinds]
    of = {k: kd for kd in kinds for k in kd.drones}
    return kinds, costs, of


def _loads(mis: Mission, of, per_drone) -> list[float]:  # type: ignore[no-untyped-def]
    return [sum(_flown_mean(mis, of[k].rep, s) for s in x) + of[k].swap * max(0, len(x) - 1)
            for k, x in enumerate(per_drone)]


@pytest.mark.parametrize("motion", ["paper", "vehicle"])
def test_a_pieces_terms_are_its_flown_time_on_every_type(motion):
    mis = field(12, 3, fleet(motion))
    kinds, costs, _ = _setup(mis)
    rng = np.random.default_rng(0)
    seqs = [rng.permutation(mis.n)[:7].astype(np.int64), np.asarray([4, 9], dtype=np.int64)]
    for t, kd in enumerate(kinds):
        terms = all_terms(mis, kd, costs[t], seqs)
        for s, tm in zip(seqs, terms):
            for a in range(len(s)):
                for b in range(a + 1, len(s) + 1):
                    got = float(tm.works(np.asarray([a]), np.asarray([b]))[0])
                    want = _flown_mean(mis, kd.rep, s[a:b].tolist())
                    assert got == pytest.approx(want, rel=1e-9, abs=1e-9)
                    piece = tm.piece(a, b)
                    again = float(piece.works(np.asarray([0]), np.asarray([b - a]))[0])
                    assert again == pytest.approx(want, rel=1e-9, abs=1e-9)


@settings(max_examples=5, deadline=None)
@given(seed=st.integers(0, 1000))
def test_moves_keep_every_target_and_limit_and_never_lengthen_the_busiest(seed):
    mis = field(60, seed, fleet("vehicle"))
    kinds, costs, of = _setup(mis)
    plan = search(mis, method="memetic", stop=MaxIterations(0), seed=seed, progress=None).plan
    per_drone = [[list(s) for s in r.sorties] for r in plan.routes]
    per_drone[0] += per_drone[1]  # drone 1's sorties on drone 0: work for the moves
    per_drone[1] = []
    span, out = type_moves(mis, kinds, costs, per_drone)
    assert out[1], "drone 1 gets targets back"
    assert sorted(t for x in out for s in x for t in s) == list(range(mis.n))
    after = _loads(mis, of, out)
    assert span == pytest.approx(max(after), rel=1e-9)
    assert span <= max(_loads(mis, of, per_drone)) * (1 + 1e-9)
    for k, x in enumerate(out):
        for s in x:
            assert _flown_mean(mis, of[k].rep, s) <= of[k].limit * (1 + 1e-9) + 1e-9
            assert float(mis.dose[np.asarray(s)].sum()) <= of[k].tank * (1 + 1e-9) + 1e-9


def _full_sorties() -> tuple[Mission, list[list[list[int]]]]:
    """Tank-full sorties, three on drone 0 and one on each other drone (two types)."""
    a = Drone(speed=4.0, endurance=600.0, tank=2.0, swap_time=5.0)
    b = Drone(speed=3.0, endurance=600.0, tank=1.0, swap_time=5.0)
    pts = np.column_stack([np.arange(1, 17, dtype=float) * 3.0, np.full(16, 5.0), np.zeros(16)])
    mis = Mission.build([0, 0, 0], pts, drones=[a, a, b], spray_time=4.0, dose=0.5)
    per_drone = [[[0, 1, 2, 3], [4, 5, 6, 7], [8, 9, 10, 11]], [[12, 13, 14, 15]], []]
    return mis, per_drone


def test_full_sorties_with_unequal_counts_are_evened_out_within_each_types_limits():
    mis, per_drone = _full_sorties()
    kinds, costs, of = _setup(mis)
    before = max(_loads(mis, of, per_drone))
    span, out = type_moves(mis, kinds, costs, per_drone)
    after = _loads(mis, of, out)
    assert span == pytest.approx(max(after), rel=1e-9)
    assert span < 0.8 * before
    assert out[2], "the small-tank drone flies too"
    for s in out[2]:
        assert float(mis.dose[np.asarray(s)].sum()) <= 1.0 + 1e-9
    assert sorted(t for x in out for s in x for t in s) == list(range(mis.n))
    validate(_plan(mis, out))


def _plan(mis: Mission, per_drone: list[list[list[int]]]):  # type: ignore[no-untyped-def]
    from sprayplan.plan import Plan

    return Plan.from_sorties(mis, per_drone)


def test_the_search_with_moves_is_never_longer_and_repeats(monkeypatch):
    """On a field of full sorties the moves shorten the search's plan; the same seed gives
    the same plan."""
    import sprayplan.large.mixed as mixed

    a = Drone(speed=4.0, endurance=300.0, tank=2.0, swap_time=5.0)
    b = Drone(speed=3.0, endurance=300.0, tank=1.0, swap_time=5.0)
    rng = np.random.default_rng(2)
    pts = np.column_stack([rng.uniform(-30, 30, (80, 2)), np.zeros(80)])
    mis = Mission.build([0, 0, 0], pts, drones=[a, a, a, b, b], spray_time=3.0, dose=0.5)
    runs = [search(mis, method="memetic", stop=MaxIterations(0), seed=0, progress=None).plan
            for _ in range(2)]
    assert runs[0].routes == runs[1].routes
    validate(runs[0])
    monkeypatch.setattr(mixed, "type_moves", lambda mis, kinds, costs, pd: (float("inf"), pd))
    without = search(mis, method="memetic", stop=MaxIterations(0), seed=0, progress=None).plan
    assert runs[0].metrics.makespan <= without.metrics.makespan * (1 + 1e-9)


@pytest.mark.parametrize("seed", range(3))
def test_a_windows_split_is_optimal_by_the_flown_times(seed):
    """A window of a part (fewer targets than the part, in local ids) is split with each
    stop's turn on its own points: its least total against every cut of it timed by the
    model itself (the legs all known: a part over a complete neighbour list)."""
    from sprayplan.large.mixed import Part, _local, _rebuild, part_turns
    from sprayplan.large.solve import linked
    from sprayplan.large.windows import split_window

    a = Drone(speed=4.0, endurance=90.0, tank=2.0, swap_time=7.0, motion="vehicle")
    b = Drone(speed=2.5, endurance=120.0, tank=1.5, swap_time=5.0, motion="vehicle")
    mis = field(14, 40 + seed, [a, b])
    rng = np.random.default_rng(seed)
    dose = np.asarray(mis.dose, dtype=np.float64)
    for kd in drone_types(mis):
        sc = sparse_costs(mis, kd.rep, mis.n - 1)  # every leg known
        ids = np.arange(mis.n, dtype=np.int64)
        near, ncost, base = _local(sc, ids, np.zeros((0, 2), dtype=np.int64))
        part = Part(kd, ids, near, ncost, base, dose, kd.limit,
                    linked(mis.n, [[int(x)] for x in ids], 2), part_turns(mis, kd, ids))
        _rebuild(part)
        window = rng.permutation(np.arange(6, mis.n))[:7].astype(np.int64)  # ids >= 6
        got = split_window(part, window)
        assert got is not None
        best = _best_split(mis, kd, window, dose)
        assert math.isfinite(best)
        assert got[0] == pytest.approx(best, rel=1e-9)
        flown = sum(_flown_mean(mis, kd.rep, s) + kd.swap for s in got[1])
        assert flown == pytest.approx(got[0], rel=1e-9)
