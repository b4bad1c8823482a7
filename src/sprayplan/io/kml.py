"""KML tree surveys: Placemarks with a Point (``lon,lat[,alt]``, always WGS84).

The placemark's ``name`` is the tree id (when the names are unique). ``ExtendedData``
(``<Data name="...">`` or ``<SimpleData name="...">``) gives the geo CSV's fields
(``alt``, ``ground_alt``, ``height``, ``spray_time``, ``id``; map others with ``columns``).
The coordinate altitude is the crown top (m AMSL) when the Point's ``altitudeMode`` is
``absolute``; KML's default, clampToGround, ignores it, so then the altitude must come from
ExtendedData. Placemarks that are not Points (field boundaries, lines) are skipped.
"""

from __future__ import annotations

import logging
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from typing import Any

from pyproj import CRS

from ..errors import InputError, Option, mention
from ..geo import WGS84, crs_label
from .geo_targets import GeoTable, build_table, resolve_names

log = logging.getLogger("sprayplan")


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


def _child(el: ET.Element, name: str) -> ET.Element | None:
    for c in el:
        if _local(c.tag) == name:
            return c
    return None


def _find(el: ET.Element, name: str) -> ET.Element | None:
    for c in el.iter():
        if _local(c.tag) == name:
            return c
    return None


def parse_kml_targets(text: str, file: str | None = None, *, crs: CRS | None = None,
                      columns: Mapping[str, str] | None = None) -> GeoTable:
    """Point placemarks to a GeoTable; errors name the placemark (0-based, document order)."""
    if crs is not None and not crs.equals(CRS.from_user_input(WGS84)):
        raise InputError(f"mixed CRSs: KML coordinates are always WGS84 lon/lat, but "
                         f"{mention('crs')} says {crs_label(crs)}; drop {mention('crs')}",
                         file=file, field=Option("crs"))
    try:
        root = ET.fromstring(text)
    except ET.ParseError as e:
        raise InputError(f"not valid XML: {e}", file=file, row=e.position[0]) from None
    if _local(root.tag) != "kml":
        raise InputError(f"not a KML document (root element <{_local(root.tag)}>)", file=file)
    records: list[dict[str, Any]] = []
    numbers: list[int] = []
    keys: set[str] = set()
    for k, pm in enumerate(el for el in root.iter() if _local(el.tag) == "Placemark"):
        point = _find(pm, "Point")
        if point is None:
            log.info("%s: placemark %d is not a Point; skipped", file or "KML", k)
            continue
        coord_el = _child(point, "coordinates")
        raw = (coord_el.text or "").split() if coord_el is not None else []
        if len(raw) != 1:
            raise InputError(f"placemark {k}: a Point needs one 'lon,lat[,alt]' coordinate",
                             file=file, field="coordinates")
        parts = raw[0].split(",")
        if len(parts) not in (2, 3):
            raise InputError(f"placemark {k}: coordinates {raw[0]!r} are not lon,lat[,alt]",
                             file=file, field="coordinates")
        rec: dict[str, Any] = {}
        ext = _child(pm, "ExtendedData")
        if ext is not None:
            for el in ext.iter():
                if _local(el.tag) == "Data" and el.get("name"):
                    v = _child(el, "value")
                    rec[str(el.get("name"))] = (v.text or "").strip() if v is not None else ""
                elif _local(el.tag) == "SimpleData" and el.get("name"):
                    rec[str(el.get("name"))] = (el.text or "").strip()
        name_el = _child(pm, "name")
        rec["__name"] = (name_el.text or "").strip() if name_el is not None else ""
        rec["__lon"], rec["__lat"] = parts[0], parts[1]
        mode_el = _child(point, "altitudeMode")
        if len(parts) == 3 and mode_el is not None and (mode_el.text or "").strip() == "absolute":
            rec["__alt"] = parts[2]
        records.append(rec)
        numbers.append(k)
        keys.update(r for r in rec if not r.startswith("__"))
    if not records:
        raise InputError("no Point placemarks (trees) in the file", file=file)
    names = resolve_names(sorted(keys), columns, file)
    for key in ("lat", "lon", "x", "y", "crs"):
        names.pop(key, None)
    names.update(lon="coordinates lon", lat="coordinates lat")
    tree_names = [r["__name"] for r in records]
    if "id" not in names and all(tree_names) and len(set(tree_names)) == len(tree_names):
        names["id"] = "name"
    has_alt = "alt" in names or {"ground_alt", "height"} <= set(names)
    if not has_alt and all("__alt" in r for r in records):
        names["alt"] = "coordinates alt (absolute)"
    canon = []
    for rec in records:
        c = {key: rec.get(col) for key, col in names.items() if col in rec}
        c["lon"], c["lat"] = rec["__lon"], rec["__lat"]
        if names.get("id") == "name":
            c["id"] = rec["__name"]
        if names.get("alt", "").startswith("coordinates"):
            c["alt"] = rec["__alt"]
        canon.append(c)
    return build_table(canon, numbers, names, file, None, where="placemark",
                       swap_hint="KML coordinates are lon,lat")
