"""The local search's cheap pre-tests: direct move deltas equal the costed routes, and a
move a pre-test refuses is one the full test (``improves``) refuses in every orientation."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sprayplan._kernels import reference_memetic as ref
from sprayplan._kernels.local_search import (
    _exchange_may_improve,
    _or_delta,
    _segment_in,
    _two_opt_delta,
    improves,
)
from sprayplan._kernels.routes import load_routes

from .conftest import random_mission


def _case(seed: int, n: int, m: int):  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(seed)
    cost = random_mission(rng, n, m).cost_matrix()
    giant = rng.permutation(n).astype(np.int64) + 1
    bounds = np.concatenate([[0], np.sort(rng.integers(0, n + 1, size=m - 1)), [n]])
    arrays = load_routes(cost, giant, bounds.astype(np.int64), m)
    routes, lens = arrays[0], arrays[1]
    tours = [[int(x) for x in routes[r, : lens[r] + 2]] for r in range(m)]
    return cost, arrays, tours


def _cost(cost: np.ndarray, nodes: list[int]) -> float:
    return ref.route_cost(cost, nodes)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(4, 14), st.integers(1, 3))
def test_intra_deltas_equal_the_rebuilt_route(seed, n, m):
    cost, (routes, lens, pre, rcost, *_), tours = _case(seed, n, m)
    for a, t in enumerate(tours):
        la = lens[a]
        for i, j in itertools.combinations(range(la + 1), 2):
            new = t[: i + 1] + t[i + 1 : j + 1][::-1] + t[j + 1 :]
            got = _two_opt_delta(cost, routes, pre, a, i, j)
            assert got == pytest.approx(_cost(cost, new) - rcost[a], abs=1e-9)
        for s, e in itertools.combinations_with_replacement(range(1, la + 1), 2):
            for q in [*range(0, s - 1), *range(e + 1, la + 1)]:
                seg = t[s : e + 1]
                rest = t[:s] + t[e + 1 :]
                at = q + 1 if q < s else q + 1 - len(seg)
                best = min(_cost(cost, rest[:at] + x + rest[at:]) for x in (seg, seg[::-1]))
                got = _or_delta(cost, routes, pre, a, s, e, q)
                assert got == pytest.approx(best - rcost[a], abs=1e-9)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(4, 12), st.integers(2, 4), st.booleans())
def test_a_refused_exchange_fails_the_full_test(seed, n, m, tight):
    cost, (routes, lens, pre, rcost, *_), tours = _case(seed, n, m)
    cur = float(rcost.max())
    limit = cur * 1.05 if tight else np.inf
    h = 5e-11 * cur
    for a, b in itertools.permutations(range(m), 2):
        ta, tb = tours[a], tours[b]
        for s1, e1 in itertools.combinations_with_replacement(range(1, lens[a] + 1), 2):
            for s2 in range(1, lens[b] + 2):
                for e2 in range(s2 - 1, lens[b] + 1):  # e2 = s2 - 1: nothing from B
                    seg1, seg2 = ta[s1 : e1 + 1], tb[s2 : e2 + 1]
                    news_a = [ta[:s1] + x + ta[e1 + 1 :] for x in (seg2, seg2[::-1])]
                    news_b = [tb[:s2] + x + tb[e2 + 1 :] for x in (seg1, seg1[::-1])]
                    ca = [_cost(cost, x) for x in news_a]
                    cb = [_cost(cost, x) for x in news_b]
                    da = _segment_in(cost, routes, pre, a, s1 - 1, e1 + 1, b, s2, e2)
                    db = _segment_in(cost, routes, pre, b, s2 - 1, e2 + 1, a, s1, e1)
                    assert da == pytest.approx(min(ca) - rcost[a], abs=1e-9)
                    assert db == pytest.approx(min(cb) - rcost[b], abs=1e-9)
                    if _exchange_may_improve(cost, routes, pre, rcost, cur, h, a, b, s1, e1,
                                             s2, e2, rcost[a] >= cur, rcost[b] >= cur):
                        continue
                    for na, nb in itertools.product(ca, cb):
                        assert not improves(rcost, cur, a, b, na, nb, limit)
