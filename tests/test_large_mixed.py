"""The large-field path for mixed fleets and fleets without limits: sparse costs per motion
class equal the dense ones, the route-cut kernel against its twin and brute force, the
mixed scheduler, the bound against brute-force optima, plans that validate, solve()'s
dispatch (no n x n matrix built) and the fail-fast memory check of the dense methods."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import sprayplan.large as large
import sprayplan.mission as mission_mod
from sprayplan import solve
from sprayplan._kernels import reference_mixed as ref
from sprayplan._kernels.split_routes import fewest_routes
from sprayplan.cli import main
from sprayplan.fleet import Drone
from sprayplan.heights import HeightModel
from sprayplan.large import memory
from sprayplan.large.bound_mixed import mixed_bound, mixed_lower_bound
from sprayplan.large.costs import sparse_costs
from sprayplan.large.mixed import drone_types, search
from sprayplan.mission import Mission
from sprayplan.solvers import MaxIterations
from sprayplan.sorties.schedule_mixed import assign_mixed, mixed_loads, mixed_lpt
from sprayplan.validate import validate

from .conftest import frozen
from .fleet_cases import brute_force_fleet, tiny_fleet_mission


def fleet(motion: str, *, limits: bool = True) -> list[Drone]:
    """Two types of two motion classes: fast with a big tank, slow with a small one."""
    if not limits:
        return [Drone(speed=4.0, motion=motion), Drone(speed=4.0, motion=motion),
                Drone(speed=2.5, motion=motion)]
    a = Drone(speed=4.0, endurance=400.0, tank=3.0, swap_time=7.0, motion=motion)
    b = Drone(speed=2.5, endurance=300.0, tank=1.5, swap_time=5.0, motion=motion,
              climb_speed=1.5 if motion == "paper" else None)
    return [a, a, b]


def field(n: int, seed: int, drones: list[Drone], *, heights: bool = False) -> Mission:
    rng = np.random.default_rng(seed)
    pts = np.column_stack([rng.uniform(-40, 40, (n, 2)), rng.uniform(0, 4, n)])
    return Mission.build([0, 0, 0], pts, drones=drones, spray_time=rng.uniform(0, 3, n),
                         dose=rng.uniform(0.2, 0.8, n),
                         heights=HeightModel() if heights else None)


@pytest.mark.parametrize("motion", ["paper", "vehicle"])
@pytest.mark.parametrize("heights", [False, True])
def test_sparse_costs_of_every_motion_class_equal_the_dense_matrix(motion, heights):
    mis = field(60, 2, fleet(motion), heights=heights)
    reps, _ = mis.motion_classes()
    assert len(reps) == 2
    rows = np.arange(mis.n)[:, None]
    for rep in reps:
        sc = sparse_costs(mis, rep, k=7)
        dense = mis.cost_matrix(rep)
        assert np.array_equal(sc.cost, dense[rows + 1, sc.near + 1])
        assert np.array_equal(sc.base, dense[0, 1:])
    # the two classes really differ
    assert not np.array_equal(mis.cost_matrix(reps[0]), mis.cost_matrix(reps[1]))


def _brute_fewest(legs, base, limit):
    n = len(base)
    best = 0
    for mask in range(1 << (n - 1)):
        cuts = [0] + [q + 1 for q in range(n - 1) if mask >> q & 1] + [n]
        ok = all(base[a] + sum(legs[a:b - 1]) + base[b - 1] <= limit * (1 + 1e-9)
                 for a, b in itertools.pairwise(cuts))
        if ok and (best == 0 or len(cuts) - 1 < best):
            best = len(cuts) - 1
    return best


@pytest.mark.parametrize("seed", range(12))
def test_fewest_routes_is_optimal_and_matches_its_twin(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 10))
    legs = rng.uniform(1, 10, max(n - 1, 0))
    base = rng.uniform(2, 30, n)  # not monotone along the tour: a real test of the cut
    limit = float(rng.uniform(2 * base.max() * 0.9, base.sum() + legs.sum() + 60))
    count, starts = fewest_routes(legs, base, limit, 1e-12)
    twin = ref.fewest_routes(legs, base, limit, 1e-12)
    assert count == twin[0] and np.array_equal(starts, twin[1])
    assert count == _brute_fewest(legs, base, limit)
    if count:
        assert starts[0] == 0 and np.all(np.diff(starts) > 0)
        ends = [*starts[1:].tolist(), n]
        for a, b in zip(starts.tolist(), ends):
            assert base[a] + legs[a:b - 1].sum() + base[b - 1] <= limit * (1 + 1e-9)


def _opt_mixed(d, kind, swap):
    best = math.inf
    m = len(kind)
    for who in itertools.product(range(m), repeat=d.shape[0]):
        groups = [[i for i, w in enumerate(who) if w == k] for k in range(m)]
        best = min(best, float(mixed_loads(d, kind, swap, groups).max()))
    return best


@pytest.mark.parametrize("seed", range(8))
def test_mixed_schedule_is_a_local_optimum_near_the_brute_force_one(seed):
    rng = np.random.default_rng(seed)
    s = 6
    kind = np.array([0, 0, 1])
    swap = np.array([10.0, 10.0, 4.0])
    quick = rng.uniform(50, 300, s)
    d = np.column_stack([quick, quick * rng.uniform(1.0, 1.8, s)])
    d[rng.random(s) < 0.3, 1] = np.inf  # some sorties the second type cannot fly
    groups = assign_mixed(d, kind, swap)
    assert sorted(i for g in groups for i in g) == list(range(s))
    assert all(np.isfinite(d[g, kind[k]]).all() for k, g in enumerate(groups))
    span = float(mixed_loads(d, kind, swap, groups).max())
    assert span <= float(mixed_loads(d, kind, swap, mixed_lpt(d, kind, swap)).max()) + 1e-9
    opt = _opt_mixed(d, kind, swap)
    assert opt - 1e-9 <= span <= 1.5 * opt + swap.max()
    # no single move of a sortie off the busiest drone shortens the makespan
    load = mixed_loads(d, kind, swap, groups)
    top = int(np.argmax(load))
    for a in groups[top]:
        for k in range(len(kind)):
            if k != top:
                moved = [list(g) for g in groups]
                moved[top].remove(a)
                moved[k].append(a)
                assert mixed_loads(d, kind, swap, moved).max() >= span - 1e-9


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("limits", [True, False])
def test_mixed_bound_never_exceeds_the_brute_force_optimum(seed, limits):
    rng = np.random.default_rng(300 + seed)
    mis = tiny_fleet_mission(rng, 5, 2, mixed=True, vertical=seed % 2 == 1)
    if not limits:
        mis = mis.replace(drones=tuple(dataclasses.replace(d, endurance=None, reserve=0.0,
                                                           tank=None) for d in mis.drones))
    try:
        mis.check_feasible()
    except Exception:
        pytest.skip("infeasible draw")
    opt = brute_force_fleet(mis)
    assert math.isfinite(opt)
    got = mixed_bound(mis)
    assert 0 < max(got.values()) <= opt * (1 + 1e-9)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("motion", ["paper", "vehicle"])
def test_the_strongest_drone_bound_never_exceeds_the_brute_force_optimum(seed, motion):
    rng = np.random.default_rng(500 + seed)
    pts = np.column_stack([rng.uniform(-25, 25, (5, 2)), rng.uniform(0, 4, 5)])
    a = Drone(speed=float(rng.uniform(3, 6)), endurance=float(rng.uniform(90, 160)),
              tank=float(rng.uniform(1.0, 2.0)), swap_time=float(rng.uniform(0, 20)),
              motion=motion)
    b = dataclasses.replace(a, speed=a.speed * float(rng.uniform(0.5, 1.0)),
                            endurance=a.endurance * float(rng.uniform(0.7, 1.3)),
                            tank=a.tank * float(rng.uniform(0.5, 1.2)),
                            swap_time=float(rng.uniform(0, 20)))
    mis = Mission.build([0, 0, 0], pts, drones=[a, b], spray_time=rng.uniform(0, 3, 5),
                        dose=rng.uniform(0.2, 0.8, 5))
    try:
        mis.check_feasible()
    except Exception:
        pytest.skip("infeasible draw")
    got = mixed_bound(mis)
    assert "sorties" in got
    assert max(got.values()) <= brute_force_fleet(mis) * (1 + 1e-9)


def test_vehicle_legs_are_never_slower_at_a_higher_cruise_speed():
    """The property the strongest-drone bound rests on, on a grid (straight legs: under a
    height model the blended corners break it by a few ms, so the bound is not used)."""
    from sprayplan import motion as vehicle_motion

    p = Drone(speed=7.0, motion="vehicle").vehicle
    h = np.linspace(0.0, 150.0, 61)[:, None, None]
    dz = np.linspace(0.0, 25.0, 11)[None, :, None]
    v = np.linspace(1.0, 12.0, 45)[None, None, :]
    zero = np.zeros_like(dz)
    with np.errstate(divide="ignore", invalid="ignore"):
        for up, dn in ((dz, zero), (zero, dz)):
            t = np.asarray(vehicle_motion.leg_time(p, v, h, up, dn, straight=True))
            assert np.all(np.diff(t, axis=2) <= 1e-9)
        for end in ("rtl", "land"):
            t = np.asarray(vehicle_motion.end_time(p, end, h, 5.0 + dz, v))
            assert np.all(np.diff(t, axis=2) <= 1e-9)


@pytest.mark.parametrize("motion", ["paper", "vehicle"])
@pytest.mark.parametrize("limits", [True, False])
def test_mixed_search_plans_validate_and_repeat(motion, limits):
    mis = field(90, 4, fleet(motion, limits=limits))
    runs = [search(mis, method="memetic", stop=MaxIterations(60), seed=1, progress=None)
            for _ in range(2)]
    plan = validate(runs[0].plan.oriented())  # each sortie in its quicker direction
    assert runs[0].plan.routes == runs[1].plan.routes
    served = sorted(t for r in plan.routes for s in r.sorties for t in s)
    assert served == list(range(mis.n))
    if not limits:
        assert all(len(r.sorties) <= 1 for r in plan.routes)
    else:  # both types fly
        assert all(plan.routes[k].sorties for k in (0, 2))
    assert plan.metrics.makespan >= mixed_lower_bound(mis) - 1e-9
    # the history is the makespan of the plans found, the last one the plan's (flown times
    # are never longer than the planned costs)
    assert plan.metrics.makespan <= runs[0].history[-1][1] + 1e-6


def test_targets_a_type_cannot_reach_go_to_one_that_can():
    near = Drone(speed=4.0, endurance=20.0, tank=3.0, swap_time=5.0)
    far = Drone(speed=4.0, endurance=400.0, tank=3.0, swap_time=5.0)
    rng = np.random.default_rng(8)
    pts = np.column_stack([rng.uniform(-40, 40, (70, 2)), np.zeros(70)])
    mis = Mission.build([0, 0, 0], pts, drones=[near, near, far], spray_time=1.0, dose=0.3)
    reach = mis.round_trip_time(0) <= 20.0
    assert not reach.all()
    plan = validate(search(mis, method="memetic", stop=MaxIterations(30), seed=0,
                           progress=None).plan)
    for k in (0, 1):
        for s in plan.routes[k].sorties:
            assert reach[list(s)].all()
    assert len(drone_types(mis)) == 2


def test_solve_plans_a_mixed_fleet_without_a_dense_matrix(monkeypatch):
    monkeypatch.setattr(large, "LARGE_N", 30)
    monkeypatch.setattr(mission_mod, "DENSE_MAX", 30)
    for limits in (True, False):
        mis = field(60, 9, fleet("vehicle", limits=limits))
        res = solve(mis, "memetic", stop=MaxIterations(30), seed=2)
        assert not any(isinstance(k, tuple) and k[0] in ("time", "cost") for k in mis._cache)
        assert res.stats["phase"].startswith("large-field")
        assert res.plan.lower_bound is not None
        assert res.plan.metrics.makespan >= res.plan.lower_bound - 1e-9


def test_one_type_needs_equal_tanks_too(monkeypatch):
    """Drones of one motion class but different tanks are a mixed fleet: the uniform
    sparse path (one tank for all) would overfill the small one."""
    monkeypatch.setattr(large, "LARGE_N", 30)
    monkeypatch.setattr(mission_mod, "DENSE_MAX", 30)
    big = Drone(speed=4.0, endurance=400.0, tank=3.0, swap_time=7.0)
    mis = field(60, 3, [big, dataclasses.replace(big, tank=1.0)])
    assert mis.uniform_fleet and not large.one_type(mis)
    assert large.is_large_mixed(mis) and not large.is_large(mis)
    validate(solve(mis, "memetic", stop=MaxIterations(20), seed=0).plan)


def test_dense_methods_fail_fast_when_their_matrices_cannot_fit(monkeypatch):
    mis = field(40, 1, fleet("paper"))
    need = memory.dense_bytes(mis)
    assert need == (memory.MATRICES + memory.PER_CLASS) * 41 ** 2 * 8  # two classes
    monkeypatch.setattr(memory, "available_bytes", lambda: need - 1)
    for method in ("conventional", "hierarchical", "greedy"):
        with pytest.raises(memory.TooLargeError, match=f"{method} method at n = 40"):
            solve(mis, method, stop=MaxIterations(2))
    monkeypatch.setattr(memory, "available_bytes", lambda: need)
    validate(solve(mis, "greedy").plan)


def test_cli_says_it_in_one_line_with_exit_code_3(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(memory, "available_bytes", lambda: 100)
    csv = tmp_path / "trees.csv"
    csv.write_text("x,y,z\n1,2,3\n4,0,0\n5,5,1\n")
    out = tmp_path / "o"
    code = main(["plan", str(csv), "--base", "0,0,0", "--drones", "2", "--method",
                 "conventional", "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert code == 3
    line = [x for x in err.splitlines() if "needs about" in x]
    assert len(line) == 1 and "n = 3" in line[0] and "--method memetic" in line[0]
    assert "Traceback" not in err and not out.exists()


@pytest.mark.parametrize("seed", [2, 3, 6, 11])
def test_dense_bounds_stay_below_the_optimum_when_tanks_differ_in_one_motion_class(seed):
    """The radial sorties bound takes one drone's tank for the whole fleet: with the
    small tank first it once overshot the optimum by up to 63 %."""
    from sprayplan.bounds import bounds

    rng = np.random.default_rng(seed)
    pts = np.column_stack([rng.uniform(-25, 25, (5, 2)), rng.uniform(0, 4, 5)])
    big = Drone(speed=4.0, endurance=float(rng.uniform(80, 160)), tank=2.0, swap_time=10.0)
    small = dataclasses.replace(big, tank=0.8)
    mis = Mission.build([0, 0, 0], pts, drones=[small, big], spray_time=1.0,
                        dose=rng.uniform(0.3, 0.8, 5))
    mis.check_feasible()
    assert max(bounds(mis).values()) <= brute_force_fleet(mis) * (1 + 1e-9)


def test_mixed_search_starts_from_a_plan():
    mis = field(80, 6, fleet("paper"))
    first = search(mis, method="memetic", stop=MaxIterations(10), seed=0, progress=None).plan
    runs = [search(mis, method="memetic", stop=MaxIterations(10), seed=0, progress=None,
                   initial=first).plan for _ in range(2)]
    plan = validate(runs[0])
    assert runs[0].routes == runs[1].routes
    assert sorted(t for r in plan.routes for s in r.sorties for t in s) == list(range(mis.n))


def _flown_mean(mis: Mission, drone: int, s: list[int]) -> float:
    """Mean over the two directions of a sortie's flown working time on ``drone``."""
    nodes = np.asarray([0, *(t + 1 for t in s), 0])
    hold = float(mis.hold_time[np.asarray(s)].sum())
    return hold + 0.5 * float(mis.route_leg_times(drone, nodes).sum()
                              + mis.route_leg_times(drone, nodes[::-1]).sum())


def _best_split(mis: Mission, kd, tour: np.ndarray, dose: np.ndarray) -> float:  # type: ignore[no-untyped-def]
    """The least total work + swaps over every cut of ``tour`` into sorties of type ``kd``,
    each sortie timed as flown (brute force)."""
    best, n = math.inf, len(tour)
    for mask in range(1 << (n - 1)):
        cuts = [0] + [q + 1 for q in range(n - 1) if mask >> q & 1] + [n]
        total = 0.0
        for x, y in zip(cuts[:-1], cuts[1:]):
            s = tour[x:y].tolist()
            w = _flown_mean(mis, kd.rep, s)
            if w > kd.limit * (1 + 1e-9) + 1e-9 or dose[s].sum() > kd.tank * (1 + 1e-9):
                total = math.inf
                break
            total += w + kd.swap
        best = min(best, total)
    return best


@pytest.mark.parametrize("seed", range(3))
def test_a_parts_split_is_optimal_by_the_flown_times(seed):
    """A part (some of the targets, in local ids) is cut by each stop's turn as flown: its
    split against every cut of its tour timed by the model itself, and the kernels' work
    of its sorties (the part's own turn points) equal to those times."""
    from sprayplan.large.mixed import Part, _local, _rebuild, part_turns, split_part
    from sprayplan.large.solve import linked

    a = Drone(speed=4.0, endurance=90.0, tank=2.0, swap_time=7.0, motion="vehicle")
    b = Drone(speed=2.5, endurance=120.0, tank=1.5, swap_time=5.0, motion="vehicle")
    mis = field(14, 30 + seed, [a, b])
    kinds = drone_types(mis)
    rng = np.random.default_rng(seed)
    tour = rng.permutation(mis.n)[:8].astype(np.int64)  # the part's targets, in order
    for kd in kinds:
        sc = sparse_costs(mis, kd.rep, 8)
        dose = np.asarray(mis.dose, dtype=np.float64)
        got = split_part(sc, tour, kd, dose, None)
        best = _best_split(mis, kd, tour, dose)
        assert math.isfinite(best)
        assert float(got.work.sum()) + kd.swap * len(got.sorties) == pytest.approx(best,
                                                                                     rel=1e-9)
        for s, w in zip(got.sorties, got.work):
            assert w == pytest.approx(_flown_mean(mis, kd.rep, s.tolist()), rel=1e-9)
        # the kernels count the same on the part's local ids
        ids = np.sort(tour)
        local = np.full(mis.n, -1, dtype=np.int64)
        local[ids] = np.arange(len(ids))
        sorties = [local[s].tolist() for s in got.sorties]
        pairs = np.asarray([(x, y) for s in sorties for x, y in zip(s[:-1], s[1:])],
                           dtype=np.int64).reshape(-1, 2)
        near, ncost, base = _local(sc, ids, pairs)
        part = Part(kd, ids, near, ncost, base, frozen(dose[ids]), kd.limit,
                    linked(len(ids), sorties, 2), part_turns(mis, kd, ids))
        _rebuild(part)
        for r, s in enumerate(got.sorties):
            assert part.sol.rwork[r] == pytest.approx(_flown_mean(mis, kd.rep, s.tolist()),
                                                      rel=1e-9)


def test_a_part_is_split_along_the_rows_when_that_totals_less():
    """On rows, the part's sorties come from the row tour when its split totals less than
    the given (shuffled) order's."""
    from sprayplan.large.mixed import _total, build_part, split_part

    a = Drone(speed=4.0, endurance=120.0, tank=3.0, swap_time=7.0, motion="vehicle")
    xs, ys = np.meshgrid(np.arange(12) * 2.0, np.arange(4) * 4.5)
    pts = np.column_stack([xs.ravel(), ys.ravel() + 5.0, np.full(xs.size, 2.0)])
    mis = Mission.build([11.0, 0.0, 0.0], pts, drones=[a, a], spray_time=1.0, dose=0.2)
    kd = drone_types(mis)[0]
    sc = sparse_costs(mis, kd.rep, 8)
    dose = np.asarray(mis.dose, dtype=np.float64)
    shuffled = np.random.default_rng(0).permutation(mis.n).astype(np.int64)
    part = build_part(sc, shuffled, kd, dose, False, np.random.default_rng(0))
    given = _total(split_part(sc, shuffled, kd, dose, None), kd)
    assert part.sol.objective(kd.swap) < given
    assert sorted(t for s in part.sorties() for t in s) == list(range(mis.n))


def test_the_start_takes_the_tour_whose_parts_finish_first(monkeypatch):
    """On rows with a fast and a slow type, the start tries the Hilbert curve and the row
    tour both ways; here the far rows first wins: the fast type flies them, and the plan
    is shorter than from the Hilbert curve alone."""
    import sprayplan.large.mixed as mixed_mod

    fast = Drone(speed=6.0, endurance=150.0, tank=3.0, swap_time=7.0, motion="vehicle")
    slow = Drone(speed=3.0, endurance=120.0, tank=1.5, swap_time=7.0, motion="vehicle")
    xs, ys = np.meshgrid(np.arange(16) * 2.0, np.arange(10) * 4.5)
    pts = np.column_stack([xs.ravel(), ys.ravel() + 5.0, np.full(xs.size, 2.0)])
    mis = Mission.build([15.0, 0.0, 0.0], pts, drones=[fast, fast, slow, slow],
                        spray_time=1.0, dose=0.2)
    both = validate(search(mis, method="memetic", stop=MaxIterations(0), seed=0,
                           progress=None).plan)
    tours = mixed_mod.start_tours(mis, sparse_costs(mis, 0, 16), False)
    assert len(tours) == 3
    for t in tours:
        assert sorted(t.tolist()) == list(range(mis.n))
    spans = [mixed_mod.shares(mis, drone_types(mis), [sparse_costs(mis, k, 16) for k in (0, 2)],
                              t, False)[0] for t in tours]
    real = mixed_mod.start_tours
    monkeypatch.setattr(mixed_mod, "start_tours", lambda *a: real(*a)[:1])
    hilbert = validate(search(mis, method="memetic", stop=MaxIterations(0), seed=0,
                              progress=None).plan)
    assert int(np.argmin(spans)) == 2  # the far rows first, to the fast type
    assert both.metrics.makespan < hilbert.metrics.makespan
    y = np.asarray(mis.flight_points)[1:, 1]
    mean_y = [float(np.mean([y[t] for s in r.sorties for t in s])) for r in both.routes]
    assert min(mean_y[:2]) > max(mean_y[2:])


@settings(max_examples=4, deadline=None)
@given(seed=st.integers(0, 1000))
def test_balanced_types_keep_every_target_and_never_lengthen_the_longest_drone(seed):
    """Each type's sorties, scheduled again on its drones and balanced: every target once,
    each sortie within its drone's battery and tank, no drone longer than the longest
    before (every drone timed on its type, as the flown mean of its sorties)."""
    from sprayplan.large.mixed import balanced_types

    mis = field(60, seed, fleet("vehicle"))
    kinds = drone_types(mis)
    plan = search(mis, method="memetic", stop=MaxIterations(0), seed=seed, progress=None).plan
    per_drone = [[list(s) for s in r.sorties] for r in plan.routes]
    costs = [sparse_costs(mis, kd.rep, 16) for kd in kinds]
    of = {k: kd for kd in kinds for k in kd.drones}

    def loads(pd: list[list[list[int]]]) -> list[float]:
        return [sum(_flown_mean(mis, of[k].rep, s) for s in x) + of[k].swap * max(0, len(x) - 1)
                for k, x in enumerate(pd)]

    span, out = balanced_types(mis, kinds, costs, per_drone)
    assert sorted(t for x in out for s in x for t in s) == list(range(mis.n))
    after = loads(out)
    assert span == pytest.approx(max(after), rel=1e-9)
    assert span <= max(loads(per_drone)) * (1 + 1e-9)
    for k, x in enumerate(out):
        for s in x:
            assert _flown_mean(mis, of[k].rep, s) <= of[k].limit * (1 + 1e-9) + 1e-9
            assert float(mis.dose[np.asarray(s)].sum()) <= of[k].tank * (1 + 1e-9) + 1e-9
