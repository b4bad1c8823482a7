"""The large-field path: sparse costs equal the dense ones, its kernels against their
twins, the scheduler, the sorties bound against brute-force optima, and solve()'s
dispatch (no n x n matrix built)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import sprayplan.large as large
from sprayplan import motion as vehicle_motion
from sprayplan._kernels import reference_large as ref
from sprayplan._kernels.cvrp import local_search, ruin_recreate
from sprayplan._kernels.split_sparse import split_total
from sprayplan.fleet import Drone
from sprayplan.heights import HeightModel
from sprayplan.large.bound import sortie_bound
from sprayplan.large.costs import pair_costs, pair_lower_times, sparse_costs
from sprayplan.large.solve import Sortied, _rebuild_all, linked, turn_model, with_legs
from sprayplan.mission import Mission
from sprayplan.sorties.schedule import assign, loads, lpt

from .conftest import frozen

MODELS = [
    ("paper", {}),
    ("paper", {"climb_speed": 1.5, "descent_speed": 2.5}),
    ("vehicle", {}),
]


def field(n: int, seed: int, *, motion: str = "paper", heights: bool = False, m: int = 2,
          endurance: float | None = 400.0, tank: float | None = 3.0, **drone: float) -> Mission:
    rng = np.random.default_rng(seed)
    pts = np.column_stack([rng.uniform(-40, 40, (n, 2)), rng.uniform(0, 4, n)])
    d = Drone(speed=4.0, endurance=endurance, tank=tank, swap_time=7.0, motion=motion,
              **drone)
    return Mission.build([0, 0, 0], pts, drones=[d] * m, spray_time=rng.uniform(0, 3, n),
                         dose=rng.uniform(0.2, 0.8, n),
                         heights=HeightModel() if heights else None)


@pytest.mark.parametrize("motion,extra", MODELS)
@pytest.mark.parametrize("heights", [False, True])
def test_sparse_costs_equal_the_dense_matrix(motion, extra, heights):
    mis = field(70, 1, motion=motion, heights=heights, **extra)
    sc = sparse_costs(mis, 0, k=9)
    dense = mis.cost_matrix(0)
    rows = np.arange(mis.n)[:, None]
    assert np.array_equal(sc.cost, dense[rows + 1, sc.near + 1])
    assert np.array_equal(sc.base, dense[0, 1:])
    a, b = np.array([0, 3, 5, 0, 7]), np.array([4, 0, 5, 9, 2])
    assert np.array_equal(pair_costs(mis, 0, a, b), dense[a, b])
    assert np.array_equal(pair_lower_times(mis, 0, a, b), mis.lower_time_matrix(0)[a, b])
    # the neighbour lists are the k nearest flight points, without the target itself
    pts = mis.flight_points[1:]
    d = np.linalg.norm(pts[:, None] - pts[None], axis=2)
    np.fill_diagonal(d, np.inf)
    kth = np.sort(d, axis=1)[:, 8]
    assert np.allclose(sc.radius, kth)
    assert not np.any(sc.near == np.arange(mis.n)[:, None])


def test_leg_times_skip_the_matrix_on_large_fields(monkeypatch):
    import sprayplan.mission as mission_mod

    mis = field(30, 2, motion="vehicle")
    dense = mis.time_matrix(0)
    fresh = field(30, 2, motion="vehicle")
    monkeypatch.setattr(mission_mod, "DENSE_MAX", 10)
    a, b = np.array([0, 1, 2, 9]), np.array([5, 0, 3, 9])
    assert np.array_equal(fresh.leg_times(0, a, b), dense[a, b])
    assert np.array_equal(fresh.round_trip_time(0), mis.round_trip_time(0))
    assert not any(isinstance(k, tuple) and k[0] in ("time", "cost") for k in fresh._cache)


def _all_cuts(tour, legs, base, dose, limit, tank, swap):
    n = len(tour)
    best = math.inf
    for mask in range(1 << (n - 1)):
        cuts = [0] + [q + 1 for q in range(n - 1) if mask >> q & 1] + [n]
        total = 0.0
        for a, b in zip(cuts[:-1], cuts[1:]):
            w = base[tour[a]] + sum(legs[a:b - 1]) + base[tour[b - 1]]
            if w > limit * (1 + 1e-9) + 1e-9 or sum(dose[t] for t in tour[a:b]) > tank + 1e-9:
                total = math.inf
                break
            total += w + swap
        best = min(best, total)
    return best


@pytest.mark.parametrize("seed", range(6))
def test_split_total_is_optimal_and_matches_its_twin(seed):
    rng = np.random.default_rng(seed)
    n = 9
    tour = rng.permutation(n).astype(np.int64)
    legs = rng.uniform(1, 5, n - 1)
    base = frozen(rng.uniform(3, 9, n))  # read-only, as the solver's (sparse_costs.base)
    dose = frozen(rng.uniform(0.1, 1.0, n))
    limit, tank, swap = float(rng.uniform(18, 30)), 2.0, float(rng.uniform(0, 6))
    value, starts = split_total(tour, legs, base, dose, limit, tank, swap, 1e-9)
    tv, ts = ref.split_total(tour.tolist(), legs, base, dose, limit, tank, swap, 1e-9)
    assert value == pytest.approx(tv, rel=1e-12)
    assert starts.tolist() == ts
    assert value == pytest.approx(_all_cuts(tour, legs, base, dose, limit, tank, swap), rel=1e-12)


def _turned_split_case(seed: int, heights: bool):
    """A vehicle-model field, a random tour over it, its leg costs and turn terms."""
    from sprayplan._kernels.split_sparse import tour_turns

    mis = field(8, 60 + seed, motion="vehicle", heights=heights,
                endurance=200.0 if heights else 90.0, tank=2.0)
    rng = np.random.default_rng(seed)
    tour = rng.permutation(mis.n).astype(np.int64)
    legs = pair_costs(mis, 0, tour[:-1] + 1, tour[1:] + 1)
    base = frozen(pair_costs(mis, 0, np.zeros(mis.n, dtype=np.int64), np.arange(1, mis.n + 1)))
    turns = turn_model(mis)
    return mis, tour, legs, base, turns, tour_turns(tour, *turns)


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("heights", [False, True])
def test_split_turned_is_optimal_by_the_flown_times(seed, heights):
    """The split with turn terms against its twin and against every cut of the tour,
    each sortie timed by the model itself (mean of its two flown directions)."""
    from sprayplan._kernels.split_sparse import split_turned

    mis, tour, legs, base, turns, tt = _turned_split_case(seed, heights)
    d = mis.drones[0]
    dose = np.asarray(mis.dose, dtype=np.float64)
    limit, tank, swap = float(d.sortie_limit), float(d.tank), float(d.swap_time)
    value, starts = split_turned(tour, legs, base, dose, *tt, limit, tank, swap, 1e-9)
    tv, ts = ref.split_total(tour.tolist(), legs, base, dose, limit, tank, swap, 1e-9,
                             turns=turns)
    assert value == pytest.approx(tv, rel=1e-9)
    assert starts.tolist() == ts
    n = len(tour)
    best = math.inf
    for mask in range(1 << (n - 1)):
        cuts = [0] + [q + 1 for q in range(n - 1) if mask >> q & 1] + [n]
        total = 0.0
        for a, b in zip(cuts[:-1], cuts[1:]):
            s = tour[a:b].tolist()
            w = flown_mean(mis, s)
            if w > limit * (1 + 1e-9) + 1e-9 or dose[s].sum() > tank * (1 + 1e-9) + 1e-9:
                total = math.inf
                break
            total += w + swap
        best = min(best, total)
    assert math.isfinite(best)
    assert value == pytest.approx(best, rel=1e-9)


def test_turn_terms_vanish_without_the_vehicle_model():
    from sprayplan._kernels.split_sparse import split_total, split_turned, tour_turns
    from sprayplan.large.solve import NO_TURNS

    rng = np.random.default_rng(3)
    tour = rng.permutation(9).astype(np.int64)
    legs, base, dose = rng.uniform(1, 5, 8), frozen(rng.uniform(3, 9, 9)), frozen(rng.uniform(0.1, 1.0, 9))
    tt = tour_turns(tour, *NO_TURNS)
    assert all(not np.any(a) for a in tt)
    got = split_turned(tour, legs, base, dose, *tt, 25.0, 2.0, 3.0, 1e-9)
    want = split_total(tour, legs, base, dose, 25.0, 2.0, 3.0, 1e-9)
    assert got[0] == want[0] and got[1].tolist() == want[1].tolist()


@pytest.mark.parametrize("seed", range(3))
def test_resplit_never_worsens_and_keeps_every_target(seed):
    from sprayplan.large.solve import fleet_limits, resplit

    mis = field(60, 80 + seed, motion="vehicle", endurance=160.0)
    sol, args, _ = _solution(mis, 6, seed)
    local_search(np.arange(mis.n, dtype=np.int64), 10**6, mis.n, *sol.arrays(), *args)
    before = sol.objective(args.swap)
    rank = np.asarray(mis.flight_points[1:, 0], dtype=np.float64)
    cut = resplit(sol, sparse_costs(mis, 0, k=6), fleet_limits(mis), args.turns, args.near,
                  args.ncost, rank)
    sol2 = linked(mis.n, sol.sorties() if cut is None else cut, 4)
    _rebuild_all(sol2, args.dose, args.near, args.ncost, args.base, args.turns)
    assert sol2.objective(args.swap) <= before * (1 + 1e-12)
    _check(mis, sol2, args)
    if cut is not None:
        assert sol2.objective(args.swap) < before


def _solution(mis: Mission, k: int, seed: int) -> tuple[Sortied, Args, list[list[int]]]:
    rng = np.random.default_rng(seed)
    sc = sparse_costs(mis, 0, k=k)
    order = rng.permutation(mis.n)
    sorties = [order[i:i + 3].tolist() for i in range(0, mis.n, 3)]
    pairs = np.asarray([(a, b) for s in sorties for a, b in zip(s[:-1], s[1:])]).reshape(-1, 2)
    near, ncost = with_legs(sc, pairs)
    dose = np.asarray(mis.dose, dtype=np.float64)
    turns = turn_model(mis)
    sol = linked(mis.n, sorties, 4)
    _rebuild_all(sol, dose, near, ncost, np.asarray(sc.base), turns)
    d = mis.drones[0]
    args = Args(dose, near, ncost, np.asarray(sc.base), *turns, float(d.sortie_limit),
                float(d.tank), float(d.swap_time), 1e-9)
    return sol, args, sorties


class Args(tuple):
    """The kernels' problem arguments, splatted after the solution's arrays."""

    def __new__(cls, *a):  # type: ignore[no-untyped-def]
        return super().__new__(cls, a)

    dose = property(lambda s: s[0])
    near = property(lambda s: s[1])
    ncost = property(lambda s: s[2])
    base = property(lambda s: s[3])
    turns = property(lambda s: (s[4], s[5], s[6]))
    limit = property(lambda s: s[7])
    tank = property(lambda s: s[8])
    swap = property(lambda s: s[9])
    rtol = property(lambda s: s[10])


def flown_mean(mis: Mission, s: list[int]) -> float:
    """Mean over the two directions of a sortie's flown working time (real turns)."""
    nodes = np.asarray([0, *(t + 1 for t in s), 0])
    hold = float(mis.hold_time[np.asarray(s)].sum())
    return hold + 0.5 * float(mis.route_leg_times(0, nodes).sum()
                              + mis.route_leg_times(0, nodes[::-1]).sum())


def _check(mis: Mission, sol: Sortied, args: Args) -> None:
    got = sol.sorties()
    assert sorted(t for s in got for t in s) == list(range(mis.n))
    for s in got:
        w = flown_mean(mis, s)  # the kernels' work is the model's, turns and all
        r = int(sol.route[s[0]])
        assert sol.rwork[r] == pytest.approx(w, rel=1e-9)
        assert w <= args.limit * (1 + 1e-9) + 1e-9
        assert float(args.dose[s].sum()) <= args.tank * (1 + 1e-9) + 1e-9


@pytest.mark.parametrize("motion,extra", MODELS)
@pytest.mark.parametrize("heights", [False, True])
def test_local_search_reaches_a_local_optimum_of_the_twin(motion, extra, heights):
    mis = field(40, 3, motion=motion, heights=heights, endurance=160.0, **extra)
    sol, args, _start = _solution(mis, 6, 0)
    before = sol.objective(args.swap)
    moves, converged = local_search(np.arange(mis.n, dtype=np.int64), 10**6, mis.n,
                                    *sol.arrays(), *args)
    assert converged and moves > 0
    assert sol.objective(args.swap) < before
    _check(mis, sol, args)
    assert ref.improving_move(sol.sorties(), args.near.tolist(), args.ncost.tolist(),
                              args.base, args.dose, args.limit, args.tank, args.swap,
                              turns=args.turns) is None


@pytest.mark.parametrize("seed", range(3))
def test_ruin_and_recreate_keeps_every_target_once(seed):
    mis = field(50, 4 + seed, motion="vehicle", endurance=160.0)
    sol, args, _ = _solution(mis, 6, seed)
    out = np.empty(12, dtype=np.int64)
    key = np.array(mis.flight_points[1:, 0], dtype=np.float64)  # C order, as the solver's keys
    removed, back = ruin_recreate(seed, 12, mis.n, *sol.arrays(), *args, out, key,
                                  float(seed % 3 - 1))
    assert removed == back > 0
    _check(mis, sol, args)


def _opt_schedule(d, m, swap):
    best = math.inf
    for who in itertools.product(range(m), repeat=len(d)):
        groups = [[i for i, w in enumerate(who) if w == k] for k in range(m)]
        best = min(best, max(loads(d, groups, swap)))
    return best


@pytest.mark.parametrize("seed", range(8))
def test_schedule_improves_lpt_and_stays_near_the_optimum(seed):
    rng = np.random.default_rng(seed)
    d = rng.uniform(50, 400, 7).tolist()
    m, swap = int(rng.integers(2, 4)), float(rng.uniform(0, 60))
    groups = assign(d, m, swap)
    assert sorted(i for g in groups for i in g) == list(range(len(d)))
    span = max(loads(d, groups, swap))
    assert span <= max(loads(d, lpt(d, m, swap), swap)) + 1e-9
    opt = _opt_schedule(d, m, swap)
    assert opt - 1e-9 <= span <= 4 / 3 * opt + swap


def _sortie_times(mis: Mission) -> dict[frozenset, float]:
    """Least flown working time (either order) of every feasible sortie, by target set."""
    n = mis.n
    t = mis.time_matrix(0)
    hold = mis.hold_time
    d = mis.drones[0]
    dp = {}
    for j in range(n):
        dp[(1 << j, j)] = float(t[0, j + 1])
    for mask in range(1, 1 << n):
        for j in range(n):
            cur = dp.get((mask, j))
            if cur is None:
                continue
            for q in range(n):
                if not mask >> q & 1:
                    key = (mask | 1 << q, q)
                    v = cur + float(t[j + 1, q + 1])
                    if v < dp.get(key, math.inf):
                        dp[key] = v
    out = {}
    for mask in range(1, 1 << n):
        members = [i for i in range(n) if mask >> i & 1]
        if d.tank is not None and float(mis.dose[members].sum()) > d.tank:
            continue
        w = min(dp[(mask, j)] + float(t[j + 1, 0]) for j in members) + float(hold[members].sum())
        if d.sortie_limit is None or w <= d.sortie_limit:
            out[frozenset(members)] = w
    return out


def _optimum(mis: Mission, sortie: dict[frozenset, float] | None = None) -> float:
    """Brute-force least makespan: sorties partition the targets (each a set with its
    least working time, ``_sortie_times`` by default); drones fly groups of them."""
    sortie = _sortie_times(mis) if sortie is None else sortie
    n, m, swap = mis.n, mis.m, mis.drones[0].swap_time
    full = frozenset(range(n))

    # least working time of one drone covering exactly a set, with swaps
    one: dict[frozenset, float] = {frozenset(): 0.0}
    for size in range(1, n + 1):
        for c in itertools.combinations(range(n), size):
            s = frozenset(c)
            best = math.inf
            low = min(s)
            for part, w in sortie.items():
                if low in part and part <= s:
                    rest = s - part
                    v = w + (one[rest] + swap if rest else 0.0)
                    best = min(best, v)
            one[s] = best

    def split(rest: frozenset, k: int) -> float:
        if k == 1:
            return one[rest]
        best = one[rest] if not rest else math.inf
        items = sorted(rest)
        for size in range(0, len(items) + 1):
            for c in itertools.combinations(items, size):
                s = frozenset(c)
                best = min(best, max(one[s], split(rest - s, k - 1)))
        return best

    return split(full, m)


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("motion,extra", MODELS)
@pytest.mark.parametrize("heights", [False, True])
def test_sortie_bound_never_exceeds_the_optimum(seed, motion, extra, heights):
    rng = np.random.default_rng(100 + seed)
    n = 6
    mis = field(n, 100 + seed, motion=motion, heights=heights, m=int(rng.integers(1, 3)),
                endurance=float(rng.uniform(90, 200)), tank=float(rng.uniform(0.9, 2.0)),
                **extra)
    try:
        mis.check_feasible()
    except Exception:
        pytest.skip("infeasible draw")
    opt = _optimum(mis)
    assert math.isfinite(opt)
    got = sortie_bound(mis, k=2)
    assert got["makespan"] <= opt * (1 + 1e-9)
    assert got["makespan"] > 0


def rows_field(n: int, seed: int, motion: str, m: int, gap: float, spread: float) -> Mission:
    """Targets in short rows ``gap`` apart, a block ``spread`` m from the base (so legs
    between targets and the take-off / landing legs both matter to the bound)."""
    rng = np.random.default_rng(seed)
    i = np.arange(n)
    pts = np.column_stack([(i % 3) * gap + rng.normal(0, 0.3, n),
                           spread + (i // 3) * 2.5 * gap + rng.normal(0, 0.3, n),
                           rng.uniform(0, 3, n)])
    d = Drone(speed=4.0, endurance=float(rng.uniform(60, 160)) + 4 * spread / 4.0,
              tank=float(rng.uniform(1.0, 2.5)), swap_time=float(rng.uniform(0, 20)),
              motion=motion)
    return Mission.build([0, 0, 0], pts, drones=[d] * m, spray_time=rng.uniform(0, 4, n),
                         dose=rng.uniform(0.2, 0.8, n))


@settings(max_examples=40, deadline=None)
@given(n=st.integers(2, 6), seed=st.integers(0, 10**6), m=st.integers(1, 2),
       motion=st.sampled_from(["paper", "vehicle"]), gap=st.floats(0.5, 8.0),
       spread=st.floats(0.0, 60.0), k=st.integers(1, 4))
def test_sortie_bound_stays_below_the_optimum_on_rows(n, seed, m, motion, gap, spread, k):
    """Any neighbour-list size, rows near or far: never above the brute-force optimum."""
    mis = rows_field(n, seed, motion, m, gap, spread)
    try:
        mis.check_feasible()
    except Exception:
        return
    opt = _optimum(mis)
    if not math.isfinite(opt):
        return
    got = sortie_bound(mis, k=k)
    assert 0 < got["makespan"] <= opt * (1 + 1e-9)
    parts = ("hold", "ends", "between", "radial", "swaps")
    assert sum(got[p] for p in parts) == pytest.approx(got["total_work"] + got["swaps"])


def test_sortie_bound_by_degrees_binds_below_the_optimum():
    """Vehicle-model rows (stops make every leg between targets cost): the degree count
    of those legs is the part that binds on some fields, and stays below the optimum."""
    won = 0
    for seed in range(12):
        mis = rows_field(6, 500 + seed, "vehicle", 1 + seed % 2, 3.0, 30.0)
        try:
            mis.check_feasible()
        except Exception:
            continue
        opt = _optimum(mis)
        got = sortie_bound(mis, k=3)
        assert got["makespan"] <= opt * (1 + 1e-9)
        won += got["by_degrees"] > 0
    assert won > 0


@pytest.mark.parametrize("straight", [True, False])
def test_vehicle_leg_times_grow_with_length_and_height_change(straight):
    """The property ``far_floors`` rests on, on a grid."""
    p = Drone(speed=7.0, motion="vehicle").vehicle
    h = np.linspace(0.0, 120.0, 241)
    dz = np.linspace(0.0, 30.0, 61)
    hh, zz = np.meshgrid(h, dz, indexing="ij")
    zero = np.zeros_like(hh)
    with np.errstate(divide="ignore", invalid="ignore"):
        for up, dn in ((zz, zero), (zero, zz)):
            t = np.asarray(vehicle_motion.leg_time(p, 7.0, hh, up, dn, straight=straight))
            assert np.all(np.diff(t, axis=0) >= -1e-9)
            assert np.all(np.diff(t, axis=1) >= -1e-9)


def test_solve_takes_the_sparse_path_without_a_dense_matrix(monkeypatch):
    import sprayplan.mission as mission_mod
    from sprayplan import solve
    from sprayplan.solvers import MaxIterations

    monkeypatch.setattr(large, "LARGE_N", 30)
    monkeypatch.setattr(mission_mod, "DENSE_MAX", 30)
    mis = field(60, 9, motion="vehicle", m=3, endurance=150.0)
    plans = [solve(mis, "memetic", stop=MaxIterations(40), seed=3).plan for _ in range(2)]
    assert not any(isinstance(k, tuple) and k[0] in ("time", "cost") for k in mis._cache)
    assert plans[0].routes == plans[1].routes
    assert plans[0].lower_bound is not None
    assert plans[0].metrics.makespan >= plans[0].lower_bound
    assert sum(len(r.sorties) for r in plans[0].routes) > 3


def _nearest(xy: np.ndarray) -> np.ndarray:
    from scipy.spatial import cKDTree

    return cKDTree(xy).query(xy, k=2)[1][:, 1].astype(np.int64)


@pytest.mark.parametrize("angle", [0.0, 0.4, 1.3, -2.0])
def test_strip_order_flies_each_row_end_to_end(angle):
    from sprayplan.large.strips import row_direction, strip_order

    rng = np.random.default_rng(7)
    rows, per = 5, 9
    r, c = np.meshgrid(np.arange(rows), np.arange(per), indexing="ij")
    local = np.column_stack([c.ravel() * 2.0, r.ravel() * 4.5]) + rng.normal(0, 0.05, (45, 2))
    rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    xy = local @ rot.T
    near = _nearest(xy)
    assert abs(abs(float(row_direction(xy, near) @ rot[:, 0])) - 1.0) < 1e-3
    start = np.array([8.0, -10.0]) @ rot.T  # beside row 0
    order = strip_order(xy, near, start)
    assert sorted(order.tolist()) == list(range(45))
    row_of = r.ravel()[order]
    assert row_of.tolist() == sorted(row_of.tolist())  # row by row from the start's side
    col_of = c.ravel()[order]
    for k in range(rows):
        cols = col_of[row_of == k]
        assert np.all(np.abs(np.diff(cols)) == 1)  # each row end to end
    ends = [col_of[row_of == k] for k in range(rows)]
    for a, b in zip(ends[:-1], ends[1:]):
        assert a[-1] == b[0]  # boustrophedon: the next row starts where this one ended


@settings(max_examples=30, deadline=None)
@given(n=st.integers(2, 60), seed=st.integers(0, 10**6))
def test_strip_order_is_a_permutation(n, seed):
    from sprayplan.large.strips import strip_order

    rng = np.random.default_rng(seed)
    xy = rng.uniform(-30, 30, (n, 2))
    if seed % 3 == 0:
        xy[: n // 2] = xy[0]  # duplicates
    order = strip_order(xy, _nearest(xy), rng.uniform(-40, 40, 2))
    assert sorted(order.tolist()) == list(range(n))


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("motion", ["paper", "vehicle"])
def test_best_relocation_matches_its_twin(seed, motion):
    from sprayplan._kernels.balance import best_relocation

    mis = field(30, 40 + seed, motion=motion, endurance=260.0, tank=4.0)
    sol, args, _ = _solution(mis, 6, seed)
    dose, near, ncost, base, limit, tank, swap = (args.dose, args.near, args.ncost, args.base,
                                                  args.limit, args.tank, args.swap)
    sorties = [s for s in sol.sorties()]
    routes = [int(sol.route[s[0]]) for s in sorties]
    m = 3
    drone_of = np.full(len(sol.rwork), -1, dtype=np.int64)
    for i, r in enumerate(routes):
        drone_of[r] = i % m
    load = np.zeros(m)
    for i, r in enumerate(routes):
        load[i % m] += sol.rwork[r] + (swap if i >= m else 0.0)
    top = int(np.argmax(load))
    cands = np.asarray([t for s, r in zip(sorties, routes) if drone_of[r] == top for t in s],
                       dtype=np.int64)
    span, u, a, _b = best_relocation(cands, top, drone_of, load, mis.n, sol.succ, sol.pred,
                                    sol.route, sol.legc, sol.turnc, sol.rwork, sol.rload,
                                    sol.rsize, dose, near, ncost, base, *args.turns, limit,
                                    tank, args.rtol)
    twin = ref.best_relocation(sorties, [int(drone_of[r]) for r in routes], near.tolist(),
                               ncost.tolist(), base, dose, limit, tank, swap, top,
                               turns=args.turns)
    if twin[1] is None:
        assert u == -1 and span == math.inf
    else:
        assert span == pytest.approx(twin[0], rel=1e-9)
        assert drone_of[sol.route[u]] == top and drone_of[sol.route[a]] != top


@pytest.mark.parametrize("seed", [1, 2])
def test_balanced_lowers_the_schedule_and_keeps_every_target(seed):
    from sprayplan.large.balance import balanced
    from sprayplan.large.solve import fleet_limits, schedule

    mis = field(60, 70 + seed, motion="vehicle", m=3, endurance=200.0, tank=4.0)
    sol, args, _ = _solution(mis, 6, seed)
    swap = args.swap
    lim = fleet_limits(mis)
    before = schedule(sol, 3, lim)[0]
    span, per_drone = balanced(sol, 3, swap, args.limit, args.tank, args.dose, args.near,
                               args.ncost, args.base, args.rtol, turns=args.turns)
    assert span < before - 1.0  # these fields leave a drone idle after the schedule
    assert sorted(t for d in per_drone for s in d for t in s) == list(range(mis.n))
    _check(mis, sol, args)
    works = []
    for d in per_drone:
        w = sum(flown_mean(mis, s) for s in d)
        works.append(w + swap * max(0, len(d) - 1))
    assert max(works) == pytest.approx(span, rel=1e-9)


@pytest.mark.parametrize("seed", range(3))
def test_recut_of_a_window_gains_what_it_says(seed):
    """A window of sorties re-cut along a key and put back: every target once, the sorties
    timed as the model flies them, the total lower by the gain ``recut`` reported."""
    from sprayplan.large.solve import fleet_limits, recut, replace

    mis = field(60, 90 + seed, motion="vehicle", endurance=160.0)
    sol, args, _ = _solution(mis, 30, seed)
    before = sol.objective(args.swap)
    routes = [r for r in range(len(sol.rwork)) if sol.rsize[r]]
    key = np.array(mis.flight_points[1:, 0], dtype=np.float64)  # C order, as the solver's keys
    got = recut(sol, routes, key, sparse_costs(mis, 0, k=30), fleet_limits(mis), args.turns,
                args.near, args.ncost)
    assert got is not None  # random sorties of three: cutting along x gains
    gain, cut = got
    assert sorted(t for c in cut for t in c) == list(range(mis.n))
    assert replace(sol, routes, cut, tuple(args[:7]))
    _check(mis, sol, args)
    assert sol.objective(args.swap) == pytest.approx(before - gain, rel=1e-9)


@pytest.mark.parametrize("seed", range(3))
def test_recut_of_part_of_the_field_times_its_turns_on_its_own_targets(seed):
    """A window of some sorties only (fewer targets than the field): its new sorties carry
    the turns their own stops make, so the total drops by exactly the gain reported and
    every sortie fits the battery as flown (the base was read from the wrong row)."""
    from sprayplan.large.solve import fleet_limits, recut, replace

    mis = field(60, 90 + seed, motion="vehicle", endurance=160.0)
    sol, args, _ = _solution(mis, 30, seed)
    live = [r for r in range(len(sol.rwork)) if sol.rsize[r]]
    routes = live[: 2 * len(live) // 3]
    before = sol.objective(args.swap)
    key = np.array(mis.flight_points[1:, 0], dtype=np.float64)  # C order, as the solver's keys
    got = recut(sol, routes, key, sparse_costs(mis, 0, k=30), fleet_limits(mis), args.turns,
                args.near, args.ncost)
    assert got is not None
    gain, cut = got
    assert sum(len(c) for c in cut) < mis.n
    assert replace(sol, routes, cut, tuple(args[:7]))
    _check(mis, sol, args)
    assert sol.objective(args.swap) == pytest.approx(before - gain, rel=1e-9)
    limit = float(mis.drones[0].sortie_limit)
    assert all(flown_mean(mis, c) <= limit * (1 + 1e-9) for c in cut)


def test_flown_schedule_evens_the_drones_on_their_flown_times():
    from sprayplan.large.solve import flown_schedule
    from sprayplan.plan import Plan
    from sprayplan.validate import validate

    mis = field(40, 11, motion="vehicle", m=3, endurance=160.0)
    order = np.random.default_rng(2).permutation(mis.n).tolist()
    sorties = [order[i:i + 2] for i in range(0, mis.n, 2)]
    plan = Plan.from_sorties(mis, [sorties[:12], sorties[12:16], sorties[16:]])  # uneven
    got = validate(flown_schedule(plan, mis.drones[0].swap_time))
    assert sorted(s for r in got.routes for s in r.sorties) == \
        sorted(tuple(s) for s in sorties)
    assert got.metrics.makespan < plan.metrics.makespan
    swap = mis.drones[0].swap_time
    dur = [sum(plan.sortie_time(0, s)) for s in sorties]
    assert got.metrics.makespan == pytest.approx(max(loads(dur, assign(dur, 3, swap), swap)))


def test_sparse_path_plans_stacked_targets_validly(monkeypatch):
    """Targets at one ground position (their legs vertical: the kernels charge those stops
    the mean turn, the flown times may differ): the plan still validates."""
    import sprayplan.mission as mission_mod
    from sprayplan import solve
    from sprayplan.solvers import MaxIterations

    monkeypatch.setattr(large, "LARGE_N", 30)
    monkeypatch.setattr(mission_mod, "DENSE_MAX", 30)
    rng = np.random.default_rng(5)
    xy = np.repeat(rng.uniform(-40, 40, (20, 2)), 3, axis=0)  # three crowns a stem
    pts = np.column_stack([xy, np.tile([1.0, 2.5, 4.0], 20)])
    d = Drone(speed=4.0, endurance=150.0, tank=3.0, swap_time=7.0, motion="vehicle")
    mis = Mission.build([0, 0, 0], pts, drones=[d] * 3, spray_time=rng.uniform(0, 3, 60),
                        dose=rng.uniform(0.2, 0.8, 60))
    plan = solve(mis, "memetic", stop=MaxIterations(60), seed=1).plan
    assert sorted(t for r in plan.routes for s in r.sorties for t in s) == list(range(60))
