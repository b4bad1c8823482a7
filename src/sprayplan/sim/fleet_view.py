"""What the simulator reads from the fleet model (fleet.py), as plain floats: unlimited
endurance and tank become inf."""

from __future__ import annotations

import math

import numpy as np

from ..fleet import Drone
from ..mission import Mission
from ..motion import end_time


def endurance(d: Drone) -> float:
    """Seconds of flight plus hover one battery gives (inf: unlimited)."""
    return math.inf if d.endurance is None else float(d.endurance)


def reserve(d: Drone) -> float:
    """Seconds of the endurance every sortie keeps back."""
    return float(d.reserve)


def tank(d: Drone) -> float:
    """Tank capacity in litres (inf: unlimited)."""
    return math.inf if d.tank is None else float(d.tank)


def swap_time(d: Drone) -> float:
    """Seconds on the ground between two sorties (battery swap and refill)."""
    return float(d.swap_time)


def dose(mission: Mission) -> np.ndarray:
    """Litres per target, shape (n,) (zeros without doses)."""
    return np.asarray(mission.dose, dtype=np.float64)


def rtl_time(mission: Mission, k: int, point: np.ndarray) -> float:
    """Seconds drone k's RTL takes from rest at ``point`` (ENU, in the air) to disarmed at the
    base: under the vehicle model the flight controller's RTL (climb to RTL_ALT, fly home,
    loiter, land: ``motion.end_time``), else the straight leg to the base."""
    d = mission.drones[k]
    p = np.asarray(point, dtype=np.float64)
    base = np.asarray(mission.flight_points[0], dtype=np.float64)
    if not d.flies_vehicle or d.vehicle is None:
        return float(d.travel_time(p, base))
    horizontal = float(np.hypot(p[0] - base[0], p[1] - base[1]))
    return float(end_time(d.vehicle, "rtl", horizontal, max(float(p[2] - base[2]), 0.0)))
