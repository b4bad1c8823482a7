""""Drone k fails at time t": the simulator's re-plan (sprayplan.sim), for the web app.

The plan is flown by the discrete-event simulator until t; drone k then stops where it is
(a spray it had not finished does not count); the others re-plan from where they are at t
(open starts, regret repair and local search, sorties cut to their batteries) and fly on
to the end. The stored plan lists what each drone sprayed, sortie by sortie, in the order
it sprayed (the failed drone: what it finished before t). Its metrics are those of these
sorties flown from the base; the time-accurate figures of the simulated run (completion
time, re-plan latency) are in the info.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ..errors import InfeasibleError, InputError
from ..plan import Plan
from ..sim import Event, check_history, flown_plan, flown_sorties, simulate
from ..solvers import Progress, ProgressEvent
from ..validate import validate

MODEL = (
    "simulator: drone k stops where it is at t (an unfinished spray does not count); the "
    "others re-plan from their positions at t, with their batteries, and fly on"
)
DEFAULT_BUDGET = 0.4  # re-plan latency budget, seconds
MAX_BUDGET = 10.0


def fail_drone(
    plan: Plan,
    drone: int,
    at: float,
    *,
    method: str,
    time_limit: float | None,
    seed: int = 0,
    progress: Progress | None = None,
) -> tuple[Plan, dict[str, Any]]:
    """(the flown plan of the original mission, a description of what was done).

    ``method`` is recorded but the re-plan is always the simulator's; ``time_limit`` is its
    latency budget (default 0.4 s, at most 10 s).
    """
    mission = plan.mission
    if not 0 <= drone < mission.m:
        raise InputError(f"drone must be one of 0..{mission.m - 1}, got {drone}", field="drone")
    if not np.isfinite(at) or at < 0:
        raise InputError(f"time must be a finite number >= 0, got {at!r}", field="time")
    budget = DEFAULT_BUDGET if time_limit is None else min(max(float(time_limit), 0.01),
                                                           MAX_BUDGET)
    t0 = time.perf_counter()
    h = simulate(plan, [Event(float(at), "fail", drone)], budget=budget, rounds=10_000,
                 seed=seed)
    report = check_history(h)
    if not report.ok:  # pragma: no cover - the checker guards the simulator
        raise RuntimeError(f"simulated history is invalid: {report.violations[:3]}")
    if h.unserved:
        raise InfeasibleError(
            f"drone {drone} was the only drone left able to fly: {len(h.unserved)} targets are "
            "left and no drone can re-plan them")
    out = validate(flown_plan(h))
    flown = sorted(flown_sorties(h)[drone])
    stop = _where_it_stopped(h.segments[drone], flown, mission.base)
    kept = sorted(s.target for s in h.sprays if s.drone == drone)
    rp = h.replans[0] if h.replans else None
    info: dict[str, Any] = {
        "failed_drone": drone, "at": float(at), "kept": kept,
        "replanned": rp.remaining if rp else 0, "model": MODEL,
        "iterations": rp.rounds if rp else 0,
        "completion": h.completion, "planned_makespan": h.planned, "penalty": h.penalty,
        "latency": rp.latency if rp else 0.0, "budget": budget, "requested_method": method,
        "aborted": [x for x, k, _ in h.aborted if k == drone],
        "elapsed": time.perf_counter() - t0, **stop,
    }
    if progress is not None:
        progress(ProgressEvent("replan", info["iterations"], time.perf_counter() - t0,
                               h.completion, 1.0))
    return out, info


def _where_it_stopped(segs: list[Any], flown: list[int], base: np.ndarray) -> dict[str, Any]:
    """Where the failed drone stopped: its position (``stopped_at``, x, y, z), whether it
    was in the air, and which of its listed sorties it was flying (``stopped_sortie``: an
    index into them, or None when that sortie had sprayed nothing yet or it was on the
    ground)."""
    if not segs:
        return {"stopped_at": [float(v) for v in base], "airborne": False, "stopped_sortie": None}
    last = segs[-1]
    pos = np.asarray(last.p1, dtype=np.float64)
    airborne = last.kind != "swap" and not bool(np.allclose(pos, base, atol=1e-6))
    idx = flown.index(last.sortie) if airborne and last.sortie in flown else None
    return {"stopped_at": [float(v) for v in pos], "airborne": airborne, "stopped_sortie": idx}
