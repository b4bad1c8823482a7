"""The sorties bound's ladders (large/bound.py ``ladder``): every plan's k-th farthest
sortie reaches at least the k-th step, and the bound with them stays below brute-force
optima where they bind."""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Iterator

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import sprayplan.large.bound as bound_mod
from sprayplan.fleet import Drone
from sprayplan.mission import Mission

from .test_bounds_turns import true_sortie_times
from .test_large import _optimum


def _groups(draw_sizes: list[int], n: int, rng: np.random.Generator) -> list[np.ndarray]:
    perm = rng.permutation(n)
    cuts = np.cumsum(draw_sizes)[:-1]
    return [g for g in np.split(perm, cuts) if g.size]


@settings(max_examples=200, deadline=None)
@given(n=st.integers(1, 40), seed=st.integers(0, 10**6), kappa=st.floats(0.0, 2.0),
       count=st.booleans(), ends=st.booleans())
def test_every_partition_reaches_the_ladder(n, seed, kappa, count, ends):
    """Any partition into sorties whose u fit the caps (the room set to the least that
    fits it; with ``ends``, less each sortie's first and last targets' excess) has at least as many sorties as the ladder, and its k-th farthest
    sortie is at least the k-th step away."""
    rng = np.random.default_rng(seed)
    u = rng.uniform(0.0, 5.0, n) * (rng.random(n) > 0.1)
    h = np.round(rng.uniform(0.0, 50.0, n), int(rng.integers(0, 3)))  # some ties
    ef, el = rng.uniform(0, 3, n), rng.uniform(0, 3, n)
    sizes = list(rng.integers(1, 6, n))
    groups = _groups(sizes, n, rng)
    need = []
    for g in groups:
        far = float(h[g].max())
        x = float(ef[rng.choice(g)] - ef.min() + el[rng.choice(g)] - el.min()) if ends else 0.0
        need.append(float(u[g].sum()) + x + kappa * far)
    room = max(need)
    extra = None
    if ends and not count:
        extra = np.cumsum(np.sort(ef - ef.min())) + np.cumsum(np.sort(el - el.min()))
    steps = bound_mod.ladder(u, h, room, kappa, count, extra)
    if steps is None:
        assert room - kappa * float(h.max()) <= 1e-6 or u.max() == 0 or count
        return
    fars = np.sort([float(h[g].max()) for g in groups])[::-1]
    assert len(groups) >= steps.size
    assert np.all(fars[:steps.size] >= steps - 1e-9)
    assert np.all(np.diff(steps) <= 0)


def test_ladder_counts_whole_targets():
    """Equal targets, a room of 2.5 of them: the count ladder needs ceil(n / 2) sorties,
    the fractional one n / 2.5."""
    u, h = np.full(10, 2.0), np.linspace(10.0, 1.0, 10)
    assert bound_mod.ladder(u, h, 5.0, 0.0, False).size == 4
    whole = bound_mod.ladder(u, h, 5.0, 0.0, True)
    assert whole.size == 5
    assert whole.tolist() == [10.0, 8.0, 6.0, 4.0, 2.0]
    # the room shrinks with distance: 3 targets near, 1 far
    far = bound_mod.ladder(u, h, 8.0, 0.5, True)
    assert far.tolist()[:2] == [10.0, 9.0]


def even_field(n: int, seed: int, m: int, motion: str) -> Mission:
    """Targets of equal holds at about the same distance, the battery a few of them: the
    sorties' integrality binds."""
    rng = np.random.default_rng(seed)
    ang = rng.uniform(0, 2 * math.pi, n)
    r = rng.uniform(8.0, 14.0, n)
    pts = np.column_stack([r * np.cos(ang), r * np.sin(ang), rng.uniform(0, 2, n)])
    hold = float(rng.uniform(5.0, 15.0))
    trip = 80.0 if motion == "vehicle" else 2 * 14.0 / 4.0  # a round trip, about
    endurance = trip + hold * float(rng.uniform(1.6, 3.4)) + 8.0
    d = Drone(speed=4.0, endurance=endurance, tank=None, swap_time=float(rng.uniform(0, 10)),
              motion=motion)
    return Mission.build([0, 0, 0], pts, drones=[d] * m,
                         spray_time=np.full(n, hold) + rng.uniform(0, 0.3, n),
                         dose=np.full(n, 0.1))


def _solved(fields: Iterable[Mission], motion: str) -> Iterator[tuple[int, Mission, float]]:
    """(index, field, brute-force optimum) of the feasible ``fields`` with a finite optimum
    (vehicle: real turns)."""
    for seed, mis in enumerate(fields):
        try:
            mis.check_feasible()
        except Exception:
            continue
        opt = _optimum(mis, true_sortie_times(mis)) if motion == "vehicle" else _optimum(mis)
        if math.isfinite(opt):
            yield seed, mis, opt


def _without_ladders(mis: Mission, k: int) -> float:
    keep = bound_mod.ladder
    bound_mod.ladder = lambda *a, **kw: None  # type: ignore[assignment]
    try:
        return bound_mod._sortie_bound(mis, k)["makespan"]
    finally:
        bound_mod.ladder = keep


@pytest.mark.parametrize("motion", ["paper", "vehicle"])
def test_ladders_raise_the_bound_and_stay_below_the_optimum(motion):
    """On fields where whole targets fill the battery, the ladders raise the bound on
    some, and never above the brute-force optimum (vehicle: real turns)."""
    raised = 0
    fields = (even_field(5, 900 + seed, 1 + seed % 2, motion) for seed in range(10))
    for seed, mis, opt in _solved(fields, motion):
        for k in (2, 4):
            got = bound_mod._sortie_bound(mis, k)["makespan"]
            assert 0 < got <= opt * (1 + 1e-9), (seed, k, got, opt)
            raised += got > _without_ladders(mis, k) * (1 + 1e-9)
    assert raised > 0


@settings(max_examples=100, deadline=None)
@given(a=st.lists(st.floats(0.0, 4.0), min_size=1, max_size=4), b=st.floats(0.0, 3.0))
def test_held_is_the_best_split_of_the_budget(a, b):
    """``_held`` against every split of the budget that gives each a_j none or just enough
    for its next whole units (floor only steps there)."""
    arr = np.asarray(a)
    got = int(bound_mod._held(arr, b)[0])
    low = high = int(np.floor(arr).sum())  # the best split, rounded down / up
    steps = [[0.0] + [1.0 - (x - math.floor(x)) + j for j in range(5)] for x in a]
    for x in itertools.product(*steps):
        if sum(x) <= b:
            low = max(low, int(np.floor(arr + np.asarray(x)).sum()))
        if sum(x) <= b + 1e-9:
            high = max(high, int(np.floor(arr + np.asarray(x) + 1e-9).sum()))
    assert low <= got <= high


def row_field(n: int, seed: int, m: int, motion: str, *, spread: float, gap: float) -> Mission:
    """Trees on rows across the way out from the base (an orchard block's middle), the
    battery a few of them: a sortie along a row flies little farther from the base."""
    rng = np.random.default_rng(seed)
    per = 3
    i = np.arange(n)
    pts = np.column_stack([((i % per) - (per - 1) / 2) * gap + rng.normal(0, 0.05, n),
                           spread + (i // per) * 4.5 + rng.normal(0, 0.05, n),
                           rng.uniform(2.5, 3.5, n)])
    hold = float(rng.uniform(2.0, 6.0))
    trip = (60.0 if motion == "vehicle" else 0.0) + 2 * spread / 5.0
    d = Drone(speed=5.0, endurance=trip + (hold + 4.0) * float(rng.uniform(1.5, 3.5)),
              tank=None, swap_time=float(rng.uniform(0, 10)), motion=motion)
    return Mission.build([0, 0, 0], pts, drones=[d] * m, spray_time=np.full(n, hold),
                         dose=np.full(n, 0.1))


def _horizontal(mis: Mission):  # type: ignore[no-untyped-def]
    """``radial_lengths`` replaced by the legs' whole horizontal lengths (the old bound)."""
    pts = np.asarray(mis.flight_points)[:, :2]
    return lambda h0, near: np.hypot(*np.moveaxis(pts[near + 1] - pts[1:, None], -1, 0))


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10**6), n=st.integers(2, 30), k=st.integers(1, 8))
def test_radial_travel_is_at_most_the_leg_and_adds_up_to_twice_far(seed, n, k):
    """The two facts the radial excess rests on: a leg moves at most its horizontal length
    away from or towards the base, and a closed sortie's radial travel (base to base, in
    any order) is at least twice its farthest target's distance."""
    rng = np.random.default_rng(seed)
    pts = rng.normal(0, 30, (n + 1, 2))
    h0 = np.hypot(*(pts[1:] - pts[0]).T)
    near = np.stack([rng.choice(np.delete(np.arange(n), i), min(k, max(n - 1, 1)))
                     if n > 1 else np.zeros(1, dtype=np.int64) for i in range(n)])
    got = bound_mod.radial_lengths(h0, near)
    flat = np.hypot(*np.moveaxis(pts[near + 1] - pts[1:, None], -1, 0))
    assert (got <= flat + 1e-9).all()
    order = rng.permutation(n)
    r = np.r_[0.0, h0[order], 0.0]
    assert np.abs(np.diff(r)).sum() >= 2 * h0.max() * (1 - 1e-12)


@pytest.mark.parametrize("motion", ["paper", "vehicle"])
def test_radial_excess_raises_the_bound_on_rows_and_stays_below_the_optimum(motion,
                                                                              monkeypatch):
    """Rows across the way out: charging the legs between trees beyond their radial travel
    (not their length) raises the bound on some fields, never above the brute-force
    optimum (vehicle: real turns)."""
    raised = 0
    fields = (row_field(5, 300 + seed, 1 + seed % 2, motion, spread=float(10 + 6 * seed),
                        gap=2.0) for seed in range(8))
    for seed, mis, opt in _solved(fields, motion):
        for k in (2, 4):
            got = bound_mod._sortie_bound(mis, k)["makespan"]
            assert 0 < got <= opt * (1 + 1e-9), (seed, k, got, opt)
            with monkeypatch.context() as mp:
                mp.setattr(bound_mod, "radial_lengths", _horizontal(mis))
                old = bound_mod._sortie_bound(mis, k)["makespan"]
            assert old <= got * (1 + 1e-12)
            raised += got > old * (1 + 1e-9)
    assert raised > 0


def block_field(seed: int, rows: int, per_row: int, m: int, off: float) -> Mission:
    """A small orchard block (rows along x, the base ``off`` m south of its middle), the
    vehicle model, a battery of a few trees a sortie."""
    rng = np.random.default_rng(seed)
    r, c = np.meshgrid(np.arange(rows), np.arange(per_row), indexing="ij")
    x = c.ravel() * 2.0 + rng.normal(0, 0.05, r.size)
    y = r.ravel() * 4.5 + rng.normal(0, 0.05, r.size)
    z = 3.0 + rng.uniform(-1.0, 1.0, r.size)
    hold = float(rng.uniform(2.0, 6.0))
    far = math.hypot(per_row, off + 4.5 * rows)
    d = Drone(speed=7.0, endurance=60.0 + 2 * far / 5 + (hold + 4.0) * float(rng.uniform(2, 6)),
              tank=float(rng.uniform(1.0, 3.0)), swap_time=float(rng.uniform(0, 30)),
              motion="vehicle")
    return Mission.build([x.mean(), -off, 0.0], np.column_stack([x, y, z]), drones=[d] * m,
                         spray_time=np.full(r.size, hold), dose=np.full(r.size, 0.25))


@settings(max_examples=4, deadline=None)
@given(seed=st.integers(0, 10**6), rows=st.integers(2, 4), per_row=st.integers(3, 8),
       m=st.integers(1, 3), off=st.floats(2.0, 40.0))
def test_bound_is_below_every_solvers_plan_on_orchard_blocks(seed, rows, per_row, m, off):
    """Every method's validated plan (timed with its real turns), and the sparse
    large-field path's, never beat the sorties bound."""
    import sprayplan.large as large
    from sprayplan import solve
    from sprayplan.solvers import METHODS, MaxIterations, large_field
    from sprayplan.validate import validate

    mis = block_field(seed, rows, per_row, m, off)
    try:
        mis.check_feasible()
    except Exception:
        return
    lb = bound_mod.sortie_bound(mis)["makespan"]
    plans = [solve(mis, name, stop=MaxIterations(3), seed=seed % 5).plan for name in METHODS]
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(large, "LARGE_N", 2)
        assert large_field(mis)
        plans.append(solve(mis.replace(), "memetic", stop=MaxIterations(3), seed=1).plan)
    for plan in plans:
        validate(plan)
        assert lb <= plan.metrics.makespan * (1 + 1e-9)
