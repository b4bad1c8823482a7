"""The route TSP kernel (2-opt and or-opt on candidate lists, segment-exchange kicks)
against its plain-Python twin and brute-force optima."""

from __future__ import annotations

import itertools

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sprayplan._kernels import reference_route_tsp as ref
from sprayplan._kernels.route_tsp import near_lists, sub_matrix, tour_cost, tsp_ils

from .conftest import frozen

seeds = st.integers(0, 2**31 - 1)


def _matrix(rng: np.random.Generator, size: int, high: int = 100) -> np.ndarray:
    """A symmetric matrix of integer costs (sums are exact in float64)."""
    a = rng.integers(1, high, size=(size, size)).astype(np.float64)
    d = np.triu(a, 1)
    return d + d.T


def _points(rng: np.random.Generator, size: int) -> np.ndarray:
    """Rounded Euclidean distances between random points (a metric with structure)."""
    xy = rng.integers(0, 60, size=(size, 2))
    return np.round(np.hypot(*(xy[:, None, :] - xy[None, :, :]).transpose(2, 0, 1)))


@settings(max_examples=80, deadline=None)
@given(st.integers(4, 16), st.integers(1, 15), st.integers(0, 30), st.integers(1, 6),
       st.booleans(), seeds)
def test_ils_matches_its_twin(size, k, n_kicks, window, euclid, seed):
    rng = np.random.default_rng(seed)
    d = _points(rng, size) if euclid else _matrix(rng, size)
    neigh = near_lists(d, k)
    tour = rng.permutation(size).astype(np.int64)
    kicks = rng.integers(0, 2**31, size=(n_kicks, 3)).astype(np.int64)
    want, want_cost = ref.tsp_ils(d, neigh, tour.tolist(), kicks, window)
    got = tour.copy()
    cost = tsp_ils(d, neigh, got, kicks, window)
    assert got.tolist() == want
    assert cost == want_cost == tour_cost(d, got)
    assert sorted(got.tolist()) == list(range(size))
    assert cost <= tour_cost(d, tour)


def _optimum(d: np.ndarray) -> float:
    size = d.shape[0]
    return min(ref.cycle_cost(d, [0, *p]) for p in itertools.permutations(range(1, size)))


def test_kicks_reach_the_brute_force_optimum_on_tiny_tours():
    rng = np.random.default_rng(7)
    for case in range(40):
        size = 5 + case % 5  # 4 to 8 targets and the base
        d = _matrix(rng, size) if case % 2 else _points(rng, size)
        tour = rng.permutation(size).astype(np.int64)
        kicks = rng.integers(0, 2**31, size=(300, 3)).astype(np.int64)
        cost = tsp_ils(d, near_lists(d, 5), tour, kicks, 3)
        assert cost == _optimum(d), case


def test_sub_matrix_and_near_lists():
    rng = np.random.default_rng(3)
    cost = frozen(_points(rng, 12))  # the mission's matrix, as the solver's
    nodes = np.array([0, 5, 2, 9, 11], dtype=np.int64)
    d = sub_matrix(cost, nodes)
    assert np.array_equal(d, cost[np.ix_(nodes, nodes)])
    neigh = near_lists(d, 3)
    for i in range(len(nodes)):
        others = [j for j in range(len(nodes)) if j != i]
        want = sorted(others, key=lambda j: (d[i, j], j))[:3]
        assert neigh[i].tolist() == want
