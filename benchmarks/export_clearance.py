"""The exports' clearance check on the Chablais 3 survey, for several crown radii.

The survey (../shared/data/chablais3_trees110_l93.csv: 110 stem-mapped trees on a steep
slope, stems as close as 0.2 m, no crown sizes) is planned once (greedy, seed 0, 3 drones at
3 m/s, 3 s per tree, the base of the README), then exported with each crown radius. Per
radius the table gives the places the independent check finds too close (consecutive legs
of one sortie beside one crown), the sprayed trees whose spray column they are, and whether
the export would be written; and the seconds the export (items, capacity, check) takes.
Then, as ``--unsafe-trees skip`` does, the trees whose spray column is unsafe are left out
before planning (greedy again): how many, and whether that plan's export passes the check.

    PYTHONPATH=src python benchmarks/export_clearance.py [--radii 2 1 0.5 0.25 0.1]
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

from sprayplan import solve
from sprayplan.errors import InfeasibleError
from sprayplan.export import ExportOptions, plan_missions, sortie_violations
from sprayplan.export import items as mi
from sprayplan.export.clearance import ground_model
from sprayplan.export.unsafe import skip_unsafe
from sprayplan.io import read_mission
from sprayplan.options import MissionOptions

ROOT = Path(__file__).resolve().parents[1]
CANDIDATES = [ROOT.parents[k] / "shared" / "data" / "chablais3_trees110_l93.csv" for k in (0, 1)]
COLUMNS = {"id": "tree_no", "x": "x_l93", "y": "y_l93", "ground_alt": "ground_z_m",
           "height": "height_m"}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--radii", type=float, nargs="+", default=[2.0, 1.0, 0.5, 0.25, 0.1])
    args = ap.parse_args()
    logging.getLogger("sprayplan").setLevel(logging.ERROR)  # the table says what was skipped
    data = next((p for p in CANDIDATES if p.exists()), None)
    if data is None:
        print("the Chablais 3 survey is not in ../shared/data: skipped")
        return 0
    mission = read_mission(data, MissionOptions(crs="EPSG:2154", columns=COLUMNS, base=(974336.0, 6581661.0, 1359.0),
                           drones=3, speed=3.0, spray_time=3.0))
    plan = solve(mission, "greedy", seed=0).plan
    print(f"Chablais 3: {mission.n} trees, {sum(len(r.sorties) for r in plan.routes)} sorties, "
          f"crown margin {mi.DEFAULT_CROWN_MARGIN:g} m")
    print(f"{'radius m':>9} {'places':>7} {'columns':>8} {'exported':>9} {'check s':>8}"
          f" {'skipped':>8} {'planned':>8} {'then exported':>14}")
    for r in args.radii:
        options = ExportOptions(crown_radius=r)
        t0 = time.perf_counter()
        try:
            plan_missions(plan, options)
            ok = True
        except InfeasibleError:
            ok = False
        took = time.perf_counter() - t0
        ground = ground_model(plan, options)
        missions = [mi.sortie_mission(plan, rt.drone, s, options)
                    for rt in plan.routes for s in range(len(rt.sorties))]
        bad = [v for sm in missions for v in sortie_violations(plan, sm, options, ground)]
        columns = {(v.drone, v.sortie, v.legs[0].items[0]) for v in bad}
        left = skip_unsafe(mission, options)
        try:
            plan_missions(solve(left, "greedy", seed=0).plan, options)
            then = "yes"
        except InfeasibleError:
            then = "no"
        print(f"{r:>9g} {len(bad):>7d} {len(columns):>8d} {'yes' if ok else 'no':>9} {took:>8.2f}"
              f" {len(left.skipped):>8d} {left.n:>8d} {then:>14}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
