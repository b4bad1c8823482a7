"""Planning large fields without any dense n x n matrix.

Above ``LARGE_N`` targets (``SORTIES_N`` when it must fly more sorties than drones) a
uniform fleet is planned here: leg costs come from the one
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
SORTIES_N = 1000  # above this many, also a uniform fleet that must fly more sorties than drones


def one_type(mission: Mission) -> bool:
    """True when every drone flies, carries and swaps alike (one sortie model for all)."""
    first = mission.drones[0]
    key = (first.motion_key, first.sortie_limit, first.tank, first.swap_time)
    return all((d.motion_key, d.sortie_limit, d.tank, d.swap_time) == key
               for d in mission.drones)


def many_sorties(mission: Mission) -> bool:
    """True when no plan can fly one sortie per drone: the litres fill more than m tanks,
    or the holds alone take more than m sorties' working time."""
    d = mission.drones[0]
    m = mission.m
    if d.tank is not None and mission.total_dose > m * d.tank * (1 + 1e-9):
        return True
    return d.sortie_limit is not None and \
        float(mission.hold_time.sum()) > m * d.sortie_limit * (1 + 1e-9)


def is_large(mission: Mission) -> bool:
    """True when ``mission`` is planned by the sparse path of ``solve.py``: one drone type
    and many targets (above ``LARGE_N``, or above ``SORTIES_N`` when it must fly more
    sorties than drones, where the sparse target moves between sorties plan better than
    the dense search: benchmarks/fleet.py)."""
    if not one_type(mission):
        return False
    return mission.n > LARGE_N or (mission.n > SORTIES_N and many_sorties(mission))


def is_large_mixed(mission: Mission) -> bool:
    """True when ``mission`` is planned by the sparse path of ``mixed.py``: many targets,
    and a mixed fleet or no battery and tank limits."""
    return mission.n > LARGE_N and not (one_type(mission) and mission.has_limits)
