"""Speed of the paper's two methods: compiled GA kernels against their plain-Python twins,
and the demo mission (n = 163) with the default budgets.

    PYTHONPATH=src python benchmarks/bench_paper_methods.py

Prints two tables. The kernel/twin comparison runs the same generations with the same
seed (the results are identical, only the time differs).
"""

from __future__ import annotations

import time

import numpy as np

import sprayplan as sp
from sprayplan._kernels import paper_ga
from sprayplan._kernels import reference_paper_ga as ref
from sprayplan.solvers import conventional, hierarchical


def _timed(fn, *args):
    t = time.perf_counter()
    out = fn(*args)
    return time.perf_counter() - t, out


def kernels_vs_twins() -> None:
    mission = sp.demo_mission(drones=3)
    cost = np.ascontiguousarray(mission.cost_matrix())
    rng = np.random.default_rng(0)
    pop, lens = conventional.initial_population(rng, mission.n, 3, 80, 1)
    nodes = np.arange(1, 55, dtype=np.int64)
    paper_ga.mtsp_ga(cost, pop.copy(), lens.copy(), np.inf, 10.0, 1, 1, 0)  # compile / load cache
    paper_ga.tsp_ga(cost, nodes, 80, 1, 0, 0)
    print("kernel vs twin (same seed, same result)")
    print(f"{'kernel':<34} {'gens':>6} {'numba s':>9} {'python s':>9} {'speed-up':>9}")
    gens = 20
    tn, a = _timed(paper_ga.mtsp_ga, cost, pop.copy(), lens.copy(), np.inf, 10.0, 1, gens, 7)
    tp, b = _timed(ref.mtsp_ga, cost, pop.copy(), lens.copy(), np.inf, 10.0, 1, gens, 7)
    assert np.array_equal(a[0], b[0])
    print(f"{'mtsp_ga n=163 m=3 P=80':<34} {gens:>6} {tn:>9.4f} {tp:>9.3f} {tp / tn:>8.0f}x")
    gens = 100
    tn, a = _timed(paper_ga.tsp_ga, cost, nodes, 80, gens, 0, 7)
    tp, b = _timed(ref.tsp_ga, cost, nodes, 80, gens, 0, 7)
    assert a[0] == b[0]
    print(f"{'tsp_ga k=54 P=80':<34} {gens:>6} {tn:>9.4f} {tp:>9.3f} {tp / tn:>8.0f}x")


def demo_runs() -> None:
    print("\ndemo mission n=163, default budgets (seed 0)")
    print(f"{'m':>2} {'method':<20} {'makespan':>9} {'T_total':>9} {'dT':>7} {'s':>6}")
    variants = [("conventional", "conventional", conventional.Params()),
                ("hierarchical", "hierarchical", hierarchical.Params()),
                ("hierarchical-exact", "hierarchical", hierarchical.Params(outer="exact"))]
    for m in (3, 5):
        mission = sp.demo_mission(drones=m)
        for label, method, params in variants:
            r = sp.solve(mission, method, params=params, seed=0)
            met = r.plan.metrics
            print(f"{m:>2} {label:<20} {met.makespan:>9.2f} {met.total:>9.2f} {met.spread:>7.2f} "
                  f"{r.runtime:>6.2f}")


if __name__ == "__main__":
    kernels_vs_twins()
    demo_runs()
