"""The large-field ILS walk's acceptance (solvers/walk.py) against tuple order of sorted lists."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sprayplan.solvers.walk import sorted_no_worse

costs = st.lists(st.integers(0, 50), min_size=1, max_size=8)


@settings(max_examples=150, deadline=None)
@given(st.data())
def test_is_tuple_order_of_costs_sorted_longest_first(data):
    a = data.draw(costs)
    b = data.draw(st.lists(st.integers(0, 50), min_size=len(a), max_size=len(a)))
    want = sorted(a, reverse=True) <= sorted(b, reverse=True)
    assert sorted_no_worse(np.array(a, float), np.array(b, float)) == want


@settings(max_examples=100, deadline=None)
@given(costs, st.randoms(use_true_random=False))
def test_order_of_routes_does_not_matter_and_ties_within_rtol(a, rnd):
    b = list(a)
    rnd.shuffle(b)
    x = np.array(a, float) * 1000.0
    y = np.array(b, float) * 1000.0 * (1 + 1e-13)
    assert sorted_no_worse(x, y) and sorted_no_worse(y, x)


def test_shorter_second_route_counts_longer_longest_does_not():
    cur = np.array([10.0, 10.0, 5.0])
    assert sorted_no_worse(np.array([10.0, 9.0, 5.5]), cur)  # the plain walk keeps it too
    assert not sorted_no_worse(np.array([10.0, 10.0, 6.0]), cur)  # the plain walk would keep it
    assert not sorted_no_worse(np.array([10.5, 1.0, 1.0]), cur)
    with pytest.raises(ValueError):
        sorted_no_worse(np.array([1.0]), cur)


def test_walk_sorted_below_is_checked():
    from sprayplan.solvers.memetic import Params

    with pytest.raises(ValueError):
        Params(walk_sorted_below=0)
    assert Params(walk_sorted_below=None).walk_sorted_below is None
