"""KML of a plan: a Folder per drone with one 3D LineString per sortie (absolute altitudes),
and a Folder of the trees as Points with their drone, sortie and order (all from 1, as in
the file names ``drone1_sortie1.plan``)."""

from __future__ import annotations

import xml.etree.ElementTree as ET

from ..plan import Plan
from .items import SortieMission

NS = "http://www.opengis.net/kml/2.2"
COLOURS = ["ff1f77b4", "ff0e7fff", "ff2ca02c", "ff2827d6", "ffbd6794", "ff4b568c", "ffc277e3",
           "ff7f7f7f", "ff22bdbc", "ffcfbe17"]  # aabbggrr


def _coords(points: list[tuple[float, float, float]]) -> str:
    return " ".join(f"{lon:.10f},{lat:.10f},{alt:.3f}" for lat, lon, alt in points)


def _sub(parent: ET.Element, tag: str, text: str | None = None, **attrs: str) -> ET.Element:
    el = ET.SubElement(parent, f"{{{NS}}}{tag}", attrs)
    if text is not None:
        el.text = text
    return el


def plan_kml(plan: Plan, missions: list[SortieMission]) -> str:
    m = plan.mission
    geo = m.geo
    assert geo is not None
    ET.register_namespace("", NS)
    root = ET.Element(f"{{{NS}}}kml")
    doc = _sub(root, "Document")
    _sub(doc, "name", m.name or "sprayplan")
    for k in range(m.m):
        style = _sub(doc, "Style", id=f"drone{k}")
        ls = _sub(style, "LineStyle")
        _sub(ls, "color", COLOURS[k % len(COLOURS)])
        _sub(ls, "width", "3")
    base = _sub(doc, "Placemark")
    _sub(base, "name", "base")
    pt = _sub(base, "Point")
    _sub(pt, "altitudeMode", "absolute")
    _sub(pt, "coordinates", _coords([(geo.lat, geo.lon, geo.alt)]))
    for k in range(m.m):
        folder = _sub(doc, "Folder")
        _sub(folder, "name", f"drone {k + 1}")
        for sm in (x for x in missions if x.drone == k):
            pm = _sub(folder, "Placemark")
            _sub(pm, "name", f"drone {k + 1} sortie {sm.sortie + 1}")
            _sub(pm, "styleUrl", f"#drone{k}")
            ext = _sub(pm, "ExtendedData")
            for key, val in (("drone", k + 1), ("sortie", sm.sortie + 1),
                             ("targets", ",".join(m.ids[t] for t in sm.targets))):
                d = _sub(ext, "Data", name=key)
                _sub(d, "value", str(val))
            line = _sub(pm, "LineString")
            _sub(line, "altitudeMode", "absolute")
            _sub(line, "coordinates", _coords([tuple(p) for p in sm.path]))
    trees = _sub(doc, "Folder")
    _sub(trees, "name", "trees")
    crowns = geo.to_geodetic(m.targets)
    where = {t: (r.drone, s, q) for r in plan.routes for s, ss in enumerate(r.sorties)
             for q, t in enumerate(ss)}
    for t in range(m.n):
        pm = _sub(trees, "Placemark")
        _sub(pm, "name", m.ids[t])
        ext = _sub(pm, "ExtendedData")
        drone, sortie, order = where[t]
        for key, text in (("drone", str(drone + 1)), ("sortie", str(sortie + 1)),
                          ("order", str(order + 1)),
                          ("spray_time", str(float(m.spray_time[t])))):
            data = _sub(ext, "Data", name=key)
            _sub(data, "value", text)
        p = _sub(pm, "Point")
        _sub(p, "altitudeMode", "absolute")
        _sub(p, "coordinates", _coords([tuple(crowns[t])]))
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"
