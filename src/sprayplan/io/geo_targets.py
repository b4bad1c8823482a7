"""Geo-referenced tree surveys: a CSV in WGS84 lat/lon or in a projected CRS, to a Mission.

Column names (case-insensitive; map others with ``columns={"x": "x_l93", ...}``,
``--columns x=x_l93,...`` on the command line):

- position: ``lat``, ``lon`` (WGS84 degrees; also ``latitude``, ``longitude``, ``lng``), or
  ``x``, ``y`` (easting, northing in the CRS given with ``--crs``; also ``easting``, ``northing``);
- altitude of the crown top, metres above sea level: ``alt`` (also ``altitude``), or
  ``ground_alt`` plus ``height`` (the tree height above the ground);
  or ``alt`` plus ``ground_alt`` (a crown model and a terrain model, as from a LiDAR survey);
  a ground altitude above the crown top is refused;
- optional: ``id``, ``spray_time`` (s), ``dose`` (litres), ``crs`` (per row; all rows must
  agree), ``crown_radius`` or ``crown_diameter`` (m; the exports' clearance check uses it).

All readers of geo data (this CSV, GeoJSON, KML) give a :class:`GeoTable`, which
:func:`geo_mission` turns into a Mission in a local East-North-Up frame around the base.
"""

from __future__ import annotations

import csv
import io
import logging
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from pyproj import CRS

from ..errors import InputError, Option, mention
from ..fleet import Drone
from ..geo import (
    WGS84,
    GeoRef,
    check_latlon,
    check_range,
    crs_label,
    parse_crs,
    projected_to_latlon,
)
from ..heights import HeightModel
from ..mission import Mission
from ._values import number

log = logging.getLogger("sprayplan")
BASE = Option("base")

FIELDS = ("id", "lat", "lon", "x", "y", "alt", "ground_alt", "height", "spray_time", "dose",
          "crs", "crown_radius", "crown_diameter")
ALIASES: dict[str, tuple[str, ...]] = {
    "lat": ("latitude",),
    "lon": ("longitude", "lng", "long"),
    "x": ("easting",),
    "y": ("northing",),
    "alt": ("altitude",),
}


@dataclass(frozen=True)
class GeoTable:
    """Trees as read from a geo file: WGS84 positions and crown-top altitudes (AMSL)."""

    lat: np.ndarray  # (n,) degrees
    lon: np.ndarray  # (n,)
    crown: np.ndarray  # (n,) crown-top altitude, m AMSL
    ground: np.ndarray | None  # (n,) ground altitude under each tree, when known
    ids: tuple[str, ...]
    spray_time: np.ndarray | None  # (n,), NaN where not given
    crs: CRS  # the CRS the positions came in
    rows: tuple[int, ...]  # where each tree came from (file row or feature number)
    name: str = ""
    crown_radius: np.ndarray | None = None  # (n,) metres, when the survey gives it
    dose: np.ndarray | None = None  # (n,) litres, NaN where not given


def parse_columns(text: str, field: str = Option("columns")) -> dict[str, str]:
    """'x=x_l93,y=y_l93,ground_alt=ground_z_m' to {"x": "x_l93", ...}."""
    out: dict[str, str] = {}
    for part in (p.strip() for p in text.split(",")):
        if not part:
            continue
        key, sep, value = part.partition("=")
        key, value = key.strip().lower(), value.strip()
        if not sep or not key or not value:
            raise InputError(f"expected NAME=COLUMN, got {part!r}", field=field)
        if key not in FIELDS:
            raise InputError(f"unknown field {key!r} (known: {', '.join(FIELDS)})", field=field)
        if key in out:
            raise InputError(f"field {key!r} mapped twice", field=field)
        out[key] = value
    return out


def resolve_names(available: Sequence[str], columns: Mapping[str, str] | None,
                  file: str | None, row: int | None = None) -> dict[str, str]:
    """Canonical field -> the name used in the file (columns or property keys)."""
    lower = {a.strip().lower(): a for a in available}
    out: dict[str, str] = {}
    for key, name in (columns or {}).items():
        if name.strip().lower() not in lower:
            raise InputError(f"column {name!r} (mapped to {key}) is not in the file",
                             file=file, row=row, field=name)
        out[key] = lower[name.strip().lower()]
    used = set(out.values())
    for key in FIELDS:
        if key in out:
            continue
        for cand in (key, *ALIASES.get(key, ())):
            if cand in lower and lower[cand] not in used:
                out[key] = lower[cand]
                used.add(lower[cand])
                break
    return out


def is_geo_header(header: Sequence[str], columns: Mapping[str, str] | None) -> bool:
    """True when a CSV header names lat/lon columns (or the user's mapping names geo fields)."""
    names = resolve_names(header, None, None)
    return bool({"lat", "lon"} & set(names)) or bool(columns)


def parse_geo_csv(text: str, file: str | None = None, *, crs: CRS | None = None,
                  columns: Mapping[str, str] | None = None) -> GeoTable:
    """A geo CSV (see the module docstring). Errors name the file, row (1 = header) and column."""
    reader = csv.reader(io.StringIO(text))
    rows = [(i, r) for i, r in enumerate(reader, start=1) if any(c.strip() for c in r)]
    if not rows:
        raise InputError("the file is empty (expected a header row, e.g. lat,lon,alt)", file=file)
    head_row, header = rows[0]
    stripped = [h.strip() for h in header]
    dupes = {c.lower() for c in stripped if c and [s.lower() for s in stripped].count(c.lower()) > 1}
    if dupes:
        raise InputError(f"column '{sorted(dupes)[0]}' appears twice", file=file, row=head_row)
    names = resolve_names(stripped, columns, file, head_row)
    index = {k: [s.lower() for s in stripped].index(v.lower()) for k, v in names.items()}
    records: list[dict[str, str]] = []
    lines: list[int] = []
    for line, r in rows[1:]:
        rec = {}
        for k, j in index.items():
            rec[k] = r[j] if j < len(r) else ""
        records.append(rec)
        lines.append(line)
    if not records:
        raise InputError("the target list is empty (a header but no rows)", file=file)
    return build_table(records, lines, names, file, crs, where="row", head_row=head_row)


def build_table(
    records: Sequence[Mapping[str, object]], lines: Sequence[int], names: Mapping[str, str],
    file: str | None, crs: CRS | None, *, where: str = "row", head_row: int | None = None,
    file_crs: CRS | None = None, swap_hint: str | None = None,
) -> GeoTable:
    """Records (canonical field -> raw value) to a GeoTable; shared by the CSV and GeoJSON readers.

    ``names`` gives, per canonical field, the name the file used (for messages); ``crs`` is
    the user's --crs, ``file_crs`` what the file itself declares.
    """
    def row_of(k: int) -> int | None:
        return lines[k] if where == "row" else None

    def label(k: int) -> str:
        return "" if where == "row" else f"{where} {lines[k]}: "

    def num(k: int, key: str, allow_negative: bool = True) -> float:
        raw = records[k].get(key)
        try:
            return number(raw, file=file, row=row_of(k), field=names.get(key, key),
                          allow_negative=allow_negative)
        except InputError as e:
            raise InputError(label(k) + e.message, file=file, row=e.row, field=e.field) from None

    has = set(names)
    geographic = {"lat", "lon"} & has
    projected = {"x", "y"} & has
    if geographic and projected:
        raise InputError(
            f"mixed CRSs: the file has both lat/lon ({', '.join(names[k] for k in sorted(geographic))}) "
            f"and x/y ({', '.join(names[k] for k in sorted(projected))}) columns; keep one pair or "
            f"choose with {mention('columns')}", file=file, row=head_row)
    pair = ("lat", "lon") if geographic else ("x", "y")
    for key in pair:
        if key not in has:
            other = pair[1] if key == pair[0] else pair[0]
            hint = (f" (or x and y with {mention('crs')})" if pair[0] == "lat" else "")
            raise InputError(f"missing column '{key}' next to '{names.get(other, other)}'{hint}",
                             file=file, row=head_row, field=key)
    # the CRS: --crs, the file's own, and a per-row crs column must all agree
    declared: list[tuple[str, CRS]] = []
    if crs is not None:
        declared.append((mention("crs"), crs))
    if file_crs is not None:
        declared.append(("the file", file_crs))
    if "crs" in has:
        first: tuple[int, CRS] | None = None
        for k, rec in enumerate(records):
            raw = str(rec.get("crs") or "").strip()
            if not raw:
                continue
            try:
                c = parse_crs(raw, field=names["crs"])
            except InputError as e:
                raise InputError(label(k) + e.message, file=file, row=row_of(k),
                                 field=names["crs"]) from None
            if first is None:
                first = (k, c)
            elif not c.equals(first[1]):
                where_first = f"{where} {lines[first[0]]}"
                raise InputError(
                    f"{label(k)}mixed CRSs: {crs_label(c)} here, {crs_label(first[1])} on "
                    f"{where_first}; convert the survey to one CRS", file=file, row=row_of(k),
                    field=names["crs"])
        if first is not None:
            declared.append(("the crs column", first[1]))
    for (who_a, a), (who_b, b) in zip(declared, declared[1:]):
        if not a.equals(b):
            raise InputError(f"mixed CRSs: {who_a} says {crs_label(a)}, {who_b} says "
                             f"{crs_label(b)}", file=file, field="crs")
    src = declared[0][1] if declared else None
    n = len(records)
    if geographic:
        if src is not None and src.is_projected:
            raise InputError(
                f"mixed CRSs: lat/lon columns ({names['lat']}, {names['lon']}) with the projected "
                f"CRS {crs_label(src)}; projected coordinates go in x/y columns", file=file,
                row=head_row, field="crs")
        lat = np.array([num(k, "lat") for k in range(n)])
        lon = np.array([num(k, "lon") for k in range(n)])
        try:
            check_latlon(lat, lon, file=file, rows=lines if where == "row" else None,
                         fields=(names["lat"], names["lon"]), swap_hint=swap_hint)
        except InputError as e:
            if where != "row":
                k = int(np.flatnonzero((np.abs(lat) > 90) | (np.abs(lon) > 180))[0])
                raise InputError(label(k) + e.message, file=file, field=e.field) from None
            raise
        src = src or CRS.from_user_input(WGS84)
        if not src.equals(CRS.from_user_input(WGS84)):
            lat, lon = projected_to_latlon(lon, lat, src, file=file,
                                           rows=lines if where == "row" else None,
                                           fields=(names["lon"], names["lat"]))
    else:
        if src is None:
            raise InputError(
                f"x/y columns ({names['x']}, {names['y']}) need their CRS: give {mention('crs')} "
                f"(for example {mention('crs')} EPSG:2154)", file=file, row=head_row, field="crs")
        x = np.array([num(k, "x") for k in range(n)])
        y = np.array([num(k, "y") for k in range(n)])
        try:
            lat, lon = projected_to_latlon(x, y, src, file=file,
                                           rows=lines if where == "row" else None,
                                           fields=(names["x"], names["y"]))
        except InputError as e:
            if where != "row":
                raise InputError(e.message, file=file, field=e.field) from None
            raise
    # altitudes
    if "alt" in has and "height" in has:
        both = ", ".join(names[k] for k in ("alt", "ground_alt", "height") if k in has)
        raise InputError(f"both a crown-top altitude and a tree height ({both}): give alt "
                         "(with ground_alt if known), or ground_alt and height", file=file,
                         row=head_row)
    ground: np.ndarray | None = None
    if "alt" in has:
        crown = np.array([num(k, "alt") for k in range(n)])
        if "ground_alt" in has:
            ground = np.array([num(k, "ground_alt") for k in range(n)])
            above = np.flatnonzero(ground > crown)
            if above.size:
                k = int(above[0])
                tree = str(records[k].get("id") or "").strip() if "id" in has else ""
                raise InputError(
                    f"{label(k)}the ground altitude {ground[k]:g} m lies above the crown top "
                    f"{crown[k]:g} m ({names['alt']}) of tree {tree or k}", file=file,
                    row=row_of(k),
                    field=names["ground_alt"])
    elif {"ground_alt", "height"} <= has:
        ground = np.array([num(k, "ground_alt") for k in range(n)])
        crown = ground + np.array([num(k, "height", allow_negative=False) for k in range(n)])
    else:
        missing = "height" if "ground_alt" in has else "ground_alt" if "height" in has else None
        msg = (f"'{names.get('ground_alt', names.get('height'))}' needs '{missing}' too"
               if missing else "no altitude")
        raise InputError(
            f"{msg}: give the crown-top altitude as alt (m AMSL), or ground_alt and height; "
            f"map differently named columns with {mention('columns')}, e.g. "
            f"{mention('columns')} alt=z",
            file=file, row=head_row, field=missing or "alt")
    ids: list[str] = []
    for k, rec in enumerate(records):
        tid = str(rec.get("id") if rec.get("id") is not None else "").strip() if "id" in has else ""
        if "id" in has and not tid:
            raise InputError(f"{label(k)}id is empty", file=file, row=row_of(k), field=names["id"])
        ids.append(tid or str(k + 1))
    seen: dict[str, int] = {}
    for k, tid in enumerate(ids):
        if tid in seen:
            there = f"{where} {lines[seen[tid]]}"
            raise InputError(f"{label(k)}id {tid!r} already used on {there}", file=file,
                             row=row_of(k), field=names.get("id", "id"))
        seen[tid] = k

    def optional(key: str) -> np.ndarray | None:
        """A column of numbers >= 0 where a blank cell is NaN (the mission's default)."""
        if key not in has:
            return None
        blank = [str(v if (v := records[k].get(key)) is not None else "").strip() == ""
                 for k in range(n)]
        return np.array([np.nan if blank[k] else num(k, key, allow_negative=False)
                         for k in range(n)])

    spray, dose = optional("spray_time"), optional("dose")
    radius = None
    if "crown_radius" in has and "crown_diameter" in has:
        raise InputError(f"both {names['crown_radius']} and {names['crown_diameter']}: give one",
                         file=file, row=head_row)
    for key, scale in (("crown_radius", 1.0), ("crown_diameter", 0.5)):
        if key in has:
            radius = scale * np.array([num(k, key, allow_negative=False) for k in range(n)])
    name = os.path.splitext(os.path.basename(file))[0] if file else ""
    return GeoTable(lat=lat, lon=lon, crown=crown, ground=ground, ids=tuple(ids), spray_time=spray,
                    crs=src or CRS.from_user_input(WGS84), rows=tuple(lines), name=name,
                    crown_radius=radius, dose=dose)


# the base ---------------------------------------------------------------------------
def resolve_base(table: GeoTable, base: Sequence[float], base_crs: CRS | None = None,
                 file: str | None = None) -> tuple[float, float, float]:
    """(lat, lon, alt) of the base from --base LAT,LON[,ALT] or X,Y[,Z] in the survey's CRS.

    Without ``base_crs`` the values are read as lat/lon when they can be, otherwise in the
    survey's CRS. Without an altitude, the ground altitude of the nearest tree is used
    (with a warning); when the survey has no ground altitudes that is an error.
    """
    vals = [float(v) for v in base]
    if len(vals) not in (2, 3):
        raise InputError("expected LAT,LON[,ALT] (or X,Y[,Z] in the survey's CRS)", field=BASE)
    a, b = vals[0], vals[1]
    if base_crs is None:
        latlon_ok = abs(a) <= 90 and abs(b) <= 180
        base_crs = CRS.from_user_input(WGS84) if latlon_ok or table.crs.is_geographic else table.crs
    if base_crs.is_geographic:
        check_latlon(np.array([a]), np.array([b]), fields=(BASE, BASE))
        lat, lon = (a, b) if base_crs.equals(CRS.from_user_input(WGS84)) else (
            float(v[0]) for v in projected_to_latlon(np.array([b]), np.array([a]), base_crs,
                                                     fields=(BASE, BASE)))
    else:
        la, lo = projected_to_latlon(np.array([a]), np.array([b]), base_crs, fields=(BASE, BASE))
        lat, lon = float(la[0]), float(lo[0])
        log.info("base read as x=%.3f, y=%.3f in %s (lat %.7f, lon %.7f)", a, b, crs_label(base_crs),
                 lat, lon)
    check_range(table.lat, table.lon, lat, lon, file=file, rows=table.rows,
                targets_latlon=table.crs.is_geographic)
    if len(vals) == 3:
        alt = vals[2]
    elif table.ground is not None:
        from ..geo import haversine_m

        k = int(np.argmin(haversine_m(table.lat, table.lon, lat, lon)))
        alt = float(table.ground[k])
        log.warning("no base altitude given; using %.2f m, the ground altitude of the nearest "
                    "tree (id %s); give the base as LAT,LON,ALT to set it", alt, table.ids[k])
    else:
        raise InputError(f"the base altitude is needed ({mention('base')} LAT,LON,ALT, metres "
                         "AMSL): the survey gives crown-top altitudes but no ground altitudes",
                         field=BASE)
    return lat, lon, alt


def geo_mission(
    table: GeoTable,
    base: Sequence[float],
    *,
    base_crs: CRS | None = None,
    drones: int | Sequence[Drone] = 1,
    speed: float = 1.0,
    spray_time: float = 0.0,
    endurance: float | None = None,
    heights: HeightModel | None = None,
    file: str | None = None,
) -> Mission:
    """A Mission in the local ENU frame around the base, carrying its GeoRef and height model.

    The targets are the crown tops; ``heights`` defaults to HeightModel() (spray 2.5 m
    above the crown, transit 5 m above the crowns under each leg), with the ground
    altitudes of the survey when it has them.
    """
    lat0, lon0, alt0 = resolve_base(table, base, base_crs, file)
    geo = GeoRef(lat0, lon0, alt0, crs_label(table.crs))
    crowns = geo.to_enu(table.lat, table.lon, table.crown)
    model = heights or HeightModel()
    if (table.ground is not None and model.ground is None) or (
            table.crown_radius is not None and model.crown_radius is None):
        ground = model.ground
        if ground is None and table.ground is not None:
            ground = geo.to_enu(table.lat, table.lon, table.ground)[:, 2]
        radius = model.crown_radius if model.crown_radius is not None else table.crown_radius
        model = HeightModel(model.spray_height, model.clearance, model.corridor, ground, radius)
    spray = np.full(len(crowns), float(spray_time))
    if table.spray_time is not None:
        given = ~np.isnan(table.spray_time)
        spray[given] = table.spray_time[given]
    if isinstance(drones, (int, np.integer)):
        return Mission.build([0.0, 0.0, 0.0], crowns, drones=int(drones), speed=speed,
                             spray_time=spray, endurance=endurance, ids=table.ids,
                             name=table.name, geo=geo, heights=model)
    return Mission.build([0.0, 0.0, 0.0], crowns, drones=drones, spray_time=spray, ids=table.ids,
                         name=table.name, geo=geo, heights=model)
