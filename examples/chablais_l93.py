"""A real tree survey in a projected CRS, planned and exported for flight software.

The survey is the Chablais 3 plot (110 stem-mapped trees on a steep 50 x 50 m slope at
about 1,360 m in the French Alps; see ../shared/data/SOURCES.md): positions in
Lambert-93 (EPSG:2154), ground elevation under each stem, tree heights. The crown top is
ground_z_m + height_m; the base is 5 m outside the plot's downhill (west) edge.

    PYTHONPATH=src python examples/chablais_l93.py [--out DIR] [--data PATH]

The same run on the command line:

    sprayplan plan ../shared/data/chablais3_trees110_l93.csv --crs EPSG:2154 \\
        --columns id=tree_no,x=x_l93,y=y_l93,ground_alt=ground_z_m,height=height_m \\
        --base 974336,6581661,1359 --drones 3 --speed 3 --spray-time 3 \\
        --export qgc,wpl,geojson,kml --out chablais-out
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from pyproj import Transformer

import sprayplan as sp
from sprayplan.export import ExportOptions
from sprayplan.formats import write_exports
from sprayplan.io import read_mission, write_plan_json
from sprayplan.options import MissionOptions
from sprayplan.report import summary_table

HERE = Path(__file__).resolve().parent
# ../shared next to the repository (also two levels up, for a git worktree in a subfolder)
CANDIDATES = [HERE.parents[k] / "shared" / "data" / "chablais3_trees110_l93.csv" for k in (1, 2)]
COLUMNS = {"id": "tree_no", "x": "x_l93", "y": "y_l93", "ground_alt": "ground_z_m",
           "height": "height_m"}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--data", type=Path, help="the survey CSV (default: ../shared/data/...)")
    ap.add_argument("--out", type=Path, default=Path("chablais-out"))
    ap.add_argument("--drones", type=int, default=3)
    args = ap.parse_args()
    data = args.data or next((p for p in CANDIDATES if p.exists()), None)
    if data is None or not data.exists():
        print("The Chablais 3 survey (chablais3_trees110_l93.csv) is not here: it lives in "
              "../shared/data next to the repository. Pass --data PATH to use a copy.")
        return 0
    print(f"reading {data.resolve()}")

    # the base: 5 m west of the westernmost stem, level with the plot's middle, on the
    # ground there (the lowest stems stand at 1359.0 m)
    base_x, base_y, base_alt = 974336.0, 6581661.0, 1359.0
    lon, lat = Transformer.from_crs("EPSG:2154", "EPSG:4326", always_xy=True).transform(base_x, base_y)
    print(f"base: x={base_x}, y={base_y} (EPSG:2154) = lat {lat:.7f}, lon {lon:.7f}, "
          f"alt {base_alt} m AMSL")

    mission = read_mission(data, MissionOptions(crs="EPSG:2154", columns=COLUMNS,
                                                base=(lat, lon, base_alt), drones=args.drones,
                                                speed=3.0, spray_time=3.0))
    assert mission.heights is not None and mission.geo is not None
    crowns = mission.geo.to_geodetic(mission.targets)[:, 2]
    print(f"{mission.n} trees, crown tops {crowns.min():.1f}-{crowns.max():.1f} m AMSL; spray "
          f"{mission.heights.spray_height} m above each crown, transit "
          f"{mission.heights.clearance} m above the crowns under each leg")

    result = sp.solve(mission, "greedy", seed=0)
    print(summary_table(result))
    straight = mission.replace(heights=None)
    t_straight = sp.Plan(straight, result.plan.routes).metrics.makespan
    print(f"the same routes with straight 3D legs (no clearance): makespan {t_straight:.1f} s; "
          f"with the flight heights: {result.plan.metrics.makespan:.1f} s")

    args.out.mkdir(parents=True, exist_ok=True)
    write_plan_json(result.plan, args.out / "plan.json")
    try:
        files = write_exports(result.plan, args.out, ["qgc", "wpl", "geojson", "kml"],
                              ExportOptions(frame="relative", sprayer="servo", servo=9))
    except sp.SprayplanError as e:  # e.g. a spray column beside a taller crown
        print(f"wrote {args.out / 'plan.json'}; the exports were refused: {e}")
        return 0
    print(f"wrote {args.out / 'plan.json'} and {len(files)} exports:")
    for f in files:
        print(f"  {f}")
    first = next(f for f in files if f.suffix == ".waypoints")
    lines = first.read_text().splitlines()
    print(f"{first.name}: {len(lines) - 1} items; the first tree:")
    print("\n".join("  " + ln for ln in lines[4:11]))
    return 0 if np.isfinite(result.plan.metrics.makespan) else 1


if __name__ == "__main__":
    sys.exit(main())
