"""The memetic min-max solver: giant tours, exact split, granular local search, diversity.

After the hybrid genetic searches for the min-max mTSP (Mahmoudinazlou & Kwon 2023; He &
Hao 2022) and HGS (Vidal): every individual is a giant tour (an order of all targets);
it is cut into m routes by the exact min-max split, the routes are improved by the local
search in ``_kernels/local_search.py`` on the objective (makespan, total), and the
improved routes, joined in angular order around the base, become its giant tour again.
Children come from order crossover of two parents picked by binary tournament on a
biased fitness (rank by objective plus rank by diversity, the broken-pairs distance to
the closest members). The population is trimmed back to ``population`` members when it
reaches ``population + generation``; it restarts from scratch after ``restart_after``
children without a new best (``restart_small`` iterations on fields below ``ils_from``;
the best is kept, and the kicks go on from it).

After each local search, or-3opt (``_kernels/oropt.py``: a segment of any length moved
within its route, either way round) and the local search take turns from the targets the
other moved. Between the children, batches of ruin-and-recreate kicks improve the best
solution directly (on large fields most iterations, see below; one in ``kick_every`` on
the others, and while the first members are being made also the next one after a batch
that improved the best, so that a short budget spends its first iterations on the best
start rather than on random members): a cluster of
targets is removed and reinserted cheapest first (``_kernels/insert.py``), then searched
from the changed links; a step that keeps the makespan is kept even with a longer total
(a walk along the plateau of equal makespans, which min-max objectives have), and
whatever beats the best joins the population.

On large fields (``ils_from`` targets or more) the iterations are such batches, without
children (``child_every``: a child's search of the whole field costs more than it finds),
with ruins of one or four times the size (``ils_scales``: each batch takes the scale that
gained most per removed target lately), their local searches stay near the change
(``near_from``: ``local_search_near``), and one iteration in four is a TSP phase instead: each route of at
least ``route_tsp_from`` targets is improved as a TSP of its own (``_kernels/route_tsp.py``:
2-opt and or-opt on its k nearest neighbours, with segment-exchange kicks), then the local
search from the changed links moves targets between the routes, while the makespan drops.

Spray time is folded into the arc costs (``mission.cost_matrix``), so route costs are
working times exactly; the endurance is a hard limit on every route in the split and in
every local-search move. Plans are single-sortie, one route per drone (route r flies
with drone r); when batteries, tanks or a mixed fleet need more, the solve pipeline's
sorties phase (sorties/search.py, kind "search") takes over.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from .._kernels.insert import ruin_recreate
from .._kernels.local_search import (
    DONE,
    local_search_active,
    local_search_near,
    local_search_resume,
    search_state,
)
from .._kernels.oropt import or_opt_route
from .._kernels.route_tsp import near_lists, sub_matrix, tsp_ils
from .._kernels.routes import load_routes, refresh_route
from .._kernels.split_fast import split_auto
from .._kernels.tours import broken_pairs, nearest_neighbour, order_crossover, route_links
from ..mission import Mission
from ..plan import Plan
from ..routing import bearings, endurance_limit, mean_angle, neighbour_lists
from ..stop import seconds_left
from .base import (
    FirstOf,
    MaxRuntime,
    NoImprovement,
    NoSingleSortie,
    Progress,
    ProgressEvent,
    Result,
    Stop,
    Throttle,
)
from .params import FromFile
from .walk import sorted_no_worse

NAME = "memetic"
SORTIES = "search"
LS_CHUNK = 300  # local-search moves of one call (a call starts with a full pass)
LS_SCANS = 500  # targets the local search scans between two looks at the clock


@dataclass(frozen=True)
class Params(FromFile):
    """Knobs of the memetic search (defaults suit 50 to a few thousand targets).

    population: members kept after survivor selection (mu).
    generation: children added before survivors are selected again (lambda).
    elite: members protected by their objective rank in the biased fitness.
    close: how many nearest members define a member's diversity contribution.
    neighbours: granular neighbour-list length of the local search.
    restart_after: children without a new best before the population restarts.
    restart_small: on fields below ``ils_from`` targets, iterations (children and batches of
        kicks) without a new best makespan before the population restarts instead (None:
        ``restart_after``). There a converged population stalls for most of a 30 s budget
        (mtsp150, 3 routes: no gain from 0.7 s to 23 s, 0.8 % above the best known);
        a fresh one, beside the kicks that keep working on the best, finds other routes.
    max_moves: cap on improving moves per local search.
    default_time: time budget in seconds when neither a stop nor a time limit is given.
    default_patience: children without a new best that end a run without stop or limit
        (None: max(500, 20 n)).
    ils_from: fields of at least this many targets alternate the children with batches of
        iterated local search on the best solution (a child costs a long local search there).
    ils_steps: ruin-and-recreate steps per batch.
    ils_ruin: range of how many targets near a random one each step removes and reinserts.
    ils_scales: on fields of at least ``ils_from`` targets, each ILS batch multiplies
        ``ils_ruin`` by one of these: mostly the one whose batches gained the most makespan
        per removed target lately (a moving average), one batch in ten one at random;
        a batch with scale s makes ``ils_steps // s`` steps (on u2152, 10 routes gained
        most from 4, 3 routes from 1).
    or_opt: after each local search, move segments of up to ``or_opt_len`` targets within
        their route (or-3opt, either orientation), then search again while it helps.
    or_opt_len: longest segment of those moves.
    walk: the ILS keeps a step that does not raise the makespan, even with a longer total,
        and goes on from there (else it keeps only improvements of the best).
    walk_sorted_below: on fields of at least ``ils_from`` and fewer than this many targets,
        the walk keeps instead a step whose route costs, sorted longest first, are
        lexicographically no greater (``walk.py``: a step that shortens a route near the
        makespan counts; on pcb1173 with 10 routes, all ended within 0.2 % of the makespan
        without it, at a 2.3 % gap; with it 0.5 %). None: never. On u2152 (2151 targets) it
        lost 1-2.8 % at 3, 5 and 10 routes (one seed each), hence the bound.
    kick_after: on fields below ``ils_from``, children without a new best after which the
        search alternates them with kicks on the best solution (None: never).
    kick_every: then one iteration in this many is a batch of kicks (``kick_steps``
        ruin-and-recreate steps on the best, as the large fields' ILS), the others children.
    kick_steps: steps per batch of kicks.
    kick_again: while the first (random) members are being made, a batch of kicks that
        improved the best is followed by another at once (short budgets reach good plans
        from the best start sooner than from random ones; later the schedule is as without).
    kick_again_within: kick_again only in runs whose time budget is at most this many
        seconds, or unknown (at 30 s the random members it skips find more; None: any budget).
    child_every: on fields of at least ``ils_from`` targets, one iteration in this many
        makes a child; the others are ILS batches (or the TSP phase). None: no children
        there (a child's local search on the whole field costs more than the ILS batches
        and TSP phases that the same time buys find).
    near_from: on fields of at least this many targets, the local searches from changed
        targets (after a kick, an or-3opt pass or the TSP phase) stay near the change: a
        new longest route is not re-scanned as a whole (None: it always is).
    route_tsp: on fields of at least ``ils_from`` targets, one iteration in
        ``route_tsp_every`` (the second, then every ``route_tsp_every``-th) is an iterated
        TSP search (``_kernels/route_tsp.py``) on every route of at least
        ``route_tsp_from`` targets of the best solution, the local search from the
        changed links (which moves targets off the longest route), and again while the
        makespan drops (else the search is as without it).
    route_tsp_from: shortest route given the TSP search.
    route_tsp_every: one iteration in this many is the TSP phase.
    route_tsp_kicks: kicks per node of a route per TSP search.
    route_tsp_window: longest segment a kick moves.
    route_tsp_near: candidate-list length of the TSP search.
    starts: on fields of ``starts_from`` to ``starts_below`` targets, the run begins with
        this many independent starts (the seed solution and its ILS, each with its own
        random stream), each for ``start_share`` of a known time budget; the best of them
        is searched for the rest. There the first seconds fix which routes take which
        clusters, and ruins of up to 160 targets do not move a cluster of 100-500 (d1655,
        3 and 5 routes, 60 s: a bad seed's best at 6 s is its best at 60 s within 0.8 %,
        and four 6 s starts on one seed spread from 2.7 to 5.3 %). 1: one start.
    start_share: fraction of the time budget each start gets.
    starts_from, starts_below: the field sizes given ``starts`` (None: none).
    """

    population: int = 25
    generation: int = 40
    elite: int = 4
    close: int = 5
    neighbours: int = 16
    restart_after: int = 4000
    restart_small: int | None = 300
    max_moves: int = 10_000_000
    default_time: float = 10.0
    default_patience: int | None = None
    ils_from: int = 400
    ils_steps: int = 40
    ils_ruin: tuple[int, int] = (15, 40)
    ils_scales: tuple[int, int] = (1, 4)
    or_opt: bool = True
    walk: bool = True
    walk_sorted_below: int | None = 2000
    or_opt_len: int = 100
    kick_after: int | None = 0
    kick_every: int = 4
    kick_steps: int = 20
    kick_again: bool = True
    kick_again_within: float | None = 5.0
    child_every: int | None = None
    near_from: int | None = 400
    route_tsp: bool = True
    route_tsp_from: int = 100
    route_tsp_every: int = 4
    route_tsp_kicks: int = 10
    route_tsp_window: int = 30
    route_tsp_near: int = 10
    starts: int = 4
    start_share: float = 0.1
    starts_from: int | None = 1500
    starts_below: int = 2000

    def __post_init__(self) -> None:
        if self.default_patience is not None and self.default_patience < 1:
            raise ValueError("memetic: default_patience must be >= 1")
        if self.near_from is not None and self.near_from < 1:
            raise ValueError("memetic: near_from must be >= 1 or None")
        if self.walk_sorted_below is not None and self.walk_sorted_below < 1:
            raise ValueError("memetic: walk_sorted_below must be >= 1 or None")
        if self.child_every is not None and self.child_every < 1:
            raise ValueError("memetic: child_every must be >= 1 or None")
        if self.kick_again_within is not None and not self.kick_again_within >= 0:
            raise ValueError("memetic: kick_again_within must be >= 0 or None")
        if self.starts < 1 or not 0 < self.start_share * self.starts < 1:
            raise ValueError("memetic: starts must be >= 1 and starts * start_share in (0, 1)")
        if self.restart_small is not None and self.restart_small < 1:
            raise ValueError("memetic: restart_small must be >= 1 or None")
        if self.kick_after is not None and self.kick_after < 0:
            raise ValueError("memetic: kick_after must be >= 0 or None")
        for name in ("population", "generation", "neighbours", "restart_after", "max_moves",
                     "or_opt_len", "kick_every", "kick_steps", "route_tsp_from", "route_tsp_every",
                     "route_tsp_kicks", "route_tsp_window", "route_tsp_near"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"memetic: {name} must be >= 1")
        if not 0 <= self.elite <= self.population:
            raise ValueError("memetic: elite must be in 0..population")
        if self.close < 1:
            raise ValueError("memetic: close must be >= 1")
        if not 1 <= self.ils_ruin[0] <= self.ils_ruin[1]:
            raise ValueError("memetic: ils_ruin must be (low, high) with 1 <= low <= high")
        if min(self.ils_scales) < 1:
            raise ValueError("memetic: ils_scales must be two integers >= 1")
        if self.ils_steps < 1:
            raise ValueError("memetic: ils_steps must be >= 1")
        if not self.default_time > 0:
            raise ValueError("memetic: default_time must be > 0")


@dataclass
class Individual:
    giant: np.ndarray  # node ids, routes joined in angular order
    routes: list[np.ndarray]  # node ids per route (no base)
    makespan: float
    total: float
    succ: np.ndarray
    pred: np.ndarray

    @property
    def key(self) -> tuple[float, float]:
        return (self.makespan, self.total)


class _Population:
    """Members plus their pairwise broken-pairs distances, kept in one square array."""

    def __init__(self, cap: int, n: int) -> None:
        self.items: list[Individual] = []
        self.dist = np.zeros((cap, cap))
        self.nodes = np.arange(1, n + 1, dtype=np.int64)
        self.n = n

    def __len__(self) -> int:
        return len(self.items)

    def distance(self, a: Individual, b: Individual) -> float:
        return broken_pairs(a.succ, a.pred, b.succ, b.pred, self.nodes) / max(self.n, 1)

    def add(self, ind: Individual) -> None:
        i = len(self.items)
        for j, other in enumerate(self.items):
            d = self.distance(ind, other)
            self.dist[i, j] = self.dist[j, i] = d
        self.dist[i, i] = 0.0
        self.items.append(ind)

    def remove(self, i: int) -> None:
        last = len(self.items) - 1
        if i != last:
            self.items[i] = self.items[last]
            self.dist[i, :] = self.dist[last, :]
            self.dist[:, i] = self.dist[:, last]
            self.dist[i, i] = 0.0
        self.items.pop()

    def is_clone(self, ind: Individual) -> bool:
        return any(o.key == ind.key and self.distance(ind, o) == 0 for o in self.items)

    def biased_fitness(self, elite: int, close: int) -> np.ndarray:
        size = len(self.items)
        if size <= 1:
            return np.zeros(size)
        keys = [ind.key for ind in self.items]
        fit_rank = np.empty(size)
        fit_rank[sorted(range(size), key=keys.__getitem__)] = np.arange(size) / (size - 1)
        d = self.dist[:size, :size] + np.diag(np.full(size, np.inf))
        c = min(close, size - 1)
        div = np.partition(d, c - 1, axis=1)[:, :c].mean(axis=1)
        div_rank = np.empty(size)
        div_rank[np.argsort(-div, kind="stable")] = np.arange(size) / (size - 1)
        return fit_rank + (1.0 - elite / size) * div_rank


class _Search:
    """The state of one run: problem arrays, random generator, population, best."""

    def __init__(self, mission: Mission, params: Params, rng: np.random.Generator,
                 stop: Stop | None = None) -> None:
        self.stop = stop
        self.mission = mission
        self.params = params
        self.rng = rng
        self.cost = np.ascontiguousarray(mission.cost_matrix(0), dtype=np.float64)
        self.n = mission.n
        self.m = mission.m
        # the tightest endurance binds every route (any route may fly with any drone)
        self.limit = endurance_limit(mission)
        self.neigh = neighbour_lists(self.cost, params.neighbours)
        self.angle = np.concatenate([[0.0], bearings(mission)])
        self.targets = np.arange(1, self.n + 1, dtype=np.int64)
        self.walk: tuple[np.ndarray, ...] | None = None  # where the ILS walk stands
        near = params.near_from is not None and self.n >= params.near_from
        self._ls_from = local_search_near if near else local_search_active
        self.scale = 1  # multiplies ils_ruin
        self.removed = 0  # targets removed by the ILS steps so far
        self.rates: list[float | None] = [None] * len(params.ils_scales)

    def halt(self) -> bool:
        """True once the budget is spent (asked inside long local searches)."""
        fraction = self.stop.fraction() if self.stop is not None else None
        return fraction is not None and fraction >= 1.0

    # building individuals ---------------------------------------------------
    def _from_arrays(self, routes: np.ndarray, lens: np.ndarray, rcost: np.ndarray) -> Individual:
        tours = [routes[r, 1 : lens[r] + 1].copy() for r in range(self.m)]
        angles = [mean_angle(self.angle[t]) if len(t) else math.inf for t in tours]
        order = np.argsort(angles, kind="stable")
        tours = [tours[r] for r in order]
        giant = np.concatenate(tours) if tours else np.zeros(0, dtype=np.int64)
        succ, pred = route_links(routes, lens, self.n + 1)
        return Individual(giant.astype(np.int64), tours, float(rcost.max()), float(rcost.sum()),
                          succ, pred)

    def educate_routes(self, giant: np.ndarray, bounds: np.ndarray) -> Individual:
        """Local search on the routes cut from ``giant`` at ``bounds``, then re-split while it helps."""
        for _ in range(4):
            routes, lens, pre, rcost, route_of, pos = load_routes(self.cost, giant, bounds, self.m)
            order = self.rng.permutation(self.targets)
            self._search(routes, lens, pre, rcost, route_of, pos, order)
            ind = self._from_arrays(routes, lens, rcost)
            if self.halt():
                return ind
            value, cut = split_auto(self.cost, ind.giant, self.m, self.limit)
            if not value < ind.makespan * (1 - 1e-12):
                return ind
            giant, bounds = ind.giant, cut
        return ind

    def _search(self, routes: np.ndarray, lens: np.ndarray, pre: np.ndarray, rcost: np.ndarray,
                route_of: np.ndarray, pos: np.ndarray, order: np.ndarray) -> None:
        """The local search to a local optimum, as calls of up to LS_CHUNK moves (each
        starting with a full pass) run in parts of LS_SCANS targets scanned, so that a long
        search on a big field still sees the deadline; with ``or_opt``, then or-3opt on
        every route and the two in turn from the targets the other moved, while either
        moves any."""
        done = 0
        max_moves = self.params.max_moves
        while done < max_moves:
            step = min(LS_CHUNK, max_moves - done)
            paused = search_state(routes, lens, rcost, self.n + 1)
            made = 0
            while made < step and paused[0][DONE] == 0:
                made += local_search_resume(self.cost, self.neigh, routes, lens, pre, rcost,
                                            route_of, pos, order, self.limit, step - made,
                                            LS_SCANS, *paused)
                if self.halt():
                    return
            done += made
            if made < step:
                break
        if self.params.or_opt:
            arr = (routes, lens, pre, rcost, route_of, pos)
            self._alternate(arr, order, None)

    def _alternate(self, arr: tuple[np.ndarray, ...], order: np.ndarray,
                   active: np.ndarray | None) -> None:
        """Or-3opt (on every route when ``active`` is None, else from its targets), then
        the local search from the targets it moved, and so on while both move something."""
        routes, lens, pre, rcost, route_of, pos = arr
        for _ in range(20):
            which = range(self.m) if active is None else np.unique(route_of[np.flatnonzero(active)])
            made, active = self._or_opt(routes, lens, pre, rcost, route_of, pos, which, active)
            if made == 0 or self.halt():
                return
            snap = (routes.copy(), lens.copy())
            if self._ls_from(self.cost, self.neigh, routes, lens, pre, rcost, route_of,
                             pos, order, self.limit, self.params.max_moves, active) == 0:
                return
            active = self._changed_links(snap, arr)

    def _or_opt(self, routes: np.ndarray, lens: np.ndarray, pre: np.ndarray, rcost: np.ndarray,
                route_of: np.ndarray, pos: np.ndarray, which: Iterable[int],
                active: np.ndarray | None = None) -> tuple[int, np.ndarray]:
        """Or-3opt on the routes ``which``: in full, or from the targets in ``active``.
        Returns the moves made and the targets whose links changed."""
        made = 0
        touched = np.zeros(self.n + 1, dtype=np.bool_)
        full = active is None
        if active is None:
            active = np.zeros(self.n + 1, dtype=np.bool_)
        for r in which:
            made += or_opt_route(self.cost, self.neigh, routes, lens, pre, rcost, route_of, pos,
                                 int(r), self.params.or_opt_len, self.params.max_moves, active,
                                 touched, full)
            if self.halt():
                break
        return made, touched

    def educate(self, giant: np.ndarray) -> Individual | None:
        value, bounds = split_auto(self.cost, giant, self.m, self.limit)
        if not math.isfinite(value):
            return None
        return self.educate_routes(giant, bounds)

    def random_giant(self) -> np.ndarray:
        if self.n <= 300:
            return self.rng.permutation(self.targets)
        # large fields: nearest neighbour from a random target, cut and rotated at random
        start = int(self.rng.integers(1, self.n + 1))
        giant = nearest_neighbour(self.cost, start)
        return np.roll(giant, int(self.rng.integers(0, self.n)))

    def seeds(self, initial: Plan | None) -> list[Individual]:
        """Individuals from the warm start, the nearest-neighbour order and the sweep."""
        out = []
        if initial is not None:
            tours = [np.asarray(t, dtype=np.int64) + 1 for t in initial.tours]
            giant = np.concatenate(tours) if tours else np.zeros(0, dtype=np.int64)
            if len(tours) <= self.m and sorted(giant.tolist()) == list(range(1, self.n + 1)):
                bounds = np.concatenate([[0], np.cumsum([len(t) for t in tours]),
                                         np.full(self.m - len(tours), self.n)]).astype(np.int64)
                seg = self._cut_costs(giant, bounds)
                if max(seg) <= self.limit:
                    out.append(self.educate_routes(giant, bounds))
                else:
                    ind = self.educate(giant)
                    if ind is not None:
                        out.append(ind)
            else:
                raise ValueError("memetic: the initial plan does not cover this mission's targets")
        orders = [nearest_neighbour(self.cost, 0)]
        if self.n <= 300:  # a sweep around the base; on large fields its zigzag costs a long search
            orders.append(self.targets[np.argsort(self.angle[1:], kind="stable")])
        for giant in orders:
            ind = self.educate(giant)
            if ind is not None:
                out.append(ind)
        return out

    def _cut_costs(self, giant: np.ndarray, bounds: np.ndarray) -> list[float]:
        costs = []
        for r in range(self.m):
            nodes = np.concatenate([[0], giant[bounds[r] : bounds[r + 1]], [0]])
            costs.append(float(self.cost[nodes[:-1], nodes[1:]].sum()))
        return costs

    def crossover(self, pop: _Population, fitness: np.ndarray) -> np.ndarray:
        def pick() -> Individual:
            i, j = self.rng.integers(0, len(pop), size=2)
            return pop.items[i] if fitness[i] <= fitness[j] else pop.items[j]

        p1, p2 = pick(), pick()
        a, b = sorted(self.rng.integers(0, self.n, size=2))
        return order_crossover(p1.giant, p2.giant, int(a), int(b))

    # iterated local search on the best solution (large fields) ---------------
    def _arrays_of(self, ind: Individual) -> tuple[np.ndarray, ...]:
        giant = np.concatenate(ind.routes) if ind.routes else np.zeros(0, dtype=np.int64)
        bounds = np.concatenate([[0], np.cumsum([len(t) for t in ind.routes])]).astype(np.int64)
        return load_routes(self.cost, giant.astype(np.int64), bounds, self.m)

    def ils_step(self, cur: tuple[np.ndarray, ...]) -> tuple[np.ndarray, ...] | None:
        """Ruin ~15-40 targets near a random one (from the longest route half the time),
        reinsert them cheapest first, then a local search from the touched targets only.
        Returns the new arrays, or None when no reinsertion fits the endurance."""
        arr = tuple(a.copy() for a in cur)
        routes, lens, pre, rcost, route_of, pos = arr
        lo, hi = self.params.ils_ruin
        k = min(int(self.rng.integers(lo * self.scale, hi * self.scale + 1)), max(1, self.n // 5))
        self.removed += k
        longest = int(np.argmax(rcost))
        if self.rng.random() < 0.5 and lens[longest] > 0:
            seed = int(routes[longest, 1 + self.rng.integers(0, lens[longest])])
        else:
            seed = int(self.rng.integers(1, self.n + 1))
        row = self.cost[seed, 1:].copy()
        row[seed - 1] = -np.inf
        gone = np.argpartition(row, k - 1)[:k] + 1 if k < self.n else self.targets.copy()
        active = np.zeros(self.n + 1, dtype=np.bool_)
        if not ruin_recreate(self.cost, self.neigh, routes, lens, pre, rcost, route_of, pos,
                             gone, self.rng.permutation(gone), float(cur[3].max()), self.limit,
                             active):
            return None
        order = self.rng.permutation(self.targets)
        self._ls_from(self.cost, self.neigh, routes, lens, pre, rcost, route_of, pos,
                      order, self.limit, self.params.max_moves, active)
        if self.params.or_opt:  # or-3opt from the targets whose links the step changed
            self._alternate(arr, order, self._changed_links(cur, arr))
        return arr

    def _links(self, arr: tuple[np.ndarray, ...]) -> tuple[np.ndarray, np.ndarray]:
        routes, lens = arr[0], arr[1]
        succ = np.zeros(self.n + 1, dtype=np.int64)
        pred = np.zeros(self.n + 1, dtype=np.int64)
        for r in range(self.m):
            nodes = routes[r, : lens[r] + 2]
            succ[nodes[1:-1]] = nodes[2:]
            pred[nodes[1:-1]] = nodes[:-2]
        return succ, pred

    def _changed_links(self, old: tuple[np.ndarray, ...], new: tuple[np.ndarray, ...]) -> np.ndarray:
        """The targets whose predecessor or successor differs between two solutions."""
        s0, p0 = self._links(old)
        s1, p1 = self._links(new)
        out = (s0 != s1) | (p0 != p1)
        out[0] = False
        return out

    def ils(self, best: Individual, steps: int) -> Individual | None:
        """A batch of ILS steps from ``best``; the better solution if one was found.

        With ``walk``, a step is kept when it does not raise the makespan (a longer total
        is allowed: a walk on the plateau of equal makespans), and the walk goes on from
        where the last batch left it while that is still as good as ``best``."""
        start = self._arrays_of(best)
        key = (float(start[3].max()), float(start[3].sum()))
        cur = start
        if self.params.walk and self.walk is not None:
            if float(self.walk[3].max()) <= key[0] * (1 + 1e-12):
                cur = self.walk
        at = float(cur[3].max())
        found = None
        for _ in range(steps):
            new = self.ils_step(cur)
            if new is not None:
                nkey = (float(new[3].max()), float(new[3].sum()))
                if nkey < key:
                    key, found = nkey, new
                if found is new or (self.params.walk and self._keeps(new, cur, at)):
                    cur, at = new, nkey[0]
            if self.halt():
                break
        self.walk = cur
        if found is None:
            return None
        return self._from_arrays(found[0], found[1], found[3])

    def _keeps(self, new: tuple[np.ndarray, ...], cur: tuple[np.ndarray, ...], at: float) -> bool:
        """Whether the walk goes on from ``new`` (see ``walk`` and ``walk_sorted_below``)."""
        below = self.params.walk_sorted_below
        if below is not None and self.params.ils_from <= self.n < below:
            return sorted_no_worse(new[3], cur[3])
        return float(new[3].max()) <= at * (1 + 1e-12)

    def ils_scaled(self, best: Individual, steps: int) -> Individual | None:
        """``ils`` with the ruin scaled by one of ``ils_scales`` (see Params), whose moving
        average of makespan gained per removed target this batch then updates."""
        rates = self.rates
        untried = [a for a, r in enumerate(rates) if r is None]
        if untried:
            arm = untried[-1]  # the largest ruin first
        elif self.rng.random() < 0.1:
            arm = int(self.rng.integers(0, len(rates)))
        else:
            arm = int(np.argmax([float(r or 0.0) for r in rates]))
        self.scale = self.params.ils_scales[arm]
        removed = self.removed
        found = self.ils(best, max(1, steps // self.scale))  # batches of about equal work
        self.scale = 1
        gain = 0.0 if found is None else max(0.0, 1.0 - found.makespan / best.makespan)
        rate = gain / max(1, self.removed - removed)
        old = rates[arm]
        rates[arm] = rate if old is None else 0.7 * old + 0.3 * rate
        return found

    # iterated TSP search on the long routes of the best solution --------------------
    def _tsp_routes(self, arr: tuple[np.ndarray, ...]) -> bool:
        """The TSP search on every long route (longest first); True if one got shorter."""
        routes, lens, pre, rcost, route_of, pos = arr
        p = self.params
        better = False
        for r in np.argsort(-rcost, kind="stable"):
            ln = int(lens[r])
            if ln < p.route_tsp_from or routes[r, 0] != 0 or self.halt():
                continue
            nodes = routes[r, : ln + 1].copy()
            d = sub_matrix(self.cost, nodes)
            tour = np.arange(ln + 1, dtype=np.int64)
            kicks = self.rng.integers(0, 2**31, size=(p.route_tsp_kicks * (ln + 1), 3))
            value = tsp_ils(d, near_lists(d, p.route_tsp_near), tour, kicks, p.route_tsp_window)
            if value < rcost[r] * (1 - 1e-12):
                tour = np.roll(tour, -int(np.flatnonzero(tour == 0)[0]))
                routes[r, 1 : ln + 1] = nodes[tour[1:]]
                refresh_route(self.cost, routes, lens, pre, rcost, route_of, pos, int(r))
                better = True
        return better

    def tsp_phase(self, best: Individual) -> Individual | None:
        """The TSP search on the long routes of ``best``, then the local search from the
        changed links, while the makespan drops; the better solution if one was found."""
        start = self._arrays_of(best)
        arr = tuple(a.copy() for a in start)
        at = float(arr[3].max())
        for _ in range(4):
            before = tuple(a.copy() for a in arr)
            if not self._tsp_routes(arr) or self.halt():
                break
            order = self.rng.permutation(self.targets)
            routes, lens, pre, rcost, route_of, pos = arr
            self._ls_from(self.cost, self.neigh, routes, lens, pre, rcost, route_of, pos,
                          order, self.limit, self.params.max_moves,
                          self._changed_links(before, arr))
            if self.params.or_opt:
                self._alternate(arr, order, self._changed_links(before, arr))
            now = float(arr[3].max())
            if not now < at * (1 - 1e-9):
                break
            at = now
        if (float(arr[3].max()), float(arr[3].sum())) < best.key:
            return self._from_arrays(arr[0], arr[1], arr[3])
        return None

    def plan(self, ind: Individual) -> Plan:
        return Plan.from_tours(self.mission, [[int(t) - 1 for t in r] for r in ind.routes])


def default_stop(mission: Mission, params: Params) -> Stop:
    """The budget without a stop or time limit: ``default_time`` seconds, or
    ``default_patience`` children without a new best (default max(500, 20 n))."""
    patience = params.default_patience or max(500, 20 * mission.n)
    return FirstOf(MaxRuntime(params.default_time), NoImprovement(patience))


def run(mission: Mission, *, params: Params, stop: Stop | None, seed: int,
        progress: Progress | None, initial: Plan | None) -> Result:
    if stop is None:
        stop = default_stop(mission, params)
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    search = _Search(mission, params, rng, stop)
    mu, lam = params.population, params.generation
    pop = _Population(mu + lam + 1, mission.n)
    # random starts cost a long local search on big fields: fewer of them there
    init_size = 4 * mu if mission.n <= 300 else min(4 * mu, 8)
    history: list[tuple[float, float]] = []
    best: Individual | None = None
    since_best = 0
    restarts = 0
    iteration = 0
    init_left = init_size
    again = False  # the last batch of kicks improved the best (first members): another next
    kick_again = params.kick_again and _short_budget(stop, params.kick_again_within)
    restart_after = params.restart_after
    if params.restart_small is not None and mission.n < params.ils_from:
        restart_after = params.restart_small
    due = Throttle()
    first_time = None
    starts, share = _starts(mission, params, stop)
    kept: list[Individual] = []  # the bests of the finished starts
    record = math.inf  # the best makespan over all starts
    begun = 1

    def offer(ind: Individual | None) -> None:
        nonlocal best, since_best, first_time, record
        if ind is None:
            return
        if best is None or ind.key < best.key:
            improved = best is None or ind.makespan < best.makespan
            best = ind
            if first_time is None:
                first_time = time.perf_counter() - t0
            if ind.makespan < record:
                history.append((time.perf_counter() - t0, ind.makespan))
                record = ind.makespan
            if improved:
                since_best = 0
        if not pop.is_clone(ind):
            pop.add(ind)
        if len(pop) >= mu + lam:
            _select_survivors(pop, mu, params)

    seeds = search.seeds(initial)
    for ind in seeds:
        offer(ind)
    while not stop(record):
        now = time.perf_counter() - t0
        if begun < starts and now >= begun * share:
            if best is not None:  # the next start: the seed solution again, a fresh walk
                kept.append(best)
            best, search.walk, search.rates = None, None, [None] * len(params.ils_scales)
            begun += 1
            for ind in search.seeds(initial):
                offer(ind)
            continue
        if kept and now >= starts * share:  # the starts are over: the best of all goes on
            best = _best_of(kept, best)
            kept, search.walk = [], None
        iteration += 1
        since_best += 1
        large = mission.n >= params.ils_from
        kicks = params.kick_after is not None and since_best >= params.kick_after
        tsp_due = large and params.route_tsp and (iteration - 2) % params.route_tsp_every == 0
        every = params.child_every
        child = every is not None and iteration % every == 1 % every
        if best is not None and tsp_due:
            offer(search.tsp_phase(best))
        elif best is not None and ((large and not child) or (not large and kicks and (
                iteration % params.kick_every == 0 or again))):
            # large fields every other step, smaller ones every kick_every-th (once kicks
            # are due, and again after a batch that improved): ruin-and-recreate steps on
            # the best, which keep what improves it
            if large:
                offer(search.ils_scaled(best, params.ils_steps))
            else:
                found = search.ils(best, params.kick_steps)
                again = kick_again and found is not None and init_left > 0
                offer(found)
        elif init_left > 0 or len(pop) < 2:
            init_left -= 1
            offer(search.educate(search.random_giant()))
        else:
            fitness = pop.biased_fitness(params.elite, params.close)
            offer(search.educate(search.crossover(pop, fitness)))
        if since_best > restart_after and init_left <= 0:
            pop = _Population(mu + lam + 1, mission.n)
            init_left = init_size
            since_best = 0
            restarts += 1
        now = time.perf_counter() - t0
        if progress is not None and best is not None and due(now):
            progress(ProgressEvent(NAME, iteration, now, record, stop.fraction()))
    if kept:
        best = _best_of(kept, best)
    if best is None:
        raise NoSingleSortie(
            f"no split of any tried order into {mission.m} single-sortie routes keeps every "
            "route within the endurance; add drones or raise the endurance"
        )
    plan = search.plan(best)
    if progress is not None:
        progress(ProgressEvent(NAME, iteration, time.perf_counter() - t0, best.makespan, 1.0))
    return Result(plan=plan, method=NAME, seed=seed, runtime=0.0, iterations=iteration,
                  history=history, stats={"restarts": restarts, "starts": begun,
                                          "first_plan_time": first_time,
                                          "total": best.total})


def _best_of(kept: list[Individual], best: Individual | None) -> Individual:
    """The best of the finished starts' bests and the current one."""
    return min(kept + ([best] if best is not None else []), key=lambda i: i.key)


def _starts(mission: Mission, params: Params, stop: Stop) -> tuple[int, float]:
    """(starts, seconds each): ``params.starts`` on fields in the ``starts_from`` range
    when the time budget is known, else one."""
    left = seconds_left(stop)
    lo = params.starts_from
    if left is None or lo is None or not lo <= mission.n < params.starts_below:
        return 1, math.inf
    return params.starts, params.start_share * left


def _short_budget(stop: Stop, within: float | None) -> bool:
    """True when the run's time budget is at most ``within`` seconds or not known."""
    left = seconds_left(stop)
    return within is None or left is None or left <= within


def _select_survivors(pop: _Population, mu: int, params: Params) -> None:
    """Remove clones first, then the worst biased fitness, until ``mu`` members remain."""
    while len(pop) > mu:
        size = len(pop)
        fitness = pop.biased_fitness(params.elite, params.close)
        d = pop.dist[:size, :size] + np.diag(np.full(size, np.inf))
        clones = np.flatnonzero(d.min(axis=1) == 0.0)
        worst = int(clones[np.argmax(fitness[clones])]) if clones.size else int(np.argmax(fitness))
        pop.remove(worst)
