"""The paper's "conventional approach" (Sec. III-A): one min-max mTSP solved by a GA.

The arc cost is C_ij = c_ij + tau_j (eq. 1), each route must obey sum C_ij <= T_lim (eq. 7)
and the objective is min max_p T_p (eq. 2). The paper solves this with the genetic
algorithm of Király & Abonyi, "A novel approach to solve multiple traveling salesmen
problem by genetic algorithm" (2010): a multi-chromosome representation (one gene sequence
per salesman), the population shuffled into groups of 8 whose best survives and makes 7
offspring by in-route inversion, cross-route segment exchange, slide and in-individual
crossover (the operators are in ``_kernels/paper_ga.py``). The battery limit is a penalty
proportional to the excess; route merging is off, so every drone keeps at least
``min_tour`` targets.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .._kernels.paper_ga import mtsp_ga, route_costs
from ..mission import Mission
from ..plan import Plan
from ..routing import endurance_limit
from ..stop import seconds_left
from .base import NoSingleSortie, Progress, ProgressEvent, Result, Stop, Throttle
from .params import FromFile

NAME = "conventional"
SORTIES = "per-drone"


@dataclass(frozen=True)
class Params(FromFile):
    """Knobs of the Király & Abonyi GA.

    population: individuals, a multiple of 8 (MATLAB mTSP GA default 80).
    generations: generation budget; ``None`` runs until the stop criterion (time limit).
    min_tour: minimum targets per drone (capped at n // m); route merging is off.
    penalty: seconds of fitness per second a route exceeds the endurance T_lim.
    chunk: generations per compiled call, the granularity of progress and stop checks.
    """

    population: int = 80
    generations: int | None = 20000
    min_tour: int = 1
    penalty: float = 10.0
    chunk: int = 250

    def __post_init__(self) -> None:
        if self.population < 8 or self.population % 8:
            raise ValueError(f"population must be a positive multiple of 8, got {self.population}")
        if self.generations is not None and self.generations < 0:
            raise ValueError("generations must be >= 0")
        if self.min_tour < 0:
            raise ValueError("min_tour must be >= 0")
        if not self.penalty >= 0:
            raise ValueError("penalty must be >= 0")
        if self.chunk < 1:
            raise ValueError("chunk must be >= 1")


def _random_lengths(rng: np.random.Generator, n: int, m: int, min_tour: int) -> np.ndarray:
    extra = n - m * min_tour
    cuts = np.sort(rng.integers(0, extra + 1, size=m - 1))
    return np.diff(np.concatenate([[0], cuts, [extra]])).astype(np.int64) + min_tour


def initial_population(
    rng: np.random.Generator, n: int, m: int, size: int, min_tour: int
) -> tuple[np.ndarray, np.ndarray]:
    """Random permutations of the target nodes 1..n with random route lengths >= min_tour."""
    pop = np.empty((size, n), dtype=np.int64)
    lens = np.empty((size, m), dtype=np.int64)
    for q in range(size):
        pop[q] = rng.permutation(n) + 1
        lens[q] = _random_lengths(rng, n, m, min_tour)
    return pop, lens


def _seed_with(plan: Plan, pop: np.ndarray, lens: np.ndarray, min_tour: int) -> bool:
    """Put a single-sortie plan in slot 0 of the population if it fits the representation."""
    if any(len(r.sorties) > 1 for r in plan.routes):
        return False
    tours = plan.tours
    if any(len(t) < min_tour for t in tours):
        return False
    pop[0] = np.concatenate([np.asarray(t, dtype=np.int64) + 1 for t in tours])
    lens[0] = [len(t) for t in tours]
    return True


def run(mission: Mission, *, params: Params, stop: Stop | None, seed: int,
        progress: Progress | None, initial: Plan | None) -> Result:
    if params.generations is None and stop is None:
        raise ValueError("give a generation count or a time limit")
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    n, m = mission.n, mission.m
    cost = np.ascontiguousarray(mission.cost_matrix(0))
    limit = endurance_limit(mission)
    min_tour = min(params.min_tour, n // m)
    pop, lens = initial_population(rng, n, m, params.population, min_tour)
    if initial is not None:
        _seed_with(initial, pop, lens, min_tour)

    history: list[tuple[float, float]] = []
    done = 0
    best = np.inf
    due = Throttle()
    halted = False
    fit = np.full(params.population, np.inf)
    per_generation: float | None = None
    while not halted:
        step = params.chunk
        if params.generations is not None:
            step = min(step, params.generations - done)
        left = seconds_left(stop)
        if left is not None:  # under a time limit: a short first chunk times a generation,
            # then the last chunk ends near the limit
            step = min(step, 10 if per_generation is None else
                       max(1, int(left / max(per_generation, 1e-9))))
        if step <= 0:
            break
        started = time.perf_counter()
        hist, fit = mtsp_ga(cost, pop, lens, limit, params.penalty, min_tour, step,
                            int(rng.integers(2**32)))
        per_generation = (time.perf_counter() - started) / step
        for g in range(step):
            done += 1
            if stop is not None and stop(float(hist[g])):
                halted = True
                break
        elapsed = time.perf_counter() - t0
        if hist[-1] < best:
            best = float(hist[-1])
            history.append((elapsed, best))
        if progress is not None and due(elapsed, force=halted):
            frac = stop.fraction() if stop is not None else None
            if params.generations:
                frac = max(frac or 0.0, done / params.generations)
            progress(ProgressEvent(NAME, done, elapsed, best, frac))

    q = int(np.argmin(fit)) if np.isfinite(fit).any() else 0
    seq, ln = pop[q], lens[q]
    times = np.empty(m)
    route_costs(cost, seq, ln, times)
    if np.any(times > limit * (1 + 1e-9) + 1e-9):
        raise NoSingleSortie(
            f"the conventional GA found no plan with every route within the {limit:g} s "
            f"endurance (longest route {times.max():.1f} s after {done} generations); "
            "add drones, raise the penalty or the generation budget"
        )
    bounds = np.concatenate([[0], np.cumsum(ln)])
    tours = [[int(v) - 1 for v in seq[bounds[k] : bounds[k + 1]]] for k in range(m)]
    plan = Plan.from_tours(mission, tours)
    if not history:
        history.append((time.perf_counter() - t0, float(times.max())))
    return Result(plan=plan, method=NAME, seed=seed, runtime=0.0, iterations=done,
                  history=history,
                  stats={"generations": done, "min_tour": min_tour,
                         "population": params.population, "route_times": times.tolist()})
