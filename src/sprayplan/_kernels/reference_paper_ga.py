"""Plain-Python twins of ``paper_ga.py`` for tests: same algorithm, same random stream.

``np.random.RandomState(seed).random_sample()`` yields the same doubles as numba's
``np.random.random()`` after ``np.random.seed(seed)``, so the twins reproduce the compiled
kernels draw for draw and must return identical results.
"""

from __future__ import annotations

import math

import numpy as np

GROUP = 8


class _Rng:
    def __init__(self, seed: int) -> None:
        self.rs = np.random.RandomState(seed)

    def random(self) -> float:
        return float(self.rs.random_sample())

    def randint(self, k: int) -> int:
        return int(self.random() * k)

    def shuffle(self, a: list[int]) -> None:
        for i in range(len(a) - 1, 0, -1):
            j = self.randint(i + 1)
            a[i], a[j] = a[j], a[i]

    def two_positions(self, length: int) -> tuple[int, int]:
        i, j = self.randint(length), self.randint(length)
        return (j, i) if i > j else (i, j)


def _split(seq: list[int], lens: list[int]) -> list[list[int]]:
    out, pos = [], 0
    for length in lens:
        out.append(seq[pos : pos + length])
        pos += length
    return out


def _join(routes: list[list[int]]) -> tuple[list[int], list[int]]:
    return [c for r in routes for c in r], [len(r) for r in routes]


def route_cost(cost: np.ndarray, route: list[int]) -> float:
    if not route:
        return 0.0
    nodes = [0, *route, 0]
    c = float(cost[nodes[0], nodes[1]])
    for q in range(1, len(nodes) - 1):
        c += float(cost[nodes[q], nodes[q + 1]])
    return c


def mtsp_fitness(cost: np.ndarray, seq: list[int], lens: list[int], limit: float,
                 penalty: float) -> float:
    costs = [route_cost(cost, r) for r in _split(list(seq), list(lens)) if r]
    worst = max(costs, default=0.0)
    return worst + penalty * sum(c - limit for c in costs if c > limit)


def _invert(rng: _Rng, routes: list[list[int]]) -> None:
    eligible = [r for r in range(len(routes)) if len(routes[r]) >= 2]
    if not eligible:
        return
    r = eligible[rng.randint(len(eligible))]
    i, j = rng.two_positions(len(routes[r]))
    routes[r][i : j + 1] = routes[r][i : j + 1][::-1]


def _two_routes(rng: _Rng, m: int) -> tuple[int, int]:
    a = rng.randint(m)
    b = rng.randint(m - 1)
    return a, b + 1 if b >= a else b


def _exchange(rng: _Rng, routes: list[list[int]]) -> None:
    m = len(routes)
    if m < 2:
        return
    a, b = _two_routes(rng, m)
    length = min(len(routes[a]), len(routes[b]))
    if length == 0:
        return
    i, j = rng.two_positions(length)
    ra, rb = routes[a], routes[b]
    ra[i : j + 1], rb[i : j + 1] = rb[i : j + 1], ra[i : j + 1]


def _slide(rng: _Rng, routes: list[list[int]]) -> None:
    m = len(routes)
    if m < 2:
        return
    chosen = [r for r in range(m) if routes[r] and rng.random() < 0.5]
    if len(chosen) < 2:
        nonempty = [r for r in range(m) if routes[r]]
        if len(nonempty) < 2:
            return
        a = rng.randint(len(nonempty))
        b = rng.randint(len(nonempty) - 1)
        if b >= a:
            b += 1
        chosen = sorted([nonempty[a], nonempty[b]])
    lasts = [routes[r][-1] for r in chosen]
    for q, r in enumerate(chosen):
        routes[r] = [lasts[q - 1], *routes[r][:-1]]


def _crossover(rng: _Rng, routes: list[list[int]], min_tour: int) -> None:
    m = len(routes)
    if m < 2:
        return
    a, b = sorted(_two_routes(rng, m))
    la, lb = len(routes[a]), len(routes[b])
    for _ in range(10):
        x, y = rng.randint(la + 1), rng.randint(lb + 1)
        if x + lb - y >= min_tour and y + la - x >= min_tour:
            ra, rb = routes[a], routes[b]
            routes[a], routes[b] = ra[:x] + rb[y:], rb[:y] + ra[x:]
            return


def _offspring(rng: _Rng, t: int, routes: list[list[int]], min_tour: int) -> None:
    if t in (1,):
        _invert(rng, routes)
    elif t == 2:
        _exchange(rng, routes)
    elif t == 3:
        _slide(rng, routes)
    elif t == 4:
        _crossover(rng, routes, min_tour)
    elif t == 5:
        _crossover(rng, routes, min_tour)
        _invert(rng, routes)
    elif t == 6:
        _exchange(rng, routes)
        _invert(rng, routes)
    elif t == 7:
        _slide(rng, routes)
        _invert(rng, routes)


def mtsp_ga(cost: np.ndarray, pop: np.ndarray, lens: np.ndarray, limit: float, penalty: float,
            min_tour: int, generations: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Twin of ``ga.mtsp_ga`` (updates ``pop`` and ``lens`` in place too)."""
    rng = _Rng(seed)
    size = pop.shape[0]
    people = [[list(map(int, pop[q])), list(map(int, lens[q]))] for q in range(size)]
    fit = [mtsp_fitness(cost, s, ln, limit, penalty) for s, ln in people]
    order = list(range(size))
    hist = []
    for _ in range(generations):
        rng.shuffle(order)
        new = []
        for grp in range(size // GROUP):
            members = order[grp * GROUP : (grp + 1) * GROUP]
            best = members[0]
            for cand in members[1:]:
                if fit[cand] < fit[best]:
                    best = cand
            for t in range(GROUP):
                routes = _split(*people[best])
                if t > 0:
                    _offspring(rng, t, routes, min_tour)
                new.append(list(_join(routes)))
        people = new
        fit = [mtsp_fitness(cost, s, ln, limit, penalty) for s, ln in people]
        hist.append(min(fit))
    for q, (s, ln) in enumerate(people):
        pop[q] = s
        lens[q] = ln
    return np.asarray(hist), np.asarray(fit)


def tsp_ga(cost: np.ndarray, nodes: np.ndarray, size: int, generations: int, stall: int,
           seed: int) -> tuple[float, np.ndarray, int]:
    """Twin of ``ga.tsp_ga``."""
    rng = _Rng(seed)
    k = len(nodes)
    base = [int(v) for v in nodes]
    if k <= 1:
        return route_cost(cost, base), np.asarray(base, dtype=np.int64), 0
    pop = []
    for _ in range(size):
        p = list(base)
        rng.shuffle(p)
        pop.append(p)
    fit = [route_cost(cost, p) for p in pop]
    best_q = min(range(size), key=lambda q: (fit[q], q))
    best_cost, best_tour = fit[best_q], list(pop[best_q])
    order = list(range(size))
    since, g = 0, 0

    def mutate(kind: int, tour: list[int]) -> None:
        i, j = rng.two_positions(len(tour))
        if kind == 0:
            tour[i : j + 1] = tour[i : j + 1][::-1]
        elif kind == 1:
            tour[i], tour[j] = tour[j], tour[i]
        else:
            tour[i : j + 1] = [*tour[i + 1 : j + 1], tour[i]]

    while g < generations:
        g += 1
        rng.shuffle(order)
        new = []
        for grp in range(size // GROUP):
            members = order[grp * GROUP : (grp + 1) * GROUP]
            best = members[0]
            for cand in members[1:]:
                if fit[cand] < fit[best]:
                    best = cand
            for t in range(GROUP):
                child = list(pop[best])
                if t in (1, 4, 5, 7):
                    mutate(0, child)
                if t in (2, 4, 6, 7):
                    mutate(1, child)
                if t in (3, 5, 6, 7):
                    mutate(2, child)
                new.append(child)
        pop = new
        fit = [route_cost(cost, p) for p in pop]
        improved = False
        for q in range(size):
            if fit[q] < best_cost:
                best_cost, best_tour = fit[q], list(pop[q])
                improved = True
        if improved:
            since = 0
        else:
            since += 1
            if stall > 0 and since >= stall:
                break
    return (best_cost if math.isfinite(best_cost) else math.inf,
            np.asarray(best_tour, dtype=np.int64), g)
