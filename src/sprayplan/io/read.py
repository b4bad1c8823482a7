"""``read_mission(source, options)``: a target file (or its text) to a Mission.

The file's suffix picks its reader in ``TARGET_FORMATS``; each reader parses the text
once and builds the Mission with the options the file's figures yield to; then
``sprayplan.options`` sets the fleet, the doses and the motion model.
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from pyproj import CRS

from ..errors import InputError, Option, mention
from ..geo import parse_crs
from ..heights import HeightModel
from ..mission import Mission
from ..options import MissionOptions, apply_motion, fit, override
from .csv_dialect import normalise_csv
from .geo_targets import GeoTable, geo_mission, is_geo_header, parse_columns, parse_geo_csv
from .geojson import geojson_targets, is_geojson
from .kml import parse_kml_targets
from .mission_json import mission_from_dict, parse_json
from .targets_csv import TargetTable, parse_targets_csv
from .tsplib import parse_tsplib


class Read(NamedTuple):
    """What a reader gives: the Mission before the fleet and doses, whether the file gave
    spray times, and its per-target doses (NaN where empty; None without a dose column)."""

    mission: Mission
    spray_given: bool = False
    file_dose: np.ndarray | None = None


@dataclass(frozen=True)
class ReadInput:
    """A reader's input: the file's name (for messages), its text and the options, with
    the geo options parsed."""

    file: str
    text: str
    options: MissionOptions
    crs: CRS | None
    base_crs: CRS | None
    columns: Mapping[str, str] | None
    parsed: Any = None  # a JSON file's parsed text, when the caller parsed it already

    @property
    def suffix(self) -> str:
        return Path(self.file).suffix.lower()


def read_text(path: str | os.PathLike[str]) -> str:
    try:
        return Path(path).read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise InputError("file not found", file=str(path)) from None
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(f"cannot read: {e}", file=str(path)) from None


def read_mission(
    source: str | os.PathLike[str],
    options: MissionOptions | None = None,
    *,
    text: str | None = None,
    parsed: Any = None,
) -> Mission:
    """Read targets (CSV, mission/plan JSON, TSPLIB, GeoJSON or KML) into a Mission.

    Geo surveys (a CSV with lat/lon columns, or x/y with a CRS; GeoJSON; KML) become a
    Mission in a local East-North-Up frame around the base.

    Parameters
    ----------
    source : the file; its suffix picks the reader (``TARGET_FORMATS``), and errors name it.
    options : what overrides or completes the file (see ``sprayplan.options``).
    text : the file's content, when it is not to be read from ``source`` (an upload).
    parsed : a JSON file's ``text`` already parsed (``parse_json``), not to parse it again.

    Returns
    -------
    Mission
        With the options' fleet, doses and motion model; with ``unsafe_trees="skip"``
        without the trees whose spray column is unsafe (``export.unsafe.skip_unsafe``).

    Raises
    ------
    InputError
        Naming the file, row and field (or the option) at fault.
    """
    o = options or MissionOptions()
    file = str(source)
    suffix = Path(file).suffix.lower()
    kind = TARGET_FORMATS.get(suffix)
    if kind is None:
        known = ", ".join(sorted(TARGET_FORMATS))
        raise InputError(f"unknown file type {suffix or '(none)'} (expected one of {known})",
                         file=file)
    if text is None:
        text = read_text(source)
    try:
        src = ReadInput(
            file, text, o,
            crs=o.crs if isinstance(o.crs, CRS) or o.crs is None else parse_crs(str(o.crs)),
            base_crs=o.base_crs if isinstance(o.base_crs, CRS) or o.base_crs is None else
            parse_crs(str(o.base_crs), field=Option("base_crs")),
            columns=parse_columns(o.columns) if isinstance(o.columns, str) else o.columns,
            parsed=parsed)
        got = READERS[kind](src)
        mission = fit(got.mission, o, spray_given=o.spray_time is not None or got.spray_given,
                      file_dose=got.file_dose)
    except InputError as e:
        raise e.located(file) from None
    from . import warn_duplicates

    warn_duplicates(mission, file)
    mission = apply_motion(mission, o)
    if o.unsafe_trees == "skip":
        from ..export.unsafe import skip_unsafe, unsafe_options

        mission = skip_unsafe(mission, unsafe_options(o))
    return mission


# the readers ---------------------------------------------------------------------------
def _csv(src: ReadInput) -> Read:
    text = normalise_csv(src.text)  # ; or tab delimiters, , decimals
    header = first_row(text)
    if src.crs is not None or src.columns or is_geo_header(header, None):
        return _geo(src, parse_geo_csv(text, src.file, crs=src.crs, columns=src.columns))
    o = src.options
    table = parse_targets_csv(text, src.file)
    if o.base is None:
        raise InputError(f"a target CSV needs the base position ({mention('base')} X,Y[,Z])",
                         field="base")
    names = [c.lower() for c in header]
    mission = _from_table(table, np.asarray(o.base, dtype=np.float64), o)
    return Read(mission, "spray_time" in names, table.dose if "dose" in names else None)


def _tsplib(src: ReadInput) -> Read:
    _not_geo(src)
    base, table = parse_tsplib(src.text, src.file)
    o = src.options
    if o.base is not None:
        base = np.asarray(o.base, dtype=np.float64)
    return Read(_from_table(table, base, o))


def _json(src: ReadInput) -> Read:
    d = src.parsed if src.parsed is not None else parse_json(src.text, src.file)
    if is_geojson(d):
        return _geo_json(src, d)
    _not_geo(src)
    o = src.options
    inner = isinstance(d, dict) and str(d.get("format", "")).startswith("sprayplan.plan")
    mission = mission_from_dict(d.get("mission"), src.file, "mission.") if inner else \
        mission_from_dict(d, src.file)
    if o.base is not None and mission.geo is not None:
        raise InputError("this mission is geo-referenced around its base; plan the "
                         "original survey again to move the base", field=Option("base"))
    mission = override(mission, o)
    if o.heights is not None:
        h, old = o.heights, mission.heights
        ground = h.ground if h.ground is not None or old is None else old.ground
        mission = mission.replace(heights=HeightModel(
            h.spray_height, h.clearance, h.corridor, ground,
            None if old is None else old.crown_radius))
    raw = d.get("mission") if inner else d
    given = isinstance(raw, dict) and ("spray_time" in raw or any(
        isinstance(t, dict) and "spray_time" in t for t in raw.get("targets") or []))
    return Read(mission, given)


def _geojson(src: ReadInput) -> Read:
    return _geo_json(src, parse_json(src.text, src.file))


def _geo_json(src: ReadInput, d: Any) -> Read:
    return _geo(src, geojson_targets(d, src.file, crs=src.crs, columns=src.columns))


def _kml(src: ReadInput) -> Read:
    return _geo(src, parse_kml_targets(src.text, src.file, crs=src.crs, columns=src.columns))


READERS: dict[str, Callable[[ReadInput], Read]] = {
    "csv": _csv, "json": _json, "tsplib": _tsplib, "geojson": _geojson, "kml": _kml}
TARGET_FORMATS = {".csv": "csv", ".tsv": "csv", ".txt": "csv", ".json": "json", ".tsp": "tsplib",
                  ".geojson": "geojson", ".kml": "kml"}
"""Target file suffix -> reader (``READERS``)."""


# shared steps --------------------------------------------------------------------------
def _geo(src: ReadInput, table: GeoTable) -> Read:
    o = src.options
    if o.base is None:
        raise InputError(f"a geo survey needs the base position ({mention('base')} "
                         "LAT,LON[,ALT])", field=Option("base"))
    mission = geo_mission(
        table, o.base, base_crs=src.base_crs,
        drones=1 if o.drones is None else o.drones,
        speed=1.0 if o.speed is None or o.whole_fleet else o.speed,
        spray_time=0.0 if o.spray_time is None else o.spray_time,
        endurance=None if o.whole_fleet else o.endurance, heights=o.heights, file=src.file)
    given = table.spray_time is not None and bool(np.any(~np.isnan(table.spray_time)))
    return Read(mission, given, table.dose)


def _not_geo(src: ReadInput) -> None:
    if src.crs is not None or src.columns:
        raise InputError(f"{mention('crs')} and {mention('columns')} apply to geo surveys "
                         f"(CSV, GeoJSON, KML), not to {src.suffix} files")


def _from_table(table: TargetTable, base: np.ndarray, o: MissionOptions) -> Mission:
    mission = from_table(
        table, base,
        drones=1 if o.drones is None else o.drones,
        speed=1.0 if o.speed is None or o.whole_fleet else o.speed,
        spray_time=0.0 if o.spray_time is None else o.spray_time,
        endurance=None if o.whole_fleet else o.endurance)
    return mission if o.heights is None else mission.replace(heights=o.heights)


def from_table(
    table: TargetTable,
    base: Any,
    *,
    drones: int = 1,
    speed: float = 1.0,
    spray_time: float = 0.0,
    endurance: float | None = None,
) -> Mission:
    """A Mission from a TargetTable plus base and fleet."""
    spray = np.full(len(table.xyz), float(spray_time))
    if table.spray_time is not None:
        given = ~np.isnan(table.spray_time)
        spray[given] = table.spray_time[given]
    return Mission.build(base, table.xyz, drones=drones, speed=speed, spray_time=spray,
                         endurance=endurance, ids=table.ids, name=table.name)


def first_row(text: str) -> list[str]:
    """The first non-empty row of a normalised CSV text, stripped."""
    for row in csv.reader(io.StringIO(text)):
        if any(c.strip() for c in row):
            return [c.strip() for c in row]
    return []


def csv_header(text: str) -> list[str]:
    """The first non-empty row of a CSV text (any delimiter), stripped."""
    return first_row(normalise_csv(text))
