"""Live mission control on the MAVLink emulator over loopback: re-plan latency and a fault
campaign.

1. Latency: the demo field (n = 163 trees, made geo-referenced), m = 4 drones under the
   vehicle model, one drone crashing mid-flight; each re-plan's wall time from the decision
   to the last verified upload (every drone in the air loitered, re-planned, uploaded, read
   back, resumed).
2. Campaign: random scenarios of one or two faults (crash, lost link, battery drop,
   refused upload, operator "fail") on a smaller field, sped up; per scenario the emulator's
   physical truth is compared: trees never sprayed (and not reported unserved), trees
   sprayed twice, landings below the reserve (by the emulator's own battery), and the
   flight log through the simulator's history checker.

    python benchmarks/live.py --scenarios 200 [--scale 50] [--trees 12] [--seed 0]
"""

from __future__ import annotations

import argparse
import platform
import socket
import sys
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path

import numpy as np

from sprayplan import solve
from sprayplan.demo import demo_field
from sprayplan.export.items import ExportOptions
from sprayplan.fleet import Drone
from sprayplan.geo import GeoRef
from sprayplan.io import read_mission
from sprayplan.live import EmulatorProcess, Faults, FlyOptions, MissionControl, ScaledClock
from sprayplan.mission import Mission
from sprayplan.options import MissionOptions
from sprayplan.plan import Plan
from sprayplan.sim.check import check_history

ORIGIN = (46.2791, 6.5640, 1000.0)
# the demo's trees stand about 2 m apart: crowns of 0.6 m radius, kept 0.5 m clear
EXPORT = ExportOptions(crown_radius=0.6, crown_margin=0.5)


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
    clock = ScaledClock(scale)
    ps = ports(m.m)
    emu = EmulatorProcess(m, ps, clock, faults).start()
    mc = MissionControl(plan, {k: f"udp:127.0.0.1:{p}" for k, p in enumerate(ps)},
                        export=EXPORT, options=FlyOptions(auto=True, link_timeout=max(20.0, scale),
                                           max_time=20000, seed=seed), clock=clock)
    timers = [threading.Timer(t / scale, mc.commands.put, args=(c,)) for t, c in operator]
    for tm in timers:
        tm.start()
    try:
        h = mc.run()
    finally:
        for tm in timers:
            tm.cancel()
        mc.close()
        recs = emu.stop()
    return mc, recs, h


def latency(scale: float) -> None:
    m = geo_demo(163, 4, 600.0)
    plan = solve(m, method="memetic", time_limit=5.0, seed=0).plan
    per = [len(r.sorties) for r in plan.routes]
    print(f"latency: n={m.n}, m={m.m}, sorties per drone {per}, planned makespan "
          f"{plan.makespan:.0f} s, emulator x{scale:g}")
    mc, recs, h = fly(plan, [Faults(), Faults(crash_at=120.0), Faults(), Faults()], scale, [])
    rep = check_history(h, tol=1e-3)  # type: ignore[arg-type]
    phys = Counter(x for r in recs for x, _, _ in r.sprays)
    print("| re-plan | t (s) | trees left | drones | decision + uploads (s) |")
    print("|---|---|---|---|---|")
    for i, r in enumerate(mc.replans):
        print(f"| {i + 1} | {r.t:.1f} | {r.remaining} | {len(r.plans)} | {r.latency:.3f} |")
    print(f"sprayed {len(mc.sprays)}/{m.n}, physically twice "
          f"{sum(1 for c in phys.values() if c > 1)}, never {m.n - len(phys)}, "
          f"checker ok {rep.ok}")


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


def campaign(n_scen: int, trees: int, scale: float, seed: int) -> None:
    m = geo_demo(trees, 3, 250.0)
    plan = solve(m, method="memetic", time_limit=2.0, seed=0).plan
    rng = np.random.default_rng(seed)
    totals = Counter()
    lat: list[float] = []
    t0 = time.perf_counter()
    print(f"campaign: {n_scen} scenarios, n={m.n}, m={m.m}, emulator x{scale:g}, seed {seed}")
    print("| # | faults | sprayed | unserved | never | twice | reserve breaches | check |")
    print("|---|---|---|---|---|---|---|---|")
    for i in range(n_scen):
        faults, ops, name = scenario(rng, m.m, plan.makespan)
        mc, recs, h = fly(plan, faults, scale, ops, seed=i)
        phys = Counter(x for r in recs for x, _, _ in r.sprays)
        unserved = set(h.unserved)  # type: ignore[attr-defined]
        never = [x for x in range(m.n) if x not in phys and x not in unserved]
        twice = [x for x, c in phys.items() if c > 1]
        breaches = sum(1 for r in recs for _, left in r.landings
                       if left < m.drones[r.drone].reserve)
        rep = check_history(h, tol=1e-3)  # type: ignore[arg-type]
        totals["never"] += len(never)
        totals["twice"] += len(twice)
        totals["breaches"] += breaches
        totals["unserved"] += len(unserved)
        totals["check_failed"] += 0 if rep.ok else 1
        lat += mc.latencies
        print(f"| {i + 1} | {name} | {len(phys)} | {len(unserved)} | {len(never)} | "
              f"{len(twice)} | {breaches} | {'ok' if rep.ok else rep.violations[0][:60]} |",
              flush=True)
    wall = time.perf_counter() - t0
    print(f"totals over {n_scen} scenarios: trees lost (never sprayed, not reported) "
          f"{totals['never']}, sprayed twice {totals['twice']}, reserve breaches "
          f"{totals['breaches']}, unserved (reported) {totals['unserved']}, checker failures "
          f"{totals['check_failed']}; re-plans {len(lat)}, decision + uploads p50 "
          f"{np.median(lat) if lat else 0:.3f} s, max {max(lat, default=0):.3f} s; "
          f"wall {wall:.0f} s")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenarios", type=int, default=200)
    ap.add_argument("--trees", type=int, default=12)
    ap.add_argument("--scale", type=float, default=50.0)
    ap.add_argument("--latency-scale", type=float, default=10.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--skip-latency", action="store_true")
    a = ap.parse_args()
    print(f"machine: {platform.node()} {platform.machine()}, python {sys.version.split()[0]}")
    if not a.skip_latency:
        latency(a.latency_scale)
    if a.scenarios > 0:
        campaign(a.scenarios, a.trees, a.scale, a.seed)


if __name__ == "__main__":
    main()
