"""The sparse sorties search for large fields (no n x n matrix anywhere).

Every cost below is a sortie's working time as the vehicle flies it: the leg costs plus
each stop's real turn (the mean of the sortie's two directions, ``_kernels/cvrp.py``),
so sorties fill the battery as flown, not as the matrices' 90 degree turns say.

1. Three giant tours: the targets in Hilbert-curve order (local, and O(n log n)), and
   along the rows (``strips.py``), the first row flown either way.
2. Each cut into sorties by the least total work + swaps (``_kernels/split_sparse.py``);
   the best split is the start.
3. Target moves between sorties (relocate, swap, 2-opt*, 2-opt; ``_kernels/cvrp.py``),
   then, until the stop fires: ruin-and-recreate around a random target (reinserted in
   random order, or along the rows or by distance to the base, either way) followed by
   the same local search, kept when the total work + swaps does not grow; a window of
   adjacent sorties along the rows cut anew (``recut``: their targets as they fly or in
   either strip tour's order, split again); every ``RESPLIT_EVERY`` iterations all
   sorties joined into one giant tour and split again (``resplit``, never worse).
4. The sorties assigned to drones by the makespan scheduler (``sorties/schedule.py``),
   then single targets moved from the busiest drone's sorties to other drones' while
   that lowers the makespan (``balance.py``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._kernels import cvrp, frozen
from .._kernels.split_sparse import split_turned, tour_turns
from ..errors import InfeasibleError
from ..mission import Mission
from ..plan import Plan, Route
from ..solvers.base import Progress, ProgressEvent, Result, Stop
from ..sorties.repair import fit_true_times
from ..sorties.schedule import assign, loads
from ..stop import seconds_left
from .balance import balanced
from .costs import SparseCosts, sparse_costs
from .strips import joined, pick_window, row_direction, rows_of, strip_order

# the kernels, typed loosely: they take the solution's arrays splatted
local_search: Any = cvrp.local_search
rebuild: Any = cvrp.rebuild
ruin_recreate: Any = cvrp.ruin_recreate
RTOL = 1e-9
K = 16  # neighbours per target
ACCEPT = 5e-5  # mixed.py: relative worsening of the total accepted at the start (none at the end)
SCHEDULE_EVERY = 50  # iterations between schedules of an improved solution


Turns = tuple[np.ndarray, float, float]
NO_TURNS = (frozen(np.zeros((1, 2))), 0.0, 0.0)  # the kernels' turn arguments without turn terms


def turn_model(mission: Mission, drone: int = 0) -> Turns:
    """The kernels' turn arguments for ``drone`` (``_kernels/cvrp.py``): (xy of the
    targets' flight points with the base's in the last row, the delay of a half turn's
    difference, 1.0 when the return to the base turns too)."""
    d = mission.drones[drone]
    if not d.flies_vehicle:
        return NO_TURNS
    assert d.vehicle is not None
    pts = np.asarray(mission.flight_points, dtype=np.float64)
    xy = frozen(np.ascontiguousarray(np.concatenate([pts[1:, :2], pts[:1, :2]])))
    return xy, float(d.vehicle.SPRAYPLAN_TURN_DELAY), 0.0 if mission.heights is None else 1.0


def hilbert_order(xy: np.ndarray, bits: int = 16) -> np.ndarray:
    """Indices of the points ``xy`` (n, 2) along a Hilbert curve over their bounding box."""
    lo = xy.min(axis=0)
    span = float(max(np.ptp(xy[:, 0]), np.ptp(xy[:, 1]), 1e-12))
    side = (1 << bits) - 1
    x = np.minimum(((xy[:, 0] - lo[0]) / span * side).astype(np.int64), side)
    y = np.minimum(((xy[:, 1] - lo[1]) / span * side).astype(np.int64), side)
    d = np.zeros(len(xy), dtype=np.int64)
    s = 1 << (bits - 1)
    while s > 0:
        rx = ((x & s) > 0).astype(np.int64)
        ry = ((y & s) > 0).astype(np.int64)
        d += s * s * ((3 * rx) ^ ry)
        flip = ry == 0
        swap_xy = flip & (rx == 1)
        x = np.where(swap_xy, side - x, x)
        y = np.where(swap_xy, side - y, y)
        x, y = np.where(flip, y, x), np.where(flip, x, y)
        s >>= 1
    return np.argsort(d, kind="stable")


@dataclass
class Sortied:
    """A solution in the kernels' linked form (see _kernels/cvrp.py)."""

    n: int
    succ: np.ndarray
    pred: np.ndarray
    route: np.ndarray
    pos: np.ndarray
    legc: np.ndarray
    turnc: np.ndarray
    cumw: np.ndarray
    cuml: np.ndarray
    rwork: np.ndarray
    rload: np.ndarray
    rsize: np.ndarray

    def arrays(self) -> tuple[np.ndarray, ...]:
        return (self.succ, self.pred, self.route, self.pos, self.legc, self.turnc, self.cumw,
                self.cuml, self.rwork, self.rload, self.rsize)

    def copy(self) -> Sortied:
        return Sortied(self.n, *(a.copy() for a in self.arrays()))

    def sorties(self) -> list[list[int]]:
        out = []
        for r in range(len(self.rwork)):
            d = self.n + r
            x = int(self.succ[d])
            s = []
            while x != d:
                s.append(x)
                x = int(self.succ[x])
            if s:
                out.append(s)
        return out

    def objective(self, swap: float) -> float:
        return float(self.rwork.sum() + swap * np.count_nonzero(self.rsize))


def linked(n: int, sorties: list[list[int]], spare: int) -> Sortied:
    """The linked form of ``sorties`` over n targets with ``spare`` empty sorties (its
    bookkeeping still to be built by ``_rebuild_all``)."""
    slots = len(sorties) + spare
    size = n + slots
    succ = np.arange(size, dtype=np.int64)
    for r, s in enumerate(sorties):
        d = n + r
        chain = [d, *s, d]
        for a, b in zip(chain[:-1], chain[1:]):
            succ[a] = b
    sol = Sortied(n, succ, np.arange(size, dtype=np.int64), np.zeros(size, dtype=np.int64),
                  np.zeros(size, dtype=np.int64), np.zeros(size), np.zeros(size),
                  np.zeros(size), np.zeros(size), np.zeros(slots), np.zeros(slots),
                  np.zeros(slots, dtype=np.int64))
    return sol


def _rebuild_all(sol: Sortied, dose: np.ndarray, near: np.ndarray, ncost: np.ndarray,
                 base: np.ndarray, turns: Turns | None = None) -> None:
    xy, delay, home = NO_TURNS if turns is None else turns
    for r in range(len(sol.rwork)):
        rebuild(r, sol.n, *sol.arrays(), dose, near, ncost, base, xy, delay, home)



def with_legs(sc: SparseCosts, pairs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Neighbour lists widened by one column that holds the legs ``pairs`` (m, 2) the
    lists miss (target ids), so the kernels know them: (near, cost)."""
    near = np.asarray(sc.near)
    n = near.shape[0]
    a, b = pairs[:, 0], pairs[:, 1]
    known = (near[a] == b[:, None]).any(axis=1) | (near[b] == a[:, None]).any(axis=1)
    a, b = a[~known], b[~known]
    extra = np.full((n, 2), -1, dtype=np.int64)
    cost = np.zeros((n, 2))
    fill = np.zeros(n, dtype=np.int64)
    for x, y in zip(a.tolist(), b.tolist()):
        if fill[x] < 2:
            extra[x, fill[x]] = y
            fill[x] += 1
        elif fill[y] < 2:
            extra[y, fill[y]] = x
            fill[y] += 1
    rows, cols = np.nonzero(extra >= 0)
    if rows.size:
        cost[rows, cols] = sc.legs(rows, extra[rows, cols])
    return (frozen(np.ascontiguousarray(np.concatenate([near, extra], axis=1))),
            frozen(np.ascontiguousarray(np.concatenate([np.asarray(sc.cost), cost], axis=1))))


@dataclass(frozen=True)
class Limits:
    limit: float
    tank: float
    swap: float


def fleet_limits(mission: Mission) -> Limits:
    d = mission.drones[0]
    return Limits(math.inf if d.sortie_limit is None else float(d.sortie_limit),
                  math.inf if d.tank is None else float(d.tank), float(d.swap_time))


def start_sorties(sc: SparseCosts, lim: Limits, m: int, turns: Turns = NO_TURNS
                  ) -> list[list[int]]:
    """The start: splits of three giant tours, along a Hilbert curve and along the rows
    (``strips.strip_order``, the first row flown either way), each by the least total
    work + swaps and, when the drones fly few sorties each, also within shorter limits (more, shorter sorties,
    which even out over the drones); the split whose schedule has the least makespan
    (then total)."""
    pts = np.asarray(sc.mission.flight_points)
    nearest = np.asarray(sc.near)[:, 0]
    tours = (hilbert_order(pts[1:, :2]).astype(np.int64),
             strip_order(pts[1:, :2], nearest, pts[0, :2]),
             strip_order(pts[1:, :2], nearest, pts[0, :2], flip=True))
    best: tuple[float, float, list[list[int]]] | None = None
    for tour in tours:
        for c, share in enumerate(SHARES):
            if c and (best is None or len(best[2]) >= FEW * m or not math.isfinite(lim.limit)):
                break
            try:
                _, cut, dur = split_giant(sc, tour, Limits(lim.limit * share, lim.tank,
                                                           lim.swap), total=True, turns=turns)
            except InfeasibleError:
                break
            total = float(sum(dur)) + lim.swap * len(cut)
            span = max(loads(dur, assign(dur, m, lim.swap), lim.swap))
            if best is None or (span, total) < best[:2]:
                best = (span, total, cut)
    assert best is not None
    return best[2]


SHARES = (1.0, 0.995, 0.99, 0.985, 0.98, 0.975, 0.97, 0.96, 0.95, 0.94, 0.93, 0.92, 0.9)
FEW = 40  # sorties per drone below which the shorter-sortie splits are tried


def split_giant(sc: SparseCosts, tour: np.ndarray, lim: Limits, total: bool = False,
                turns: Turns = NO_TURNS, legs: np.ndarray | None = None) -> Any:
    """The giant tour cut into sorties (least total work + swaps, turn terms included);
    with ``total``, (that total, the sorties, their costs). ``legs``: the legs between
    consecutive targets of the tour (inf: never in one sortie), else from the model."""
    if legs is None:
        legs = sc.legs(tour[:-1], tour[1:]) if len(tour) > 1 else np.zeros(0)
    dose = np.asarray(sc.mission.dose, dtype=np.float64)
    base = np.asarray(sc.base)
    inner, first, last, single = tour_turns(tour, *turns)
    value, starts = split_turned(tour, np.ascontiguousarray(legs), base, dose, inner, first,
                                 last, single, lim.limit, lim.tank, lim.swap, RTOL)
    if not math.isfinite(value):
        raise InfeasibleError("no split of the field into sorties fits the drones' endurance "
                              "and tanks; check the fleet")
    bounds = [*starts.tolist(), len(tour)]
    cut = [tour[a:b].tolist() for a, b in zip(bounds[:-1], bounds[1:])]
    if not total:
        return cut
    # each sortie's work: its legs, base legs and turn terms, as split_turned counts them
    step = np.concatenate([[0.0], np.cumsum(np.where(np.isfinite(legs), legs, 0.0)
                                            + inner[1:])]) if len(tour) > 1 else np.zeros(1)
    dur = []
    for a, b in zip(bounds[:-1], bounds[1:]):
        w = float(base[tour[a]] + base[tour[b - 1]])
        if b - a == 1:
            w += float(single[a])
        else:  # legs a .. b-2 and the inner turns a+1 .. b-2
            w += float(step[b - 1] - step[a] - inner[b - 1] + first[a] + last[b - 1])
        dur.append(w)
    return float(value), cut, dur


def resplit(sol: Sortied, sc: SparseCosts, lim: Limits, turns: Turns, near: np.ndarray,
            ncost: np.ndarray, rank: np.ndarray) -> list[list[int]] | None:
    """The sorties of ``sol`` joined into one giant tour (in the order of their mean
    ``rank``, each from its lower-ranked end) and split again by ``split_turned``, with
    only the legs the kernels know; the new sorties when that lowers the total work +
    swaps, else None. The current cut is one split of that tour, so the result is never
    worse."""
    sorties = sol.sorties()
    if len(sorties) < 2:
        return None
    keys = [float(np.mean(rank[s])) for s in sorties]
    parts = []
    for i in np.argsort(keys, kind="stable").tolist():
        s = sorties[i]
        parts.append(s if rank[s[0]] <= rank[s[-1]] else s[::-1])
    tour = np.asarray([t for s in parts for t in s], dtype=np.int64)
    legs = known_legs(tour, near, ncost)
    value, cut, _ = split_giant(sc, tour, lim, total=True, turns=turns, legs=legs)
    if not value < sol.objective(lim.swap) * (1 - 1e-12):
        return None
    return cut


def known_legs(tour: np.ndarray, near: np.ndarray, ncost: np.ndarray) -> np.ndarray:
    """Costs of the legs tour[q] -> tour[q + 1] that the neighbour lists hold, inf for
    the others."""
    a, b = tour[:-1], tour[1:]
    out = np.full(len(a), np.inf)
    hit = near[a] == b[:, None]
    rows = np.flatnonzero(hit.any(axis=1))
    out[rows] = ncost[a[rows], hit[rows].argmax(axis=1)]
    back = near[b] == a[:, None]
    rows = np.flatnonzero(back.any(axis=1) & ~hit.any(axis=1))
    out[rows] = ncost[b[rows], back[rows].argmax(axis=1)]
    return out


def recut(sol: Sortied, routes: list[int], rank: np.ndarray | None, sc: SparseCosts,
          lim: Limits, turns: Turns, near: np.ndarray, ncost: np.ndarray
          ) -> tuple[float, list[list[int]]] | None:
    """A window of sorties cut anew: their targets in ascending ``rank`` (None: the
    sorties ``routes`` joined in the given order, each as it flies), split by
    ``split_turned`` on the legs the kernels know; (gain in total work + swaps, the
    new sorties) when that gains, else None."""
    tour = joined(sol, routes, rank)
    now = float(sum(sol.rwork[r] for r in routes)) + lim.swap * len(routes)
    try:
        value, cut, _ = split_giant(sc, tour, lim, total=True, turns=turns,
                                    legs=known_legs(tour, near, ncost))
    except InfeasibleError:
        return None
    gain = now - value
    if not gain > 1e-9 * max(1.0, now):
        return None
    return gain, cut


def replace(sol: Sortied, routes: list[int], cut: list[list[int]], rebuild_args: tuple[Any, ...]
            ) -> bool:
    """Sorties ``routes`` of ``sol`` replaced by ``cut`` (in place; more sorties take
    empty slots); False, and nothing changed, when there are too few empty slots."""
    n = sol.n
    slots = list(routes)
    if len(cut) > len(slots):
        spare = [int(r) for r in np.flatnonzero(sol.rsize == 0) if int(r) not in routes]
        if len(spare) < len(cut) - len(slots):
            return False
        slots += spare[:len(cut) - len(slots)]
    for i, r in enumerate(slots):
        d = n + r
        chain = [d, *(cut[i] if i < len(cut) else []), d]
        for x, y in zip(chain[:-1], chain[1:]):
            sol.succ[x] = y
            sol.pred[y] = x
    for r in slots:
        rebuild(r, n, *sol.arrays(), *rebuild_args)
    return True


def schedule(sol: Sortied, m: int, lim: Limits) -> tuple[float, list[list[list[int]]]]:
    """(makespan, sorties per drone): the makespan schedule of the sorties' costs."""
    sorties, dur = [], []
    for r in range(len(sol.rwork)):
        if sol.rsize[r]:
            d = sol.n + r
            x, s = int(sol.succ[d]), []
            while x != d:
                s.append(x)
                x = int(sol.succ[x])
            sorties.append(s)
            dur.append(float(sol.rwork[r]))
    groups = assign(dur, m, lim.swap)
    span = max(loads(dur, groups, lim.swap))
    return span, [[sorties[i] for i in g] for g in groups]


RESPLIT_EVERY = 200  # iterations between re-splits of the current solution
RECUT_SHARE = 0.25  # of the iterations: a window of sorties cut anew (else a ruin)
FINISH_PER_TARGET = 1.5e-4  # s the steps after the search take per target (orchard benchmark)
WINDOW = 6  # sorties either side of a random target, at most, in a window


def search(mission: Mission, *, method: str, stop: Stop, seed: int,
           progress: Progress | None, initial: Plan | None = None) -> Result:
    """Plan a large uniform-fleet mission with sorties; see the module doc. ``initial``
    (a plan of this mission) replaces steps 1-2: its sorties are the start."""
    t0 = time.perf_counter()
    spent = dict.fromkeys(("start", "first search", "ruin", "repair search", "resplit",
                           "recut", "schedule", "finish"), 0.0)  # seconds, where the time goes
    rng = np.random.default_rng(seed)
    mission.check_feasible()
    lim = fleet_limits(mission)
    sc = sparse_costs(mission, 0, K)
    turns = turn_model(mission)
    n = mission.n
    if initial is not None:
        sorties = [list(x) for r in initial.routes for x in r.sorties if len(x)]
    else:
        sorties = start_sorties(sc, lim, mission.m, turns)
    pairs = np.asarray([(a, b) for s in sorties for a, b in zip(s[:-1], s[1:])],
                       dtype=np.int64).reshape(-1, 2)
    near, ncost = with_legs(sc, pairs)
    dose = np.ascontiguousarray(np.asarray(mission.dose, dtype=np.float64))
    base = np.asarray(sc.base)
    spare = max(8, len(sorties) // 10)

    def relinked(ss: list[list[int]]) -> Sortied:
        out = linked(n, ss, spare)
        _rebuild_all(out, dose, near, ncost, base, turns)
        return out

    sol = relinked(sorties)
    args = (dose, near, ncost, base, *turns, lim.limit, lim.tank, lim.swap, RTOL)
    order = rng.permutation(n).astype(np.int64)
    tick = time.perf_counter()
    spent["start"] = tick - t0
    local_search(order, 50 * n, n, *sol.arrays(), *args)
    spent["first search"] = time.perf_counter() - tick
    value = sol.objective(lim.swap)
    best = sol.copy()
    kept = schedule(best, mission.m, lim)  # the best schedule seen (by its makespan)
    history = [(time.perf_counter() - t0, kept[0])]
    last_report = time.perf_counter()
    touched = np.empty(64, dtype=np.int64)
    iteration = 0
    fresh = False  # a better total since the last schedule
    current, cur_value = best, value
    start_value, unplaced, resplits, recuts = value, 0, 0, 0
    xy = np.asarray(mission.flight_points, dtype=np.float64)
    along = np.ascontiguousarray(xy[1:, :2] @ row_direction(xy[1:, :2], np.asarray(sc.near)[:, 0]))
    keys = (along, np.ascontiguousarray(np.hypot(*(xy[1:, :2] - xy[0, :2]).T)))
    rows = rows_of(xy[1:, :2], np.asarray(sc.near)[:, 0], xy[0, :2], len(sorties))
    rank = rows.ranks[0]
    while not stop(history[-1][1]):
        left = seconds_left(stop)
        if left is not None and left <= FINISH_PER_TARGET * n:  # keep time for step 4
            break
        iteration += 1
        if rng.random() < RECUT_SHARE:  # a window of sorties along the rows, cut anew
            tick = time.perf_counter()
            picked, by = pick_window(current, rows, rng, WINDOW)
            cut = recut(current, picked, by, sc, lim, turns, near, ncost)
            if cut is not None and replace(current, picked, cut[1], args[:7]):
                window = np.asarray([t for c in cut[1] for t in c], dtype=np.int64)
                local_search(_around(window, near), 10 * len(window), n,
                             *current.arrays(), *args)
                recuts += 1
                if np.count_nonzero(current.rsize == 0) < 2:
                    current = relinked(current.sorties())
                cur_value = current.objective(lim.swap)
                if cur_value < value * (1 - 1e-12):
                    value, best = cur_value, current
                    fresh = True
            spent["recut"] += time.perf_counter() - tick
            if fresh and iteration % SCHEDULE_EVERY == 0:
                fresh = False
                kept = _record(best, mission.m, lim, kept, history, t0)
            continue
        if iteration % RESPLIT_EVERY == 0:  # the giant tour of the current sorties, cut anew
            tick = time.perf_counter()
            again = resplit(current, sc, lim, turns, near, ncost, rank)
            if again is not None:
                trial = relinked(again)
                local_search(rng.permutation(n).astype(np.int64), 2 * n, n, *trial.arrays(),
                             *args)
                resplits += 1
                current, cur_value = trial, trial.objective(lim.swap)
                if cur_value < value * (1 - 1e-12):
                    value, best = cur_value, trial
                    fresh = True
            spent["resplit"] += time.perf_counter() - tick
        tick = time.perf_counter()
        trial = current.copy()
        size = int(rng.integers(5, 41))
        if touched.shape[0] < size:
            touched = np.empty(size, dtype=np.int64)
        way = int(rng.integers(0, 2 * len(keys) + 1))  # random, or by a key either way
        removed, back = ruin_recreate(int(rng.integers(0, 2**31 - 1)), size, n,
                                      *trial.arrays(), *args, touched, keys[(way - 1) // 2],
                                      0.0 if way == 0 else (1.0 if way % 2 else -1.0))
        tock = time.perf_counter()
        spent["ruin"] += tock - tick
        if back < removed:
            unplaced += 1
            continue
        local_search(_around(touched[:back], near), 10 * size, n, *trial.arrays(), *args)
        v = trial.objective(lim.swap)
        tick = time.perf_counter()
        spent["repair search"] += tick - tock
        # kept when not worse: with many full sorties the moves gain a second or so, and
        # any slack on the total lets the current solution drift above the best for good
        if v <= cur_value * (1 + 1e-12):
            if np.count_nonzero(trial.rsize == 0) < 2:  # keep empty sorties for the ruin
                trial = relinked(trial.sorties())
            current, cur_value = trial, v
            if v < value * (1 - 1e-12):
                value, best = v, trial
                fresh = True
        if fresh and iteration % SCHEDULE_EVERY == 0:  # by count: same seed, same plan
            fresh = False
            tick = time.perf_counter()
            kept = _record(best, mission.m, lim, kept, history, t0)
            now = time.perf_counter()
            spent["schedule"] += now - tick
            if now - last_report >= 0.5:
                last_report = now
                if progress is not None:
                    progress(ProgressEvent(method, iteration, now - t0, history[-1][1],
                                           stop.fraction()))
    tick = time.perf_counter()
    got = balanced(best.copy(), mission.m, lim.swap, lim.limit, lim.tank, dose, near, ncost,
                   base, RTOL, turns=turns)
    if got[0] < kept[0] * (1 - 1e-12):
        kept = got
        history.append((time.perf_counter() - t0, got[0]))
    per_drone = kept[1]
    # flown in the quicker direction, each sortie within its battery by the real turns
    plan = flown_schedule(fit_true_times(Plan.from_sorties(mission, per_drone).oriented()),
                          lim.swap)
    spent["finish"] = time.perf_counter() - tick
    return Result(plan=plan, method=method, seed=seed, runtime=0.0, iterations=iteration,
                  history=history, stats={"phase": "large-field sorties",
                                          "sorties": sum(len(s) for s in per_drone),
                                          "total_work": value, "start_work": start_value,
                                          "unplaced": unplaced, "resplits": resplits,
                                          "recuts": recuts,
                                          "seconds": spent})


def flown_schedule(plan: Plan, swap: float) -> Plan:
    """``plan`` with its sorties assigned to the drones again (``schedule.assign``) on the
    times they are flown (the search scheduled them on the mean of their two directions);
    the plan itself when that is not shorter. One drone type: any drone flies a sortie
    in the same time."""
    sorties = [s for r in plan.routes for s in r.sorties]
    if len(sorties) <= plan.mission.m:
        return plan
    dur = [sum(plan.sortie_time(0, s)) for s in sorties]
    groups = assign(dur, plan.mission.m, swap)
    if not max(loads(dur, groups, swap)) < plan.metrics.makespan * (1 - 1e-12):
        return plan
    routes = tuple(Route(k, tuple(sorties[i] for i in g)) for k, g in enumerate(groups))
    return plan.derived(routes, plan.lower_bound, plan.info)


def _record(best: Sortied, m: int, lim: Limits, kept: tuple[float, Any],
            history: list[tuple[float, float]], t0: float) -> tuple[float, Any]:
    """The schedule of ``best`` when its makespan beats ``kept``'s (then in the history)."""
    got = schedule(best, m, lim)
    if got[0] < kept[0] * (1 - 1e-12):
        history.append((time.perf_counter() - t0, got[0]))
        return got
    return kept


def _around(targets: np.ndarray, near: np.ndarray) -> np.ndarray:
    """The targets and their neighbours, each once, in a fixed order."""
    k = min(near.shape[1], 8)
    rows = near[targets, :k].ravel()
    ids = np.concatenate([targets, rows[rows >= 0]])
    _, first = np.unique(ids, return_index=True)
    return np.ascontiguousarray(ids[np.sort(first)])
