"""Memetic against the best-known values (BKS) of the min-max mTSP, real distances.

    python benchmarks/bks.py [--instances DIR] [--only a280,mtsp150] [--max-n N]
        [--small-budgets 1,30] [--large-budget 60] [--small-n 300] [--seeds K]
        [--large-seeds K2] [--baseline] [--variants a,b] [--cpu-time] [--jobs J]

Runs the memetic solver on every ``distance=real``, ``objective=minmax`` row of the BKS
file (DIR/bks.csv) whose instance file is in DIR: instances of at most ``--small-n``
targets at each of ``--small-budgets`` seconds, larger ones at ``--large-budget``
seconds; seeds 0..K-1 (0..K2-1 for the larger ones). Each run is one process on one core (``--jobs`` runs that many
at once). With ``--baseline`` each cell is also run with the search's newer phases
switched off (``Params`` with ``or_opt=False, kick_after=None, walk=False``, and for the
large fields ``route_tsp=False, near_from=None, child_every=2``: the solver as it was
before them), side by side in the same run; ``--variants`` names the variants to run
instead (keys of ``VARIANTS``; ``no-again``: without ``kick_again``, the small budgets'
back-to-back batches of kicks; ``again``: with them at any budget, not only up to
``kick_again_within`` seconds). With ``--cpu-time`` every clock the solve reads is the
process's CPU time, so a budget is CPU seconds: what a run on a core of its own would
get, on a shared machine where wall-clock budgets give each run only part of a core.
Prints one row per cell (mean and worst gap to the BKS over the seeds, per variant) and
a summary per size class and budget against the targets: mean <= 0.3 % and worst
<= 0.8 % at 30 s for n <= 300, mean <= 2 % at 60 s for every n, within 1 % at 1 s for
n <= 200. Without the instance folder it prints a message and exits 0.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np

import sprayplan as sp
from sprayplan.io import read_mission
from sprayplan.options import MissionOptions
from sprayplan.solvers import memetic

sys.path.insert(0, os.path.dirname(__file__))
from mtsp import default_dir, read_bks

# (class, budget) -> (most mean gap %, most gap % of any cell's mean, as said)
TARGETS = {("n<=300", 30.0): (0.3, 0.8, "mean <= 0.3 %, no cell above 0.8 %"),
           ("n>300", 60.0): (2.0, 2.0, "every cell <= 2 %"),
           ("n<=200", 1.0): (1.0, 1.0, "every cell within 1 %")}
VARIANTS = {"new": memetic.Params(),
            "baseline": memetic.Params(or_opt=False, kick_after=None, walk=False, route_tsp=False,
                                       near_from=None, child_every=2),
            "no-again": memetic.Params(kick_again=False),
            "again": memetic.Params(kick_again_within=None)}


def _run(task: tuple[str, str, int, float, int, str, bool]) -> tuple[float, float]:
    """One solve: (makespan, time of the last improvement)."""
    folder, name, m, budget, seed, variant, cpu = task
    if cpu:  # the solver's clock (time.perf_counter) becomes this process's CPU time
        time.perf_counter = time.process_time
    mission = read_mission(Path(folder) / f"{name}.tsp", MissionOptions(drones=m))
    sp.solvers.warm_up("memetic")
    res = sp.solve(mission, "memetic", time_limit=budget, seed=seed, params=VARIANTS[variant])
    sp.validate(res.plan)
    t_best = res.history[-1][0] if res.history else float("nan")
    return res.plan.metrics.makespan, t_best


def _size(folder: Path, name: str) -> int:
    for line in (folder / f"{name}.tsp").read_text().splitlines():
        if line.upper().startswith("DIMENSION"):
            return int(line.split(":")[1]) - 1  # node 1 is the base
    raise ValueError(f"{name}.tsp: no DIMENSION line")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--instances", type=Path, default=default_dir("benchmarks", "mtsp"))
    ap.add_argument("--only", default="", help="comma-separated instance names")
    ap.add_argument("--drones", default="", help="comma-separated m values")
    ap.add_argument("--max-n", type=int, default=10**9, help="skip instances with more targets")
    ap.add_argument("--small-n", type=int, default=300)
    ap.add_argument("--small-budgets", default="1,30", help="seconds, for n <= --small-n")
    ap.add_argument("--large-budget", type=float, default=60.0, help="seconds, for larger n")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--large-seeds", type=int, default=None, help="seeds for the larger n "
                    "(default: --seeds)")
    ap.add_argument("--baseline", action="store_true", help="also run without the new phases")
    ap.add_argument("--variants", default="", help="comma-separated variants to run "
                    f"(of {', '.join(VARIANTS)})")
    ap.add_argument("--cpu-time", action="store_true", help="budgets in CPU seconds per run")
    ap.add_argument("--jobs", type=int, default=1, help="runs at once, one core each")
    args = ap.parse_args(argv)
    bks_path = args.instances / "bks.csv"
    if not bks_path.is_file():
        print(f"best-known values not found at {bks_path}; skipping")
        return 0
    only = {s for s in args.only.split(",") if s}
    ms = {int(s) for s in args.drones.split(",") if s}
    small_budgets = [float(s) for s in args.small_budgets.split(",") if s]
    cells = []  # (n, name, m, budget)
    for (name, m), value in read_bks(bks_path).items():
        if (only and name not in only) or (ms and m not in ms):
            continue
        if not (args.instances / f"{name}.tsp").is_file():
            continue
        n = _size(args.instances, name)
        if n > args.max_n:
            continue
        for budget in (small_budgets if n <= args.small_n else [args.large_budget]):
            seeds = args.seeds if n <= args.small_n or args.large_seeds is None else args.large_seeds
            cells.append((n, name, m, budget, value, seeds))
    if not cells:
        print("no instance of the BKS file found in the instance folder; skipping")
        return 0
    cells.sort(key=lambda c: (c[3], c[0], c[1], c[2]))
    variants = ["baseline", "new"] if args.baseline else ["new"]
    if args.variants:
        variants = [v for v in args.variants.split(",") if v]
        unknown = [v for v in variants if v not in VARIANTS]
        if unknown:
            ap.error(f"unknown variant(s) {', '.join(unknown)}; known: {', '.join(VARIANTS)}")
    tasks = [(str(args.instances), name, m, budget, seed, v, args.cpu_time)
             for _n, name, m, budget, _b, seeds in cells for v in variants for seed in range(seeds)]
    sp.solvers.warm_up("memetic")  # compile once here; workers load the cache
    large = "" if args.large_seeds is None else f" ({args.large_seeds} for n > {args.small_n})"
    clock = "CPU seconds" if args.cpu_time else "wall-clock seconds"
    print(f"memetic, one core per run, budgets in {clock}, {args.seeds} seed(s){large}, "
          f"{args.jobs} run(s) at once; "
          f"gaps in % to the BKS (mean over seeds / worst seed)")
    if args.jobs > 1:
        with ProcessPoolExecutor(args.jobs) as pool:
            results = list(pool.map(_run, tasks))
    else:
        results = [_run(t) for t in tasks]
    got = dict(zip(tasks, results, strict=True))
    cols = "".join(f" {v + ' mean':>13} {v + ' worst':>14} {'t best':>7}" for v in variants)
    head = f"{'instance':<9} {'n':>5} {'m':>3} {'budget s':>8} {'BKS':>10}{cols}"
    print(head)
    print("-" * len(head))
    summary: dict[tuple[str, float, str], list[tuple[float, float]]] = {}
    for n, name, m, budget, value, seeds in cells:
        line = f"{name:<9} {n:>5} {m:>3} {budget:>8g} {value:>10.2f}"
        for v in variants:
            runs = [got[(str(args.instances), name, m, budget, s, v, args.cpu_time)]
                    for s in range(seeds)]
            gaps = [100 * (ms_ / value - 1) for ms_, _t in runs]
            t_best = float(np.mean([t for _m, t in runs]))
            line += f" {np.mean(gaps):>13.3f} {max(gaps):>14.3f} {t_best:>7.1f}"
            classes = ["n<=200"] if n <= 200 else []
            classes += ["n<=300"] if n <= 300 else ["n>300"]
            for c in classes:
                summary.setdefault((c, budget, v), []).append((float(np.mean(gaps)), max(gaps)))
        print(line, flush=True)
    print()
    print(f"{'class':<7} {'budget s':>8} {'variant':<9} {'cells':>5} {'mean gap %':>10} "
          f"{'worst cell mean %':>17} {'worst run %':>11}  target")
    for (c, budget, v), rows in sorted(summary.items(), key=lambda kv: (kv[0][1], kv[0][0], kv[0][2])):
        means = [r[0] for r in rows]
        mean, worst = float(np.mean(means)), max(means)
        goal = TARGETS.get((c, budget))
        verdict = "" if goal is None else (
            f"{goal[2]}: {'met' if mean <= goal[0] and worst <= goal[1] else 'missed'}")
        print(f"{c:<7} {budget:>8g} {v:<9} {len(rows):>5} {mean:>10.3f} "
              f"{worst:>17.3f} {max(r[1] for r in rows):>11.3f}  {verdict}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
