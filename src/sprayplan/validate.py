"""The one plan checker. It shares no code with any solver and recomputes every time itself:
leg and hold times come from ``_leg_check`` (its own geometry and motion models), never from
``Mission.leg_time`` or the solvers' matrices."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from ._leg_check import LegTimes
from .errors import PlanValidationError
from .plan import Plan, SortieTimes, Visit


def _close(a: float, b: float, tol: float) -> bool:
    return abs(a - b) <= tol * max(1.0, abs(a), abs(b))


def check(plan: Plan, reported: Mapping[str, Any] | None = None, tol: float = 1e-6) -> list[str]:
    """Every rule the plan breaks, as readable sentences (empty when the plan is valid).

    Rules: one route per drone; every target exactly once; no empty sortie; every sortie,
    timed with the real turn at each of its stops (vehicle model), within its drone's
    endurance less reserve, and its doses within the tank; a drone's
    sorties flown one after the other with ``swap_time`` between them (none after the
    last), so its working time is their sum plus the swaps; the plan's metrics and
    schedule agree with this recomputation; the makespan is not below the lower bound.

    ``reported`` is a metrics mapping (as written in plan JSON: makespan, total, spread,
    and optionally per-drone ``working_time`` and ``sortie_times``) to compare with a
    fresh recomputation.
    """
    mission = plan.mission
    n, m = mission.n, mission.m
    out: list[str] = []
    times = LegTimes.of(mission)
    # where a leg's own time is an interval (a tie at a corner limit, see _leg_check), the
    # plan's figure picks the point in it; anything outside the interval is still caught
    claimed = _claims(plan)
    planned = _planned_legs(*claimed) if claimed is not None else {}

    if len(plan.routes) != m:
        out.append(f"plan has {len(plan.routes)} routes for {m} drones")
    seen: dict[int, tuple[int, int]] = {}
    work: list[float] = []
    ids_ok = True
    # the drone's own timeline: (drone, sortie, target) -> (arrive, depart), and sortie spans
    arrivals: dict[tuple[int, int, int], tuple[float, float]] = {}
    spans: dict[tuple[int, int], tuple[float, float]] = {}
    for k, route in enumerate(plan.routes):
        if route.drone != k:
            out.append(f"route {k} is labelled drone {route.drone}")
        kd = k if k < m else 0
        drone = mission.drones[kd]
        limit = drone.sortie_limit
        clock = 0.0
        for s, sortie in enumerate(route.sorties):
            if len(sortie) == 0:
                out.append(f"drone {k} sortie {s} is empty")
                continue
            if s:
                clock += drone.swap_time  # battery swap and refill before this sortie
            takeoff = clock
            # a sortie is base -> targets... -> base; ids must name targets, never the base
            prev = 0  # node id: 0 = base, target i = i + 1
            course: tuple[float, float] | None = None  # ground direction flown last
            t = 0.0
            litres = 0.0
            ok = True
            for q, tgt in enumerate(sortie):
                if not isinstance(tgt, int) or isinstance(tgt, bool) or not 0 <= tgt < n:
                    out.append(f"drone {k} sortie {s} names {tgt!r}, which is not a target id")
                    ok = ids_ok = False
                    continue
                if tgt in seen:
                    dk, ds = seen[tgt]
                    out.append(
                        f"{mission.label(tgt)} visited twice: drone {dk} sortie {ds} "
                        f"and drone {k} sortie {s}"
                    )
                seen[tgt] = (k, s)
                turn, course = times.turn(kd, course, prev, tgt + 1)
                t += _pick(_plus(times.leg(kd, prev, tgt + 1), turn), planned.get((k, s, q)))
                arrive = takeoff + t
                t += times.hold(drone, float(mission.spray_time[tgt]))
                arrivals[(k, s, q)] = (arrive, takeoff + t)
                litres += float(mission.dose[tgt])
                prev = tgt + 1
            turn, course = times.turn(kd, course, prev, 0)
            t += _pick(_plus(times.leg(kd, prev, 0), turn), planned.get((k, s, len(sortie))))
            if ok and limit is not None and t > limit * (1 + tol) + tol:
                what = "endurance" if drone.reserve == 0 else \
                    f"endurance less the {drone.reserve:.3f} s reserve"
                out.append(f"drone {k} sortie {s} takes {t:.3f} s, over the {limit:.3f} s {what}")
            if ok and drone.tank is not None and litres > drone.tank * (1 + tol) + tol:
                out.append(f"drone {k} sortie {s} carries {litres:.3f} L, over the "
                           f"{drone.tank:.3f} L tank")
            clock = takeoff + t
            spans[(k, s)] = (takeoff, clock)
        work.append(clock)

    missing = [i for i in range(n) if i not in seen]
    if missing:
        shown = ", ".join(mission.ids[i] for i in missing[:10])
        more = f" and {len(missing) - 10} more" if len(missing) > 10 else ""
        out.append(f"{len(missing)} target(s) never visited: {shown}{more}")

    if not work or not ids_ok:
        return out
    busy = [w for w, r in zip(work, plan.routes, strict=True) if r.sorties] or work
    fresh = {"makespan": max(work), "total": math.fsum(work), "spread": max(busy) - min(busy)}
    met = plan.metrics
    for key, value in fresh.items():
        if not _close(getattr(met, key), value, tol):
            out.append(f"plan metric {key} = {getattr(met, key):.6f}, recomputed {value:.6f}")
    for k, value in enumerate(work):
        if k < len(met.working_time) and not _close(met.working_time[k], value, tol):
            out.append(
                f"drone {k} working time {met.working_time[k]:.6f}, recomputed {value:.6f}"
            )
    if reported is not None:
        for key, value in fresh.items():
            if key in reported and not _close(float(reported[key]), value, tol):
                out.append(f"reported {key} = {float(reported[key]):.6f}, recomputed {value:.6f}")
        per = reported.get("working_time")
        if per is not None:
            for k, value in enumerate(work):
                if k < len(per) and not _close(float(per[k]), value, tol):
                    out.append(
                        f"reported drone {k} working time {float(per[k]):.6f}, "
                        f"recomputed {value:.6f}"
                    )
    if claimed is None:  # names only targets, but not one route per drone
        claimed = plan.schedule(), plan.sortie_schedule()
    out.extend(_check_timing(*claimed, arrivals, spans, reported, tol))
    lb = plan.lower_bound
    if lb is not None and fresh["makespan"] < lb * (1 - tol) - tol:
        out.append(f"makespan {fresh['makespan']:.6f} is below the lower bound {lb:.6f}")
    return out


def _plus(span: tuple[float, float], extra: float) -> tuple[float, float]:
    return span[0] + extra, span[1] + extra


def _pick(span: tuple[float, float], planned: float | None) -> float:
    lo, hi = span
    return lo if planned is None else min(max(planned, lo), hi)


def _claims(plan: Plan) -> tuple[list[Visit], list[SortieTimes]] | None:
    """The plan's own schedule of sprays and of sorties (built once, checked below); None
    when the plan names a non-target or has not one route per drone."""
    n = plan.mission.n
    if not all(isinstance(t, int) and not isinstance(t, bool) and 0 <= t < n
               for r in plan.routes for s in r.sorties for t in s) \
            or len(plan.routes) != plan.mission.m:
        return None
    return plan.schedule(), plan.sortie_schedule()


def _planned_legs(visits: list[Visit], sorties: list[SortieTimes]
                  ) -> dict[tuple[int, int, int], float]:
    """The plan's own duration of every leg, (drone, sortie, leg), from its schedule."""
    out: dict[tuple[int, int, int], float] = {}
    last: dict[tuple[int, int], tuple[int, float]] = {}
    for st in sorties:
        last[(st.drone, st.sortie)] = (0, st.takeoff)
    for v in visits:
        key = (v.drone, v.sortie)
        q, t = last.get(key, (0, 0.0))
        out[(v.drone, v.sortie, v.seq)] = v.arrive - t
        last[key] = (v.seq + 1, v.depart)
    for st in sorties:
        q, t = last[(st.drone, st.sortie)]
        out[(st.drone, st.sortie, q)] = st.landing - t
    return out


def _check_timing(
    visits: list[Visit],
    sorties: list[SortieTimes],
    arrivals: dict[tuple[int, int, int], tuple[float, float]],
    spans: dict[tuple[int, int], tuple[float, float]],
    reported: Mapping[str, Any] | None,
    tol: float,
) -> list[str]:
    """The plan's schedule (sprays and sortie takeoffs/landings) against the timeline above."""
    out: list[str] = []
    for v in visits:
        mine = arrivals.get((v.drone, v.sortie, v.seq))
        if mine is None:
            out.append(f"schedule lists drone {v.drone} sortie {v.sortie} stop {v.seq}, "
                       "which the plan does not have")
        elif not (_close(v.arrive, mine[0], tol) and _close(v.depart, mine[1], tol)):
            out.append(f"drone {v.drone} sortie {v.sortie} stop {v.seq}: schedule says "
                       f"{v.arrive:.3f}-{v.depart:.3f} s, recomputed {mine[0]:.3f}-{mine[1]:.3f} s")
    for st in sorties:
        span = spans.get((st.drone, st.sortie))
        if span is not None and not (_close(st.takeoff, span[0], tol)
                                     and _close(st.landing, span[1], tol)):
            out.append(f"drone {st.drone} sortie {st.sortie} flies {st.takeoff:.3f}-"
                       f"{st.landing:.3f} s, recomputed {span[0]:.3f}-{span[1]:.3f} s")
    per = None if reported is None else reported.get("sortie_times")
    if per is not None:
        for k, times in enumerate(per):
            for s, value in enumerate(times):
                span = spans.get((k, s))
                if span is not None and not _close(float(value), span[1] - span[0], tol):
                    out.append(f"reported drone {k} sortie {s} time {float(value):.6f}, "
                               f"recomputed {span[1] - span[0]:.6f}")
    return out


def validate(plan: Plan, reported: Mapping[str, Any] | None = None, tol: float = 1e-6) -> Plan:
    """Return the plan if it is valid; otherwise raise PlanValidationError listing every violation."""
    violations = check(plan, reported, tol)
    if violations:
        raise PlanValidationError(violations)
    return plan
