"""Flight-software exports of a geo-referenced plan: the mission items of every sortie, as
QGroundControl .plan and MAVLink waypoint files, and GeoJSON and KML of the whole plan.

``plan_missions(plan, ExportOptions())`` builds every sortie's mission items and refuses
sorties the vehicle cannot store or fly safely (mission capacity per firmware; the
independent clearance check against crowns and the ground, clearance.py). The files are
formats of :mod:`sprayplan.formats` (``write_exports(plan, out_dir, ["qgc", "wpl",
"geojson", "kml"], options)`` writes ``drone{k}_sortie{s}.plan`` / ``.waypoints`` (k, s from
1), ``plan.geojson`` and ``plan.kml``). Coordinates come back from the local frame with the
exact inverse of the ENU conversion (geo.py).
"""

from __future__ import annotations

from .clearance import check_clearance, sortie_violations
from .geojson import plan_geojson
from .items import MAX_ITEMS, ExportOptions, Item, SortieMission, plan_missions, sortie_mission
from .kml import plan_kml
from .qgc import plan_dict
from .terrain import Dem, read_dem
from .wpl import waypoint_loader, wpl_text

__all__ = [
    "MAX_ITEMS",
    "Dem",
    "ExportOptions",
    "Item",
    "SortieMission",
    "check_clearance",
    "plan_dict",
    "plan_geojson",
    "plan_kml",
    "plan_missions",
    "read_dem",
    "sortie_mission",
    "sortie_violations",
    "waypoint_loader",
    "wpl_text",
]
