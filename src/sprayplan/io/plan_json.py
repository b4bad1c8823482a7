"""Plan JSON (format sprayplan.plan/2): a self-contained plan with its mission embedded.

Version 2 (vehicle-model plans) times sorties with the real turn at each stop
(``Plan.sortie_time``); version 1 vehicle-model files charged every stop 90°. Paper-model
plans, which have no turns, are still written as version 1. A version-1 file still reads:
its paper-model figures are checked as before, its vehicle-model times are recomputed (the
file's own are not compared, they were the 90° figures).
"""

from __future__ import annotations

import json
import logging
import os
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..plan import Plan
from ..validate import validate
from . import atomic
from .mission_json import mission_from_dict, mission_to_dict, parse_json

log = logging.getLogger("sprayplan")
FORMAT = "sprayplan.plan/2"
PAPER_FORMAT = "sprayplan.plan/1"
TIME_KEYS = ("makespan", "total", "spread", "gap", "working_time", "sortie_times")


def plan_to_dict(plan: Plan, solver: dict[str, Any] | None = None) -> dict[str, Any]:
    met = plan.metrics
    mission = mission_to_dict(plan.mission)
    mission.pop("format")
    drones = []
    # fleet figures only where the mission uses them, so paper-model plans stay as they were
    extra = plan.mission.has_fleet_model or any(len(r.sorties) > 1 for r in plan.routes)
    for k, r in enumerate(plan.routes):
        row: dict[str, Any] = {
            "id": r.drone,
            "sorties": [list(s) for s in r.sorties],
            "working_time": met.working_time[k],
            "flight_time": met.flight_time[k],
            "spray_time": met.spray_time[k],
            "sortie_times": list(met.sortie_times[k]),
        }
        if extra:
            row["swap_time"] = met.swap_time[k]
            row["sortie_litres"] = list(met.sortie_litres[k])
        drones.append(row)
    out: dict[str, Any] = {
        # paper-model plans have no turns: their files stay as they were (version 1)
        "format": FORMAT if plan.mission.motion == "vehicle" else PAPER_FORMAT,
        "mission": mission,
        "drones": drones,
        "metrics": {
            "makespan": met.makespan,
            "total": met.total,
            "spread": met.spread,
            "lower_bound": met.lower_bound,
            "gap": met.gap,
            "working_time": list(met.working_time),
        },
    }
    if solver:
        out["solver"] = solver
    return out


def plan_from_dict(d: Any, file: str | None = None) -> tuple[Plan, dict[str, Any]]:
    """(plan, reported metrics). Call ``validate(plan, reported)`` to check the file's figures."""
    if not isinstance(d, dict) or not str(d.get("format", "")).startswith("sprayplan.plan"):
        raise InputError(f"not a sprayplan plan (expected \"format\": \"{FORMAT}\")", file=file,
                         field="format")
    if d["format"] not in (FORMAT, PAPER_FORMAT):
        raise InputError(f"plan format {d['format']!r} is not one this version reads "
                         f"({PAPER_FORMAT!r} or {FORMAT!r})", file=file, field="format")
    mission = mission_from_dict(d.get("mission"), file, "mission.")
    drones = d.get("drones")
    if not isinstance(drones, list):
        raise InputError("drones must be a list", file=file, field="drones")
    sorties: list[list[list[int]]] = [[] for _ in range(mission.m)]
    sortie_times: list[list[Any]] = [[] for _ in range(mission.m)]
    for k, dr in enumerate(drones):
        if not isinstance(dr, dict) or not isinstance(dr.get("sorties"), list):
            raise InputError("each drone needs a list of sorties", file=file,
                             field=f"drones[{k}].sorties")
        did = dr.get("id", k)
        if isinstance(did, bool) or not isinstance(did, int) or not 0 <= did < mission.m:
            raise InputError(f"drone id {did!r} is not one of 0..{mission.m - 1}", file=file,
                             field=f"drones[{k}].id")
        for s, sortie in enumerate(dr["sorties"]):
            f = f"drones[{k}].sorties[{s}]"
            if not isinstance(sortie, list) or not all(
                isinstance(t, int) and not isinstance(t, bool) for t in sortie
            ):
                raise InputError("a sortie is a list of integer target ids", file=file, field=f)
            bad = [t for t in sortie if not 0 <= t < mission.n]
            if bad:
                raise InputError(f"target id {bad[0]} is out of range 0..{mission.n - 1}",
                                 file=file, field=f)
            sorties[did].append(list(sortie))
        times = dr.get("sortie_times")
        if times is not None:
            if not isinstance(times, list) or not all(
                    isinstance(t, (int, float)) and not isinstance(t, bool) for t in times):
                raise InputError("sortie_times must be a list of numbers", file=file,
                                 field=f"drones[{k}].sortie_times")
            sortie_times[did].extend(times)
    metrics = d.get("metrics") or {}
    if not isinstance(metrics, dict):
        raise InputError("metrics must be an object", file=file, field="metrics")
    metrics = dict(metrics)
    if any(sortie_times):
        metrics["sortie_times"] = sortie_times
    if str(d.get("format")) == "sprayplan.plan/1" and mission.motion == "vehicle":
        dropped = [key for key in TIME_KEYS if key in metrics]
        for key in dropped:
            del metrics[key]
        if dropped:
            log.info("%s: a version 1 plan: its vehicle-model times are recomputed with the real "
                     "turn at each stop", file or "plan")
        metrics.pop("lower_bound", None)
    lb = metrics.get("lower_bound")
    plan = Plan.from_sorties(mission, sorties, lower_bound=float(lb) if lb is not None else None)
    return plan, metrics


def read_plan(path: str | os.PathLike[str]) -> Plan:
    """Read and validate a plan file (its reported metrics must match a recomputation)."""
    file = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as e:
        raise InputError(f"cannot read: {e.strerror}", file=file) from None
    plan, reported = plan_from_dict(parse_json(text, file), file)
    return validate(plan, reported)


def write_plan_json(
    plan: Plan, path: str | os.PathLike[str], solver: dict[str, Any] | None = None
) -> Path:
    """Validate, then write atomically."""
    validate(plan)
    return atomic.write_text(path, json.dumps(plan_to_dict(plan, solver), indent=1) + "\n")
