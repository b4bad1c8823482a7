"""Min-max mTSP benchmark on published instances (TSPLIB, real Euclidean distances).

    PYTHONPATH=src python benchmarks/mtsp.py [--instances DIR] [--bks FILE] [--time-limit S]
        [--seeds K] [--method M] [--only eil51,berlin52] [--drones 2,3,5,7]

Per instance, m and seed: makespan, gap to the best-known value, gap to our lower bound,
time to the final best and total time; then a summary per instance and m, and overall.
Defaults: ../shared/benchmarks/mtsp relative to the repository, its bks.csv, 10 s, 5 seeds,
the default method. Without the instance folder it prints a message and exits 0.
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path

import numpy as np

import sprayplan as sp
from sprayplan.io import read_mission
from sprayplan.options import MissionOptions

REPO = Path(__file__).resolve().parent.parent


def default_dir(*parts: str) -> Path:
    """../shared/<parts> next to the repository (or next to its parent, for a git worktree)."""
    for root in (REPO.parent, REPO.parent.parent):
        if (root / "shared").is_dir():
            return root.joinpath("shared", *parts)
    return REPO.parent.joinpath("shared", *parts)


def read_bks(path: Path) -> dict[tuple[str, int], float]:
    out: dict[tuple[str, int], float] = {}
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            if row.get("objective", "minmax") == "minmax" and row.get("distance", "real") == "real":
                out[(row["instance"], int(row["m"]))] = float(row["bks"])
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--instances", type=Path, default=default_dir("benchmarks", "mtsp"))
    ap.add_argument("--bks", type=Path, default=None, help="CSV of best-known values (default DIR/bks.csv)")
    ap.add_argument("--time-limit", type=float, default=10.0)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--method", default=sp.DEFAULT_METHOD)
    ap.add_argument("--only", default="", help="comma-separated instance names")
    ap.add_argument("--drones", default="", help="comma-separated m values (default: every m in the BKS file)")
    args = ap.parse_args(argv)
    if not args.instances.is_dir():
        print(f"benchmark instances not found at {args.instances}; skipping")
        return 0
    bks_path = args.bks or args.instances / "bks.csv"
    if not bks_path.is_file():
        print(f"best-known values not found at {bks_path}; skipping")
        return 0
    bks = read_bks(bks_path)
    only = {s for s in args.only.split(",") if s}
    ms = {int(s) for s in args.drones.split(",") if s}
    cases = sorted(k for k in bks if (not only or k[0] in only) and (not ms or k[1] in ms)
                   and (args.instances / f"{k[0]}.tsp").is_file())
    if not cases:
        print("no instance of the BKS file found in the instance folder; skipping")
        return 0
    # compile the kernels outside the timed runs
    warm = read_mission(args.instances / f"{cases[0][0]}.tsp", MissionOptions(drones=2))
    sp.solve(warm, args.method, stop=sp.MaxIterations(3), seed=0)
    print(f"method {args.method}, {args.time_limit:g} s per run, {args.seeds} seeds")
    head = f"{'instance':<10} {'m':>2} {'seed':>4} {'makespan':>10} {'BKS':>10} {'gap BKS %':>9} {'LB':>10} {'gap LB %':>8} {'t best s':>8} {'t s':>6}"
    print(head)
    print("-" * len(head))
    summary = []
    for name, m in cases:
        mission = read_mission(args.instances / f"{name}.tsp", MissionOptions(drones=m))
        gaps = []
        for seed in range(args.seeds):
            t0 = time.perf_counter()
            res = sp.solve(mission, args.method, time_limit=args.time_limit, seed=seed)
            wall = time.perf_counter() - t0
            sp.validate(res.plan)
            ms_ = res.plan.metrics.makespan
            lb = res.plan.lower_bound or float("nan")
            gap = 100 * (ms_ / bks[(name, m)] - 1)
            gaps.append(gap)
            t_best = res.history[-1][0] if res.history else float("nan")
            print(f"{name:<10} {m:>2} {seed:>4} {ms_:>10.2f} {bks[(name, m)]:>10.2f} {gap:>9.3f} "
                  f"{lb:>10.2f} {100 * (ms_ / lb - 1):>8.2f} {t_best:>8.2f} {wall:>6.1f}", flush=True)
        summary.append((name, m, float(np.mean(gaps)), float(np.max(gaps))))
    print()
    print(f"{'instance':<10} {'m':>2} {'mean gap %':>10} {'worst gap %':>11}")
    for name, m, mean, worst in summary:
        print(f"{name:<10} {m:>2} {mean:>10.3f} {worst:>11.3f}")
    allm = [s[2] for s in summary]
    allw = [s[3] for s in summary]
    print(f"{'all':<10} {'':>2} {np.mean(allm):>10.3f} {np.max(allw):>11.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
