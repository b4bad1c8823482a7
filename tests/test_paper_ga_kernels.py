"""The compiled GA kernels agree draw for draw with their plain-Python twins."""

from __future__ import annotations

import numpy as np

from sprayplan._kernels import paper_ga
from sprayplan._kernels import reference_paper_ga as ref

from .conftest import frozen


def _instance(rng: np.random.Generator, n: int) -> np.ndarray:
    pts = rng.uniform(0, 10, size=(n + 1, 3))
    cost = np.sqrt(((pts[:, None] - pts[None]) ** 2).sum(-1))
    return frozen(cost + rng.uniform(0, 2, size=n + 1)[None, :] * (np.arange(n + 1) > 0))


def test_mtsp_ga_matches_its_twin():
    rng = np.random.default_rng(1)
    for trial in range(25):
        n, m = int(rng.integers(1, 12)), int(rng.integers(1, 5))
        cost = _instance(rng, n)
        size = 16
        pop = np.array([rng.permutation(n) + 1 for _ in range(size)], dtype=np.int64)
        lens = np.zeros((size, m), dtype=np.int64)
        for q in range(size):
            cuts = np.sort(rng.integers(0, n + 1, size=m - 1))
            lens[q] = np.diff(np.concatenate([[0], cuts, [n]]))
        limit = float(rng.choice([np.inf, 20.0]))
        min_tour = int(rng.integers(0, 2))
        p1, l1, p2, l2 = pop.copy(), lens.copy(), pop.copy(), lens.copy()
        h1, f1 = paper_ga.mtsp_ga(cost, p1, l1, limit, 10.0, min_tour, 25, trial)
        h2, f2 = ref.mtsp_ga(cost, p2, l2, limit, 10.0, min_tour, 25, trial)
        assert np.array_equal(p1, p2) and np.array_equal(l1, l2), trial
        assert np.array_equal(h1, h2) and np.array_equal(f1, f2)
        # the elitist GA never loses its best, keeps every target once and the lengths
        assert np.all(np.diff(h1) <= 0)
        assert all(sorted(p1[q]) == list(range(1, n + 1)) for q in range(size))
        assert np.all(l1.sum(axis=1) == n)


def test_tsp_ga_matches_its_twin():
    rng = np.random.default_rng(2)
    for trial in range(25):
        n = int(rng.integers(1, 12))
        cost = _instance(rng, n)
        nodes = (rng.permutation(n) + 1).astype(np.int64)
        stall = int(rng.integers(0, 6))
        a = paper_ga.tsp_ga(cost, nodes, 16, 40, stall, trial)
        b = ref.tsp_ga(cost, nodes, 16, 40, stall, trial)
        assert a[0] == b[0] and np.array_equal(a[1], b[1]) and a[2] == b[2], trial
        assert sorted(a[1].tolist()) == sorted(nodes.tolist())
        assert a[0] == ref.route_cost(cost, a[1].tolist())


def test_route_costs_and_fitness_match_the_twin():
    rng = np.random.default_rng(3)
    for _ in range(20):
        n, m = int(rng.integers(1, 10)), int(rng.integers(1, 4))
        cost = _instance(rng, n)
        seq = (rng.permutation(n) + 1).astype(np.int64)
        cuts = np.sort(rng.integers(0, n + 1, size=m - 1))
        lens = np.diff(np.concatenate([[0], cuts, [n]])).astype(np.int64)
        out = np.empty(m)
        paper_ga.route_costs(cost, seq, lens, out)
        routes = np.split(seq, np.cumsum(lens)[:-1])
        assert np.allclose(out, [ref.route_cost(cost, r.tolist()) for r in routes])
        assert paper_ga.mtsp_fitness(cost, seq, lens, 5.0, 3.0) == ref.mtsp_fitness(
            cost, seq.tolist(), lens.tolist(), 5.0, 3.0)
