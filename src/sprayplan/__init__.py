"""sprayplan: mission assignment and path planning for precision spraying by quadcopters."""

from __future__ import annotations

__version__ = "0.1.0"

from . import io, report
from .bounds import lower_bound
from .demo import demo_field, demo_mission
from .errors import InfeasibleError, InputError, PlanValidationError, SprayplanError
from .fleet import Drone
from .mission import Mission
from .options import MissionOptions
from .plan import Metrics, Plan, Route, Visit
from .solvers import (
    DEFAULT_METHOD,
    METHODS,
    FirstOf,
    MaxIterations,
    MaxRuntime,
    NoImprovement,
    ProgressEvent,
    Result,
    solve,
)
from .validate import check, validate

__all__ = [
    "DEFAULT_METHOD",
    "METHODS",
    "Drone",
    "FirstOf",
    "InfeasibleError",
    "InputError",
    "MaxIterations",
    "MaxRuntime",
    "Metrics",
    "Mission",
    "MissionOptions",
    "NoImprovement",
    "Plan",
    "PlanValidationError",
    "ProgressEvent",
    "Result",
    "Route",
    "SprayplanError",
    "Visit",
    "__version__",
    "check",
    "demo_field",
    "demo_mission",
    "io",
    "lower_bound",
    "report",
    "solve",
    "validate",
]
