"""Planning large fields without any dense n x n matrix.

Above ``LARGE_N`` targets a uniform fleet is planned here: leg costs come from the one
``Mission.leg_time`` model, evaluated only for the legs a k-d tree's neighbour lists and
the base need (``costs.py``); tours are cut into sorties by a sparse split, improved by
target moves between sorties (``_kernels/cvrp.py``) and the sorties assigned to drones by
a makespan scheduler (``sorties/schedule.py``); the lower bound is the sparse one of
``bound.py``.
"""

from __future__ import annotations

from ..mission import Mission

LARGE_N = 3000  # above this many targets (and for a uniform fleet) the sparse path plans


def is_large(mission: Mission) -> bool:
    """True when ``mission`` is planned by the sparse path (many targets, uniform fleet)."""
    return mission.n > LARGE_N and mission.uniform_fleet
