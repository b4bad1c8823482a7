"""Does ``solve`` return within its time limit on large fields (bound and validation included)?

    python benchmarks/time_limit.py [--limit 2] [--m 10] [--methods memetic] [--repeat 2]
                                    [--small]

Instances: the large TSPLIB files of ../shared/benchmarks/mtsp (pr1002 when present,
pcb1173, d1655, u2152; first node = base), and a uniform random field of 1001 targets;
with ``--small`` the fields of at most 200 targets there (the interactive case, 1 s
budgets) instead. "setup" is the share of the call spent before the search (the
feasibility check, the cost matrix, the lower bound: ``stats["setup_time"]``).
Each solve runs in this one process after ``warm_up`` (compilation is not what this
measures; see cold_start.py), on a fresh Mission object, so the cost matrix and the
lower bound are computed inside the timed call as a user's first solve would. "wall" is
the whole ``solve`` call; "over" is wall minus the limit.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from sprayplan import Mission, solve
from sprayplan.io import read_mission
from sprayplan.options import MissionOptions
from sprayplan.solvers import warm_up

REPO = Path(__file__).resolve().parent.parent
# ../shared next to the repository, or next to its parent for a git worktree
SHARED = next((r / "shared" for r in (REPO.parent, REPO.parent.parent) if (r / "shared").is_dir()),
              REPO.parent / "shared") / "benchmarks" / "mtsp"
FILES = ("pr1002.tsp", "pcb1173.tsp", "d1655.tsp", "u2152.tsp")
SMALL = ("rand100.tsp", "kroA100.tsp", "kroA150.tsp", "mtsp150.tsp")


def instances(m: int, small: bool = False) -> list[tuple[str, object]]:
    out: list[tuple[str, object]] = []
    for name in SMALL if small else FILES:
        path = SHARED / name
        if path.exists():
            out.append((name.removesuffix(".tsp"), lambda p=path: read_mission(p, MissionOptions(drones=m))))
        else:
            print(f"# {path} not found: skipped")
    if small:
        return out
    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.uniform(0, 1000, (1001, 2)), np.zeros(1001)])
    out.append(("uniform1001", lambda: Mission.build([500.0, 500.0, 0.0], pts, drones=m)))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--limit", type=float, default=2.0)
    ap.add_argument("--m", type=int, default=10)
    ap.add_argument("--methods", nargs="+", default=["memetic"])
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--small", action="store_true", help="the fields of at most 200 targets")
    args = ap.parse_args()
    print(f"# {' '.join(['python', *sys.argv])}")
    print(f"# {datetime.now(UTC):%Y-%m-%d %H:%M} UTC, {platform.node()}, "
          f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}")
    cases = instances(args.m, args.small)
    for method in args.methods:
        warm_up(method)
    print(f"{'instance':<12} {'n':>5} {'method':<13} {'limit':>6} {'wall s':>7} {'over':>6} "
          f"{'setup':>6} {'makespan':>10} {'bound':>10}", flush=True)
    worst = -np.inf
    shares: list[float] = []
    for name, make in cases:
        for method in args.methods:
            for _ in range(args.repeat):
                mission = make()  # type: ignore[operator]
                t0 = time.perf_counter()
                res = solve(mission, method, time_limit=args.limit, seed=0)
                wall = time.perf_counter() - t0
                worst = max(worst, wall - args.limit)
                setup = float(res.stats.get("setup_time", np.nan))  # type: ignore[arg-type]
                shares.append(setup / wall)
                print(f"{name:<12} {mission.n:>5} {method:<13} {args.limit:6.1f} {wall:7.2f} "
                      f"{wall - args.limit:+6.2f} {setup / wall:6.1%} {res.makespan:10.1f} "
                      f"{res.lower_bound or 0:10.1f}", flush=True)
    print(f"worst overrun: {worst:+.2f} s; mean setup share {np.mean(shares):.1%}")


if __name__ == "__main__":
    main()
