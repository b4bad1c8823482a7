"""Multi-sortie planning where capacity binds: T40-like drones on the demo field at 2,000 trees.

For m = 2..4 drones it compares, side by side in one run:

- naive: the single-sortie plan of METHOD (planned as if batteries and tanks were
  unlimited), each drone's tour cut greedily wherever the next tree would run the
  battery (less reserve) or the tank out;
- split: the same tours, each cut by the optimal multi-sortie split for its drone;
- METHOD: the multi-sortie plan of each method (greedy, memetic when present...); above
  ``large.SORTIES_N`` trees memetic plans these missions on the sparse large-field path
  (target moves between sorties), and "memetic dense" is its dense search on the same
  mission, for comparison;
- PyVRP (0.14: its iterated local search; the row label says HGS, its earlier
  algorithm; with the bench extra: ``pip install -e '.[bench]'``) on the same mission,
  as benchmarks/orchard.py runs it (its routes are sorties, scheduled on the drones);
- the lower bound (bounds.py: MST work, sorties needed, forced swaps; the radial sorties
  bound of large/bound.py), and memetic's plan beside it in the same parts
  (benchmarks/orchard.py ``decompose``: the side that holds the gap).

Drones: the ``t40`` preset (7 min hover at full load, 40 L tank, 7 m/s, 60 s swap) with a
30 s reserve. Trees: 0.1 L each, sprayed at an assumed 6 L/min (1 s per tree).

    PYTHONPATH=src python benchmarks/fleet.py [--time 20] [--m 2 3 4] [--n 2000]
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import importlib.util
import time
from collections.abc import Iterator

from orchard import decompose, print_parts, pyvrp_plan  # (benchmarks/ is on the path)

import sprayplan.large as large
from sprayplan import solve
from sprayplan.bounds import lower_bound, sorties_needed
from sprayplan.demo import demo_mission
from sprayplan.fleet import derive_spray_time, preset
from sprayplan.mission import Mission
from sprayplan.plan import Plan
from sprayplan.solvers import DEFAULT_METHOD, METHODS
from sprayplan.sorties import cut_tours, split_each
from sprayplan.validate import validate


def fleet_mission(n: int, m: int) -> Mission:
    area = 800.0 * n / 163  # the demo field's tree density, scaled up
    base = demo_mission(n=n, area=area, drones=m)
    dose = 0.1
    drone = preset("t40", reserve=30.0)
    return base.replace(drones=tuple(drone for _ in range(m)),
                        dose=base.spray_time * 0 + dose,
                        spray_time=derive_spray_time(base.spray_time * 0 + dose, 6.0))


def relaxed(mission: Mission) -> Mission:
    """The same mission with unlimited batteries and tanks (what a single-sortie planner sees)."""
    return mission.replace(drones=tuple(dataclasses.replace(d, endurance=None, reserve=0.0,
                                                            tank=None) for d in mission.drones))


@contextlib.contextmanager
def dense_path() -> Iterator[None]:
    """Plan below ``large.LARGE_N`` on the dense path, as before ``SORTIES_N``."""
    before = large.SORTIES_N
    large.SORTIES_N = large.LARGE_N
    try:
        yield
    finally:
        large.SORTIES_N = before


def row(name: str, plan: Plan, lb: float, base: float | None, secs: float) -> str:
    met = plan.metrics
    sorties = sum(len(r.sorties) for r in plan.routes)
    ratio = f"{met.makespan / base:7.3f}" if base else "      -"
    return (f"{name:<18} {met.makespan:10.1f} {sorties:8d} {sorties - plan.mission.m:6d} "
            f"{100 * (met.makespan / lb - 1):7.1f}% {ratio} {secs:7.1f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=2000)
    ap.add_argument("--m", type=int, nargs="+", default=[2, 3, 4])
    ap.add_argument("--time", type=float, default=20.0, help="time limit per solve, s")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    methods = [x for x in ("greedy", "memetic", "hierarchical") if x in METHODS]
    has_pyvrp = importlib.util.find_spec("pyvrp") is not None  # the bench extra
    single_method = DEFAULT_METHOD
    print(f"demo field, {args.n} trees x 0.1 L, t40 drones (reserve 30 s); single-sortie plans "
          f"by {single_method}; {args.time:g} s per solve")
    for m in args.m:
        mission = fleet_mission(args.n, m)
        lb = lower_bound(mission)
        print(f"\nm = {m}: lower bound {lb:.1f} s, at least {sorties_needed(mission)} sorties, "
              f"{mission.total_dose:.0f} L")
        print(f"{'plan':<18} {'makespan':>10} {'sorties':>8} {'swaps':>6} {'gap LB':>8} "
              f"{'/naive':>7} {'time s':>7}")
        t0 = time.perf_counter()
        single = solve(relaxed(mission), single_method, time_limit=args.time, seed=args.seed)
        tours = single.plan.tours
        naive = validate(Plan.from_sorties(mission, cut_tours(mission, tours)).oriented())
        t_single = time.perf_counter() - t0
        base = naive.metrics.makespan
        print(row("naive cut", naive, lb, base, t_single))
        split = validate(Plan.from_sorties(mission, split_each(mission, tours)).oriented())
        print(row("split per drone", split, lb, base, t_single))
        parts = None
        for method in methods:
            t0 = time.perf_counter()
            res = solve(mission, method, time_limit=args.time, seed=args.seed)
            print(row(method, validate(res.plan), lb, base, time.perf_counter() - t0))
            if method == "memetic":
                parts = decompose(res.plan)
            if method == "memetic" and large.is_large(mission) and mission.n <= large.LARGE_N:
                with dense_path():
                    t0 = time.perf_counter()
                    res = solve(fleet_mission(args.n, m), method, time_limit=args.time,
                                seed=args.seed)
                print(row("memetic dense", validate(res.plan), lb, base,
                          time.perf_counter() - t0))
        if has_pyvrp:
            t0 = time.perf_counter()
            try:
                res = pyvrp_plan(mission, args.time, args.seed)
                print(row("pyvrp (HGS)", validate(res.plan), lb, base, time.perf_counter() - t0))
            except Exception as exc:  # a peer's failure is a row, not the end of the table
                print(f"{'pyvrp (HGS)':<18} {type(exc).__name__}: {exc}")
        if parts is not None:
            print("memetic's plan and the bound, in drone-seconds:")
            print_parts(parts, m * lb)


if __name__ == "__main__":
    main()
