"""The sorties phase of the solve pipeline: what turns single-sortie search into plans that
fly several sorties per drone, when batteries, tanks or a mixed fleet need them.

``solve`` runs a method's single-sortie search, then this phase (``plan``), in one of
three kinds the method declares (``SORTIES``):

- ``"search"``: when ``needs_sorties``, or when the method finds no single-sortie plan
  within the endurance, (1) the method plans the mission with every endurance, reserve
  and tank removed (and, for a mixed fleet, every drone flying like the fastest one),
  until half of the budget (``Stop.fraction``); its tours, taken around the base by
  angle, make a short giant tour; (2) an iterated local search on the giant tour: decode
  it with the optimal contiguous multi-sortie split (``split_tour``: sorties, runs of
  sorties per drone, each drone's endurance less reserve, tank and swap times), 2-opt
  every sortie, move and swap whole sorties between drones (``rebalance``); then perturb
  the giant tour rebuilt from the best plan's sorties (a segment reversal, or a chunk of
  1-3 targets moved next to a near neighbour) and decode again, keeping the change when
  the makespan does not grow;
- ``"per-drone"``: in the same cases, the method plans the relaxed mission and each
  drone's tour (its sector) is cut into the sorties that drone can fly (``split_each``);
- ``"order"``: the method's target order (``stats["order"]``) is also split into sorties
  whenever the mission has limits or a mixed fleet, and the better plan is kept (the
  single-sortie one on ties).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable

import numpy as np

from ..errors import InfeasibleError
from ..mission import Mission
from ..plan import Plan
from ..routing import bearings, mean_angle, neighbour_lists
from ..solvers.base import NoSingleSortie, Progress, ProgressEvent, Result, Stop, Throttle
from .moves import improve_sorties, rebalance
from .split import FleetArrays, Sorties, fleet_arrays, split_each, split_tour, working_times

SingleSolver = Callable[[Mission, Stop], Plan]


def needs_sorties(mission: Mission) -> bool:
    """True when one sortie per drone may not do: a mixed fleet, a tank some route could
    overflow, or at least one drone's worth of work beyond m sorties' endurance."""
    from ..bounds import bounds, sorties_needed, total_work_bound

    if not mission.uniform_fleet:
        return True
    if not mission.has_limits:
        return False
    total = mission.total_dose
    if any(d.tank is not None and total > d.tank for d in mission.drones):
        return True
    # the bounds solve() computed (cut short on a large field under a time limit) if cached
    return sorties_needed(mission, total_work_bound(bounds(mission, math.inf), mission)) > mission.m


def relaxed(mission: Mission) -> Mission:
    """The mission with unlimited batteries and tanks, every drone flying like the fastest."""
    fastest = max(mission.drones, key=lambda d: d.speed)
    free = dataclasses.replace(fastest, endurance=None, reserve=0.0, tank=None, swap_time=0.0)
    return mission.replace(drones=tuple(free for _ in mission.drones))


class _Phase:
    """Stops when the outer criterion fires or its fraction reaches ``until``; every call
    is passed on, so iteration counters advance across phases."""

    def __init__(self, outer: Stop, until: float) -> None:
        self.outer = outer
        self.until = until

    def __call__(self, best: float) -> bool:
        if self.outer(best):
            return True
        f = self.outer.fraction()
        return f is not None and f >= self.until

    def fraction(self) -> float | None:
        f = self.outer.fraction()
        return None if f is None else min(1.0, f / self.until)


def giant_from(mission: Mission, groups: list[list[int]]) -> np.ndarray:
    """Target groups (tours or sorties) joined in angular order of their mean direction."""
    ang = bearings(mission)
    keyed = [(mean_angle(ang[g]), g) for g in groups if g]
    keyed.sort(key=lambda x: x[0])
    return np.asarray([t for _, g in keyed for t in g], dtype=np.int64)


def decode(mission: Mission, fa: FleetArrays, giant: np.ndarray) -> tuple[float, Sorties]:
    value, sorties = split_tour(mission, giant, fa)
    if not math.isfinite(value):
        return math.inf, []
    sorties = rebalance(mission, improve_sorties(mission, sorties, fa), fa)
    return max(working_times(mission, fa, sorties)), sorties


def _perturb(giant: np.ndarray, near: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    n = len(giant)
    g = giant.copy()
    if n < 4:
        rng.shuffle(g)
        return g
    if rng.random() < 0.5:
        i = int(rng.integers(0, n - 1))
        j = min(n, i + 2 + int(rng.integers(0, max(2, min(60, n // 4)))))
        g[i:j] = g[i:j][::-1]
        return g
    size = int(rng.integers(1, 4))
    i = int(rng.integers(0, n - size + 1))
    chunk = g[i:i + size].copy()
    rest = np.concatenate([g[:i], g[i + size:]])
    anchor = int(near[chunk[0], int(rng.integers(0, near.shape[1]))])
    where = np.flatnonzero(rest == anchor)
    if where.size == 0:
        return g
    q = int(where[0]) + 1
    if rng.random() < 0.5:
        chunk = chunk[::-1]
    return np.concatenate([rest[:q], chunk, rest[q:]])


def search(
    mission: Mission,
    *,
    method: str,
    single: SingleSolver,
    stop: Stop,
    seed: int,
    progress: Progress | None,
    initial: Plan | None,
) -> Result:
    """Run both phases; ``single(relaxed_mission, stop)`` is the single-sortie planner."""
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    mission.check_feasible()
    fa = fleet_arrays(mission)
    if initial is not None:
        starts = [giant_from(mission, [list(s) for r in initial.routes for s in r.sorties])]
    else:
        tours = single(relaxed(mission), _Phase(stop, 0.5)).tours
        starts = [giant_from(mission, tours), np.asarray([t for tr in tours for t in tr])]
    best_value, best = math.inf, []
    best_giant = starts[0]
    for g in starts:
        value, sorties = decode(mission, fa, g)
        if value < best_value:
            best_value, best, best_giant = value, sorties, g
    if not best:
        raise InfeasibleError("no multi-sortie split of the planned tours fits the drones' "
                              "endurance and tanks; check the fleet")
    k = min(8, mission.n - 1)
    # target ids of each target's nearest targets
    near = neighbour_lists(np.asarray(fa.costs[0]), k)[1:] - 1 if k > 0 else \
        np.zeros((mission.n, 1), dtype=np.int64)
    history = [(time.perf_counter() - t0, best_value)]
    iteration = 0
    due = Throttle()
    while not stop(best_value):
        iteration += 1
        giant = _perturb(giant_from(mission, [s for ss in best for s in ss]) if iteration % 2
                         else best_giant, near, rng)
        value, sorties = decode(mission, fa, giant)
        if value <= best_value * (1 + 1e-12):
            if value < best_value * (1 - 1e-12):
                history.append((time.perf_counter() - t0, value))
            best_value, best, best_giant = value, sorties, giant
        now = time.perf_counter() - t0
        if progress is not None and due(now):
            progress(ProgressEvent(method, iteration, now, best_value, stop.fraction()))
    plan = Plan.from_sorties(mission, best)
    return Result(plan=plan, method=method, seed=seed, runtime=0.0, iterations=iteration,
                  history=history, stats={"phase": "multi-sortie",
                                          "sorties": sum(len(s) for s in best)})


def split_relaxed(
    mission: Mission, method: str, run_relaxed: Callable[[Mission], Result],
) -> Result:
    """For the sector-style methods: plan the relaxed mission with ``run_relaxed``, then
    cut each drone's tour (its sector) into the sorties that drone can fly, optimally for
    that order (``split_each``). Sectors stay whole: no sortie moves between drones."""
    mission.check_feasible()
    res = run_relaxed(relaxed(mission))
    sorties = _fly_tours(mission, res.plan.tours)
    plan = Plan.from_sorties(mission, sorties)
    return Result(plan=plan, method=method, seed=res.seed, runtime=0.0,
                  iterations=res.iterations, history=res.history,
                  stats={**res.stats, "phase": "relaxed tours split into sorties",
                         "relaxed_makespan": res.plan.metrics.makespan,
                         "sorties": sum(len(s) for s in sorties)})


def _fly_tours(mission: Mission, tours: list[list[int]]) -> Sorties:
    """Each tour cut into sorties for the drone of its index; in a mixed fleet where that
    drone cannot carry or reach some of its targets, the tours go to the drones that can
    fly them (the assignment least in total), and failing that the tours, joined, are
    split over the whole fleet (``decode``)."""
    try:
        return split_each(mission, tours)
    except InfeasibleError:
        pass
    from scipy.optimize import linear_sum_assignment

    m = mission.m
    value = np.full((m, m), np.inf)
    cut: dict[tuple[int, int], Sorties] = {}
    for t, tour in enumerate(tours):
        for k in range(m):
            order = [list(tour) if q == k else [] for q in range(m)]
            try:
                mine = split_each(mission, order)
            except InfeasibleError:
                continue
            cut[t, k] = mine
            value[t, k] = max(working_times(mission, fleet_arrays(mission), mine))
    finite = np.isfinite(value)
    if finite.any(axis=1).all():
        rows, cols = linear_sum_assignment(np.where(finite, value, 1e18))
        if all(finite[r, c] for r, c in zip(rows, cols)):
            out: Sorties = [[] for _ in range(m)]
            for r, c in zip(rows, cols):
                out[int(c)] = cut[int(r), int(c)][int(c)]
            return out
    best, sorties = decode(mission, fleet_arrays(mission), giant_from(mission, tours))
    if not math.isfinite(best):
        raise InfeasibleError("no drone assignment or split of the planned tours fits the "
                              "drones' endurance and tanks; try the memetic method")
    return sorties


# the method's single-sortie search: (mission, stop, initial) -> Result
SingleRun = Callable[[Mission, "Stop | None", "Plan | None"], Result]
KINDS = ("search", "per-drone", "order")


def plan(
    kind: str,
    mission: Mission,
    *,
    method: str,
    single: SingleRun,
    stop: Stop | None,
    seed: int,
    progress: Progress | None,
    initial: Plan | None,
) -> Result:
    """Plan ``mission`` with the single-sortie search ``single`` and the sorties phase
    ``kind`` (see the module doc)."""
    if kind == "order":
        return _order(mission, method, single, stop, seed, progress, initial)
    if kind not in KINDS:
        raise ValueError(f"unknown sorties phase {kind!r}")

    def sorties() -> Result:
        if kind == "search":
            assert stop is not None, "the sorties search needs a stopping criterion"
            return search(mission, method=method,
                          single=lambda rm, phase: single(rm, phase, None).plan,
                          stop=stop, seed=seed, progress=progress, initial=initial)
        return split_relaxed(mission, method, lambda rm: single(rm, stop, None))

    if needs_sorties(mission):
        return sorties()
    try:
        return single(mission, stop, initial)
    except NoSingleSortie:
        if not mission.has_limits:
            raise
    # no single-sortie plan within the endurance: fly more sorties instead
    return sorties()


def _order(mission: Mission, method: str, single: SingleRun, stop: Stop | None, seed: int,
           progress: Progress | None, initial: Plan | None) -> Result:
    res: Result | None = None
    failure = ""
    try:
        res = single(mission, stop, initial)
        order = np.asarray(res.stats["order"], dtype=np.int64)
        value = float(res.stats["single_sortie"])  # type: ignore[arg-type]
    except NoSingleSortie as exc:
        if exc.order is None:
            raise
        order, value, failure = np.asarray(exc.order, dtype=np.int64), math.inf, str(exc)
    single_value = value
    chosen: Sorties | None = None
    if mission.has_limits or not mission.uniform_fleet:
        fa = fleet_arrays(mission)
        multi_value, multi = split_tour(mission, order, fa)
        if math.isfinite(multi_value):
            multi = rebalance(mission, improve_sorties(mission, multi, fa), fa)
            multi_value = max(working_times(mission, fa, multi))
            if multi_value < value * (1 - 1e-9):
                value, chosen = multi_value, multi
    if not math.isfinite(value):
        raise InfeasibleError(failure)
    if progress is not None:
        progress(ProgressEvent(method, 1, 0.0, value, 1.0))
    if chosen is None:
        assert res is not None
        return res
    return Result(plan=Plan.from_sorties(mission, chosen), method=method, seed=seed,
                  runtime=0.0, iterations=1, history=[(0.0, value)],
                  stats={"order": order.tolist(), "single_sortie": single_value})
