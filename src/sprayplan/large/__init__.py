"""Planning large fields without any dense n x n matrix.

Above ``LARGE_N`` targets a uniform fleet is planned here: leg costs come from the one
``Mission.leg_time`` model, evaluated only for the legs a k-d tree's neighbour lists and
the base need (``costs.py``); tours are cut into sorties by a sparse split, improved by
target moves between sorties (``_kernels/cvrp.py``) and the sorties assigned to drones by
a makespan scheduler (``sorties/schedule.py``); the lower bound is the sparse one of
``bound.py``. A mixed fleet, or one without batteries and tanks, is planned by
``mixed.py`` (one part of the field per drone type) and bounded by ``bound_mixed.py``;
``memory.py`` stops the dense methods early when their matrices cannot fit.
"""

from __future__ import annotations

from ..mission import Mission

LARGE_N = 3000  # above this many targets the sparse paths plan (memetic)


def one_type(mission: Mission) -> bool:
    """True when every drone flies, carries and swaps alike (one sortie model for all)."""
    first = mission.drones[0]
    key = (first.motion_key, first.sortie_limit, first.tank, first.swap_time)
    return all((d.motion_key, d.sortie_limit, d.tank, d.swap_time) == key
               for d in mission.drones)


def is_large(mission: Mission) -> bool:
    """True when ``mission`` is planned by the sparse path of ``solve.py`` (many targets,
    one drone type)."""
    return mission.n > LARGE_N and one_type(mission)


def is_large_mixed(mission: Mission) -> bool:
    """True when ``mission`` is planned by the sparse path of ``mixed.py``: many targets,
    and a mixed fleet or no battery and tank limits."""
    return mission.n > LARGE_N and not (one_type(mission) and mission.has_limits)
