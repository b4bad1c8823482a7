"""Mission execution simulator with failures, and real-time re-planning.

``simulate(plan, events)`` flies a plan through events (engine.py), re-planning at each
one (replan.py); ``check_history`` verifies the whole simulated history (check.py);
``flown_plan`` is what a run flew, as a Plan (flown.py);
``campaign`` runs many random fault scenarios (campaign.py).
"""

from .campaign import CampaignResult, campaign
from .check import HistoryReport, check_history
from .engine import History, Segment, Simulator, Spray, simulate
from .events import Event, parse_battery, parse_fail, parse_scenario, random_events, read_scenario
from .flown import flown_plan, flown_sorties
from .replan import DronePlan, Replan, Start, replan

__all__ = [
    "CampaignResult", "DronePlan", "Event", "History", "HistoryReport", "Replan", "Segment",
    "Simulator", "Spray", "Start", "campaign", "check_history", "flown_plan", "flown_sorties",
    "parse_battery", "parse_fail",
    "parse_scenario", "random_events", "read_scenario", "replan", "simulate",
]
