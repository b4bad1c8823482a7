"""Summaries of plans and results: text tables, and the same figures as plain data."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from .mission import Mission
from .plan import Plan
from .skipped import skipped_line

if TYPE_CHECKING:
    from .solvers.base import Result


def plan_table(plan: Plan) -> str:
    met = plan.metrics
    swaps = show_sorties(plan)
    head = (f"{'drone':>5}  {'targets':>7}  {'sorties':>7}  {'T_p (s)':>10}  {'flight (s)':>10}"
            f"  {'spray (s)':>10}" + (f"  {'swaps (s)':>10}" if swaps else ""))
    lines = [head, "-" * len(head)]
    for k, r in enumerate(plan.routes):
        lines.append(
            f"{r.drone + 1:>5}  {len(r.targets):>7}  {len(r.sorties):>7}  {met.working_time[k]:>10.2f}"
            f"  {met.flight_time[k]:>10.2f}  {met.spray_time[k]:>10.2f}"
            + (f"  {met.swap_time[k]:>10.2f}" if swaps else "")
        )
    lines.append("-" * len(head))
    tail = f"makespan {met.makespan:.2f} s | T_total {met.total:.2f} s | spread {met.spread:.2f} s"
    if met.lower_bound is not None:
        tail += f" | lower bound {met.lower_bound:.2f} s"
        if met.gap is not None:
            tail += f" | gap {100 * met.gap:.1f} %"
    lines.append(tail)
    if swaps:
        lines.append("")
        lines.append(sortie_table(plan))
    return "\n".join(lines)


def show_sorties(plan: Plan) -> bool:
    """Per-sortie rows are shown when sorties are limited or a drone flies more than one."""
    return plan.mission.has_limits or plan.mission.has_fleet_model or any(
        len(r.sorties) > 1 for r in plan.routes)


def sortie_rows(plan: Plan) -> list[dict[str, Any]]:
    """One row per sortie in takeoff order: ``drone`` and ``sortie`` (from 0), ``targets``
    (how many), ``litres``, ``time`` (s), ``battery`` and ``tank`` (the fractions of the
    endurance and of the tank it uses; None when unlimited), ``takeoff`` and ``landing``."""
    met, mission = plan.metrics, plan.mission
    rows = []
    for st in plan.sortie_schedule():
        d = mission.drones[st.drone]
        t = met.sortie_times[st.drone][st.sortie]
        litres = met.sortie_litres[st.drone][st.sortie]
        rows.append({
            "drone": st.drone, "sortie": st.sortie,
            "targets": len(plan.routes[st.drone].sorties[st.sortie]), "litres": litres,
            "time": t, "battery": t / d.endurance if d.endurance else None,
            "tank": litres / d.tank if d.tank else None,
            "takeoff": st.takeoff, "landing": st.landing})
    return rows


def plan_summary(plan: Plan) -> dict[str, Any]:
    """Per drone and per sortie figures as plain data (drones and sorties from 0):
    ``drones``, ``sorties`` (:func:`sortie_rows`) and ``totals``; litres (and the tank's
    share) are None when the mission has no doses."""
    met, mission = plan.metrics, plan.mission
    dosed = bool(np.any(mission.dose > 0))
    drones = []
    for k, r in enumerate(plan.routes):
        d = mission.drones[r.drone]
        drones.append({
            "drone": r.drone, "name": d.name, "preset": d.preset or None,
            "targets": len(r.targets), "sorties": len(r.sorties),
            "working_time": met.working_time[k], "flight_time": met.flight_time[k],
            "spray_time": met.spray_time[k], "swap_time": met.swap_time[k],
            "litres": float(sum(met.sortie_litres[k])) if dosed else None,
        })
    sorties = sortie_rows(plan)
    if not dosed:
        for row in sorties:
            row["litres"] = row["tank"] = None
    return {"drones": drones, "sorties": sorties,
            "totals": {"sorties": len(sorties), "swaps": _swaps(plan),
                       "litres": mission.total_dose if dosed else None}}


def _swaps(plan: Plan) -> int:
    return sum(max(0, len(r.sorties) - 1) for r in plan.routes)


def sortie_table(plan: Plan, max_rows: int = 80) -> str:
    """One row per sortie: drone, sortie, targets, litres, time, % of the battery used
    (of the endurance) and % of the tank, with its takeoff and landing times."""
    head = (f"{'drone':>5}  {'sortie':>6}  {'targets':>7}  {'litres':>7}  {'time (s)':>9}"
            f"  {'battery':>7}  {'tank':>6}  {'takeoff (s)':>11}  {'landing (s)':>11}")
    lines = [head, "-" * len(head)]
    rows = sortie_rows(plan)
    for r in rows[:max_rows]:
        battery = f"{100 * r['battery']:6.1f}%" if r["battery"] is not None else "      -"
        tank = f"{100 * r['tank']:5.1f}%" if r["tank"] is not None else "     -"
        lines.append(
            f"{r['drone'] + 1:>5}  {r['sortie'] + 1:>6}  {r['targets']:>7}  {r['litres']:>7.2f}"
            f"  {r['time']:>9.2f}  {battery:>7}  {tank:>6}  {r['takeoff']:>11.2f}"
            f"  {r['landing']:>11.2f}")
    if len(rows) > max_rows:
        lines.append(f"... and {len(rows) - max_rows} more sorties (see plan.json)")
    lines.append("-" * len(head))
    lines.append(f"{len(rows)} sorties, {_swaps(plan)} swaps, "
                 f"{plan.mission.total_dose:.2f} L in total")
    return "\n".join(lines)


def summary_table(result: Result) -> str:
    plan = result.plan
    head = (
        f"{plan.mission.name or 'mission'}: {plan.mission.n} targets, {plan.mission.m} drones, "
        f"method {result.method}, seed {result.seed}, {result.runtime:.2f} s"
        + (", times as the flight controller flies them (vehicle model)"
           if plan.mission.motion == "vehicle" else "")
    )
    skipped = skipped_line(plan.mission)
    return head + "\n" + plan_table(plan) + (f"\n{skipped}" if skipped else "")


def mission_line(mission: Mission) -> str:
    """One line: the mission's size, fleet and spraying, as planned."""
    speeds = sorted({d.speed for d in mission.drones})
    speed = f"{speeds[0]:g} m/s" if len(speeds) == 1 else f"{speeds[0]:g}-{speeds[-1]:g} m/s"
    tau = mission.spray_time
    spray = (f"{float(tau[0]):g} s of spraying per target" if mission.n and np.all(tau == tau[0])
             else f"{float(tau.sum()):g} s of spraying in all")
    litres = f", {mission.total_dose:g} L" if mission.total_dose > 0 else ""
    return (f"{mission.name or 'mission'}: {mission.n} targets, {mission.m} "
            f"drone{'s' if mission.m != 1 else ''} at {speed}, {spray}{litres}")


def summary_dict(result: Result, **extra: object) -> dict[str, object]:
    """The summary as plain data (for ``--json``): drones and sorties count from 1, targets
    are named by their ids."""
    plan = result.plan
    met = plan.metrics
    mission = plan.mission
    sched = {(st.drone, st.sortie): st for st in plan.sortie_schedule()}
    drones = []
    for k, r in enumerate(plan.routes):
        drones.append({
            "drone": k + 1, "targets": len(r.targets), "working_time": met.working_time[k],
            "flight_time": met.flight_time[k], "spray_time": met.spray_time[k],
            "swap_time": met.swap_time[k] if met.swap_time else 0.0,
            "sorties": [{"sortie": s + 1, "targets": [mission.ids[t] for t in sortie],
                         "time": met.sortie_times[k][s], "litres": met.sortie_litres[k][s],
                         "takeoff": sched[(k, s)].takeoff, "landing": sched[(k, s)].landing}
                        for s, sortie in enumerate(r.sorties)],
        })
    return {
        "format": "sprayplan.summary/1", "mission": mission.name, "targets": mission.n,
        "drones": drones, "method": result.method, "seed": result.seed,
        "runtime": result.runtime, "iterations": result.iterations,
        "makespan": met.makespan, "total": met.total, "spread": met.spread,
        "lower_bound": met.lower_bound, "gap": met.gap,
        **({"skipped": [{"id": t.id, "reason": t.reason} for t in mission.skipped]}
           if mission.skipped else {}), **extra,
    }
