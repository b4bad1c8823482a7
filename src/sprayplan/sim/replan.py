"""Re-planning in flight: the targets left, the drones left, where they are, what they hold.

Input: the current time ``t``, the targets not yet sprayed (``pool``) and one
:class:`Start` per drone still flying or at the base (its position, when it is free to
go, its battery and tank, its drain factor, and what it was going to fly: the warm start).
Output: a :class:`Replan` with, for each drone, an open first sortie from where it is
(airborne drones; possibly empty: straight home) and closed sorties from the base, each
after a battery swap, minimising the completion time (the latest landing).

How:

1. Targets no drone left can reach from the base with a fresh battery (its endurance less
   reserve, over its drain factor) or carry are **unserved**, and reported.
2. A drone in the air whose battery cannot serve any target and get home with its
   reserve **flies home first** (in the model, it starts at the base after a swap).
3. **Warm start**: each drone keeps its planned targets in order; orphans (a failed
   drone's, an aborted spray) are put in by **regret insertion** (the target whose best
   and second-best drone differ most goes first, at its cheapest place).
4. **Local search**: the memetic solver's granular local search
   (``_kernels/local_search.py``) on an augmented cost matrix: one virtual start node per
   drone, first on its route, whose arcs cost the drone's ready time plus its real leg
   time from where it is. Then ruin-and-recreate rounds (remove a target and its nearest
   neighbours, regret-insert them, local search) while the latency budget lasts.
5. Each drone's target order is cut into sorties by an exact dynamic programme over its
   battery and tank (``sorties.split.split_drone``) with the matrices' leg times (a 90° turn
   at every stop). The cut is then timed as it is flown (``flown_works``: the route times,
   ``Mission.route_leg_times``, with the real turn at each stop from the drone's heading);
   if a sortie breaks its battery by them, the cut is made again on leg times that bound
   every real one (``upper_times``: the largest turn, 180°, at every stop that can turn),
   which every sortie then fits by its real times too. The reported finish is the flown one.

The local search sees one route per drone (no battery limit); the sortie cut and the
candidate comparison in step 4 use the flown times.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .._kernels.local_search import local_search
from .._kernels.routes import refresh_route
from ..mission import Mission
from ..motion import turns as vehicle_turns
from ..motion.model import MEAN_TURN_DEG
from ..routing import neighbour_lists
from ..sorties.split import split_drone
from . import fleet_view as fv

LS_CHUNK = 300  # local-search moves between two looks at the clock
MEMO_MAX = 20_000  # drone cuts remembered over the rounds of one re-plan
RTOL = 1e-9


@dataclass
class Start:
    """One drone as the re-planner sees it.

    node: where it will be at ``ready`` (0 = the base, target i = i + 1), or None for a
        point in the air (``point``). At the base (node 0) the drone is ready with a full
        battery and tank (the caller has put any swap before ``ready``).
    battery: seconds of nominal endurance left at ``ready`` (inf: unlimited).
    tank: litres left at ``ready`` (inf: unlimited).
    factor: battery drain factor (1 = as planned).
    sequence: the targets it was going to spray, in order (the warm start).
    idle_end: when it is done if it gets no more work (airborne: its landing).
    heading: the heading it flies at ``ready`` (degrees from north; None: not known), which
        fixes the turn at its first stop.
    """

    drone: int
    ready: float
    node: int | None
    point: np.ndarray
    battery: float
    tank: float
    factor: float = 1.0
    sequence: list[int] = field(default_factory=list)
    idle_end: float = 0.0
    heading: float | None = None

    @property
    def airborne(self) -> bool:
        return self.node != 0


@dataclass
class DronePlan:
    """What one drone flies from its start: ``first`` (airborne drones: the targets of the
    open sortie it is on, maybe none), then ``sorties`` from the base, a swap before each
    (for a drone at the base, none before its first)."""

    drone: int
    first: list[int]
    sorties: list[list[int]]
    finish: float  # landing of its last sortie (absolute seconds)
    home_first: bool = False

    @property
    def targets(self) -> list[int]:
        return self.first + [x for s in self.sorties for x in s]


@dataclass
class Replan:
    t: float
    plans: list[DronePlan]
    unserved: list[int]
    makespan: float  # latest landing over the drones (absolute seconds)
    latency: float = 0.0
    rounds: int = 0
    moves: int = 0


# the re-planner ----------------------------------------------------------------------------
class _Problem:
    """The re-plan as arrays: compact node ids 0 (base), 1..p (targets), p+1.. (starts)."""

    def __init__(self, mission: Mission, t: float, starts: list[Start], served: list[int],
                 allowed: np.ndarray, home_first: list[bool]) -> None:
        self.mission = mission
        self.t = t
        self.starts = starts
        self.served = served
        self.p = p = len(served)
        self.a = a = len(starts)
        ref = starts[0].drone
        t_ref = mission.time_matrix(ref)
        tau = mission.node_spray_time
        nodes = np.concatenate([[0], np.asarray(served, dtype=np.int64) + 1]).astype(np.int64)
        self.nodes = nodes
        phi = 0.5 * (t_ref[0, :] - t_ref[:, 0])  # leg times = symmetric part + phi_j - phi_i
        size = p + 1 + a
        cost = np.full((size, size), 1e12)
        cost[: p + 1, : p + 1] = np.asarray(mission.cost_matrix(ref))[np.ix_(nodes, nodes)]
        self.rows: list[np.ndarray] = []
        for r, s in enumerate(starts):
            row = start_row(mission, s)
            self.rows.append(row)
            d = mission.drones[s.drone]
            if home_first[r]:
                base = mission.time_matrix(s.drone)[0]
                off = s.ready + float(row[0]) + fv.swap_time(d) - t
                crow = off + base[nodes] - phi[nodes] + 0.5 * tau[nodes]
            else:
                crow = (s.ready - t) + row[nodes] - phi[nodes] + 0.5 * tau[nodes]
            # an empty route: an airborne drone flies home, one at the base is done
            crow[0] = s.ready - t + float(row[0]) if s.airborne else max(s.idle_end - t, 0.0)
            i = p + 1 + r
            cost[i, : p + 1] = crow
            cost[: p + 1, i] = crow
            cost[i, i] = 0.0
        cost.setflags(write=False)  # as the mission's matrices: the kernels compile once for both
        self.cost = cost
        self.allowed = allowed  # (a, p + 1) bool: drone r may serve compact node x
        k = min(16, max(p - 1, 0))
        neigh = np.zeros((size, k), dtype=np.int64)
        if p >= 2 and k > 0:
            neigh[: p + 1] = neighbour_lists(np.ascontiguousarray(cost[: p + 1, : p + 1]), k)
        self.neigh = neigh
        self.memo: dict[tuple[int, tuple[int, ...]], tuple[float, list[int], list[list[int]]]] = {}

    def route_cost(self, route: list[int]) -> float:
        r = np.asarray(route, dtype=np.int64)
        return float(self.cost[r[:-1], r[1:]].sum())

    # regret insertion ----------------------------------------------------------------------
    def insert(self, routes: list[list[int]], orphans: list[int]) -> None:
        """Regret-2 insertion of ``orphans`` into ``routes`` (lists [start, ..., 0])."""
        if not orphans:
            return
        left = np.asarray(orphans, dtype=np.int64)
        a = len(routes)
        rcost = np.array([self.route_cost(r) for r in routes])
        best_d = np.full((a, len(left)), np.inf)
        best_q = np.zeros((a, len(left)), dtype=np.int64)

        def refresh(r: int) -> None:
            route = np.asarray(routes[r], dtype=np.int64)
            u, v = route[:-1], route[1:]
            delta = self.cost[u][:, left] + self.cost[left][:, v].T - self.cost[u, v][:, None]
            q = np.argmin(delta, axis=0)
            best_d[r] = np.where(self.allowed[r, left], delta[q, np.arange(len(left))], np.inf)
            best_q[r] = q

        for r in range(a):
            refresh(r)
        alive = np.ones(len(left), dtype=bool)
        for _ in range(len(left)):
            score = rcost[:, None] + best_d
            score[:, ~alive] = np.inf
            order = np.sort(score, axis=0)
            b1 = order[0]
            b2 = order[1] if a > 1 else np.full(len(left), np.inf)
            with np.errstate(invalid="ignore"):
                regret = np.where(np.isfinite(b2), b2 - b1, 1e15)
            regret = np.where(np.isfinite(b1) & alive, regret, -np.inf)
            if not np.isfinite(regret).any():
                break  # nothing can be placed (cannot happen: served targets are reachable)
            cand = np.flatnonzero(regret == regret.max())
            j = int(cand[np.argmin(b1[cand])])
            r = int(np.argmin(score[:, j]))
            q = int(best_q[r, j])
            routes[r].insert(q + 1, int(left[j]))
            rcost[r] = self.route_cost(routes[r])
            alive[j] = False
            refresh(r)

    # local search --------------------------------------------------------------------------
    def arrays(self, routes: list[list[int]]) -> tuple[np.ndarray, ...]:
        a, size = self.a, self.cost.shape[0]
        arr = np.zeros((a, self.p + 2), dtype=np.int64)
        lens = np.zeros(a, dtype=np.int64)
        pre = np.zeros((a, self.p + 2))
        rcost = np.zeros(a)
        route_of = np.full(size, -1, dtype=np.int64)
        pos = np.zeros(size, dtype=np.int64)
        for r, route in enumerate(routes):
            arr[r, : len(route)] = route
            lens[r] = len(route) - 2
            refresh_route(self.cost, arr, lens, pre, rcost, route_of, pos, r)
        return arr, lens, pre, rcost, route_of, pos

    def improve(self, routes: list[list[int]], rng: np.random.Generator, deadline: float) -> int:
        """Local search in place; returns the moves made."""
        if self.p < 2:
            return 0
        arr, lens, pre, rcost, route_of, pos = self.arrays(routes)
        order = rng.permutation(np.arange(1, self.p + 1, dtype=np.int64))
        moves = 0
        while True:
            made = local_search(self.cost, self.neigh, arr, lens, pre, rcost, route_of, pos,
                                order, math.inf, LS_CHUNK)
            moves += made
            if made < LS_CHUNK or time.perf_counter() >= deadline:
                break
        for r in range(self.a):
            routes[r] = [int(v) for v in arr[r, : lens[r] + 2]]
        return moves

    # exact evaluation ----------------------------------------------------------------------
    def split(self, routes: list[list[int]], home_first: list[bool]) -> list[DronePlan]:
        mission = self.mission
        tau = mission.hold_time
        dose = fv.dose(mission)
        out = []
        for r, s in enumerate(self.starts):
            d = mission.drones[s.drone]
            seq = [self.served[v - 1] for v in routes[r][1:-1]]
            key = (r, tuple(seq))
            if key in self.memo:  # a route the rounds left as it was: the same cut
                finish, first, sorties = self.memo[key]
                out.append(DronePlan(s.drone, list(first), [list(x) for x in sorties], finish,
                                     home_first[r]))
                continue
            e, res = fv.endurance(d), fv.reserve(d)
            usable = (e - res) / s.factor
            usable0 = 0.0 if home_first[r] else (s.battery - res) / s.factor
            limits = (usable0, s.tank, usable, fv.tank(d), fv.swap_time(d))
            finish, first, sorties = split_drone(
                mission.time_matrix(s.drone), tau, dose, seq, self.rows[r], s.ready,
                s.airborne, *limits)
            if d.flies_vehicle:  # time the cut as flown; cut again on bounding times if needed
                w0, ws = flown_works(mission, s, first, sorties)
                if not _fit(first, w0, ws, usable0, usable):
                    first, sorties = _upper_cut(mission, s, seq, self.rows[r], *limits)
                    w0, ws = flown_works(mission, s, first, sorties)
                finish = _finish(s, w0, ws, fv.swap_time(d))
            if not seq:
                finish = s.idle_end if not s.airborne else finish
            if len(self.memo) < MEMO_MAX:
                self.memo[key] = (finish, list(first), [list(x) for x in sorties])
            out.append(DronePlan(s.drone, first, sorties, finish, home_first[r]))
        return out


def start_row(mission: Mission, s: Start) -> np.ndarray:
    """Leg times from the drone's start to every node (n + 1,)."""
    if s.node is not None:
        return np.asarray(mission.time_matrix(s.drone)[s.node])
    d = mission.drones[s.drone]
    return np.asarray(d.travel_time(np.asarray(s.point)[None, :], mission.flight_points))


# flown times -------------------------------------------------------------------------------
def flown_works(mission: Mission, s: Start, first: list[int], sorties: list[list[int]]
                ) -> tuple[float, list[float]]:
    """Working seconds (flight + hover) of what ``s`` flies, as the simulator flies it:
    (its open sortie from the start home, 0 for a drone at the base; each closed sortie).

    The route times (``Mission.route_leg_times``) of one path through it all (a take-off
    forgets the heading): from a node the first leg turns from ``s.heading``; from a
    point in the air (paper legs) the leg to the first target, or home, is straight.
    """
    k = s.drone
    hold = mission.node_spray_time
    path: list[int] = []
    lead = 0.0
    if s.airborne and s.node is not None:
        path = [s.node]
    elif s.airborne:
        row = start_row(mission, s)
        lead = float(row[first[0] + 1] + hold[first[0] + 1] if first else row[0])
    if s.airborne:
        path += [x + 1 for x in first] + [0]
    for so in sorties:
        if not path:
            path = [0]
        path += [x + 1 for x in so] + [0]
    nodes = np.asarray(path, dtype=np.int64)
    heading = s.heading if s.airborne and s.node is not None else None
    legs = mission.route_leg_times(k, nodes, heading) if len(nodes) > 1 else np.zeros(0)
    work = legs + hold[nodes[1:]]
    sizes = [len(so) + 1 for so in sorties]
    if s.airborne:
        n_open = len(first) + (1 if s.node is not None else 0)
        sizes.insert(0, n_open)
    bounds = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    csum = np.concatenate([[0.0], np.cumsum(work)])
    parts = (csum[bounds[1:]] - csum[bounds[:-1]]).tolist()
    if not s.airborne:
        return 0.0, parts
    return lead + parts[0], parts[1:]


def _fit(first: list[int], w0: float, ws: list[float], usable0: float, usable: float) -> bool:
    ok = all(w <= usable * (1 + RTOL) + RTOL for w in ws)
    return ok and (not first or w0 <= usable0 * (1 + RTOL) + RTOL)


def _finish(s: Start, w0: float, ws: list[float], swap: float) -> float:
    """Landing of the last sortie: the open one, then a swap before each closed one (for a
    drone at the base, none before its first)."""
    pays = len(ws) if s.airborne else max(len(ws) - 1, 0)
    return s.ready + w0 + math.fsum(ws) + swap * pays


def upper_times(mission: Mission, drone: int, nodes: np.ndarray) -> np.ndarray:
    """Leg times among ``nodes`` (node ids) that no flown leg exceeds: the matrix's plus the
    most a turn can add (180° against the matrix's 90°) on every leg that can start with a
    known turn (it moves horizontally and does not leave the base; a straight-leg return to
    the base has none)."""
    t = np.asarray(mission.time_matrix(drone))[np.ix_(nodes, nodes)]
    return t + _turn_mask(mission, nodes[:, None], nodes[None, :]) * _most(mission, drone)


def _turn_mask(mission: Mission, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """1 where a leg a -> b (node ids, broadcast) can start with a known turn, else 0."""
    a, b = np.broadcast_arrays(np.asarray(a, dtype=np.int64), np.asarray(b, dtype=np.int64))
    p = mission.flight_points
    moving = np.hypot(p[b, 0] - p[a, 0], p[b, 1] - p[a, 1]) > vehicle_turns.HORIZONTAL_EPS
    can = moving & (a != 0)
    if mission.heights is None:
        can &= b != 0
    return can.astype(np.float64)


def _upper_cut(mission: Mission, s: Start, seq: list[int], row: np.ndarray, usable0: float,
               tank0: float, usable: float, cap: float, swap: float
               ) -> tuple[list[int], list[list[int]]]:
    """``split_drone`` over ``upper_times`` (on the nodes of ``seq`` alone): every sortie
    it makes fits its battery by its flown times. A single-target sortie's bound is its
    flown time, so the cut exists whenever each target fits a sortie of its own."""
    nodes = np.concatenate([[0], np.asarray(seq, dtype=np.int64) + 1])
    times = upper_times(mission, s.drone, nodes)
    row_c = np.asarray(row)[nodes]
    if s.airborne and s.node is not None:  # its first leg turns from its heading
        row_c = row_c + _turn_mask(mission, np.full(len(nodes), s.node), nodes) \
            * _most(mission, s.drone)
    tau = np.asarray(mission.hold_time)[seq]
    dose = fv.dose(mission)[seq]
    _, first, sorties = split_drone(times, tau, dose, list(range(len(seq))), row_c, s.ready,
                                    s.airborne, usable0, tank0, usable, cap, swap)
    return [seq[i] for i in first], [[seq[i] for i in so] for so in sorties]


def _fits_one(mission: Mission, s: Start, pool: list[int], idx: np.ndarray,
              usable0: float) -> bool:
    """Whether an airborne start can still serve one target of ``pool`` (node ids
    ``idx + 1``) on its battery: the open sortie to it and home as flown
    (``flown_works``: the turn from ``s.heading`` at its node, the real turn home), within
    ``usable0`` seconds and its tank. The matrices' 90° times, less and plus the most a turn
    saves or adds, settle most targets; the ones between are timed as flown."""
    tm = mission.time_matrix(s.drone)
    tau = mission.hold_time
    row = start_row(mission, s)
    lim = usable0 * (1 + RTOL) + RTOL
    cap = fv.dose(mission)[idx] <= s.tank * (1 + RTOL) + RTOL
    ninety = row[idx + 1] + tau[idx] + tm[idx + 1, 0]
    if not mission.drones[s.drone].flies_vehicle or s.node is None:
        # from a point in the air the leg out is straight, and flown_works times it so
        return bool(((ninety <= lim) & cap).any())
    at = np.full_like(idx, s.node)
    home = np.zeros_like(idx)
    most = _most(mission, s.drone)
    hi = ninety + (_turn_mask(mission, at, idx + 1) + _turn_mask(mission, idx + 1, home)) * most
    if ((hi <= lim) & cap).any():
        return True
    lo = ninety - mission.turn_savings(s.drone, at, idx + 1) \
        - mission.turn_savings(s.drone, idx + 1, home)
    for j in np.flatnonzero((lo <= lim) & cap):
        if flown_works(mission, s, [pool[int(j)]], [])[0] <= lim:
            return True
    return False


def _most(mission: Mission, drone: int) -> float:
    """The most a turn adds to a leg's matrix time (180° against 90°), s."""
    d = mission.drones[drone]
    v = d.vehicle
    if v is None or not d.flies_vehicle:
        return 0.0
    return float(v.SPRAYPLAN_TURN_DELAY * (180.0 - MEAN_TURN_DEG) / 180.0)


def _key(plans: list[DronePlan]) -> tuple[float, float]:
    fin = [p.finish for p in plans]
    return (max(fin), math.fsum(fin)) if fin else (0.0, 0.0)


def replan(mission: Mission, t: float, starts: list[Start], pool: list[int], *,
           budget: float = 0.5, rounds: int = 1000, seed: int = 0) -> Replan:
    """A new plan for ``pool`` from ``starts`` at time ``t`` (see the module doc).

    ``budget`` caps the wall time in seconds (the local search and the ruin-and-recreate
    rounds stop when it is spent); ``rounds`` caps the ruin-and-recreate rounds, so the
    same seed gives the same result whenever the budget does not bind.
    """
    t_start = time.perf_counter()
    deadline = t_start + budget
    pool = sorted(set(int(x) for x in pool))
    if not starts:
        return Replan(t, [], pool, t, time.perf_counter() - t_start)
    rng = np.random.default_rng(seed)
    tau = mission.hold_time
    dose = fv.dose(mission)
    idx = np.asarray(pool, dtype=np.int64)
    reach = np.zeros((len(starts), len(pool)), dtype=bool)
    home_first = []
    for r, s in enumerate(starts):
        d = mission.drones[s.drone]
        tm = mission.time_matrix(s.drone)
        e, res = fv.endurance(d), fv.reserve(d)
        usable = (e - res) / s.factor
        trip = tm[0, idx + 1] + tau[idx] + tm[idx + 1, 0]
        if d.flies_vehicle:  # as flown: the leg out has no known turn, the leg back 180°
            trip = trip + _turn_mask(mission, idx + 1, np.zeros_like(idx)) * _most(mission,
                                                                                  s.drone)
        reach[r] = (trip <= usable * (1 + RTOL) + RTOL) & (dose[idx] <= fv.tank(d) * (1 + RTOL))
        hf = False
        if s.airborne and len(pool) and math.isfinite(s.battery):
            hf = not _fits_one(mission, s, pool, idx, (s.battery - res) / s.factor)
        home_first.append(hf)
    can = [bool(c) for c in np.atleast_1d(reach.any(axis=0)).tolist()]
    served = [x for x, c in zip(pool, can, strict=True) if c]
    unserved = [x for x, c in zip(pool, can, strict=True) if not c]
    allowed = np.ones((len(starts), len(served) + 1), dtype=bool)
    allowed[:, 1:] = reach[:, np.asarray(can, dtype=bool)]
    prob = _Problem(mission, t, starts, served, allowed, home_first)
    compact = {x: i + 1 for i, x in enumerate(served)}
    # warm start: the planned orders, then regret insertion of the orphans
    routes: list[list[int]] = []
    placed: set[int] = set()
    for r, s in enumerate(starts):
        seq = []
        for x in s.sequence:
            c = compact.get(int(x))
            if c is not None and c not in placed and allowed[r, c]:
                seq.append(c)
                placed.add(c)
        routes.append([prob.p + 1 + r, *seq, 0])
    prob.insert(routes, [c for c in range(1, prob.p + 1) if c not in placed])
    moves = prob.improve(routes, rng, deadline)
    routes = _reach_repair(prob, routes)
    best_routes = [list(r) for r in routes]
    best = prob.split(best_routes, home_first)
    best_key = _key(best)
    done = 0
    p = prob.p
    while done < rounds and p >= 2 and time.perf_counter() < deadline:
        done += 1
        cand = [list(r) for r in best_routes]
        u = int(rng.integers(1, p + 1))
        size = int(rng.integers(2, max(3, min(15, p // 6)) + 1))
        drop = {u, *(int(v) for v in prob.neigh[u, : size - 1])}
        cand = [[v for v in r if v not in drop or v > p or v == 0] for r in cand]
        prob.insert(cand, sorted(drop))
        moves += prob.improve(cand, rng, deadline)
        cand = _reach_repair(prob, cand)
        plans = prob.split(cand, home_first)
        key = _key(plans)
        if key < best_key:
            best_routes, best, best_key = cand, plans, key
    return Replan(t, best, unserved, best_key[0], time.perf_counter() - t_start, done, moves)


def _reach_repair(prob: _Problem, routes: list[list[int]]) -> list[list[int]]:
    """Move targets the local search gave to a drone that cannot reach them elsewhere."""
    bad = []
    for r, route in enumerate(routes):
        keep = [v for v in route[1:-1] if prob.allowed[r, v]]
        bad += [v for v in route[1:-1] if not prob.allowed[r, v]]
        routes[r] = [route[0], *keep, 0]
    prob.insert(routes, bad)
    return routes
