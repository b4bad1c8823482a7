"""MAVLink waypoint files (``QGC WPL 110``, read by Mission Planner, QGC and ArduPilot tools).

The items are pymavlink ``MAVLink_mission_item_message`` objects held by a
``mavwp.MAVWPLoader``. Line 0 is the home position (the base, altitude AMSL), as
ArduPilot numbers it. pymavlink's own ``MAVWPLoader.save`` prints latitude and longitude
with ``%f`` (1e-6 degrees, about 11 cm), so the loader's waypoints are written here in the
same tab-separated layout with 10 decimals; ``MAVWPLoader.load`` reads the file back.
"""

from __future__ import annotations

from pymavlink import mavutil, mavwp

from .items import FRAME_GLOBAL, NAV_WAYPOINT, SortieMission


def waypoint_loader(sm: SortieMission) -> mavwp.MAVWPLoader:
    """A MAVWPLoader with the home item (seq 0) and the sortie's items."""
    mav = mavutil.mavlink
    loader = mavwp.MAVWPLoader()
    home = mav.MAVLink_mission_item_message(1, 0, 0, FRAME_GLOBAL, NAV_WAYPOINT, 1, 1,
                                            0, 0, 0, 0, sm.home[0], sm.home[1], sm.home[2])
    loader.add(home)
    for k, it in enumerate(sm.items, start=1):
        loader.add(mav.MAVLink_mission_item_message(1, 0, k, it.frame, it.command, 0, 1,
                                                    *it.params, it.lat, it.lon, it.alt))
    return loader


def wpl_text(loader: mavwp.MAVWPLoader) -> str:
    lines = ["QGC WPL 110"]
    for w in loader.wpoints:
        lines.append("\t".join([
            str(int(w.seq)), str(int(w.current)), str(int(w.frame)), str(int(w.command)),
            *(f"{float(v):.8f}" for v in (w.param1, w.param2, w.param3, w.param4)),
            f"{float(w.x):.10f}", f"{float(w.y):.10f}", f"{float(w.z):.6f}",
            str(int(w.autocontinue)),
        ]))
    return "\n".join(lines) + "\n"
