"""Planned sortie times against the times the exported missions fly.

    python benchmarks/plan_vs_flown.py [--iterations 60] [--seed 0]

Every field is planned with ``solve`` (memetic, a fixed iteration budget), exported with the
default export options (QGC WPL 110 files, as ``sprayplan plan --export wpl`` writes them),
each file read back by the mission-file reader and timed item by item by
``sprayplan.motion.estimate`` (what ``sprayplan estimate FILE`` prints: the walk of the items
as ArduCopter flies them, fitted on the SITL flights). Per sortie: the plan's time (take-off
to landing, as plan.json, the report and the simulator give it) and the estimate's (arming
to disarming), and their relative difference; then, per field and over all vehicle-model
sorties, the largest and the mean absolute difference.

Fields: the demo's geo survey (``sprayplan demo --write-inputs``: trees_geo.csv, 40 trees on
a hillside), generated orchards on hills (rows, ground +-HILL m) and a random slope survey,
each with DJI T40 presets (vehicle motion model) with one sortie per drone and with a
shorter battery that needs several; and the demo under the paper's constant-speed model for
contrast (its times are not what the vehicle flies, and are not counted in the totals).
"""

from __future__ import annotations

import argparse
import math
import platform
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

import sprayplan as sp
from sprayplan.demo import sample_inputs
from sprayplan.export import ExportOptions, plan_missions, waypoint_loader, wpl_text
from sprayplan.io.read import read_mission
from sprayplan.motion.estimate import estimate
from sprayplan.motion.missions import read_mission_file
from sprayplan.options import MissionOptions
from sprayplan.solvers import MaxIterations

HILL = 6.0  # m
LAT0, LON0, ALT0 = 44.1201, 4.8402, 42.0


def _latlon(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    lat = LAT0 + np.degrees(y / 6378137.0)
    lon = LON0 + np.degrees(x / (6378137.0 * math.cos(math.radians(LAT0))))
    return lat, lon


def _csv(x: np.ndarray, y: np.ndarray, ground: np.ndarray, height: np.ndarray) -> str:
    lat, lon = _latlon(x, y)
    rows = ["id,lat,lon,ground_alt,height"] + [
        f"T{i + 1},{la:.8f},{lo:.8f},{g:.2f},{h:.2f}"
        for i, (la, lo, g, h) in enumerate(zip(lat, lon, ground, height, strict=True))]
    return "\n".join(rows) + "\n"


def orchard_csv(rows: int, per_row: int, seed: int) -> str:
    """Rows 6 m apart, trees 5 m apart, on a hill; the base 8 m south of the block."""
    rng = np.random.default_rng(seed)
    r, c = np.meshgrid(np.arange(rows), np.arange(per_row), indexing="ij")
    x = c.ravel() * 5.0 + rng.normal(0, 0.05, r.size)
    y = 8.0 + r.ravel() * 6.0 + rng.normal(0, 0.05, r.size)
    w, h = float(x.max()), float(y.max())
    ground = ALT0 + HILL * (1 + np.sin(2 * math.pi * x / w) * np.cos(math.pi * y / h))
    return _csv(x - w / 2, y, ground, rng.uniform(2.0, 3.5, r.size))


def slope_csv(n: int, seed: int) -> str:
    """n trees scattered on a 60 x 60 m slope north of the base, stems at least 6 m apart."""
    rng = np.random.default_rng(seed)
    pts: list[np.ndarray] = []
    while len(pts) < n:
        p = rng.uniform((-30.0, 6.0), (30.0, 66.0))
        if all(np.hypot(*(p - q)) >= 6.0 for q in pts):
            pts.append(p)
    x, y = np.array(pts).T
    return _csv(x, y, ALT0 + 0.15 * y + rng.uniform(-0.3, 0.3, n), rng.uniform(2.0, 5.0, n))


def fields(tmp: Path) -> list[tuple[str, sp.Mission]]:
    """(name, mission) of every field planned."""
    demo = tmp / "trees_geo.csv"
    demo.write_text(sample_inputs()["trees_geo.csv"])
    base = (LAT0, LON0, ALT0)
    out: list[tuple[str, sp.Mission]] = []

    def add(name: str, path: Path, drones: int, endurance: float | None, **kw: object) -> None:
        opts = MissionOptions(base=base, preset="t40", drones=drones, spray_time=2.0, dose=0.25,
                              **kw)  # type: ignore[arg-type]
        m = read_mission(path, opts)
        if endurance is not None:
            m = m.replace(drones=tuple(replace(d, endurance=endurance) for d in m.drones))
        out.append((name, m))

    add("demo, 3 x t40", demo, 3, None)
    add("demo, 3 x t40, 150 s battery", demo, 3, 150.0)
    for rows, per_row, seed in ((6, 10, 0), (10, 12, 1)):
        path = tmp / f"orchard{seed}.csv"
        path.write_text(orchard_csv(rows, per_row, seed))
        n = rows * per_row
        add(f"orchard {n} trees on a hill, 2 x t40", path, 2, None)
        add(f"orchard {n} trees on a hill, 2 x t40, 180 s battery", path, 2, 180.0)
    path = tmp / "slope.csv"
    path.write_text(slope_csv(50, 2))
    add("slope 50 trees, 1 x t40", path, 1, None)
    add("slope 50 trees, 2 x t40, 160 s battery", path, 2, 160.0)
    add("demo, 3 x t40, paper model (contrast)", demo, 3, None, motion="paper")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iterations", type=int, default=60)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    print(f"# plan vs flown: memetic, {args.iterations} iterations, seed {args.seed}; "
          f"Python {platform.python_version()} on {platform.machine()}")
    print()
    print("| field | drone | sortie | trees | planned s | flown (estimate) s | difference "
          "| 90° figure s | its difference |")
    print("|---|---|---|---|---|---|---|---|---|")
    summary: list[tuple[str, int, float, float, str]] = []
    every: list[float] = []
    old: list[float] = []
    with tempfile.TemporaryDirectory() as tmpdir:
        tmp = Path(tmpdir)
        for name, m in fields(tmp):
            plan = sp.solve(m, "memetic", stop=MaxIterations(args.iterations), seed=args.seed).plan
            rel: list[float] = []
            for q, sm in enumerate(plan_missions(plan, ExportOptions())):
                f = tmp / f"f{len(summary)}_{q}.waypoints"
                f.write_text(wpl_text(waypoint_loader(sm)))
                d = m.drones[sm.drone]
                params = d.vehicle if d.vehicle is not None else sp.motion.VehicleParams()
                flown = estimate(read_mission_file(f), params).total
                planned = plan.metrics.sortie_times[sm.drone][sm.sortie]
                r = planned / flown - 1.0
                rel.append(r)
                # what plans said before: every stop charged a 90° turn (the matrices' figure)
                nodes = np.array([0, *(t + 1 for t in sm.targets), 0])
                mean = float(m.leg_times(sm.drone, nodes[:-1], nodes[1:]).sum()
                             + m.hold_time[list(sm.targets)].sum())
                r90 = mean / flown - 1.0
                if m.motion == "vehicle":
                    old.append(r90)
                print(f"| {name} | {sm.drone + 1} | {sm.sortie + 1} | {len(sm.targets)} | "
                      f"{planned:.2f} | {flown:.2f} | {100 * r:+.3f} % | {mean:.2f} | "
                      f"{100 * r90:+.3f} % |")
            a = np.abs(rel)
            summary.append((name, len(rel), float(a.max()), float(a.mean()),
                            "paper" if m.motion == "paper" else "vehicle"))
            if m.motion == "vehicle":
                every += rel
    print()
    print("| field | sorties | max abs difference | mean abs difference |")
    print("|---|---|---|---|")
    for name, count, mx, mean, _ in summary:
        print(f"| {name} | {count} | {100 * mx:.3f} % | {100 * mean:.3f} % |")
    a = np.abs(every)
    print()
    b = np.abs(old)
    print(f"vehicle model, all {len(every)} sorties: max {100 * a.max():.3f} %, "
          f"mean {100 * a.mean():.3f} % (the 90° figures: max {100 * b.max():.3f} %, "
          f"mean {100 * b.mean():.3f} %)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
