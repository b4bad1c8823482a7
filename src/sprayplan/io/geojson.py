"""GeoJSON tree surveys: Point features, [lon, lat] or [lon, lat, alt] (RFC 7946, WGS84).

Properties use the geo CSV's field names (io/geo_targets.py): ``id`` (or the feature's
own ``id``), ``alt``, ``ground_alt`` + ``height``, ``spray_time``; map others with
``columns``. A third coordinate is the crown-top altitude (m AMSL) unless the properties
give ``alt`` or ``ground_alt`` and ``height``. A legacy ``crs`` member (GeoJSON 2008, e.g.
``urn:ogc:def:crs:EPSG::2154``) makes the positions [x, y] in that CRS.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from typing import Any

from pyproj import CRS

from ..errors import InputError
from ..geo import parse_crs
from .geo_targets import GeoTable, build_table, resolve_names
from .mission_json import parse_json

log = logging.getLogger("sprayplan")


def _legacy_crs(obj: Any, file: str | None, where: str) -> CRS | None:
    raw = obj.get("crs") if isinstance(obj, dict) else None
    if raw is None:
        return None
    name = raw.get("properties", {}).get("name") if isinstance(raw, dict) else None
    if not isinstance(name, str):
        raise InputError("crs must be {\"type\": \"name\", \"properties\": {\"name\": ...}}",
                         file=file, field=f"{where}crs")
    text = name
    if "EPSG::" in name:
        text = "EPSG:" + name.rsplit("::", 1)[1]
    elif name.upper().endswith("CRS84"):
        text = "OGC:CRS84"
    try:
        return parse_crs(text, field=f"{where}crs")
    except InputError as e:
        raise InputError(e.message, file=file, field=e.field) from None


def is_geojson(d: Any) -> bool:
    return isinstance(d, dict) and d.get("type") in ("FeatureCollection", "Feature")


def parse_geojson_targets(text: str, file: str | None = None, *, crs: CRS | None = None,
                          columns: Mapping[str, str] | None = None) -> GeoTable:
    """Point features to a GeoTable; errors name the feature (0-based) and property."""
    return geojson_targets(parse_json(text, file), file, crs=crs, columns=columns)


def geojson_targets(d: Any, file: str | None = None, *, crs: CRS | None = None,
                    columns: Mapping[str, str] | None = None) -> GeoTable:
    """:func:`parse_geojson_targets` on the parsed JSON ``d``."""
    if not is_geojson(d):
        raise InputError("expected a GeoJSON FeatureCollection (or Feature) of Point features",
                         file=file, field="type")
    feats = d.get("features") if d["type"] == "FeatureCollection" else [d]
    if not isinstance(feats, list):
        raise InputError("features must be a list", file=file, field="features")
    file_crs = _legacy_crs(d, file, "")
    records: list[dict[str, Any]] = []
    numbers: list[int] = []
    keys: set[str] = set()
    for k, f in enumerate(feats):
        fcrs = _legacy_crs(f, file, f"features[{k}].")
        if fcrs is not None and file_crs is not None and not fcrs.equals(file_crs):
            raise InputError(f"feature {k}: mixed CRSs: {fcrs.name} here, {file_crs.name} for the file",
                             file=file, field=f"features[{k}].crs")
        geom = f.get("geometry") if isinstance(f, dict) else None
        gtype = geom.get("type") if isinstance(geom, dict) else None
        if gtype != "Point":
            if gtype in ("Polygon", "MultiPolygon", "LineString", "MultiLineString"):
                log.info("%s: feature %d is a %s, not a tree; skipped", file or "GeoJSON", k, gtype)
                continue
            raise InputError(f"feature {k} is {gtype or 'not a geometry'}; trees are Point features",
                             file=file, field=f"features[{k}].geometry")
        assert isinstance(geom, dict)
        coords = geom.get("coordinates")
        if not isinstance(coords, list) or len(coords) not in (2, 3):
            raise InputError(f"feature {k}: coordinates must be [lon, lat] or [lon, lat, alt]",
                             file=file, field=f"features[{k}].geometry.coordinates")
        props = f.get("properties") or {}
        if not isinstance(props, dict):
            raise InputError(f"feature {k}: properties must be an object", file=file,
                             field=f"features[{k}].properties")
        rec: dict[str, Any] = dict(props)
        if "id" in f and "id" not in rec:
            rec["id"] = f["id"]
        rec["__a"], rec["__b"] = coords[0], coords[1]
        if len(coords) == 3:
            rec["__z"] = coords[2]
        records.append(rec)
        numbers.append(k)
        keys.update(rec)
    if not records:
        raise InputError("no Point features (trees) in the file", file=file, field="features")
    names = resolve_names(sorted(k for k in keys if not k.startswith("__")), columns, file)
    for field in ("lat", "lon", "x", "y"):
        names.pop(field, None)
    src = crs or file_crs
    projected = src is not None and src.is_projected
    if projected:
        names.update(x="coordinates[0]", y="coordinates[1]")
    else:
        names.update(lon="coordinates[0]", lat="coordinates[1]")
    has_alt = "alt" in names or {"ground_alt", "height"} <= set(names)
    if not has_alt and all("__z" in r for r in records):
        names["alt"] = "coordinates[2]"
    canon: list[dict[str, Any]] = []
    for rec in records:
        c = {key: rec.get(col) for key, col in names.items() if not col.startswith("coordinates")}
        if projected:
            c["x"], c["y"] = rec["__a"], rec["__b"]
        else:
            c["lon"], c["lat"] = rec["__a"], rec["__b"]
        if names.get("alt") == "coordinates[2]":
            c["alt"] = rec["__z"]
        canon.append(c)
    return build_table(canon, numbers, names, file, crs, where="feature", file_crs=file_crs,
                       swap_hint="GeoJSON positions are [lon, lat]")
