"""The history checker reads live logs: positions there are reports (1e-7 degrees, whole
millimetres), so a drone cut where it stood is up to a report's resolution off its point.
That is no flight; a real move in no time stays an error."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sprayplan.sim import check_history, simulate

from .sim_cases import field, plan_for


@pytest.fixture(scope="module")
def vehicle():  # type: ignore[no-untyped-def]
    return plan_for(field(n=8, motion="vehicle"))


def _cut_at_launch(h, k: int, off: np.ndarray):  # type: ignore[no-untyped-def]
    """Drone k's history: its take-off cut at once (its link lost as it launched), where
    it reported itself, ``off`` from the base; it failed then."""
    first = h.segments[k][0]
    cut = dataclasses.replace(first, t1=first.t0, p1=first.p0 + off, node1=None,
                              battery1=first.battery0, tank1=first.tank0)
    segs = [list(s) for s in h.segments]
    segs[k] = [cut]
    return dataclasses.replace(h, segments=segs, failed={**h.failed, k: first.t0})


def test_a_cut_at_a_reported_position_by_its_resolution_is_no_flight(vehicle) -> None:  # type: ignore[no-untyped-def]
    h = simulate(vehicle)
    assert check_history(h).violations == []
    quantum = np.array([0.002, 0.005, 0.0])  # a ground report 5 mm off the base
    rep = check_history(_cut_at_launch(h, 0, quantum), tol=1e-3)
    assert not [v for v in rep.violations if "drone 0 segment 0" in v], rep.violations
    moved = np.array([0.0, 1.0, 0.0])  # a metre in no time: still an error
    rep = check_history(_cut_at_launch(h, 0, moved), tol=1e-3)
    assert any("drone 0 segment 0" in v and "straight flight" in v for v in rep.violations)
