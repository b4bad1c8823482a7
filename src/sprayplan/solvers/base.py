"""What every solver shares: progress reports, the Result, and the stopping criteria
(stop.py, re-exported here)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

from ..errors import InfeasibleError
from ..plan import Plan
from ..stop import Deadline, FirstOf, MaxIterations, MaxRuntime, NoImprovement, Stop

__all__ = ["Deadline", "FirstOf", "MaxIterations", "MaxRuntime", "NoImprovement",
           "NoSingleSortie", "Progress", "ProgressEvent", "Result", "Stop"]


class NoSingleSortie(InfeasibleError):
    """A method's single-sortie search found no plan with every route within the endurance
    (or tank). The solve pipeline then plans several sorties per drone if the mission has
    limits, and reports this error otherwise. ``order`` is the target order the method
    tried, when it has one (the "order" sorties phase splits it)."""

    def __init__(self, message: str, order: object = None) -> None:
        super().__init__(message)
        self.order = order


@dataclass(frozen=True)
class ProgressEvent:
    """A progress report from a running solver."""

    method: str
    iteration: int
    elapsed: float
    best: float
    fraction: float | None = None
    lower_bound: float | None = None


class Progress(Protocol):
    """Receives progress reports; must be cheap."""

    def __call__(self, event: ProgressEvent) -> None: ...


PROGRESS_INTERVAL = 0.25  # seconds between two progress reports, at least


class Throttle:
    """Says when a progress report is due: at most once per ``interval`` seconds (the first
    call at once), or whenever ``force`` is set (a last report).

    Parameters
    ----------
    interval : float
        Seconds between two reports, at least.
    """

    def __init__(self, interval: float = PROGRESS_INTERVAL) -> None:
        self.interval = interval
        self.last = -math.inf

    def __call__(self, now: float, force: bool = False) -> bool:
        """Whether to report at time ``now`` (seconds on any one clock)."""
        if force or now - self.last >= self.interval:
            self.last = now
            return True
        return False


@dataclass
class Result:
    """What ``solve`` returns: the best plan and how the search went."""

    plan: Plan
    method: str
    seed: int
    runtime: float
    iterations: int = 0
    history: list[tuple[float, float]] = field(default_factory=list)  # (elapsed s, best makespan)
    stats: dict[str, object] = field(default_factory=dict)

    @property
    def makespan(self) -> float:
        return self.plan.metrics.makespan

    @property
    def lower_bound(self) -> float | None:
        return self.plan.lower_bound

