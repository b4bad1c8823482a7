"""The paper's hierarchical approach (Sec. III-B): circular sectors outside, a TSP GA inside.

Outer loop: the targets are split into m circular sectors centred at the base, with angles
theta = [theta_1..theta_m], sum theta_p = the targets' angular span seen from the base and
theta_p >= 0 (eqs. 8-10). Inner loop: the tour T_tsp(theta_p) of each sector, over the base
and the sector's targets with the spray time included, by the permutation GA of the MATLAB
TSP GA family (``_kernels/paper_ga.tsp_ga``); each must be <= T_lim (eqs. 11-15). The outer
objective is f(theta) = max_p T_tsp(theta_p), or the paper's amended max - min.

f is piecewise constant in theta: it changes only when a sector boundary crosses a target.
``outer="slsqp"`` (the default) is the paper's nonlinear programme from equal angles, and
like any gradient method it barely moves; ``cobyla`` and ``nelder-mead`` are derivative-free
NLPs over the same simplex. ``outer="exact"`` searches the same space exactly: a sector
split is m - 1 cut points in the targets' angular order, found by dynamic programming (small
instances) or by binary search on the makespan.

Each sector's TSP is solved once per run and cached; its GA seed is drawn from the run's seed
and the sector's position, so f is a deterministic function of theta within a run.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from .._kernels.paper_ga import tsp_ga
from ..bounds import lower_bound
from ..mission import Mission
from ..plan import Plan
from ..routing import bearings, endurance_limit
from ..stop import seconds_left
from .base import NoSingleSortie, Progress, ProgressEvent, Result, Stop, Throttle
from .params import FromFile

NAME = "hierarchical"
SORTIES = "per-drone"
OUTER = ("slsqp", "cobyla", "nelder-mead", "exact")
OBJECTIVES = ("makespan", "spread")
SEARCHES = ("auto", "dp", "bisect")
TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class Params(FromFile):
    """Knobs of the hierarchical approach.

    outer: "slsqp" (the paper's NLP), "cobyla", "nelder-mead" or "exact" (cut-point search).
    objective: "makespan" = max_p T_tsp (eq. 8) or "spread" = max - min (the paper's amended
        objective; NLP outer loops only).
    outer_maxiter: iteration limit of the NLP.
    cobyla_rhobeg: COBYLA's first step, as a fraction of the equal sector angle.
    simplex_step: Nelder-Mead's first step in log sector-angle ratio.
    exact_search: "dp" (exhaustive over all sector ranges), "bisect" (binary search on the
        makespan, assuming a sector's tour does not shrink when it gains targets) or "auto"
        (dp when there are at most ``dp_max_ranges`` candidate sectors).
    bisect_tol: relative width at which the binary search stops.
    population, generations, stall: the inner TSP GA (population a multiple of 8; stop after
        ``generations`` or ``stall`` generations without improvement, 0 = never).
    penalty: outer-loop seconds per second a sector's tour exceeds the endurance.
    """

    outer: str = "slsqp"
    objective: str = "makespan"
    outer_maxiter: int = 100
    cobyla_rhobeg: float = 0.25
    simplex_step: float = 0.4
    exact_search: str = "auto"
    dp_max_ranges: int = 1500
    bisect_tol: float = 2e-3
    population: int = 80
    generations: int = 10000
    stall: int = 500
    penalty: float = 10.0

    def __post_init__(self) -> None:
        if self.outer not in OUTER:
            raise ValueError(f"outer must be one of {', '.join(OUTER)}, got {self.outer!r}")
        if self.objective not in OBJECTIVES:
            raise ValueError(f"objective must be one of {', '.join(OBJECTIVES)}")
        if self.outer == "exact" and self.objective != "makespan":
            raise ValueError("the exact cut-point search minimises the makespan; "
                             "use an NLP outer loop for objective='spread'")
        if self.exact_search not in SEARCHES:
            raise ValueError(f"exact_search must be one of {', '.join(SEARCHES)}")
        if self.population < 8 or self.population % 8:
            raise ValueError(f"population must be a positive multiple of 8, got {self.population}")
        if self.generations < 0 or self.stall < 0 or self.outer_maxiter < 1:
            raise ValueError("generations and stall must be >= 0, outer_maxiter >= 1")
        if not (self.cobyla_rhobeg > 0 and self.simplex_step > 0 and self.bisect_tol > 0):
            raise ValueError("cobyla_rhobeg, simplex_step and bisect_tol must be > 0")
        if not self.penalty >= 0 or self.dp_max_ranges < 1:
            raise ValueError("penalty must be >= 0 and dp_max_ranges >= 1")


# ---------------------------------------------------------------------------
# geometry: the targets' angular order seen from the base
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Fan:
    """The targets sorted by bearing from the base.

    order[k] is the k-th target counter-clockwise from ``start``; alpha[k] its angle from
    ``start`` (non-decreasing, in [0, span]); span is the smallest arc holding every target.
    cuts are the positions where a sector boundary may fall (between distinct angles).
    """

    order: np.ndarray
    alpha: np.ndarray
    start: float
    span: float
    cuts: np.ndarray


def fan(mission: Mission) -> Fan:
    phi = np.mod(bearings(mission), TWO_PI)
    n = len(phi)
    srt = np.sort(phi)
    if n == 1:
        start = float(srt[0])
    else:
        gaps = np.append(np.diff(srt), srt[0] + TWO_PI - srt[-1])
        start = float(srt[(int(np.argmax(gaps)) + 1) % n])
    alpha = np.mod(phi - start, TWO_PI)
    alpha[alpha > TWO_PI - 1e-12] = 0.0
    order = np.lexsort((np.arange(n), alpha))
    alpha = alpha[order]
    inner = [k for k in range(1, n) if alpha[k] > alpha[k - 1]]
    cuts = np.array([0, *inner, n], dtype=np.int64)
    return Fan(order=order.astype(np.int64), alpha=alpha, start=start,
               span=float(alpha[-1]), cuts=cuts)


def sectors_of(fn: Fan, theta: np.ndarray) -> list[tuple[int, int]]:
    """Sector p is the half-open arc [b_{p-1}, b_p) (the last one closed) with b = cumsum(theta)."""
    theta = np.clip(np.asarray(theta, dtype=np.float64), 0.0, None)
    total = theta.sum()
    if total <= 0:
        theta = np.full(len(theta), 1.0 / len(theta))
        total = 1.0
    b = np.cumsum(theta) / total * fn.span
    ends = [*np.searchsorted(fn.alpha, b[:-1], side="left").tolist(), len(fn.alpha)]
    starts = [0, *ends[:-1]]
    return list(zip(starts, ends))


def theta_of(fn: Fan, sectors: list[tuple[int, int]]) -> np.ndarray:
    """Sector angles realising a split in angular order (boundaries midway between targets)."""
    bounds = [0.0]
    for _, end in sectors[:-1]:
        if end <= 0:
            bounds.append(0.0)
        elif end >= len(fn.alpha):
            bounds.append(fn.span)
        else:
            bounds.append(0.5 * (fn.alpha[end - 1] + fn.alpha[end]))
    bounds.append(fn.span)
    return np.diff(np.asarray(bounds))


# ---------------------------------------------------------------------------
# the inner loop, cached per sector
# ---------------------------------------------------------------------------


class _Halt(Exception):
    """The stop criterion fired inside the outer loop."""


class Sectors:
    """T_tsp of a sector (a range of the angular order), solved once by the TSP GA."""

    def __init__(self, mission: Mission, fn: Fan, params: Params, seed: int) -> None:
        self.cost = np.ascontiguousarray(mission.cost_matrix(0))
        self.fn = fn
        self.params = params
        self.seed = seed
        self.cache: dict[tuple[int, int], tuple[float, np.ndarray]] = {}
        self.ga_generations = 0
        self.on_solve: Callable[[], None] | None = None  # called after each new GA run
        # seconds left on a wall-clock limit (None: no such limit); a GA run is sized to it
        self.seconds_left: Callable[[], float | None] = lambda: None
        self.per_node_generation: float | None = None  # measured seconds per node x generation

    def tour(self, a: int, b: int) -> tuple[float, np.ndarray]:
        key = (a, b)
        hit = self.cache.get(key)
        if hit is not None:
            return hit
        nodes = self.fn.order[a:b] + 1
        if b - a <= 1:
            value: tuple[float, np.ndarray] = (
                float(self.cost[0, nodes[0]] + self.cost[nodes[0], 0]) if b > a else 0.0, nodes)
        else:
            ss = np.random.SeedSequence([self.seed, a, b])
            p = self.params
            generations = self._generations(len(nodes))
            started = time.perf_counter()
            c, t, g = tsp_ga(self.cost, nodes, p.population, generations, p.stall,
                             int(ss.generate_state(1)[0]))
            if g > 0:
                self.per_node_generation = (time.perf_counter() - started) / (g * len(nodes))
            self.ga_generations += g
            value = (float(c), t)
        self.cache[key] = value
        if self.on_solve is not None and b - a > 1:
            self.on_solve()
        return value

    def time(self, a: int, b: int) -> float:
        return self.tour(a, b)[0]

    def _generations(self, size: int) -> int:
        """The GA's generation cap: ``params.generations``, less near a time limit (the
        first run under one, before any timing, gets at most ``stall`` generations)."""
        cap = self.params.generations
        left = self.seconds_left()
        if left is None or cap == 0:
            return cap
        if self.per_node_generation is None:
            return min(cap, self.params.stall or cap)
        return max(1, min(cap, int(left / (self.per_node_generation * size))))


# ---------------------------------------------------------------------------
# the outer loop
# ---------------------------------------------------------------------------


class Outer:
    """Evaluates sector splits, keeps the best, reports progress and honours the stop."""

    def __init__(self, mission: Mission, params: Params, seed: int, stop: Stop | None,
                 progress: Progress | None) -> None:
        self.mission = mission
        self.params = params
        self.fn = fan(mission)
        self.inner = Sectors(mission, self.fn, params, seed)
        self.limit = endurance_limit(mission)
        self.stop = stop
        self.progress = progress
        self.t0 = time.perf_counter()
        self.evaluations = 0
        self.best_key: tuple[float, float] = (math.inf, math.inf)  # (excess, objective)
        self.best: list[tuple[int, int]] | None = None
        self.best_times: list[float] = []
        self.history: list[tuple[float, float]] = []
        self.due = Throttle()
        self.inner.on_solve = self.tick
        self.inner.seconds_left = lambda: seconds_left(stop)

    def times(self, sectors: list[tuple[int, int]]) -> list[float]:
        return [self.inner.time(a, b) for a, b in sectors]

    def objective(self, times: list[float]) -> float:
        if self.params.objective == "spread":
            return max(times) - min(times)
        return max(times)

    def excess(self, times: list[float]) -> float:
        return sum(max(0.0, t - self.limit) for t in times) if math.isfinite(self.limit) else 0.0

    def evaluate(self, sectors: list[tuple[int, int]]) -> float:
        """f for a split, with the endurance penalty; records the best split seen."""
        times = self.times(sectors)
        self.evaluations += 1
        exc = self.excess(times)
        obj = self.objective(times)
        key = (exc, obj) if exc > 1e-9 else (0.0, obj)
        if key < self.best_key:
            self.best_key = key
            self.best = list(sectors)
            self.best_times = times
            self.history.append((time.perf_counter() - self.t0, max(times)))
        self.tick()
        return obj + self.params.penalty * exc

    def f_theta(self, theta: np.ndarray) -> float:
        return self.evaluate(sectors_of(self.fn, theta))

    def tick(self) -> None:
        """Once per outer evaluation and per new inner TSP: progress, then the stop check."""
        best = max(self.best_times) if self.best_times else math.inf
        elapsed = time.perf_counter() - self.t0
        if self.progress is not None and self.due(elapsed):
            frac = self.stop.fraction() if self.stop is not None else None
            self.progress(ProgressEvent(NAME, self.evaluations, elapsed, best, frac))
        if self.stop is not None and self.stop(best):
            raise _Halt

    # NLP outer loops, all starting from equal angles --------------------------------
    def nlp(self) -> str:
        m, span, p = self.mission.m, self.fn.span, self.params
        x0 = np.full(m, span / m)
        if p.outer == "slsqp":
            res = minimize(self.f_theta, x0, method="SLSQP", bounds=[(0.0, span)] * m,
                           constraints=[{"type": "eq", "fun": lambda x: np.sum(x) - span,
                                         "jac": lambda x: np.ones_like(x)}],
                           options={"maxiter": p.outer_maxiter})
        elif p.outer == "cobyla":
            cons = [{"type": "ineq", "fun": lambda x: np.sum(x) - span},
                    {"type": "ineq", "fun": lambda x: span - np.sum(x)}]
            res = minimize(self.f_theta, x0, method="COBYLA", bounds=[(0.0, span)] * m,
                           constraints=cons,
                           options={"maxiter": p.outer_maxiter * m,
                                    "rhobeg": p.cobyla_rhobeg * span / m})
        else:  # nelder-mead on the simplex: theta = span * softmax([z, 0]), z = 0 is equal angles
            def on_simplex(z: np.ndarray) -> np.ndarray:
                w = np.exp(np.append(z, 0.0) - max(0.0, float(np.max(z))))
                return span * w / w.sum()

            z0 = np.zeros(m - 1)
            simplex = np.vstack([z0, p.simplex_step * np.eye(m - 1)])
            res = minimize(lambda z: self.f_theta(on_simplex(z)), z0, method="Nelder-Mead",
                           options={"maxiter": p.outer_maxiter, "initial_simplex": simplex,
                                    "xatol": 1e-4, "fatol": 1e-9})
        return str(res.message)

    # exact search over cut points ----------------------------------------------------
    def exact(self) -> str:
        cuts = self.fn.cuts.tolist()
        k = len(cuts)
        mode = self.params.exact_search
        if mode == "auto":
            mode = "dp" if k * (k - 1) // 2 <= self.params.dp_max_ranges else "bisect"
        if mode == "dp":
            self.dp(cuts)
        else:
            self.bisect(cuts)
        return mode

    def _fits(self, t: float, cap: float) -> bool:
        return t <= cap and t <= self.limit * (1 + 1e-12)

    def dp(self, cuts: list[int]) -> None:
        """f_p(j) = min_i max(f_{p-1}(i), T(cut_i, cut_j)) over every range: exact."""
        m, k = self.mission.m, len(cuts)
        inf = math.inf
        f = [0.0] + [inf] * (k - 1)
        arg: list[list[int]] = []
        for _ in range(m):
            g = list(f)  # empty sector p: g[j] = f[j]
            a = list(range(k))
            for j in range(1, k):
                for i in range(j - 1, -1, -1):
                    if f[i] >= g[j]:
                        continue
                    t = self.inner.time(cuts[i], cuts[j])
                    if t > self.limit * (1 + 1e-12):
                        continue
                    v = max(f[i], t)
                    if v < g[j]:
                        g[j], a[j] = v, i
                self.tick()
            f = g
            arg.append(a)
        if not math.isfinite(f[k - 1]):
            return
        sectors: list[tuple[int, int]] = []
        j = k - 1
        for p in range(m - 1, -1, -1):
            i = arg[p][j]
            sectors.append((cuts[i], cuts[j]))
            j = i
        self.evaluate(sectors[::-1])

    def probe(self, cuts: list[int], cap: float) -> list[tuple[int, int]] | None:
        """Greedy fill: each sector takes as many targets as keep its tour within ``cap``.

        The end of each sector is found by galloping from an equal share of what is left and
        then bisecting, so the tours solved are of about the size the answer has.
        """
        m, last = self.mission.m, len(cuts) - 1
        sectors = []
        pos = 0
        for p in range(m):
            if pos == last:
                sectors.append((cuts[last], cuts[last]))
                continue
            if p == m - 1:
                if not self._fits(self.inner.time(cuts[pos], cuts[last]), cap):
                    return None
                q = last
            else:
                q = self._reach(cuts, pos, pos + max(1, (last - pos) // (m - p)), cap)
            sectors.append((cuts[pos], cuts[q]))
            pos = q
        return sectors if pos == last else None

    def _reach(self, cuts: list[int], pos: int, guess: int, cap: float) -> int:
        """Largest q in [pos, last] with T(cut_pos, cut_q) <= cap (T assumed monotone in q)."""
        last = len(cuts) - 1

        def fits(q: int) -> bool:
            return q == pos or self._fits(self.inner.time(cuts[pos], cuts[q]), cap)

        guess = min(max(guess, pos + 1), last)
        step = 1
        if fits(guess):  # gallop up
            lo, hi = guess, last + 1
            while lo + step <= last:
                if fits(lo + step):
                    lo += step
                    step *= 2
                else:
                    hi = lo + step
                    break
        else:  # gallop down
            lo, hi = pos, guess
            while hi - step > pos:
                if fits(hi - step):
                    lo = hi - step
                    break
                hi -= step
                step *= 2
        while hi - lo > 1:  # fits(lo) and not fits(hi) (hi = last + 1: unknown, above range)
            mid = (lo + hi) // 2
            if fits(mid):
                lo = mid
            else:
                hi = mid
        return lo

    def bisect(self, cuts: list[int]) -> None:
        """Binary search on the makespan, from the equal-angle split the NLP starts from."""
        m = self.mission.m
        self.evaluate(sectors_of(self.fn, np.full(m, self.fn.span / m)))
        hi = max(self.best_times) if self.best_key[0] == 0.0 else math.inf
        if not math.isfinite(hi):
            cap = self.limit
            found = self.probe(cuts, cap)
            if found is None:
                return
            self.evaluate(found)
            hi = max(self.times(found))
        lo = lower_bound(self.mission, math.inf) * (1 - 1e-9)  # solve()'s, if cached
        while hi - lo > self.params.bisect_tol * hi:
            cap = 0.5 * (lo + hi)
            found = self.probe(cuts, cap)
            if found is None:
                lo = cap
            else:
                self.evaluate(found)
                hi = min(cap, max(self.times(found)))


def run(mission: Mission, *, params: Params, stop: Stop | None, seed: int,
        progress: Progress | None, initial: Plan | None) -> Result:
    outer = Outer(mission, params, seed, stop, progress)
    m = mission.m
    message = ""
    search: Callable[[], str] = outer.exact if params.outer == "exact" else outer.nlp
    # the equal-angle split is where every outer loop starts; it is always evaluated in full
    outer.stop = None
    outer.f_theta(np.full(m, outer.fn.span / m))
    outer.stop = stop
    try:
        message = search() if m > 1 else "one drone: one sector"
    except _Halt:
        message = "stopped by the stop criterion"
    if outer.best is None or outer.best_key[0] > 0.0:
        worst = max(outer.best_times) if outer.best_times else math.nan
        raise NoSingleSortie(
            f"no sector split keeps every drone's tour within the {outer.limit:g} s endurance "
            f"(best found: longest tour {worst:.1f} s); add drones, allow more flight time"
            + ("" if params.outer == "exact" else ", or search the cut points exactly "
                  "(hierarchical.Params(outer='exact'))")
        )
    sectors = outer.best
    start = sectors_of(outer.fn, np.full(m, outer.fn.span / m))
    tours = [[int(v) - 1 for v in outer.inner.tour(a, b)[1]] for a, b in sectors]
    plan = Plan.from_tours(mission, tours)
    fn = outer.fn
    theta = theta_of(fn, sectors)
    stats = {
        "outer": params.outer,
        "objective": params.objective,
        "message": message,
        "theta": theta.tolist(),
        "start_angle": fn.start,
        "span": fn.span,
        "sectors": [[int(a), int(b)] for a, b in sectors],
        "sector_times": [float(t) for t in outer.best_times],
        "equal_split_times": [float(t) for t in outer.times(start)],
        "left_start": [tuple(x) for x in sectors] != [tuple(x) for x in start],
        "evaluations": outer.evaluations,
        "tsp_runs": len(outer.inner.cache),
        "ga_generations": outer.inner.ga_generations,
    }
    return Result(plan=plan, method=NAME, seed=seed, runtime=0.0,
                  iterations=outer.evaluations, history=outer.history, stats=stats)
