"""Fingerprints of the plans every method makes at fixed iteration budgets and seeds.

    python benchmarks/plans_fingerprint.py [--save FILE.json] [--check FILE.json]

For a restructuring that must not change behaviour: record the fingerprints before
(``--save``), re-run after (``--check``) and every row must say "same". Missions: the
demo field (single sortie), the fleet benchmark's T40 mission at n = 450 (45 L of
spray for 40 L tanks: multi-sortie),
a mixed fleet with vertical speeds under a height model, and the Chablais survey excerpt
in tests/data with the t40 preset (multi-sortie, legs breaking the triangle inequality).
Every method, seeds 0 and 1, ``MaxIterations`` stops (no clock), so the plans are
reproducible. The fingerprint hashes every drone's sorties; the makespan is printed too.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
from pathlib import Path

import numpy as np

from sprayplan import Mission, solve
from sprayplan.demo import demo_mission
from sprayplan.fleet import Drone
from sprayplan.heights import HeightModel
from sprayplan.io import read_mission
from sprayplan.options import MissionOptions
from sprayplan.solvers import METHODS, MaxIterations

REPO = Path(__file__).resolve().parent.parent
ITERATIONS = {"greedy": 1, "memetic": 40, "conventional": 40, "hierarchical": 8}


def missions() -> list[tuple[str, Mission]]:
    sys.path.insert(0, os.path.dirname(__file__))
    from fleet import fleet_mission

    rng = np.random.default_rng(3)
    xy = rng.uniform(-50, 50, size=(40, 2))
    tops = rng.uniform(8, 25, size=40)
    a = Drone(speed=6.0, endurance=150.0, reserve=10.0, tank=4.0, swap_time=40.0,
              climb_speed=2.0, descent_speed=1.5)
    b = Drone(speed=4.0, endurance=240.0, reserve=10.0, tank=8.0, swap_time=60.0)
    hills = Mission.build([0.0, 0.0, 0.0], np.column_stack([xy, tops]), drones=[a, a, b],
                          spray_time=2.0, dose=0.3, heights=HeightModel())
    survey = read_mission(REPO / "tests" / "data" / "chablais3_trees110_l93.csv", MissionOptions(crs="EPSG:2154",
                          columns="id=tree_no,x=x_l93,y=y_l93,ground_alt=ground_z_m,height=height_m",
                          base=[974336, 6581661, 1359], preset="t40", dose=0.5, drones=2))
    return [("demo n=60 m=3", demo_mission(n=60, drones=3, spray_time=3)),
            ("demo n=163 m=5", demo_mission(drones=5)),
            ("t40 fleet n=450 m=2", fleet_mission(450, 2)),
            ("mixed+heights n=40", hills),
            ("chablais t40 m=2", survey)]


def fingerprint(plan) -> str:  # type: ignore[no-untyped-def]
    routes = [[list(s) for s in r.sorties] for r in plan.routes]
    return hashlib.sha1(json.dumps(routes).encode()).hexdigest()[:12]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--save", type=Path)
    ap.add_argument("--check", type=Path)
    args = ap.parse_args()
    before = json.loads(args.check.read_text()) if args.check else {}
    out: dict[str, list[object]] = {}
    print(f"{'mission':<22} {'method':<13} {'seed':>4} {'makespan':>10} {'fingerprint':<13} "
          f"{'check'}")
    differ = 0
    for name, mission in missions():
        for method in sorted(METHODS):
            for seed in (0, 1):
                res = solve(mission, method, seed=seed, stop=MaxIterations(ITERATIONS[method]))
                fp = fingerprint(res.plan)
                key = f"{name}|{method}|{seed}"
                out[key] = [fp, res.makespan]
                verdict = "-"
                if args.check:
                    same = key in before and before[key][0] == fp
                    verdict = "same" if same else f"DIFF (was {before.get(key, ['?'])[0]})"
                    differ += not same
                print(f"{name:<22} {method:<13} {seed:>4} {res.makespan:10.3f} {fp:<13} {verdict}",
                      flush=True)
    if args.save:
        args.save.write_text(json.dumps(out, indent=1))
    if args.check:
        print(f"{differ} of {len(out)} plans differ")
    return 1 if differ else 0


if __name__ == "__main__":
    raise SystemExit(main())
