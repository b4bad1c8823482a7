"""QGroundControl .plan files (JSON: fileType "Plan", version 1, mission version 2).

Written from QGC's documented plan format: the mission object carries firmwareType
(MAV_AUTOPILOT), vehicleType (MAV_TYPE_QUADROTOR), cruise and hover speeds, the planned
home position [lat, lon, alt AMSL] at the base, and one SimpleItem per MISSION_ITEM.
``schemas/qgc_plan.schema.json`` is the JSON Schema the tests check every file against.
"""

from __future__ import annotations

from typing import Any

from .items import AUTOPILOTS, MAV_TYPE_QUADROTOR, ExportOptions, SortieMission


def plan_dict(sm: SortieMission, options: ExportOptions) -> dict[str, Any]:
    items = [
        {
            "type": "SimpleItem",
            "autoContinue": True,
            "command": it.command,
            "doJumpId": k + 1,
            "frame": it.frame,
            "params": [*it.params, it.lat, it.lon, it.alt],
        }
        for k, it in enumerate(sm.items)
    ]
    return {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "sprayplan",
        "mission": {
            "version": 2,
            "firmwareType": AUTOPILOTS[options.firmware],
            "vehicleType": MAV_TYPE_QUADROTOR,
            "cruiseSpeed": sm.speed,
            "hoverSpeed": sm.speed,
            "plannedHomePosition": list(sm.home),
            "items": items,
        },
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "rallyPoints": {"points": [], "version": 2},
    }
