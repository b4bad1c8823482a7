"""GeoJSON of a plan: one LineString per sortie (the flown 3D path, drone/sortie properties),
one Point per tree (id, drone, sortie, order, spray time), and the base.

Drones, sorties and the order within a sortie count from 1, as in the file names
``drone1_sortie1.plan``."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..plan import Plan
from .items import SortieMission


def _pos(lat: float, lon: float, alt: float) -> list[float]:
    return [float(lon), float(lat), float(alt)]


def plan_geojson(plan: Plan, missions: list[SortieMission]) -> dict[str, Any]:
    m = plan.mission
    geo = m.geo
    assert geo is not None
    crowns = geo.to_geodetic(m.targets)
    feats: list[dict[str, Any]] = [{
        "type": "Feature", "id": "base",
        "geometry": {"type": "Point", "coordinates": _pos(geo.lat, geo.lon, geo.alt)},
        "properties": {"kind": "base"},
    }]
    where = {t: (r.drone, s, q) for r in plan.routes for s, ss in enumerate(r.sorties)
             for q, t in enumerate(ss)}
    for t in range(m.n):
        d, s, q = where[t]
        feats.append({
            "type": "Feature", "id": m.ids[t],
            "geometry": {"type": "Point", "coordinates": _pos(*crowns[t])},
            "properties": {"kind": "tree", "id": m.ids[t], "drone": d + 1, "sortie": s + 1,
                           "order": q + 1,
                           "spray_time": float(m.spray_time[t])},
        })
    met = plan.metrics
    for sm in missions:
        feats.append({
            "type": "Feature", "id": f"drone{sm.drone + 1}-sortie{sm.sortie + 1}",
            "geometry": {"type": "LineString",
                         "coordinates": [_pos(*p) for p in np.asarray(sm.path)]},
            "properties": {"kind": "route", "drone": sm.drone + 1, "sortie": sm.sortie + 1,
                           "targets": [m.ids[t] for t in sm.targets],
                           "working_time": met.sortie_times[sm.drone][sm.sortie]},
        })
    return {"type": "FeatureCollection", "features": feats}
