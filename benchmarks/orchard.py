"""Whole orchards: tens of thousands of trees flown in hundreds of tank- and battery-limited sorties.

A synthetic orchard block: rows ROW_GAP m apart, trees TREE_GAP m apart in a row (a few
missing, jittered by a few cm), on a gentle hill (ground +-HILL m); the base ten metres
off the middle of the block's south edge. Fleet: m ``t40`` presets (7 min at full load
less a 30 s reserve, 40 L tank, 7 m/s, 60 s swap, the vehicle motion model), a DOSE L dose
per tree sprayed at an assumed 6 L/min.

Each solve runs in a fresh subprocess (kernels compiled, then cached, before its clock
starts), which reports its peak resident memory (``ru_maxrss``). Per field size:

- first plan: ``solve(..., stop=MaxIterations(0))``: the bound, the construction (split
  of a Hilbert-curve tour, local search of the sorties, schedule) and the validation;
- memetic at the time limit: its history of makespans, the final makespan, sorties and
  the gap to the lower bound (large/bound.py);
- the peer (``--peer-n``): PyVRP (pyvrp.solve's iterated local search with its defaults,
  ``pip install -e '.[bench]'``) on the same field as a CVRP with a duration limit (depot
  = base, capacity = tank in mL, fixed cost = swap, integer ms costs rounded up = the same
  symmetric costs as ours), its routes assigned to the drones by the same scheduler; its
  time limit counts from the start of its search, its setup (matrix, data, neighbours)
  reported apart. PyVRP needs two dense n x n int64 matrices (and ours while it copies
  them: 9 GB at n = 20,000), so it runs only where they fit the memory available and
  PEER_MAX_MB; memetic runs beside it at the same time limit. At the first size (--n,
  --time) it runs too when its matrices, and its peak at --peer-n scaled by n^2, fit;
  else the table says so.

    python benchmarks/orchard.py [--n 20000] [--m 10] [--time 120] [--big 50000]
        [--big-time 60] [--peer-n 2000] [--peer-time 60] [--seed 0]
"""

from __future__ import annotations

import argparse
import gc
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


def orchard(n: int, m: int, seed: int = 0):  # type: ignore[no-untyped-def]
    """The orchard block of n trees and its mission for m T40 drones."""
    from sprayplan.fleet import derive_spray_time, preset
    from sprayplan.mission import Mission

    rng = np.random.default_rng(seed)
    per_row = max(1, int(math.sqrt(n * ROW_GAP / TREE_GAP)))  # a squarish block
    rows = math.ceil(n / 0.96 / per_row) + 1
    r, c = np.meshgrid(np.arange(rows), np.arange(per_row), indexing="ij")
    keep = rng.random(r.size) > 0.04  # a few trees missing
    x = (c.ravel() * TREE_GAP)[keep][:n]
    y = (r.ravel() * ROW_GAP)[keep][:n]
    x = x + rng.normal(0, 0.05, x.size)
    y = y + rng.normal(0, 0.05, y.size)
    w, h = float(x.max()), float(y.max())
    ground = HILL * np.sin(2 * math.pi * x / max(w, 1.0)) * np.cos(math.pi * y / max(h, 1.0))
    z = ground + 3.0 + rng.normal(0, 0.2, x.size)  # crowns about 3 m tall
    base = [w / 2, -10.0, 0.0]
    drone = preset("t40", reserve=30.0)
    dose = np.full(x.size, DOSE)
    return Mission.build(base, np.column_stack([x, y, z]), drones=[drone] * m, dose=dose,
                         spray_time=derive_spray_time(dose, FLOW), name=f"orchard {n}")


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def child(job: dict) -> dict:  # type: ignore[type-arg]
    """One measurement in this (fresh) process."""
    from sprayplan import solve
    from sprayplan.solvers import MaxIterations, warm_up
    from sprayplan.validate import validate

    warm_up("memetic")
    before = _peak_mb()
    t0 = time.perf_counter()
    mission = orchard(job["n"], job["m"], job["seed"])
    built = time.perf_counter() - t0
    out: dict = {"n": mission.n, "build_s": built, "baseline_mb": before}  # type: ignore[type-arg]
    if job["kind"] == "first":
        t0 = time.perf_counter()
        res = solve(mission, "memetic", stop=MaxIterations(0), seed=job["seed"])
        out["first_s"] = time.perf_counter() - t0
    elif job["kind"] == "memetic":
        t0 = time.perf_counter()
        res = solve(mission, "memetic", time_limit=job["time"], seed=job["seed"])
        out["solve_s"] = time.perf_counter() - t0
        out["history"] = res.history
        out["iterations"] = res.iterations
        out["stats"] = {k: v for k, v in res.stats.items() if isinstance(v, (int, float, dict))}
    else:
        try:
            res = pyvrp_plan(mission, job["time"], job["seed"])
        except NoPeerPlan as e:  # a result too: none in the time
            out.update(e.stats, failed=str(e), peak_mb=_peak_mb())
            return out
        out["solve_s"] = res.runtime  # its search; the setup before it apart
        out["iterations"] = res.iterations
        out.update(res.stats)
    plan = validate(res.plan)
    met = plan.metrics
    out.update(makespan=met.makespan, bound=plan.lower_bound,
               sorties=sum(len(r.sorties) for r in plan.routes), peak_mb=_peak_mb())
    if job.get("parts"):
        out["parts"] = decompose(plan)
    return out


PARTS = (("sorties", "sorties"), ("hold", "holds"), ("ends", "take-off + landing"),
         ("between", "legs between trees"), ("radial", "radial out + back"),
         ("detour", "detour beyond radial"), ("swaps", "swaps"), ("idle", "idle"))


def decompose(plan):  # type: ignore[no-untyped-def]
    """The plan's and the bound's drone-seconds in the same parts: {part: (plan, bound)}.

    In the bound's terms (large/bound.py: its ``scale``, ``ends_scale``, ``kappa``), a
    sortie's flight is its radial part far x kappa (far: its farthest tree from the base,
    horizontally), the take-off and landing legs beyond h / (their speed x ends_scale),
    the legs between trees beyond |dr| / (v1 x scale) (dr: how far the leg moves away from
    or towards the base), and the detour: the rest of its radial travel (beyond 2 far).
    Legs are timed as flown (``Mission.route_leg_times``: the real turn at each stop, as
    the makespan is). Idle is m x makespan less the work and swaps."""
    from sprayplan.large.bound import sortie_bound, speeds

    mission = plan.mission
    b = sortie_bound(mission)
    v1, v2 = speeds(mission, 0)
    sc = b["scale"] or 1.0
    es = b["ends_scale"] or 1.0
    kappa = b["kappa"] or 1 / v1 + 1 / v2
    pts = np.asarray(mission.flight_points)
    h0 = np.hypot(*(pts[1:, :2] - pts[0, :2]).T)
    hold = np.asarray(mission.hold_time)
    got = dict.fromkeys(("hold", "ends", "between", "radial", "detour"), 0.0)
    count = 0
    for r in plan.routes:
        for s in r.sorties:
            s = np.asarray(s, dtype=np.int64)
            nodes = np.r_[0, s + 1, 0]
            legs = np.asarray(mission.route_leg_times(0, nodes))  # with its real turns
            flat = np.hypot(*(pts[nodes[1:], :2] - pts[nodes[:-1], :2]).T)
            ends = legs[0] - flat[0] / (v1 * es) + legs[-1] - flat[-1] / (v2 * es)
            dr = np.abs(np.diff(h0[s]))  # the legs between trees' radial travel
            between = float((legs[1:-1] - dr / (v1 * sc)).sum())
            radial = float(h0[s].max()) * kappa
            got["hold"] += float(hold[s].sum())
            got["ends"] += ends
            got["between"] += between
            got["radial"] += radial
            got["detour"] += float(legs.sum()) - ends - between - radial
            count += 1
    met = plan.metrics
    got["swaps"] = float(sum(met.swap_time))
    work = sum(v for k, v in got.items() if k != "swaps")
    got["idle"] = mission.m * met.makespan - work - got["swaps"]
    got["sorties"] = float(count)
    bound = {k: b.get(k, 0.0) for k, _ in PARTS}
    bound["idle"] = mission.m * b["makespan"] - b["total_work"] - b["swaps"]
    return {k: (float(got[k]), float(bound[k])) for k, _ in PARTS}


class NoPeerPlan(RuntimeError):
    """PyVRP ended without a feasible solution (``stats``: its seconds and iterations)."""

    def __init__(self, message: str, stats: dict) -> None:  # type: ignore[type-arg]
        super().__init__(message)
        self.stats = stats


def _ms_matrix(mission, pairs: int = 1 << 21):  # type: ignore[no-untyped-def]
    """Our symmetric cost (``Mission.cost_matrix``'s entries, by ``pair_costs``) in integer
    ms rounded up, (n + 1, n + 1) int64, built in row blocks of its upper triangle and
    mirrored (the cost is symmetric bit for bit): no float n x n matrix, no n x n copies."""
    from sprayplan.large.costs import pair_costs

    size = mission.n + 1
    block = max(1, pairs // size)  # rows a block: its temporaries a few tens of MB
    ms = np.empty((size, size), dtype=np.int64)
    for r0 in range(0, size, block):
        r1 = min(size, r0 + block)
        i = np.repeat(np.arange(r0, r1), size - r0)
        j = np.tile(np.arange(r0, size), r1 - r0)
        part = np.ceil(pair_costs(mission, 0, i, j) * 1000.0).astype(np.int64)
        part = part.reshape(r1 - r0, size - r0)
        ms[r0:r1, r0:] = part
        ms[r0:, r0:r1] = part.T
    np.fill_diagonal(ms, 0)  # rounded up: a route within the limit in ms is within it in s
    return ms


def _neighbours(ms: np.ndarray, k: int, block: int = 512) -> list[np.ndarray]:
    """Each client's k nearest other clients by ms, nearest first: PyVRP's default granular
    neighbourhood here (no time windows or prizes, one vehicle type with unit distance
    cost: the proximity is the symmetric distance), from the matrix in row blocks, without
    compute_neighbours' n x n proximity temporaries. Client c is location c + 1."""
    n = ms.shape[0] - 1
    k = min(k, n - 1)
    out: list[np.ndarray] = []
    for r0 in range(1, n + 1, block):
        r1 = min(n + 1, r0 + block)
        key = ms[r0:r1, 1:] * n + np.arange(n)  # by distance, ties to the lower index
        key[np.arange(r1 - r0), np.arange(r0 - 1, r1 - 1)] = np.iinfo(np.int64).max  # not itself
        near = np.argpartition(key, k - 1, axis=1)[:, :k]
        rows = np.arange(r1 - r0)[:, None]
        out.extend(near[rows, np.argsort(key[rows, near], axis=1)])
    return out


def pyvrp_plan(mission, seconds: float, seed: int):  # type: ignore[no-untyped-def]
    """PyVRP's routes for the mission (as a CVRP with a duration limit, fixed cost = swap
    per route), scheduled on the drones; a validated Result.

    pyvrp.solve's algorithm (its iterated local search, default parameters and operators,
    a random start improved by an exhaustive local search) assembled from its parts, so
    that the n x n pieces are only PyVRP's two int64 matrices (distance = duration, copied
    from one int64 matrix of ours, freed before the search) and the granular neighbours
    come from ``_neighbours`` rather than compute_neighbours. The ``seconds`` count on
    ``time.perf_counter`` from the start of the search (the random start and its local
    search included); building the matrix, the data and the neighbours is ``setup_s``."""
    from pyvrp import (
        Activity,
        ActivityType,
        Client,
        Depot,
        IteratedLocalSearch,
        Location,
        PenaltyManager,
        ProblemData,
        RandomNumberGenerator,
        Solution,
        VehicleType,
    )
    from pyvrp.search import LocalSearch, PerturbationManager
    from pyvrp.solve import SolveParams
    from pyvrp.stop import MaxRuntime

    from sprayplan.bounds import lower_bound
    from sprayplan.large.costs import pair_costs
    from sprayplan.plan import Plan
    from sprayplan.solvers.base import Result
    from sprayplan.sorties.schedule import assign, loads

    t0 = time.perf_counter()
    d = mission.drones[0]
    n = mission.n
    demand = np.rint(np.asarray(mission.dose) * 1000.0).astype(np.int64)
    ms = _ms_matrix(mission)
    # one route = one sortie; enough of them for any sensible split
    need = math.ceil(demand.sum() / (1000 * d.tank)) if d.tank else 1
    vehicle = VehicleType(num_available=max(4 * need, n // 5), capacity=[int(1000 * d.tank)],
                          start_depot=0, end_depot=0, fixed_cost=round(1000 * d.swap_time),
                          shift_duration=math.floor(1000 * d.sortie_limit))
    data = ProblemData([Location(0, 0) for _ in range(n + 1)], [
        Client(i + 1, delivery=[int(demand[i])]) for i in range(n)], [Depot(0)], [vehicle],
        [ms], [ms])
    params = SolveParams()
    near = _neighbours(ms, params.neighbourhood.num_neighbours)
    del ms  # PyVRP holds its own copies
    gc.collect()
    client = [Activity(ActivityType.CLIENT, c) for c in range(n)]
    neighbours = {client[c]: [client[int(o)] for o in near[c]] for c in range(n)}
    del near
    rng = RandomNumberGenerator(seed=seed)
    ls = LocalSearch(data, rng, neighbours, PerturbationManager(params.perturbation))
    del neighbours
    for op in params.operators:
        if op.supports(data):
            ls.add_operator(op(data))
    pm = PenaltyManager(params.penalty.midpoint_penalties(data), params.penalty)
    setup = time.perf_counter() - t0

    stop = MaxRuntime(seconds)
    stop(0)  # its clock starts here, with the search (MaxRuntime: at its first call)
    t1 = time.perf_counter()
    init = ls(Solution.make_random(data, rng), pm.max_cost_evaluator(), exhaustive=True)
    start_s = time.perf_counter() - t1
    res = IteratedLocalSearch(data, pm, ls, init, params.ils).run(stop, True, False)
    took = time.perf_counter() - t1
    sol = res.best
    if not sol.is_feasible():
        raise NoPeerPlan(f"no feasible solution in {seconds:g} s", {
            "solve_s": took, "iterations": res.num_iterations, "setup_s": setup,
            "start_s": start_s})
    sorties = [[int(a.idx) for a in r if a.is_client()] for r in sol.routes()]  # client ids
    dur = []
    for s in sorties:
        nodes = np.r_[0, np.asarray(s, dtype=np.int64) + 1, 0]
        dur.append(float(pair_costs(mission, 0, nodes[:-1], nodes[1:]).sum()))
    groups = assign(dur, mission.m, d.swap_time)
    per_drone = [[sorties[i] for i in g] for g in groups]
    plan = Plan.from_sorties(mission, per_drone).oriented()
    plan = plan.with_lower_bound(lower_bound(mission))
    span = max(loads(dur, groups, d.swap_time))
    return Result(plan=plan, method="pyvrp", seed=seed, runtime=took,
                  iterations=res.num_iterations, history=[(took, span)],
                  stats={"setup_s": setup, "start_s": start_s})


def run(job: dict) -> dict:  # type: ignore[type-arg]
    proc = subprocess.run([sys.executable, __file__, "--child", json.dumps(job)],
                          check=True, stdout=subprocess.PIPE, text=True)
    return json.loads(proc.stdout.strip().splitlines()[-1])


def gap(r: dict) -> str:  # type: ignore[type-arg]
    return f"{100 * (r['makespan'] / r['bound'] - 1):6.2f}%"


def report_size(n: int, m: int, seconds: float, seed: int) -> None:
    first = run({"kind": "first", "n": n, "m": m, "seed": seed})
    full = run({"kind": "memetic", "n": n, "m": m, "seed": seed, "time": seconds,
                "parts": True})
    print(f"\n## n = {first['n']}, m = {m}: {first['n'] * DOSE:.0f} L")
    print(f"field built in {first['build_s']:.1f} s; lower bound {full['bound']:.1f} s")
    print(f"first valid plan: {first['first_s']:.1f} s, makespan {first['makespan']:.1f} s, "
          f"{first['sorties']} sorties, gap {gap(first)}, peak {first['peak_mb']:.0f} MB")
    print(f"memetic, {seconds:g} s limit: ran {full['solve_s']:.1f} s, "
          f"{full['iterations']} iterations, peak {full['peak_mb']:.0f} MB")
    print(f"{'elapsed s':>10} {'best makespan s':>16} {'gap LB':>7} {'improvements':>13}")
    hist = full["history"]
    marks = sorted({hist[0][0], *(f * seconds for f in (0.05, 0.1, 0.25, 0.5, 0.75, 1.0))})
    for t in marks:
        seen = [v for s, v in hist if s <= t]
        if seen:
            print(f"{t:10.1f} {min(seen):16.1f} {100 * (min(seen) / full['bound'] - 1):6.2f}% "
                  f"{len(seen) - 1:13d}")
    print(f"final: makespan {full['makespan']:.1f} s, {full['sorties']} sorties, "
          f"gap to the bound {gap(full)}")
    print_spent(full.get("stats", {}))
    print_parts(full["parts"], m * full["bound"])


def print_spent(stats: dict) -> None:  # type: ignore[type-arg]
    """Where the search's time went (large/solve.py's ``seconds``) and what it kept."""
    spent = stats.get("seconds")
    if not spent:
        return
    print("search seconds: " + ", ".join(f"{k} {v:.1f}" for k, v in spent.items()))
    if "start_work" in stats:
        print(f"total work + swaps: start {stats['start_work']:.1f} s, best "
              f"{stats['total_work']:.1f} s; kept re-splits {stats.get('resplits', 0)}, "
              f"window re-cuts {stats.get('recuts', 0)}")


def print_parts(parts: dict, scale: float) -> None:  # type: ignore[type-arg]
    """The final plan's and the bound's drone-seconds side by side (``decompose``)."""
    print(f"{'drone-seconds':<22} {'plan':>10} {'bound':>10} {'plan - bound':>13} "
          f"{'% of m x LB':>12}")
    for key, label in PARTS:
        p, b = parts[key]
        if key == "sorties":
            print(f"{label:<22} {p:10.0f} {b:10.0f} {p - b:13.0f}")
        else:
            print(f"{label:<22} {p:10.1f} {b:10.1f} {p - b:13.1f} "
                  f"{100 * (p - b) / scale:11.2f}%")
    tp = sum(v[0] for k, v in parts.items() if k != "sorties")
    tb = sum(v[1] for k, v in parts.items() if k != "sorties")
    print(f"{'m x makespan':<22} {tp:10.1f} {tb:10.1f} {tp - tb:13.1f} "
          f"{100 * (tp - tb) / scale:11.2f}%")


def available_mb() -> float:
    """MemAvailable of this machine, MB (inf when unknown)."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) / 1024.0
    except OSError:
        pass
    return math.inf


def peer_need_mb(n: int, measured: dict | None) -> tuple[float, float]:  # type: ignore[type-arg]
    """(MB the peer's dense matrices alone take at n: PyVRP's distance and duration
    matrices and, while it copies them, our int64 one, 8 bytes an entry each; its
    measured peak at a smaller field, less the process's baseline, scaled by the square
    of the size, plus the baseline, or 0)."""
    dense = 3 * 8.0 * (n + 1) ** 2 / 2**20
    if measured is None:
        return dense, 0.0
    base = measured.get("baseline_mb", 0.0)
    return dense, base + (measured["peak_mb"] - base) * ((n + 1) / (measured["n"] + 1)) ** 2


def peer_refused(n: int, measured: dict | None) -> str | None:  # type: ignore[type-arg]
    """Why PyVRP is not run at n (None: it fits the memory available and PEER_MAX_MB)."""
    dense, scaled = peer_need_mb(n, measured)
    free = available_mb()
    if max(dense, scaled) <= min(free, PEER_MAX_MB):
        return None
    why = f"its dense matrices alone take {dense / 1024:.1f} GB"
    if measured is not None:
        why += (f", and its {measured['peak_mb']:.0f} MB peak at n = {measured['n']} "
                f"scaled by n^2 is {scaled / 1024:.1f} GB")
    return (f"{why}; {free / 1024:.1f} GB are available, this benchmark lets it take "
            f"{PEER_MAX_MB / 1024:.0f} GB (the target there is 2 GB; ours takes well under it)")


def report_peer(n: int, m: int, seconds: float, seed: int, big: tuple[int, float] | None = None,
                measured: dict | None = None) -> None:  # type: ignore[type-arg]
    """PyVRP beside memetic at n (and at ``big`` = (size, seconds) when it can fit)."""
    why = peer_refused(n, measured)
    if why is not None:
        print(f"\n## peer at n = {n}: PyVRP not run: {why}")
        return
    ours = run({"kind": "memetic", "n": n, "m": m, "seed": seed, "time": seconds,
                "parts": True})
    try:
        peer = run({"kind": "pyvrp", "n": n, "m": m, "seed": seed, "time": seconds,
                    "parts": True})
    except subprocess.CalledProcessError:
        print(f"\n## peer at n = {n}: PyVRP failed (is it installed? pip install -e '.[bench]')")
        return
    print(f"\n## peer at n = {ours['n']}, m = {m}, {seconds:g} s each")
    print(f"{'planner':<10} {'makespan s':>11} {'sorties':>8} {'gap LB':>8} {'run s':>7} "
          f"{'peak MB':>8}")
    for name, r in (("memetic", ours), ("pyvrp", peer)):
        if "failed" in r:
            print(f"{name:<10} {'-':>11} {'-':>8} {'-':>8} {r['solve_s']:7.1f} "
                  f"{r['peak_mb']:8.0f}")
        else:
            print(f"{name:<10} {r['makespan']:11.1f} {r['sorties']:8d} {gap(r):>8} "
                  f"{r['solve_s']:7.1f} {r['peak_mb']:8.0f}")
    print(f"pyvrp: run s = its search (perf_counter from the random start, its exhaustive "
          f"local search {peer['start_s']:.1f} s of it; {peer['iterations']} iterations); "
          f"its setup before it (matrix, data, neighbours) {peer['setup_s']:.1f} s")
    if "failed" in peer:
        print(f"pyvrp: {peer['failed']}")
        return
    print(f"memetic / pyvrp: {ours['makespan'] / peer['makespan']:.4f}")
    for name, r in (("memetic", ours), ("pyvrp", peer)):
        print(f"\n{name}:")
        print_parts(r["parts"], m * r["bound"])
    if big is None or big[0] <= n:
        return
    report_peer(big[0], m, big[1], seed, measured=peer)


PEER_MAX_MB = 16384.0  # the most this benchmark lets the peer take


def main() -> None:
    if len(sys.argv) > 2 and sys.argv[1] == "--child":
        print(json.dumps(child(json.loads(sys.argv[2]))))
        return
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=20000)
    ap.add_argument("--m", type=int, default=10)
    ap.add_argument("--time", type=float, default=120.0)
    ap.add_argument("--big", type=int, default=50000, help="second size; 0: none")
    ap.add_argument("--big-time", type=float, default=60.0)
    ap.add_argument("--peer-n", type=int, default=2000, help="PyVRP's field size; 0: none")
    ap.add_argument("--peer-time", type=float, default=60.0)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    print(f"orchard blocks: rows {ROW_GAP} m apart, trees {TREE_GAP} m apart, hill +-{HILL} m; "
          f"{args.m} t40 drones (reserve 30 s), {DOSE} L per tree at {FLOW} L/min; seed "
          f"{args.seed}")
    report_size(args.n, args.m, args.time, args.seed)
    if args.big:
        report_size(args.big, args.m, args.big_time, args.seed)
    if args.peer_n:  # and beside the first size at its time, where PyVRP can fit
        report_peer(args.peer_n, args.m, args.peer_time, args.seed, (args.n, args.time))


if __name__ == "__main__":
    main()
