"""The simple honest planner: a nearest-neighbour order from the base, split exactly.

The order is split into one sortie per drone by the exact min-max split, as in the paper.
With limits or a mixed fleet the solve pipeline's "order" sorties phase also splits it
into sorties and runs of sorties per drone (sorties/search.py) and keeps the better plan
(the single-sortie one on ties).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._kernels.split_fast import split_auto
from .._kernels.tours import nearest_neighbour
from ..mission import Mission
from ..plan import Plan
from ..routing import endurance_limit
from .base import NoSingleSortie, Progress, Result, Stop
from .params import FromFile

NAME = "greedy"
SORTIES = "order"


@dataclass(frozen=True)
class Params(FromFile):
    """No knobs: the order is fixed by the geometry."""


def nearest_neighbour_order(cost: np.ndarray) -> np.ndarray:
    """Target ids (0-based) in nearest-neighbour order from the base (node 0); ties by lower id."""
    return nearest_neighbour(cost, 0) - 1


def split_order(mission: Mission, order: np.ndarray) -> tuple[float, list[list[int]]]:
    """Exact min-max split (bisection, or the DP on non-monotone tours) of a target order
    into at most m single-sortie routes (identical drones; tanks are not checked here)."""
    value, bounds = split_auto(mission.cost_matrix(0), np.asarray(order, dtype=np.int64) + 1,
                               mission.m, endurance_limit(mission))
    tours = [[int(t) for t in order[bounds[k] : bounds[k + 1]]] for k in range(mission.m)]
    return float(value), tours


def _tank_ok(mission: Mission, tours: list[list[int]]) -> bool:
    return all(d.tank is None or float(mission.dose[t].sum()) <= d.tank
               for d, t in zip(mission.drones, tours))


def run(mission: Mission, *, params: Params, stop: Stop | None, seed: int,
        progress: Progress | None, initial: Plan | None) -> Result:
    order = nearest_neighbour_order(mission.cost_matrix(0))
    failure = (f"the greedy order cannot be split into sorties for the {mission.m} drones "
               "within their endurance and tanks; try another method")
    if not mission.uniform_fleet:
        raise NoSingleSortie(failure, order=order)
    value, tours = split_order(mission, order)
    if not np.isfinite(value) or not _tank_ok(mission, tours):
        raise NoSingleSortie(failure, order=order)
    plan = Plan.from_sorties(mission, [[t] for t in tours])
    return Result(plan=plan, method=NAME, seed=seed, runtime=0.0, iterations=1,
                  history=[(0.0, value)], stats={"order": order.tolist(),
                                                 "single_sortie": float(value)})
