"""Live mission control on the MAVLink emulator over loopback: re-plan latency and a fault
campaign.

1. Latency: the demo field (n = 163 trees, made geo-referenced), m = 4 drones under the
   vehicle model, flights with a crash, a lost link, a battery drop and operator "fail"s;
   each re-plan's wall time from the decision to the last verified upload (the new
   missions of every drone in the air uploaded at once and read back).
2. Campaign: random scenarios of one or two faults (crash, lost link, battery drop,
   refused upload, operator "fail") on a smaller field, sped up; per scenario the emulator's
   physical truth is compared: trees never sprayed (and not reported unserved), trees
   sprayed twice, landings below the reserve (by the emulator's own battery), split into
   battery failures (the drop left less than an RTL from where the vehicle was at that
   moment needs to land with the reserve: nothing the ground station decides can avoid
   them) and avoidable ones (the target: 0), uploads that reached a vehicle flying in AUTO,
   and the flight log through the simulator's history checker. The plans are
   iteration-bounded, so ``--only`` replays a scenario with the same plan and faults.

The emulator's clock is paced (``emulator.PacedClock``, ``--stall``): sped up, a stall of
the ground station's process (or the emulator's) longer than ``--stall`` wall seconds runs
at real speed, as it would against real vehicles, instead of ``scale`` times its length;
``--stall 0`` flies unpaced. Operator commands come at their emulated times. Each flight
reports the ground station's staleness (vehicle seconds from a battery report to its
handling, and from an RTL sent to the vehicle taking it).

    python benchmarks/live.py --scenarios 200 [--scale 30] [--trees 12] [--seed 0] [--jobs 2]
        [--only 42,45]  (those scenarios alone, same draws; --latency-runs 0 skips part 1)
        [--stall 0.01]  (wall seconds of a stall before the emulated time runs at real speed)
        [--lead 2]  (also at real speed while the ground station is that many vehicle seconds
                     behind the reports it has still to handle, a loaded machine: the emulator
                     streams its reports in the vehicles' time, so they slow down too; at 30
                     times real speed it would send a ground station that fell behind far more
                     reports per wall second than it could read; inf: no bound)
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import platform
import socket
import sys
import tempfile
import threading
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from sprayplan import solve
from sprayplan.demo import demo_field
from sprayplan.export.items import ExportOptions
from sprayplan.fleet import Drone
from sprayplan.geo import GeoRef
from sprayplan.io import read_mission
from sprayplan.live import EmulatorProcess, Faults, FlyOptions, MissionControl, ScaledClock
from sprayplan.live.emulator import PacedClock
from sprayplan.mission import Mission
from sprayplan.options import MissionOptions
from sprayplan.plan import Plan
from sprayplan.sim.check import check_history
from sprayplan.stop import MaxIterations

ORIGIN = (46.2791, 6.5640, 1000.0)
# the plans flown are iteration-bounded (not timed), so a scenario replays with its plan
CAMPAIGN_ITERATIONS = 2000
LATENCY_ITERATIONS = 3000
# the demo's trees stand about 2 m apart: crowns of 0.6 m radius, kept 0.5 m clear
EXPORT = ExportOptions(crown_radius=0.6, crown_margin=0.5)
UPLOAD = [FlyOptions().upload]  # --upload, set before the (forked) workers start
STALL = [0.01]  # --stall (0: unpaced), likewise
LEAD = [2.0]  # --lead, likewise


def geo_demo(n: int, drones: int, endurance: float) -> Mission:
    """The demo field as a lat/lon survey (ground altitude and tree height per tree)."""
    f = demo_field(n=n, seed=0)
    geo = GeoRef(*ORIGIN)
    xy = f.mission.targets[:, :2]
    lla = geo.to_geodetic(np.column_stack([xy, f.ground]))
    rows = ["id,lat,lon,ground_alt,height"]
    rows += [f"T{i + 1},{a:.9f},{o:.9f},{g + ORIGIN[2]:.3f},{h:.3f}"
             for i, (a, o, g, h) in enumerate(zip(lla[:, 0], lla[:, 1], f.ground, f.crown,
                                                  strict=True))]
    path = Path(tempfile.mkdtemp()) / "demo.csv"
    path.write_text("\n".join(rows) + "\n")
    # the base 5 m further out than the demo's, clear of the nearest crowns
    b = np.asarray(f.mission.base, dtype=np.float64)
    away = -np.mean(xy, axis=0) / np.linalg.norm(np.mean(xy, axis=0))
    base = geo.to_geodetic(b + np.array([5.0 * away[0], 5.0 * away[1], 0.0]))
    fleet = [Drone(speed=5.0, endurance=endurance, reserve=30.0, swap_time=20.0,
                   motion="vehicle") for _ in range(drones)]
    return read_mission(path, MissionOptions(base=(float(base[0]), float(base[1]), float(base[2])),
                        fleet=fleet, spray_time=2.0))


def ports(n: int) -> list[int]:
    out = []
    for _ in range(n):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        out.append(s.getsockname()[1])
        s.close()
    return out


def fly(plan: Plan, faults: list[Faults], scale: float, operator: list[tuple[float, str]],
        seed: int = 0) -> tuple[MissionControl, list, object]:
    m = plan.mission
    clock = PacedClock(scale, stall=STALL[0], lead=LEAD[0]) if STALL[0] > 0 \
        else ScaledClock(scale)
    ps = ports(m.m)
    emu = EmulatorProcess(m, ps, clock, faults).start()
    mc = MissionControl(plan, {k: f"udp:127.0.0.1:{p}" for k, p in enumerate(ps)},
                        export=EXPORT, options=FlyOptions(auto=True, upload=UPLOAD[0],
                                           link_timeout=5.0, max_time=20000,
                                           seed=seed), clock=clock)
    done = threading.Event()
    timers = [threading.Thread(target=at, args=(clock, t, mc.commands.put, c, done), daemon=True)
              for t, c in operator]
    for tm in timers:
        tm.start()
    try:
        h = mc.run()
    finally:
        done.set()
        mc.close()
        recs = emu.stop()
    return mc, recs, h


def at(clock: ScaledClock, t: float, fn: object, arg: str, done: threading.Event) -> None:
    """Call fn(arg) at the clock's time t (unless ``done`` is set first)."""
    while not done.is_set() and clock.now() < t:
        time.sleep(0.002)
    if not done.is_set():
        fn(arg)  # type: ignore[operator]


LATENCY_RUNS = [  # (faults per drone, operator commands): each forces re-plans in flight
    ([Faults(), Faults(crash_at=120.0), Faults(), Faults()], []),
    ([Faults(), Faults(), Faults(link_lost_at=150.0), Faults(battery_drop=(90.0, 35.0))], []),
    ([Faults(), Faults(), Faults(), Faults()], [(100.0, "fail 1"), (250.0, "fail 4")]),
]


def latency(scale: float, runs: int) -> None:
    m = geo_demo(163, 4, 600.0)
    plan = solve(m, method="memetic", stop=MaxIterations(LATENCY_ITERATIONS), seed=0).plan
    per = [len(r.sorties) for r in plan.routes]
    print(f"latency: n={m.n}, m={m.m}, sorties per drone {per}, planned makespan "
          f"{plan.makespan:.0f} s, emulator x{scale:g}, in-flight re-plan budget "
          f"{FlyOptions().budget:g} s, upload {UPLOAD[0]}")
    print("| run | faults | re-plan | t (s) | trees left | drones | uploads | "
          "decision + hold + uploads + resume (s) |")
    print("|---|---|---|---|---|---|---|---|")
    lat: list[float] = []
    rtts: list[float] = []
    holds: list[float] = []
    for j, (faults, ops) in enumerate(LATENCY_RUNS[:runs]):
        mc, recs, h = fly(plan, faults, scale, ops)
        rep = check_history(h, tol=1e-3)  # type: ignore[arg-type]
        phys = Counter(x for r in recs for x, _, _ in r.sprays)
        name = describe(faults, ops)
        uploads = Counter(round(e["t"], 6) for e in h.events  # type: ignore[attr-defined]
                          if e["type"] == "upload" and "verified" in e["message"])
        for i, r in enumerate(mc.replans):
            print(f"| {j + 1} | {name} | {i + 1} | {r.t:.1f} | {r.remaining} | {len(r.plans)} "
                  f"| {uploads.get(round(r.t, 6), 0)} | {r.latency:.3f} |")
        lat += [r.latency for r in mc.replans]
        rtts += mc.mode_rtts
        holds += mc._holds
        print(f"run {j + 1}: sprayed {len(mc.sprays)}/{m.n}, physically twice "
              f"{sum(1 for c in phys.values() if c > 1)}, never {m.n - len(phys)}, "
              f"checker ok {rep.ok}, uploads in AUTO {sum(len(r.auto_uploads) for r in recs)}",
              flush=True)
    if lat:
        print(f"latency over {len(lat)} re-plans: p50 {np.median(lat):.3f} s, max "
              f"{max(lat):.3f} s, over 1 s: {sum(1 for x in lat if x > 1.0)}")
    if rtts:
        print(f"BRAKE sent to acknowledged (wall): {len(rtts)} stops, p50 "
              f"{np.median(rtts) * 1000:.1f} ms, max {max(rtts) * 1000:.1f} ms; holds (vehicle "
              f"time, stop to AUTO): p50 {np.median(holds):.2f} s, max {max(holds):.2f} s")


def describe(faults: list[Faults], ops: list[tuple[float, str]]) -> str:
    out = []
    for k, f in enumerate(faults):
        if f.crash_at is not None:
            out.append(f"crash {k + 1}@{f.crash_at:.0f}")
        if f.link_lost_at is not None:
            out.append(f"link {k + 1}@{f.link_lost_at:.0f}")
        if f.battery_drop is not None:
            out.append(f"battery {k + 1}@{f.battery_drop[0]:.0f}")
        if f.refuse_uploads:
            out.append(f"refuse {k + 1}")
    out += [f"operator {c.split()[-1]}@{t:.0f}" for t, c in ops]
    return ", ".join(out)


def scenario(rng: np.random.Generator, m: int, horizon: float
             ) -> tuple[list[Faults], list[tuple[float, str]], str]:
    faults = [Faults() for _ in range(m)]
    ops: list[tuple[float, str]] = []
    names = []
    for k in rng.choice(m, size=int(rng.integers(1, 3)), replace=False):
        k = int(k)
        kind = str(rng.choice(["crash", "link", "battery", "refuse", "operator"]))
        t = float(rng.uniform(0.1, 0.7) * horizon)
        if kind == "crash":
            faults[k].crash_at = t
        elif kind == "link":
            faults[k].link_lost_at = t
        elif kind == "battery":
            faults[k].battery_drop = (t, float(rng.uniform(30.0, 60.0)))
        elif kind == "refuse":
            faults[k].refuse_uploads = 99
        else:
            ops.append((t, f"fail {k + 1}"))
        names.append(f"{kind} {k + 1}" + ("" if kind == "refuse" else f"@{t:.0f}"))
    return faults, ops, ", ".join(names)


def _unavoidable(r: object, reserve: float) -> bool:
    """A battery failure: the vehicle's first landing after its battery drop is below the
    reserve, and the drop itself left less than an RTL from where the vehicle was at that
    moment needs to land with the reserve (no decision of the ground station, even one
    taken at the very instant of the drop, could have kept the landing above it)."""
    drop = r.after_drop  # type: ignore[attr-defined]
    if drop is None:
        return False
    after = [left for t, left in r.landings if t >= drop[0]]  # type: ignore[attr-defined]
    return bool(after) and after[0] < reserve and drop[1] < reserve


_CAMPAIGN: dict[str, object] = {}  # the plan and scale, inherited by forked workers


def _one(job: tuple[int, list[Faults], list[tuple[float, str]]]) -> dict[str, object]:
    i, faults, ops = job
    plan, scale = _CAMPAIGN["plan"], _CAMPAIGN["scale"]
    m = plan.mission  # type: ignore[attr-defined]
    mc, recs, h = fly(plan, faults, scale, ops, seed=i)  # type: ignore[arg-type]
    phys = Counter(x for r in recs for x, _, _ in r.sprays)
    unserved = set(h.unserved)  # type: ignore[attr-defined]
    rep = check_history(h, tol=1e-3)  # type: ignore[arg-type]
    return {"sprayed": len(phys), "unserved": len(unserved),
            "never": len([x for x in range(m.n) if x not in phys and x not in unserved]),
            "twice": len([x for x, c in phys.items() if c > 1]),
            "breaches": sum(1 for r in recs for _, left in r.landings
                            if left < m.drones[r.drone].reserve),
            "unavoidable": sum(1 for r in recs if _unavoidable(r, m.drones[r.drone].reserve)),
            "auto_uploads": sum(len(r.auto_uploads) for r in recs),
            "check": "ok" if rep.ok else rep.violations[0][:60], "why": rep.violations, "ok": rep.ok,
            "latencies": list(mc.latencies), "lags": [a for _, a in mc.lags], "rtts": list(mc.rtts),
            "withheld": sum(1 for e in mc.log if e["type"] == "upload" and "withheld" in e["message"])}


def campaign_setup(n_scen: int, trees: int, seed: int, only: set[int] | None = None
                   ) -> tuple[Plan, list[tuple[int, list[Faults], list[tuple[float, str]]]],
                              list[str]]:
    """The campaign's plan (iteration-bounded: the same every time) and its scenarios
    (``only``: those alone, drawn all the same, so scenario i stays scenario i)."""
    m = geo_demo(trees, 3, 250.0)
    plan = solve(m, method="memetic", stop=MaxIterations(CAMPAIGN_ITERATIONS), seed=0).plan
    rng = np.random.default_rng(seed)
    todo, names = [], []
    for i in range(n_scen):
        faults, ops, name = scenario(rng, m.m, plan.makespan)
        if only is None or i + 1 in only:
            todo.append((i, faults, ops))
            names.append(name)
    return plan, todo, names


def campaign(n_scen: int, trees: int, scale: float, seed: int, jobs: int,
             only: set[int] | None = None) -> None:
    plan, todo, names = campaign_setup(n_scen, trees, seed, only)
    m = plan.mission
    _CAMPAIGN.update(plan=plan, scale=scale)
    totals: Counter[str] = Counter()
    lat: list[float] = []
    lags: list[float] = []
    rtts: list[float] = []
    t0 = time.perf_counter()
    print(f"campaign: {len(todo)} of {n_scen} scenarios, n={m.n}, m={m.m}, emulator x{scale:g}, seed {seed}, "
          f"{jobs} process(es)")
    print(f"plan: {[list(r.sorties) for r in plan.routes]}, makespan {plan.makespan:.3f} s")
    print("| # | faults | sprayed | unserved | never | twice | reserve breaches | "
          "battery failures | avoidable | check |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    if jobs > 1:
        pool = ProcessPoolExecutor(jobs, mp_context=mp.get_context("fork"))
        results = pool.map(_one, todo)
    else:
        pool, results = None, map(_one, todo)
    try:
        for (i, _, _), name, r in zip(todo, names, results, strict=True):
            for key in ("never", "twice", "breaches", "unavoidable", "unserved",
                        "auto_uploads"):
                totals[key] += int(r[key])  # type: ignore[call-overload]
            totals["check_failed"] += 0 if r["ok"] else 1
            lat += r["latencies"]  # type: ignore[arg-type]
            lags += r["lags"]  # type: ignore[arg-type]
            rtts += r["rtts"]  # type: ignore[arg-type]
            totals["withheld"] += int(r["withheld"])  # type: ignore[call-overload]
            avoid = int(r["breaches"]) - int(r["unavoidable"])  # type: ignore[call-overload]
            print(f"| {i + 1} | {name} | {r['sprayed']} | {r['unserved']} | {r['never']} | "
                  f"{r['twice']} | {r['breaches']} | {r['unavoidable']} | {avoid} | "
                  f"{r['check']} |", flush=True)
            if only is not None and not r["ok"]:
                for v in r["why"]:  # type: ignore[attr-defined]
                    print(f"  check: {v}")
    finally:
        if pool is not None:
            pool.shutdown()
    wall = time.perf_counter() - t0
    print(f"totals over {len(todo)} scenarios: trees lost (never sprayed, not reported) "
          f"{totals['never']}, sprayed twice {totals['twice']}, landings below the reserve "
          f"{totals['breaches']}: battery failures (the drop left less than an RTL from that "
          f"point needs to land with the reserve) {totals['unavoidable']}, avoidable "
          f"{totals['breaches'] - totals['unavoidable']}; unserved (reported) "
          f"{totals['unserved']}, checker failures {totals['check_failed']}, uploads in AUTO "
          f"{totals['auto_uploads']}; re-plans {len(lat)}, decision + hold + uploads + resume "
          f"p50 {np.median(lat) if lat else 0:.3f} s, max {max(lat, default=0):.3f} s; "
          f"wall {wall:.0f} s")
    print(f"ground station staleness (vehicle s): battery (and spray end) report age when handled p50 "
          f"{np.median(lags) if lags else 0:.2f}, p99 "
          f"{np.percentile(lags, 99) if lags else 0:.2f}, max {max(lags, default=0):.2f} over "
          f"{len(lags)}; RTL sent to taken p50 {np.median(rtts) if rtts else 0:.2f}, max "
          f"{max(rtts, default=0):.2f} over {len(rtts)}; in-flight uploads withheld at their "
          f"last item (the vehicle past its take-over point: sent home) {totals['withheld']}; "
          f"clock {f'paced, stall {STALL[0]:g} s, lead {LEAD[0]:g} s' if STALL[0] > 0 else 'unpaced'}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenarios", type=int, default=200)
    ap.add_argument("--trees", type=int, default=12)
    ap.add_argument("--scale", type=float, default=50.0)
    ap.add_argument("--latency-scale", type=float, default=10.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--latency-runs", type=int, default=len(LATENCY_RUNS),
                    help="flights of the latency part (0: skip it)")
    ap.add_argument("--jobs", type=int, default=1, help="campaign flights at once")
    ap.add_argument("--upload", choices=("splice", "hold"), default=FlyOptions().upload,
                    help="how new missions reach a flying vehicle (FlyOptions.upload)")
    ap.add_argument("--only", type=lambda v: {int(x) for x in v.split(",") if x},
                    help="fly only these scenarios (1-based, as numbered in the table)")
    ap.add_argument("--stall", type=float, default=STALL[0],
                    help="wall seconds a process may stall before the emulated time runs at "
                         "real speed (0: unpaced)")
    ap.add_argument("--lead", type=float, default=LEAD[0],
                    help="vehicle seconds the ground station may fall behind the reports it "
                         "has still to handle before the emulated time runs at real speed "
                         "(inf: no bound)")
    a = ap.parse_args()
    UPLOAD[0] = a.upload
    STALL[0] = a.stall
    LEAD[0] = a.lead
    print(f"machine: {platform.node()} {platform.machine()}, python {sys.version.split()[0]}")
    if a.latency_runs > 0:
        latency(a.latency_scale, a.latency_runs)
    if a.scenarios > 0:
        campaign(a.scenarios, a.trees, a.scale, a.seed, a.jobs, a.only)


if __name__ == "__main__":
    main()
