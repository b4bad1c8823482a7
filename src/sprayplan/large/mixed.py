"""The sparse path for mixed fleets and for fleets without limits (no n x n matrix).

Drones are grouped into *types*: equal motion class (``Drone.motion_key``), sortie limit,
tank and swap time. Leg costs come per motion class from ``costs.sparse_costs`` (the one
``Mission`` leg-time model).

1. Shares: the targets in Hilbert-curve order (with limits also along the rows, from the
   base out and from the far side in: whichever parts finish first) are cut into one
   contiguous part per type,
   sized so that the types finish together: each part is split into the sorties its type
   can fly (``split_turned``: least total work + swaps, each stop charged its turn as
   flown, as ``solve.py`` does; of the part's targets in that order or along their rows,
   ``strips.py``, whichever totals less; without limits into as many routes as the type
   has drones, the longest as short as possible) and scheduled on its drones, and the
   sizes are moved towards equal makespans for a few rounds (after the first, each
   type's split tries only the order that won the first). A target a type cannot fly
   (out of its range, over its tank) goes to a type that can.
2. Each part's sorties are improved by the target moves of ``_kernels/cvrp.py``
   evaluated with the type's costs, turns and limits (on the part's own neighbour lists), then,
   until the stop fires, by ruin-and-recreate on a part (drawn by its size), kept when
   its total does not grow, and (with limits) windows of its sorties cut anew along its
   rows (``windows.py``).
3. With limits, the sorties of every type are assigned to all drones, each sortie timed
   on every type that can fly it (``sorties/schedule_mixed.py``); at the end each type's
   drones are evened out by single-target moves between their sorties
   (``balanced_types``), then targets move between drones of any two types, a cut piece
   of a sortie of the busiest drone flown as a new sortie within the receiving type's
   limits (``type_moves.py``), and each type is balanced again. Without limits each
   drone flies one route of its type; every few iterations a part's routes are joined
   and cut again (min-max), which never lengthens the longest.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._kernels import frozen
from .._kernels.split_routes import fewest_routes
from .._kernels.split_sparse import split_turned, tour_turns
from ..errors import InfeasibleError
from ..mission import Mission
from ..plan import Plan
from ..solvers.base import Progress, ProgressEvent, Result, Stop
from ..sorties.schedule import assign, loads
from ..sorties.schedule_mixed import assign_mixed
from .balance import balanced
from .costs import SparseCosts, pair_costs, sparse_costs
from .solve import (
    ACCEPT,
    NO_TURNS,
    RECUT_SHARE,
    RTOL,
    SCHEDULE_EVERY,
    K,
    Sortied,
    Turns,
    _around,
    _rebuild_all,
    hilbert_order,
    linked,
    local_search,
    rebuild,
    ruin_recreate,
    turn_model,
    with_legs,
)
from .strips import Rows, rows_of, strip_order
from .type_moves import type_moves
from .windows import recut_window

WAYS = (0, 1, 2)  # a part's orders its split tries (``best_split``)
SHARE_ROUNDS = 6  # rounds of part sizes towards equal makespans
RECUT_EVERY = 200  # iterations between min-max re-cuts of a part (no limits)
SWEEP = 500  # targets per local-search window (no limits)
MEMO_MAX = 200_000  # sorties' costs on other motion classes kept between schedules


@dataclass(frozen=True)
class DroneType:
    """Drones that fly and carry alike: indices, a representative, limits, swap."""

    drones: tuple[int, ...]
    rep: int
    limit: float  # sortie working time (inf: none)
    tank: float  # litres (inf: none)
    swap: float


def drone_types(mission: Mission) -> list[DroneType]:
    """The fleet's types, in order of their first drone."""
    seen: dict[Any, list[int]] = {}
    for k, d in enumerate(mission.drones):
        seen.setdefault((d.motion_key, d.sortie_limit, d.tank, d.swap_time), []).append(k)
    out = []
    for ks in seen.values():
        d = mission.drones[ks[0]]
        out.append(DroneType(tuple(ks), ks[0],
                             math.inf if d.sortie_limit is None else float(d.sortie_limit),
                             math.inf if d.tank is None else float(d.tank), float(d.swap_time)))
    return out


def capable(mission: Mission, kinds: list[DroneType]) -> np.ndarray:
    """(types, n) bool: which type can fly a sortie to each target alone."""
    out = np.zeros((len(kinds), mission.n), dtype=bool)
    for t, kd in enumerate(kinds):
        ok = np.asarray(mission.dose) <= kd.tank * (1 + RTOL)
        if math.isfinite(kd.limit):
            ok &= mission.round_trip_time(kd.rep) <= kd.limit * (1 + RTOL) + RTOL
        out[t] = ok
    return out


@dataclass
class Part:
    """One type's targets (global ids, in local order) and its solution on them."""

    kind: DroneType
    ids: np.ndarray
    near: np.ndarray  # local ids, -1 where the neighbour is another part's
    ncost: np.ndarray
    base: np.ndarray
    dose: np.ndarray
    limit: float  # the working-time limit the kernels keep (the route bound without limits)
    sol: Sortied
    turns: Turns = NO_TURNS  # the kernels' turn arguments in local ids (``part_turns``)

    def args(self) -> tuple[Any, ...]:
        return (self.dose, self.near, self.ncost, self.base, *self.turns, self.limit,
                self.kind.tank, self.kind.swap, RTOL)

    def sorties(self) -> list[list[int]]:
        return [self.ids[np.asarray(s, dtype=np.int64)].tolist() for s in self.sol.sorties()]


def _local(sc: SparseCosts, ids: np.ndarray, pairs: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(near, ncost, base) of the targets ``ids`` in local ids: the neighbour lists kept
    where they stay inside, widened by two columns for the legs ``pairs`` (local ids, one
    row each) the lists miss."""
    n = sc.mission.n
    local = np.full(n, -1, dtype=np.int64)
    local[ids] = np.arange(len(ids))
    near = local[np.asarray(sc.near)[ids]]
    ncost = np.where(near >= 0, np.asarray(sc.cost)[ids], 0.0)
    size = len(ids)
    extra = np.full((size, 2), -1, dtype=np.int64)
    cost = np.zeros((size, 2))
    if pairs.size:
        a, b = pairs[:, 0], pairs[:, 1]
        known = (near[a] == b[:, None]).any(axis=1) | (near[b] == a[:, None]).any(axis=1)
        fill = np.zeros(size, dtype=np.int64)
        for x, y in zip(a[~known].tolist(), b[~known].tolist()):
            for u, v in ((x, y), (y, x)):
                if fill[u] < 2:
                    extra[u, fill[u]] = v
                    fill[u] += 1
                    break
        rows, cols = np.nonzero(extra >= 0)
        if rows.size:
            cost[rows, cols] = sc.legs(ids[rows], ids[extra[rows, cols]])
    return (frozen(np.ascontiguousarray(np.concatenate([near, extra], axis=1))),
            frozen(np.ascontiguousarray(np.concatenate([ncost, cost], axis=1))),
            frozen(np.ascontiguousarray(np.asarray(sc.base)[ids])))


def part_turns(mission: Mission, kd: DroneType, ids: np.ndarray) -> Turns:
    """The kernels' turn arguments (``solve.turn_model``) of type ``kd`` on the targets
    ``ids`` in local ids (their points, then the base's); none for a type without limits
    (its routes are cut min-max on the matrices' costs)."""
    if math.isinf(kd.limit) and math.isinf(kd.tank):
        return NO_TURNS
    xy, delay, home = turn_model(mission, kd.rep)
    if delay == 0.0:
        return NO_TURNS
    ids = np.asarray(ids, dtype=np.int64)
    return frozen(np.ascontiguousarray(np.concatenate([xy[ids], xy[-1:]]))), delay, home


def _legs(sc: SparseCosts, tour: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(sc.legs(tour[:-1], tour[1:])) if len(tour) > 1 \
        else np.zeros(0)


@dataclass(frozen=True)
class Split:
    """A part's targets cut into sorties: the sorties, each one's work, and the work
    limit they keep."""

    sorties: list[np.ndarray]
    work: np.ndarray
    limit: float


def _cut(starts: np.ndarray, tour: np.ndarray, legs: np.ndarray, base: np.ndarray,
         limit: float, terms: tuple[np.ndarray, ...] | None = None) -> Split:
    """The sorties starting at ``starts`` and their work; ``terms``: ``tour_turns``'s
    (inner, first, last, single) turn terms of the tour, None for none."""
    bounds = np.asarray([*starts.tolist(), len(tour)], dtype=np.int64)
    a, b = bounds[:-1], bounds[1:]
    if terms is None:
        path = np.concatenate([[0.0], np.cumsum(legs)])
        work = base[tour[a]] + path[b - 1] - path[a] + base[tour[b - 1]]
    else:  # as split_turned counts: legs a .. b-2, inner turns a+1 .. b-2, the ends'
        inner, first, last, single = terms
        path = np.concatenate([[0.0], np.cumsum(legs + inner[1:])])
        work = base[tour[a]] + base[tour[b - 1]] + np.where(
            b - a == 1, single[a], path[b - 1] - path[a] - inner[b - 1] + first[a]
            + last[b - 1])
    return Split([tour[x:y] for x, y in zip(a.tolist(), b.tolist())], work, limit)


def split_part(sc: SparseCosts, tour: np.ndarray, kd: DroneType, dose: np.ndarray,
               routes: int | None) -> Split:
    """The targets ``tour`` (global ids, in order) cut into sorties of type ``kd`` (least
    total work + swaps), or with ``routes`` into at most that many routes with the
    longest as short as the bisection finds."""
    if len(tour) == 0:
        return Split([], np.zeros(0), kd.limit)
    legs = _legs(sc, tour)
    base = np.asarray(sc.base)
    if routes is None and math.isinf(kd.limit) and math.isinf(kd.tank):
        routes = len(kd.drones)  # a type without limits: one route per drone
    if routes is None:  # each stop's turn as flown (``part_turns``)
        xy, delay, home = part_turns(sc.mission, kd, tour)
        terms = tour_turns(np.arange(len(tour), dtype=np.int64), xy, delay, home)
        got = split_turned(tour, legs, base, dose, *terms, kd.limit, kd.tank, kd.swap, RTOL)
        if not math.isfinite(got[0]):
            raise InfeasibleError("no split of the field into sorties fits the drones' "
                                  "endurance and tanks; check the fleet")
        return _cut(got[1], tour, legs, base, kd.limit, terms)
    bpos = np.ascontiguousarray(base[tour])
    hi = float(bpos[0] + legs.sum() + bpos[-1])
    lo = float(2 * bpos.max())
    best = fewest_routes(legs, bpos, hi, RTOL)[1]
    for _ in range(60):
        if hi - lo <= 1e-7 * hi:
            break
        mid = 0.5 * (lo + hi)
        count, starts = fewest_routes(legs, bpos, mid, RTOL)
        if 0 < count <= routes:
            hi, best = mid, starts
        else:
            lo = mid
    return _cut(best, tour, legs, base, hi * (1 + RTOL))


def _span(split: Split, kd: DroneType, single: bool) -> float:
    """The makespan of a split's sorties on the type's own drones."""
    if not split.sorties:
        return 0.0
    dur = split.work.tolist()
    if single:
        return max(dur)
    return max(loads(dur, assign(dur, len(kd.drones), kd.swap), kd.swap))


def shares(mission: Mission, kinds: list[DroneType], costs: list[SparseCosts],
           tour: np.ndarray, single: bool) -> tuple[float, list[np.ndarray]]:
    """(the longest type's makespan, the parts): the tour cut into one contiguous part
    per type, sized towards equal makespans (see the module doc); targets a type cannot
    fly go to the first type that can."""
    ok = capable(mission, kinds)
    dose = np.asarray(mission.dose, dtype=np.float64)
    n = len(tour)
    speed = np.asarray([mission.drones[kd.rep].speed for kd in kinds])
    want = np.asarray([len(kd.drones) for kd in kinds], dtype=np.float64) * speed
    best: tuple[float, list[np.ndarray]] = (math.inf, [])
    ways: list[tuple[int, ...]] = [WAYS] * len(kinds)  # after the first round: its winner
    for _ in range(SHARE_ROUNDS):
        edges = np.rint(np.concatenate([[0.0], np.cumsum(want / want.sum())]) * n).astype(int)
        owner = np.zeros(n, dtype=np.int64)
        for t in range(len(kinds)):
            owner[edges[t]:edges[t + 1]] = t
        bad = ~ok[owner, tour]
        if bad.any():  # to the first type that can fly it
            owner[bad] = np.argmax(ok[:, tour[bad]], axis=0)
        parts = [tour[owner == t] for t in range(len(kinds))]
        splits = [best_split(costs[t], parts[t], kd, dose, single, ways[t])
                  for t, kd in enumerate(kinds)]
        ways = [(way,) for _, way in splits]
        spans = np.asarray([_span(got, kd, single) for (got, _), kd in zip(splits, kinds)])
        if spans.max() < best[0]:
            best = (float(spans.max()), parts)
        sizes = np.asarray([len(p) for p in parts], dtype=np.float64)
        if len(kinds) == 1 or spans.max() <= 0:
            break
        rate = np.where(spans > 0, sizes / np.maximum(spans, 1e-12), want / want.sum() * n)
        want = 0.5 * want / want.sum() + 0.5 * rate / rate.sum()
    return best


def start_tours(mission: Mission, sc: SparseCosts, single: bool) -> list[np.ndarray]:
    """The giant tours whose cuts into parts the start tries: along a Hilbert curve and,
    with limits, along the rows (``strips.strip_order``) from the base outwards and from
    the far side in (the first type then takes the far rows: the fleet's first drones'
    type, the T40s of a T40 + T20P fleet, fly the long radial legs)."""
    pts = np.asarray(mission.flight_points)
    out = [hilbert_order(pts[1:, :2]).astype(np.int64)]
    if not single:
        rows = strip_order(pts[1:, :2], np.asarray(sc.near)[:, 0], pts[0, :2])
        out += [rows, np.ascontiguousarray(rows[::-1])]
    return out


def best_split(sc: SparseCosts, ids_in_order: np.ndarray, kd: DroneType,
               dose_all: np.ndarray, single: bool, ways: tuple[int, ...] = (0, 1, 2)
               ) -> tuple[Split, int]:
    """(split, way): ``split_part`` of the targets in the given order (way 0) or, for a
    type with limits, along their rows (``strips.strip_order``, the first row flown one
    way, 1, or the other, 2), whichever of ``ways`` totals less work + swaps."""
    limited = not (single or (math.isinf(kd.limit) and math.isinf(kd.tank))
                   or len(ids_in_order) < 2)
    if not limited or 0 in ways:
        got, way = split_part(sc, ids_in_order, kd, dose_all,
                              len(kd.drones) if single else None), 0
        if not limited:
            return got, way  # routes cut min-max: the given order
    else:
        got, way = Split([], np.zeros(0), kd.limit), -1
    xy, nn, start = _inside(sc, ids_in_order)
    for w, flip in ((1, False), (2, True)):
        if w not in ways:
            continue
        rows = ids_in_order[strip_order(xy, nn, start, flip)]
        other = split_part(sc, rows, kd, dose_all, None)
        if way < 0 or _total(other, kd) < _total(got, kd) * (1 - 1e-12):
            got, way = other, w
    return got, way


def build_part(sc: SparseCosts, ids_in_order: np.ndarray, kd: DroneType,
               dose_all: np.ndarray, single: bool, rng: np.random.Generator) -> Part:
    """A part's sorties from its best split (``best_split``), improved by the local
    search."""
    got = best_split(sc, ids_in_order, kd, dose_all, single)[0]
    return _part(sc, kd, ids_in_order, got.sorties, got.limit, single, rng)


def _total(split: Split, kd: DroneType) -> float:
    return float(split.work.sum()) + kd.swap * len(split.sorties)


def _inside(sc: SparseCosts, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(points, nearest, base point) of the targets ``ids`` as ``strip_order`` takes them:
    each one's nearest other target among ``ids`` (local indices; a nearest target
    outside them: the nearest inside)."""
    pts = np.asarray(sc.mission.flight_points)
    xy = pts[1:, :2][ids]
    nearest = np.asarray(sc.near)[ids, 0]
    local = np.full(sc.mission.n, -1, dtype=np.int64)
    local[ids] = np.arange(len(ids))
    nn = np.where(nearest >= 0, local[np.maximum(nearest, 0)], -1)
    if (nn < 0).any():
        nn = _nearest_inside(xy, nn)
    return xy, nn, pts[0, :2]


def _nearest_inside(xy: np.ndarray, nn: np.ndarray) -> np.ndarray:
    """``nn`` with each -1 replaced by the index of that point's nearest other point."""
    from scipy.spatial import cKDTree

    out = nn.copy()
    miss = np.flatnonzero(out < 0)
    _, j = cKDTree(xy).query(xy[miss], k=2)
    out[miss] = j[:, 1]
    return out


def _part(sc: SparseCosts, kd: DroneType, ids: np.ndarray, chunks: list[np.ndarray],
          limit: float, single: bool, rng: np.random.Generator) -> Part:
    local = np.full(sc.mission.n, -1, dtype=np.int64)
    local[ids] = np.arange(len(ids))
    sorties = [local[c].tolist() for c in chunks if len(c)]
    pairs = np.asarray([(a, b) for s in sorties for a, b in zip(s[:-1], s[1:])],
                       dtype=np.int64).reshape(-1, 2)
    near, ncost, base = _local(sc, ids, pairs)
    dose = frozen(np.ascontiguousarray(np.asarray(sc.mission.dose, dtype=np.float64)[ids]))
    spare = len(kd.drones) - len(sorties) if single else max(8, len(sorties) // 10)
    sol = linked(len(ids), sorties, max(0, spare))
    part = Part(kd, ids, near, ncost, base, dose, limit, sol, part_turns(sc.mission, kd, ids))
    _rebuild(part)
    order = rng.permutation(len(ids)).astype(np.int64)
    if not single:  # long routes make each move dear: the search sweeps them (SWEEP)
        local_search(order, 50 * len(ids), len(ids), *sol.arrays(), *part.args())
    return part


def part_rows(sc: SparseCosts, part: Part) -> Rows:
    """The part's ``strips.Rows`` (its targets' nearest neighbours inside it)."""
    xy, nn, start = _inside(sc, part.ids)
    return rows_of(xy, nn, start, int(np.count_nonzero(part.sol.rsize)))


def _rebuild(part: Part) -> None:
    s = part.sol
    for r in range(len(s.rwork)):
        rebuild(r, s.n, *s.arrays(), part.dose, part.near, part.ncost, part.base, *part.turns)


def durations(mission: Mission, kinds: list[DroneType], costs: list[SparseCosts],
              sorties: list[list[int]], own: list[int], work: list[float],
              load: list[float], memo: dict[Any, float] | None = None) -> np.ndarray:
    """(sorties, types): each sortie's working time on each type (inf: it cannot fly it).
    A sortie's own type gives ``work``; another motion class costs its legs anew (kept in
    ``memo`` by class and sortie)."""
    out = np.full((len(sorties), len(kinds)), np.inf)
    classes: dict[Any, np.ndarray] = {}
    memo = {} if memo is None else memo
    if len(memo) > MEMO_MAX:
        memo.clear()
    for t, kd in enumerate(kinds):
        key = mission.drones[kd.rep].motion_key
        if key not in classes:
            w = np.asarray(work, dtype=np.float64).copy()
            foreign = []
            for s in range(len(sorties)):
                if mission.drones[kinds[own[s]].rep].motion_key != key:
                    got = memo.get((key, tuple(sorties[s])))
                    if got is None:
                        foreign.append(s)
                    else:
                        w[s] = got
            if foreign:
                nodes = [np.r_[0, np.asarray(sorties[s]) + 1, 0] for s in foreign]
                a = np.concatenate([x[:-1] for x in nodes])
                b = np.concatenate([x[1:] for x in nodes])
                c = pair_costs(mission, kd.rep, a, b)
                cuts = np.cumsum([0, *[len(x) - 1 for x in nodes]])
                w[foreign] = np.add.reduceat(c, cuts[:-1])
                for s in foreign:
                    memo[(key, tuple(sorties[s]))] = float(w[s])
            classes[key] = w
        w = classes[key]
        fits = (w <= kd.limit * (1 + RTOL) + RTOL) & \
            (np.asarray(load) <= kd.tank * (1 + RTOL) + RTOL)
        out[fits, t] = w[fits]
    return out


def schedule(mission: Mission, kinds: list[DroneType], costs: list[SparseCosts],
             parts: list[Part], single: bool, memo: dict[Any, float] | None = None
             ) -> tuple[float, list[list[list[int]]]]:
    """(makespan, sorties per drone) of the parts' sorties (``memo``: see ``durations``)."""
    per_drone: list[list[list[int]]] = [[] for _ in range(mission.m)]
    if single:
        span = 0.0
        for p in parts:
            s = p.sol
            routes = [r for r in range(len(s.rwork)) if s.rsize[r]]
            for k, r in zip(p.kind.drones, routes):
                per_drone[k] = [p.ids[np.asarray(_walk(s, r), dtype=np.int64)].tolist()]
                span = max(span, float(s.rwork[r]))
        return span, per_drone
    sorties, own, work, load = [], [], [], []
    for t, p in enumerate(parts):
        s = p.sol
        for r in range(len(s.rwork)):
            if s.rsize[r]:
                sorties.append(p.ids[np.asarray(_walk(s, r), dtype=np.int64)].tolist())
                own.append(t)
                work.append(float(s.rwork[r]))
                load.append(float(s.rload[r]))
    dur = durations(mission, kinds, costs, sorties, own, work, load, memo)
    kind = np.zeros(mission.m, dtype=np.int64)
    for t, kd in enumerate(kinds):
        kind[list(kd.drones)] = t
    swap = np.asarray([d.swap_time for d in mission.drones], dtype=np.float64)
    groups = assign_mixed(dur, kind, swap)
    span = 0.0
    for k, g in enumerate(groups):
        per_drone[k] = [sorties[i] for i in g]
        span = max(span, float(dur[g, kind[k]].sum()) + swap[k] * max(0, len(g) - 1))
    return span, per_drone


def _walk(s: Sortied, r: int) -> list[int]:
    d = s.n + r
    x, out = int(s.succ[d]), []
    while x != d:
        out.append(x)
        x = int(s.succ[x])
    return out


def recut(part: Part, sc: SparseCosts, rng: np.random.Generator) -> Part | None:
    """The part's routes joined (each turned to meet the next) and cut again into at most
    as many routes, the longest as short as possible; None when that is no shorter."""
    s = part.sol
    routes = [_walk(s, r) for r in range(len(s.rwork)) if s.rsize[r]]
    if len(routes) < 2:
        return None
    tour: list[int] = []
    for r in routes:
        g = part.ids[np.asarray(r, dtype=np.int64)]
        if tour and len(g) > 1:
            last = np.asarray([tour[-1], tour[-1]])
            c = sc.legs(last, np.asarray([g[0], g[-1]]))
            if c[1] < c[0]:
                g = g[::-1]
        tour.extend(g.tolist())
    now = float(s.rwork[s.rsize > 0].max())
    kd = part.kind
    dose = np.asarray(sc.mission.dose, dtype=np.float64)
    got = split_part(sc, np.asarray(tour, dtype=np.int64), kd, dose, len(kd.drones))
    if got.limit >= now * (1 - 1e-9):
        return None
    return _part(sc, kd, part.ids, got.sorties, got.limit, True, rng)


def search(mission: Mission, *, method: str, stop: Stop, seed: int,
           progress: Progress | None, initial: Plan | None = None) -> Result:
    """Plan a large mission with a mixed fleet or without limits; see the module doc.
    ``initial`` (a plan of this mission) gives the parts: each drone's targets go to its
    type."""
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    mission.check_feasible()
    kinds = drone_types(mission)
    single = not mission.has_limits
    costs = [sparse_costs(mission, kd.rep, K) for kd in kinds]
    tours = start_tours(mission, costs[0], single)
    tour = tours[0]
    if initial is not None:
        where = np.full(mission.n, -1, dtype=np.int64)
        of = {k: t for t, kd in enumerate(kinds) for k in kd.drones}
        for r in initial.routes:
            for x in r.sorties:
                where[np.asarray(x, dtype=np.int64)] = of[r.drone]
        groups = [tour[where[tour] == t] for t in range(len(kinds))]
    else:
        # the tour whose parts finish first (their types' own schedules)
        groups = min((shares(mission, kinds, costs, t, single) for t in tours),
                     key=lambda got: got[0])[1]
    dose = np.asarray(mission.dose, dtype=np.float64)
    parts = [build_part(costs[t], groups[t], kd, dose, single, rng)
             for t, kd in enumerate(kinds)]
    memo: dict[Any, float] = {}
    kept = schedule(mission, kinds, costs, parts, single, memo)
    done = finished(mission, kinds, costs, kept, single)  # the best plan, as returned
    history = [(time.perf_counter() - t0, done[0])]

    def offer(got: tuple[float, list[list[list[int]]]], now: float) -> None:
        """A schedule of the parts: kept when shorter, and its finished plan when that
        is shorter than the best."""
        nonlocal kept, done
        if got[0] < kept[0] * (1 - 1e-12):
            kept = got
            fin = finished(mission, kinds, costs, got, single)
            if fin[0] < done[0] * (1 - 1e-12):
                done = fin
                history.append((now - t0, fin[0]))

    values = [p.sol.objective(p.kind.swap) for p in parts]
    weights = np.asarray([max(1, len(p.ids)) for p in parts], dtype=np.float64)
    weights /= weights.sum()
    touched = np.empty(64, dtype=np.int64)
    rows = [None if single or len(p.ids) < 2 else part_rows(costs[t], p)
            for t, p in enumerate(parts)]
    iteration, fresh, last_report = 0, False, time.perf_counter()
    recuts, start_work = 0, sum(values)
    while not stop(history[-1][1]):
        iteration += 1
        t = int(rng.choice(len(parts), p=weights)) if len(parts) > 1 else 0
        p = parts[t]
        n_t = len(p.ids)
        got_rows = rows[t]
        if got_rows is not None and rng.random() < RECUT_SHARE:
            if recut_window(p, got_rows, rng):
                recuts += 1
                v = p.sol.objective(p.kind.swap)
                fresh = fresh or v < values[t] * (1 - 1e-12)
                values[t] = v
            if fresh and iteration % SCHEDULE_EVERY == 0:
                fresh = False
                offer(schedule(mission, kinds, costs, parts, single, memo),
                      time.perf_counter())
            continue
        if single and iteration % RECUT_EVERY == 0:
            got = recut(p, costs[t], rng)
            if got is not None:
                parts[t] = p = got
                values[t] = got.sol.objective(p.kind.swap)
                fresh = True
        if n_t < 2:
            continue
        if single and iteration % 2:  # sweep on a window of the targets
            lo = int(rng.integers(0, n_t))
            window = np.roll(np.arange(n_t, dtype=np.int64), -lo)[:SWEEP]
            local_search(window, SWEEP, n_t, *p.sol.arrays(), *p.args())
            v = p.sol.objective(p.kind.swap)
            fresh = fresh or v < values[t] * (1 - 1e-12)
            values[t] = v
            continue
        trial = p.sol.copy()
        no_key = np.zeros(n_t)  # reinsertion in random order
        size = min(int(rng.integers(5, 41)), n_t)
        if touched.shape[0] < size:
            touched = np.empty(size, dtype=np.int64)
        removed, back = ruin_recreate(int(rng.integers(0, 2**31 - 1)), size, n_t,
                                      *trial.arrays(), *p.args(), touched, no_key, 0.0)
        if back < removed:
            continue
        local_search(_around(touched[:back], p.near), 10 * size, n_t, *trial.arrays(),
                     *p.args())
        v = trial.objective(p.kind.swap)
        # threshold acceptance: a little worse is kept early on, nothing worse at the end
        f = stop.fraction()
        slack = ACCEPT * (1.0 - (0.0 if f is None else min(1.0, f)))
        if v <= values[t] * (1 + slack + 1e-12):
            if not single and np.count_nonzero(trial.rsize == 0) < 2:
                trial = _relinked(p, trial)
            fresh = fresh or v < values[t] * (1 - 1e-12)
            p.sol, values[t] = trial, v
        if fresh and iteration % SCHEDULE_EVERY == 0:
            fresh = False
            got2 = schedule(mission, kinds, costs, parts, single, memo)
            now = time.perf_counter()
            offer(got2, now)
            if progress is not None and now - last_report >= 0.5:
                last_report = now
                progress(ProgressEvent(method, iteration, now - t0, history[-1][1],
                                       stop.fraction()))
    offer(schedule(mission, kinds, costs, parts, single, memo), time.perf_counter())
    plan = Plan.from_sorties(mission, done[1])
    return Result(plan=plan, method=method, seed=seed, runtime=0.0, iterations=iteration,
                  history=history,
                  stats={"phase": "large-field routes" if single else
                         "large-field mixed-fleet sorties",
                         "types": len(kinds), "sorties": sum(len(s) for s in done[1]),
                         "start_work": start_work, "total_work": sum(values),
                         "recuts": recuts})


def finished(mission: Mission, kinds: list[DroneType], costs: list[SparseCosts],
             got: tuple[float, list[list[list[int]]]], single: bool
             ) -> tuple[float, list[list[list[int]]]]:
    """A schedule (makespan, sorties per drone) as returned: with limits, each type's
    drones balanced (``balanced_types``), then targets moved between the types
    (``type_moves``) and each type balanced again, the shortest of these kept."""
    if single:
        return got
    out = got
    cands = [balanced_types(mission, kinds, costs, got[1])]
    if len(kinds) > 1:  # targets between the types, then each type balanced again
        moved = type_moves(mission, kinds, costs, min(got, cands[0], key=lambda c: c[0])[1])
        cands += [moved, balanced_types(mission, kinds, costs, moved[1])]
    for c in cands:
        if c[0] < out[0] * (1 - 1e-12):
            out = c
    return out


def balanced_types(mission: Mission, kinds: list[DroneType], costs: list[SparseCosts],
                   per_drone: list[list[list[int]]]) -> tuple[float, list[list[list[int]]]]:
    """(makespan, sorties per drone): each type's drones balanced by single-target moves
    between their sorties (``balance.balanced`` on the type's costs and its drones' own
    schedule, on neighbour lists within these sorties), kept per type when its longest
    drone gets shorter. Every drone timed on its type."""
    n = mission.n
    dose = np.asarray(mission.dose, dtype=np.float64)
    out = [list(x) for x in per_drone]
    span = 0.0
    for t, kd in enumerate(kinds):
        ks = list(kd.drones)
        sorties = [list(x) for k in ks for x in per_drone[k] if len(x)]
        if not sorties:
            continue
        sc = costs[t]
        pairs = np.asarray([(a, b) for x in sorties for a, b in zip(x[:-1], x[1:])],
                           dtype=np.int64).reshape(-1, 2)
        near, ncost = with_legs(sc, pairs)
        mine = np.zeros(n, dtype=bool)
        mine[[u for x in sorties for u in x]] = True
        near = frozen(np.ascontiguousarray(np.where(mine[np.maximum(near, 0)] & (near >= 0), near, -1)))
        turns = turn_model(mission, kd.rep)
        base = np.asarray(sc.base)
        sol = linked(n, sorties, 0)
        _rebuild_all(sol, dose, near, ncost, base, turns)
        at, now, groups = 0, 0.0, []  # the type's longest drone as scheduled
        for k in ks:
            c = len([x for x in per_drone[k] if len(x)])
            if c:
                now = max(now, float(sol.rwork[at:at + c].sum()) + kd.swap * (c - 1))
            groups.append(list(range(at, at + c)))
            at += c
        if len(sorties) > len(ks):
            got = balanced(sol, len(ks), kd.swap, kd.limit, kd.tank, dose, near, ncost, base,
                           RTOL, turns=turns, groups=groups)
            if got[0] < now * (1 - 1e-12):
                now = got[0]
                for k, g in zip(ks, got[1]):
                    out[k] = g
        span = max(span, now)
    return span, out


def _relinked(part: Part, sol: Sortied) -> Sortied:
    """``sol`` relinked with fresh empty sorties for the ruin."""
    sorties = sol.sorties()
    fresh = linked(len(part.ids), sorties, max(8, len(sorties) // 10))
    _rebuild(Part(part.kind, part.ids, part.near, part.ncost, part.base, part.dose,
                  part.limit, fresh, part.turns))
    return fresh
