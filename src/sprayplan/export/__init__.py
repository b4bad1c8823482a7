"""Flight-software exports of a geo-referenced plan: QGroundControl .plan and MAVLink
waypoint files per drone and sortie, and GeoJSON and KML of the whole plan.

``write_exports(plan, out_dir, ["qgc", "wpl", "geojson", "kml"], ExportOptions())``
validates the plan, builds every sortie's mission items, refuses sorties the vehicle cannot
store or fly safely (mission capacity per firmware; the independent clearance check against
crowns and the ground, clearance.py), then writes ``drone{k}_sortie{s}.plan`` /
``.waypoints`` (k, s from 1), ``plan.geojson`` and ``plan.kml``. Coordinates come back from
the local frame with the exact inverse of the ENU conversion (geo.py).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from ..errors import InputError, Option
from ..plan import Plan
from ..validate import validate
from .clearance import check_clearance, sortie_violations
from .geojson import plan_geojson, write_plan_geojson
from .items import MAX_ITEMS, ExportOptions, Item, SortieMission, plan_missions, sortie_mission
from .kml import plan_kml, write_plan_kml
from .qgc import plan_dict, write_qgc_plan
from .terrain import Dem, read_dem
from .wpl import waypoint_loader, wpl_text, write_wpl

FORMATS = ("qgc", "wpl", "geojson", "kml")


def parse_formats(text: str) -> list[str]:
    """'qgc,wpl' to ["qgc", "wpl"] ("all" = every format)."""
    out = []
    for f in (p.strip().lower() for p in text.split(",")):
        if not f:
            continue
        if f == "all":
            return list(FORMATS)
        if f not in FORMATS:
            raise InputError(f"unknown export format {f!r} (choose from {', '.join(FORMATS)})",
                             field=Option("export"))
        if f not in out:
            out.append(f)
    return out


def sortie_stem(sm: SortieMission) -> str:
    return f"drone{sm.drone + 1}_sortie{sm.sortie + 1}"


def write_exports(plan: Plan, out_dir: str | os.PathLike[str], formats: Sequence[str],
                  options: ExportOptions | None = None) -> list[Path]:
    """Validate the plan, then write every requested export into ``out_dir``; the paths written."""
    options = options or ExportOptions()
    validate(plan)
    missions = plan_missions(plan, options)
    out = Path(out_dir)
    written: list[Path] = []
    for sm in missions:
        if "qgc" in formats:
            written.append(write_qgc_plan(sm, options, out / f"{sortie_stem(sm)}.plan"))
        if "wpl" in formats:
            written.append(write_wpl(sm, out / f"{sortie_stem(sm)}.waypoints"))
    if "geojson" in formats:
        written.append(write_plan_geojson(plan, missions, out / "plan.geojson"))
    if "kml" in formats:
        written.append(write_plan_kml(plan, missions, out / "plan.kml"))
    return written


__all__ = [
    "FORMATS",
    "MAX_ITEMS",
    "Dem",
    "ExportOptions",
    "Item",
    "SortieMission",
    "check_clearance",
    "parse_formats",
    "plan_dict",
    "plan_geojson",
    "plan_kml",
    "plan_missions",
    "read_dem",
    "sortie_mission",
    "sortie_stem",
    "sortie_violations",
    "waypoint_loader",
    "wpl_text",
    "write_exports",
]
