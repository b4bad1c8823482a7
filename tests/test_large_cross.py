"""The crossed 2-opt* of ``_kernels/cvrp.py`` (two sorties' heads joined, their tails
joined): its gain against the twin's objective, every target once, and the exact
optimum of a tiny two-row field, where the hairpins win."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sprayplan._kernels import reference_large as ref
from sprayplan._kernels.cvrp import _cross, local_search
from sprayplan.fleet import Drone
from sprayplan.large.costs import sparse_costs
from sprayplan.large.solve import _rebuild_all, linked, turn_model
from sprayplan.mission import Mission

from .test_large import Args, _check, _solution, field


def _value(sorties: list[list[int]], args: Args) -> float | None:
    return ref._value(sorties, args.near.tolist(), args.ncost.tolist(), args.base, args.dose,
                      args.limit, args.tank, args.swap, args.rtol, args.turns)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), motion=st.sampled_from(["paper", "vehicle"]))
def test_cross_gains_what_the_twin_says_and_keeps_every_target(seed, motion):
    mis = field(14, seed, motion=motion, endurance=160.0)
    sol, args, _ = _solution(mis, 6, seed)
    start = sol.sorties()
    now = _value(start, args)
    assert now is not None
    where = {t: (r, q) for r, s in enumerate(start) for q, t in enumerate(s)}
    for u in range(mis.n):
        for q, v in enumerate(args.near[u].tolist()):
            if v < 0 or where[u][0] == where[v][0]:
                continue
            (ru, qu), (rv, qv) = where[u], where[v]
            a, b = start[ru], start[rv]
            vals = []
            for tail in (a[qu + 1:][::-1] + b[qv + 1:], a[qu + 1:] + b[qv + 1:][::-1]):
                want = [list(s) for s in start]  # near ends joined, far ends joined
                want[ru] = a[:qu + 1] + b[:qv + 1][::-1]
                want[rv] = tail
                val = _value(want, args)
                if val is not None:
                    vals.append((val, want))
            val, want = min(vals, key=lambda x: x[0], default=(None, None))
            trial = sol.copy()
            done = _cross(u, v, float(args.ncost[u, q]), mis.n, *trial.arrays(), *args)
            assert done == (val is not None and val < now - 1e-7), (u, v)
            if done:
                assert val is not None and want is not None
                assert trial.objective(args.swap) == pytest.approx(val, rel=1e-9)
                got = sorted(sorted(s) for s in trial.sorties())
                assert got == sorted(sorted(s) for s in want if s)
                _check(mis, trial, args)


def _two_rows(per_row: int, gap: float, base_x: float) -> Mission:
    """Two rows of trees along x (2 m apart), ``gap`` m apart in y, the base on the rows'
    axis ``base_x`` m before them: a sortie along a row flies out to its far end."""
    x = 2.0 * np.arange(per_row)
    pts = np.asarray([(xi, y, 0.0) for y in (0.0, gap) for xi in x])
    d = Drone(speed=4.0, endurance=None, tank=float(per_row), swap_time=7.0)
    return Mission.build([-base_x, 0.5 * gap, 0.0], pts, drones=[d], dose=np.ones(len(pts)),
                         spray_time=np.ones(len(pts)))


def _optimum(n: int, cap: int, args: Args) -> float:
    """Least total work + swaps by brute force: each subset's best order, then the best
    partition of the targets into subsets."""
    best = {}
    for size in range(1, cap + 1):
        for sub in itertools.combinations(range(n), size):
            w = min((ref.sortie_work(list(p), args.near.tolist(), args.ncost.tolist(),
                                     args.base, args.turns) for p in itertools.permutations(sub)
                     if p[0] <= p[-1]), default=None)
            best[frozenset(sub)] = w + args.swap
    full = (1 << n) - 1
    part = [math.inf] * (full + 1)
    part[0] = 0.0
    for mask in range(1, full + 1):
        low = mask & -mask  # the lowest target's subset
        rest = mask ^ low
        sub = rest
        while True:
            s = sub | low
            key = frozenset(i for i in range(n) if s >> i & 1)
            if key in best:
                part[mask] = min(part[mask], part[mask ^ s] + best[key])
            if sub == 0:
                break
            sub = (sub - 1) & rest
    return part[full]


def test_cross_turns_two_rows_into_the_optimal_hairpins():
    per_row = 4
    mis = _two_rows(per_row, 2.0, 1.0)
    n = mis.n
    sc = sparse_costs(mis, 0, k=n - 1)
    near, ncost = np.asarray(sc.near), np.asarray(sc.cost)
    dose = np.asarray(mis.dose, dtype=np.float64)
    turns = turn_model(mis)
    rows = [list(range(per_row)), list(range(per_row, n))]
    sol = linked(n, rows, 2)
    _rebuild_all(sol, dose, near, ncost, np.asarray(sc.base), turns)
    args = Args(dose, near, ncost, np.asarray(sc.base), *turns, math.inf, float(per_row),
                7.0, 1e-9)
    best = _optimum(n, per_row, args)
    assert sol.objective(args.swap) > best + 1e-6  # the rows are not optimal
    local_search(np.arange(n, dtype=np.int64), 10**4, n, *sol.arrays(), *args)
    assert sol.objective(args.swap) == pytest.approx(best, rel=1e-9)
    hairpins = sorted(sorted(s) for s in sol.sorties())
    assert hairpins == [[0, 1, 4, 5], [2, 3, 6, 7]]
