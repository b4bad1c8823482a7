"""Whole orchards with a mixed fleet, without limits, and with every method.

The orchard block of ``benchmarks/orchard.py`` (rows ROW_GAP m apart, trees TREE_GAP m
apart, a gentle hill, DOSE L per tree at FLOW L/min, the base off the south edge), flown by

- ``mixed``: T40 and T20P presets (reserve 30 s; the T20P also at its own working speed
  ``--t20-speed``, so the two types differ in tank and speed),
- ``free``: m drones of the T40's motion with no battery or tank limit (one route each:
  a min-max mTSP),
- ``t40``: m T40s, planned by each of the other methods (``--methods``).

"run s" is the whole solve (the lower bound, the search, the validation); the first
plan's time in the timed runs is on the search's clock, after the bound. Each solve runs
in a fresh subprocess (kernels compiled and cached before its clock
starts) under an address-space cap (``--cap-gb``) and a wall-clock cap, and reports its
peak resident memory (``ru_maxrss``). Per case: the time to the first valid plan
(``MaxIterations(0)``) or how it failed; then, for the sparse cases, a ``--time`` s run:
makespan, sorties and the gap to the lower bound.

    python benchmarks/orchard_mixed.py [--n 20000] [--t40 6] [--t20 4] [--time 60]
        [--sizes 5000,20000] [--methods conventional,hierarchical,greedy]
        [--dense-sizes 20000] [--cap-gb 8] [--wall 180]
"""

from __future__ import annotations

import argparse
import json
import math
import resource
import subprocess
import sys
import time

import numpy as np

ROW_GAP = 4.5  # m between rows
TREE_GAP = 2.0  # m between trees in a row
HILL = 8.0  # m, ground amplitude
DOSE = 0.5  # L per tree
FLOW = 6.0  # L/min (assumed)


def field(n: int, seed: int = 0) -> tuple[list[float], np.ndarray]:
    """(base, targets) of an orchard block of n trees."""
    rng = np.random.default_rng(seed)
    per_row = max(1, int(math.sqrt(n * ROW_GAP / TREE_GAP)))
    rows = math.ceil(n / 0.96 / per_row) + 1
    r, c = np.meshgrid(np.arange(rows), np.arange(per_row), indexing="ij")
    keep = rng.random(r.size) > 0.04
    x = (c.ravel() * TREE_GAP)[keep][:n] + rng.normal(0, 0.05, n)
    y = (r.ravel() * ROW_GAP)[keep][:n] + rng.normal(0, 0.05, n)
    w, h = float(x.max()), float(y.max())
    ground = HILL * np.sin(2 * math.pi * x / max(w, 1.0)) * np.cos(math.pi * y / max(h, 1.0))
    z = ground + 3.0 + rng.normal(0, 0.2, n)
    return [w / 2, -10.0, 0.0], np.column_stack([x, y, z])


def mission(job: dict):  # type: ignore[no-untyped-def,type-arg]
    """The mission of a job: its field and fleet."""
    from sprayplan.fleet import Drone, derive_spray_time, preset
    from sprayplan.mission import Mission

    base, pts = field(job["n"], job["seed"])
    dose = np.full(len(pts), DOSE)
    t40 = preset("t40", reserve=30.0)
    if job["fleet"] == "mixed":
        t20 = preset("t20p", reserve=30.0, speed=job["t20_speed"])
        drones = [t40] * job["t40"] + [t20] * job["t20"]
    elif job["fleet"] == "free":
        free = Drone(speed=t40.speed, motion=t40.motion, vehicle=t40.vehicle)
        drones = [free] * (job["t40"] + job["t20"])
    else:
        drones = [t40] * (job["t40"] + job["t20"])
    return Mission.build(base, pts, drones=drones, dose=dose,
                         spray_time=derive_spray_time(dose, FLOW), name=f"orchard {job['n']}")


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def child(job: dict) -> dict:  # type: ignore[type-arg]
    """One measurement in this (fresh) process."""
    from sprayplan import solve
    from sprayplan.solvers import MaxIterations, warm_up
    from sprayplan.validate import validate

    warm_up(job["method"])
    cap = int(job["cap_gb"] * 2**30)
    resource.setrlimit(resource.RLIMIT_AS, (cap, cap))
    ms = mission(job)
    out: dict = {"n": ms.n}  # type: ignore[type-arg]
    t0 = time.perf_counter()
    try:
        if job["time"] is None:
            res = solve(ms, job["method"], stop=MaxIterations(0), seed=job["seed"])
        else:
            res = solve(ms, job["method"], time_limit=job["time"], seed=job["seed"])
    except MemoryError:
        out.update(status="MemoryError", solve_s=time.perf_counter() - t0, peak_mb=_peak_mb())
        return out
    except Exception as e:
        out.update(status=f"{type(e).__name__}: {e}",
                   solve_s=time.perf_counter() - t0, peak_mb=_peak_mb())
        return out
    out["solve_s"] = time.perf_counter() - t0
    plan = validate(res.plan)
    out.update(status="ok", makespan=plan.metrics.makespan, bound=plan.lower_bound,
               sorties=sum(len(r.sorties) for r in plan.routes), peak_mb=_peak_mb(),
               phase=str(res.stats.get("phase", "")), history=res.history)
    return out


def run(job: dict, wall: float) -> dict:  # type: ignore[type-arg]
    try:
        proc = subprocess.run([sys.executable, __file__, "--child", json.dumps(job)],
                              capture_output=True, text=True,
                              timeout=wall)
    except subprocess.TimeoutExpired:
        return {"status": f"no plan within {wall:g} s (killed)", "solve_s": wall}
    lines = proc.stdout.strip().splitlines()
    if proc.returncode != 0 or not lines:
        tail = (proc.stderr.strip().splitlines() or ["?"])[-1][:70]
        return {"status": f"exit {proc.returncode}: {tail}"}
    got: dict = json.loads(lines[-1])  # type: ignore[type-arg]
    return got


def gap(r: dict) -> str:  # type: ignore[type-arg]
    if r.get("status") != "ok" or not r.get("bound"):
        return "-"
    return f"{100 * (r['makespan'] / r['bound'] - 1):.2f}%"


def row(case: str, method: str, n: int, r: dict) -> str:  # type: ignore[type-arg]
    span = f"{r['makespan']:.1f}" if r.get("status") == "ok" else "-"
    peak = f"{r['peak_mb']:.0f}" if "peak_mb" in r else "-"
    took = f"{r['solve_s']:.1f}" if "solve_s" in r else "-"
    return (f"{case:<7} {method:<13} {n:>6} {took:>8} {peak:>8} {span:>10} {gap(r):>8}  "
            f"{r.get('status', '?')}")


HEAD = f"{'fleet':<7} {'method':<13} {'n':>6} {'run s':>8} {'peak MB':>8} {'makespan':>10} " \
       f"{'gap LB':>8}  status"


def main() -> None:
    if len(sys.argv) > 2 and sys.argv[1] == "--child":
        print(json.dumps(child(json.loads(sys.argv[2]))))
        return
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=20000, help="the timed runs' field size")
    ap.add_argument("--t40", type=int, default=6)
    ap.add_argument("--t20", type=int, default=4)
    ap.add_argument("--t20-speed", type=float, default=5.0)
    ap.add_argument("--time", type=float, default=60.0, help="the timed runs' limit; 0: none")
    ap.add_argument("--sizes", default="5000,20000", help="first-plan table sizes")
    ap.add_argument("--methods", default="conventional,hierarchical,greedy")
    ap.add_argument("--dense-sizes", default="20000", help="sizes the other methods run at")
    ap.add_argument("--cap-gb", type=float, default=8.0, help="address-space cap per run")
    ap.add_argument("--wall", type=float, default=180.0, help="wall-clock cap per run (s)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    common = {"t40": args.t40, "t20": args.t20, "t20_speed": args.t20_speed,
              "seed": args.seed, "cap_gb": args.cap_gb}
    print(f"orchard blocks (rows {ROW_GAP} m, trees {TREE_GAP} m, hill +-{HILL} m, {DOSE} L "
          f"per tree at {FLOW} L/min); mixed: {args.t40} t40 + {args.t20} t20p at "
          f"{args.t20_speed:g} m/s (reserve 30 s); free: {args.t40 + args.t20} drones of the "
          f"t40's motion, no limits; t40: {args.t40 + args.t20} t40; cap {args.cap_gb:g} GB "
          f"address space and {args.wall:g} s per run; seed {args.seed}")
    sizes = [int(s) for s in args.sizes.split(",") if s]
    methods = [m for m in args.methods.split(",") if m]
    print("\n## time to the first valid plan (MaxIterations(0))\n")
    print(HEAD)
    dense = [int(s) for s in args.dense_sizes.split(",") if s]
    for n in sorted(set(sizes) | set(dense)):
        cases = [("mixed", "memetic"), ("free", "memetic")] if n in sizes else []
        cases += [("t40", m) for m in methods] if n in dense else []
        for fleet, method in cases:
            job = {**common, "n": n, "fleet": fleet, "method": method, "time": None}
            print(row(fleet, method, n, run(job, args.wall)), flush=True)
    if args.time:
        print(f"\n## n = {args.n}, memetic, {args.time:g} s limit\n")
        print(HEAD)
        for fleet in ("mixed", "free"):
            job = {**common, "n": args.n, "fleet": fleet, "method": "memetic",
                   "time": args.time}
            r = run(job, args.time + args.wall)
            print(row(fleet, "memetic", args.n, r), flush=True)
            if r.get("status") == "ok":
                hist = r["history"]
                print(f"{'':<7} first plan at {hist[0][0]:.1f} s ({hist[0][1]:.1f} s), "
                      f"{len(hist) - 1} improvements, {r['sorties']} sorties, "
                      f"lower bound {r['bound']:.1f} s; {r['phase']} (search clock: after "
                      f"the bound)")


if __name__ == "__main__":
    main()
