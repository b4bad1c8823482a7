"""What a simulated run flew, as a Plan: each drone's sprays, sortie by sortie, in the
order it sprayed them (a spray cut short does not count)."""

from __future__ import annotations

import math

from ..plan import Plan
from .engine import History


def flown_sorties(history: History) -> list[dict[int, list[int]]]:
    """Per drone: the simulator's sortie number -> the targets it finished spraying on
    that sortie, in order (sorties that finished none are left out)."""
    spray_time = history.plan.mission.spray_time
    out: list[dict[int, list[int]]] = []
    for segs in history.segments:
        by_sortie: dict[int, list[int]] = {}
        for s in segs:
            if s.kind == "spray" and not s.aborted and s.target is not None \
                    and s.started is not None \
                    and math.isclose(s.t1 - s.started, float(spray_time[s.target]),
                                     rel_tol=1e-9, abs_tol=1e-9):
                by_sortie.setdefault(s.sortie, []).append(s.target)
        out.append(by_sortie)
    return out


def flown_plan(history: History) -> Plan:
    """The plan of the original mission that lists what each drone sprayed, sortie by
    sortie (its metrics are those of these sorties flown from the base)."""
    return Plan.from_sorties(history.plan.mission, [[d[q] for q in sorted(d)]
                                                    for d in flown_sorties(history)])
