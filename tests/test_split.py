from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sprayplan._kernels import reference
from sprayplan._kernels.split import split_minmax

from .conftest import brute_force_split, random_mission


def _value_of(cost, tour, bounds):
    worst = 0.0
    for a, b in zip(bounds[:-1], bounds[1:]):
        if b > a:
            seg = [0, *tour[a:b], 0]
            worst = max(worst, sum(cost[seg[q], seg[q + 1]] for q in range(len(seg) - 1)))
    return worst


@settings(max_examples=80, deadline=None)
@given(st.integers(1, 8), st.integers(1, 4), st.integers(0, 2**31 - 1), st.booleans())
def test_split_is_optimal_and_matches_its_twin(n, m, seed, limited):
    rng = np.random.default_rng(seed)
    mission = random_mission(rng, n, m)
    cost = mission.cost_matrix()
    tour = list(rng.permutation(n) + 1)
    limit = float(np.quantile(cost[0, 1:] * 2.5, 0.7)) + 5 if limited else np.inf
    value, bounds = split_minmax(cost, np.asarray(tour, dtype=np.int64), m, limit)
    twin_value, twin_bounds = reference.split_minmax(cost, tour, m, limit)
    if np.isfinite(twin_value):
        assert _value_of(cost, tour, twin_bounds) == pytest.approx(twin_value, rel=1e-9)
    best = brute_force_split(cost, tour, m, limit)
    if np.isinf(best):
        assert np.isinf(value) and np.isinf(twin_value)
        return
    assert value == pytest.approx(best, rel=1e-9)
    assert twin_value == pytest.approx(best, rel=1e-9)
    assert bounds[0] == 0 and bounds[-1] == n and all(np.diff(bounds) >= 0)
    assert _value_of(cost, tour, list(bounds)) == pytest.approx(value, rel=1e-9)
