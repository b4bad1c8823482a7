"""What every router of the web app works with, passed to each explicitly."""

from __future__ import annotations

from dataclasses import dataclass

from .jobs import Runner
from .limits import Limits
from .schemas import found
from .security import Tokens
from .store import JobRow, MissionRow, PlanRow, Store


@dataclass(frozen=True)
class WebState:
    """The app's database, solver processes, limits and access tokens (None: open)."""

    store: Store
    runner: Runner
    limits: Limits
    tokens: Tokens | None

    def mission(self, mission_id: int) -> MissionRow:
        """The stored mission, or a 404."""
        return found(self.store.mission(mission_id), "mission", mission_id)

    def job(self, job_id: int) -> JobRow:
        """The stored job, or a 404."""
        return found(self.store.job(job_id), "job", job_id)

    def plan(self, plan_id: int) -> PlanRow:
        """The stored plan, or a 404."""
        return found(self.store.plan(plan_id), "plan", plan_id)
