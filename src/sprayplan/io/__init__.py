"""Readers and writers. ``parse_*`` work on text, ``read_*`` open files (or take their
text), ``write_*`` write."""

from __future__ import annotations

import logging

from ..mission import Mission
from .geo_targets import GeoTable, geo_mission, parse_columns, parse_geo_csv
from .geojson import parse_geojson_targets
from .kml import parse_kml_targets
from .mission_json import mission_from_dict, mission_to_dict, parse_mission_json
from .plan_csv import plan_to_csv, write_plan_csv
from .plan_json import plan_from_dict, plan_to_dict, read_plan, write_plan_json
from .read import READERS, TARGET_FORMATS, csv_header, from_table, read_mission, read_text
from .targets_csv import TargetTable, parse_targets_csv
from .tsplib import parse_tsplib

log = logging.getLogger("sprayplan")


def warn_hold_rounding(mission: Mission, source: str = "") -> None:
    """Warn (once, naming the targets) when the vehicle model flies a spray time as fewer
    whole seconds of hold (ArduPilot keeps a waypoint's hold as whole seconds)."""
    rounded = mission.rounded_holds()
    if rounded:
        shown = ", ".join(f"{mission.ids[i]} ({mission.spray_time[i]:g} s -> "
                          f"{mission.hold_time[i]:g} s)" for i in rounded[:5])
        more = f" and {len(rounded) - 5} more" if len(rounded) > 5 else ""
        log.warning("%s: the flight controller holds whole seconds, so %d spray time(s) are "
                    "planned as flown: %s%s", source or "mission", len(rounded), shown, more)


def warn_duplicates(mission: Mission, source: str = "") -> None:
    groups = mission.duplicate_targets()
    if groups:
        shown = "; ".join(", ".join(mission.ids[i] for i in g) for g in groups[:5])
        more = f" and {len(groups) - 5} more groups" if len(groups) > 5 else ""
        log.warning("%s: %d groups of targets share a position (ids %s%s); each is sprayed once",
                    source or "mission", len(groups), shown, more)


__all__ = [
    "READERS",
    "TARGET_FORMATS",
    "GeoTable",
    "TargetTable",
    "csv_header",
    "from_table",
    "geo_mission",
    "mission_from_dict",
    "mission_to_dict",
    "parse_columns",
    "parse_geo_csv",
    "parse_geojson_targets",
    "parse_kml_targets",
    "parse_mission_json",
    "parse_targets_csv",
    "parse_tsplib",
    "plan_from_dict",
    "plan_to_csv",
    "plan_to_dict",
    "read_mission",
    "read_plan",
    "read_text",
    "warn_duplicates",
    "warn_hold_rounding",
    "write_plan_csv",
    "write_plan_json",
]
