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


def _held_by_its_node(h, k: int, above: float, leg: float):  # type: ignore[no-untyped-def]
    """Drone k stopped on its take-off leg ``above`` metres over its first tree's point,
    held 1 s, then flew on to it in ``leg`` seconds; it failed there."""
    first = h.segments[k][0]
    x = int(first.node1)
    q = np.asarray(h.plan.mission.flight_points[x], dtype=np.float64) + np.array([0.0, 0.0, above])
    t1 = first.t1 - 0.5
    cut = dataclasses.replace(first, t1=t1, p1=q, node1=None, battery1=first.battery0 - (t1 - first.t0))
    hold = dataclasses.replace(cut, kind="hold", t0=t1, t1=t1 + 1.0, p0=q, p1=q, node0=None,
                               node1=None, battery0=cut.battery1, battery1=cut.battery1 - 1.0)
    on = dataclasses.replace(hold, kind="fly", t0=hold.t1, t1=hold.t1 + leg, node1=x,
                             p1=first.p1, battery0=hold.battery1, battery1=hold.battery1 - leg)
    segs = [list(s) for s in h.segments]
    segs[k] = [cut, hold, on]
    return dataclasses.replace(h, segments=segs, failed={**h.failed, k: on.t1})


def test_a_leg_from_a_hold_a_report_away_from_its_node_is_that_node(vehicle) -> None:  # type: ignore[no-untyped-def]
    """Stopped within a report's resolution of the node it flew to, the vehicle has reached
    it: the leg on from the hold takes no time (or what the straight line takes); from
    further away it takes the straight flight time, as before."""
    h = simulate(vehicle)
    d = vehicle.mission.drones[0]

    def errors(above: float, leg: float) -> list[str]:
        rep = check_history(_held_by_its_node(h, 0, above, leg), tol=1e-3)
        return [v for v in rep.violations if "drone 0 segment" in v]

    near = float(d.travel_time(np.zeros(3), np.array([0.0, 0.0, 0.04])))
    assert errors(0.04, 0.0) == [] and errors(0.04, near) == []
    assert errors(0.04, near + 0.05)  # slower than the straight line from there
    far = float(d.travel_time(np.zeros(3), np.array([0.0, 0.0, 0.5])))
    assert errors(0.5, far) == []
    assert errors(0.5, 0.0)  # half a metre in no time


def _held_then_sent_elsewhere(h, k: int, frac: float, dur: float):  # type: ignore[no-untyped-def]
    """Drone k stopped ``frac`` of the straight way from the base to its first tree after
    ``dur`` seconds, held 1 s, then a re-plan sent it on to another tree instead."""
    first = h.segments[k][0]
    fp = np.asarray(h.plan.mission.flight_points, dtype=np.float64)
    x = int(first.node1)
    d = h.plan.mission.drones[k]
    # the tree nearest the base, but the one it was flying to
    y = min((j for j in range(1, len(fp)) if j != x),
            key=lambda j: float(d.travel_time(first.p0, fp[j])))
    q = first.p0 + frac * (fp[x] - first.p0)
    t1 = first.t0 + dur
    cut = dataclasses.replace(first, t1=t1, p1=q, node1=None, battery1=first.battery0 - dur)
    hold = dataclasses.replace(cut, kind="hold", t0=t1, t1=t1 + 1.0, p0=q, p1=q, node0=None,
                               node1=None, battery0=cut.battery1, battery1=cut.battery1 - 1.0)
    leg = float(d.travel_time(q, fp[y]))
    on = dataclasses.replace(hold, kind="fly", t0=hold.t1, t1=hold.t1 + leg, node1=y,
                             p1=fp[y], battery0=hold.battery1, battery1=hold.battery1 - leg)
    segs = [list(s) for s in h.segments]
    segs[k] = [cut, hold, on]
    return dataclasses.replace(h, segments=segs, failed={**h.failed, k: on.t1})


def test_a_hold_then_a_re_planned_node_is_timed_from_rest(vehicle) -> None:  # type: ignore[no-untyped-def]
    """Stopped on its way to one tree, a re-plan may send the vehicle to another: the stop
    is checked against the time a flight from rest to it takes, not against the new leg."""
    h = simulate(vehicle)
    d = vehicle.mission.drones[0]
    first = h.segments[0][0]
    fp = np.asarray(vehicle.mission.flight_points, dtype=np.float64)
    q = first.p0 + 0.9 * (fp[int(first.node1)] - first.p0)
    least = float(d.travel_time(first.p0, q))

    def errors(dur: float) -> list[str]:
        rep = check_history(_held_then_sent_elsewhere(h, 0, 0.9, dur), tol=1e-3)
        return [v for v in rep.violations if "drone 0 segment 0" in v]

    assert errors(least + 0.5) == []  # braked there on its way: fine, whatever comes next
    assert errors(0.5 * least)  # there in half the time a flight from rest takes


@pytest.fixture(scope="module")
def shaped():  # type: ignore[no-untyped-def]
    return plan_for(field(n=8, heights=True, motion="vehicle"))


def _stopped_in_the_climb(h, k: int, legs: list[float], at=None):  # type: ignore[no-untyped-def]
    """Drone k's history up to its first leg between two trees, stopped in that leg's climb
    above the tree it left (or at ``at(shape)``, a point on the leg's shape), held 1 s; then
    from rest ``legs[0]`` seconds on to the next tree or, with two figures, ``legs[0]``
    seconds 1 m higher up (stopped again, held 1 s), then ``legs[1]`` seconds on to the
    tree; it failed there. Also the two rest points."""
    segs = list(h.segments[k])
    i = next(j for j, s in enumerate(segs) if s.kind == "fly" and s.node0 and s.node1)
    s = segs[i]
    a, b = int(s.node0), int(s.node1)
    shape = h.plan.mission.legs.path(a, b)
    assert len(shape) == 4 and shape[1][2] - shape[0][2] > 1.5  # a climb, level, descent
    d = h.plan.mission.drones[k]
    rests = [shape[0] + np.array([0.0, 0.0, 0.5]) if at is None else at(shape)]
    if len(legs) == 2:
        rests.append(rests[0] + np.array([0.0, 0.0, 1.0]))
    t, bat = s.t0, s.battery0
    p, node0, out = shape[0], a, segs[:i]
    for q, leg in zip(rests, [float(d.travel_time(shape[0], rests[0])) + 0.3, *legs[:-1]],
                      strict=True):
        out.append(dataclasses.replace(s, t0=t, t1=t + leg, p0=p, p1=q, node0=node0,
                                       node1=None, battery0=bat, battery1=bat - leg))
        t, bat = t + leg, bat - leg
        out.append(dataclasses.replace(s, kind="hold", t0=t, t1=t + 1.0, p0=q, p1=q,
                                       node0=None, node1=None, battery0=bat,
                                       battery1=bat - 1.0))
        t, bat, p, node0 = t + 1.0, bat - 1.0, q, None
    out.append(dataclasses.replace(s, t0=t, t1=t + legs[-1], p0=p, node0=None, battery0=bat,
                                   battery1=bat - legs[-1]))
    segments = [list(x) for x in h.segments]
    segments[k] = out
    return dataclasses.replace(h, segments=segments, failed={**h.failed, k: t + legs[-1]}), rests


def test_a_leg_from_a_hold_flies_the_rest_of_its_legs_shape(shaped) -> None:  # type: ignore[no-untyped-def]
    """Stopped in the climb above the tree it left (scenario 139 of the hold-mode campaign),
    a vehicle resumed from rest flies the rest of its leg: up to the transit altitude, the
    level part, the descent, each in its ``travel_time``. The straight line from the hold
    point to the tree is quicker than any such flight, so a leg that took it is an error;
    and a second stop is no nearer a flight from rest than the straight line allows."""
    h = simulate(shaped)
    assert check_history(h).violations == []
    d = shaped.mission.drones[0]
    _, (rest,) = _stopped_in_the_climb(h, 0, [0.0])
    seg = next(s for s in h.segments[0] if s.kind == "fly" and s.node0 and s.node1)
    shape = shaped.mission.legs.path(int(seg.node0), int(seg.node1))
    way = [rest, *shape[1:]]
    along = sum(float(d.travel_time(way[q - 1], way[q])) for q in range(1, len(way)))
    straight = float(d.travel_time(rest, shape[-1]))
    assert along > straight + 0.5

    def errors(legs: list[float]) -> list[str]:
        rep = check_history(_stopped_in_the_climb(h, 0, legs)[0], tol=1e-3)
        return [v for v in rep.violations if "drone 0 segment" in v]

    assert errors([along]) == []
    assert any("the leg takes" in v for v in errors([straight]))  # through the crown's air
    up = float(d.travel_time(rest, rest + np.array([0.0, 0.0, 1.0])))
    way = [rest + np.array([0.0, 0.0, 1.0]), *shape[1:]]
    on = sum(float(d.travel_time(way[q - 1], way[q])) for q in range(1, len(way)))
    assert errors([up + 0.1, on]) == []
    assert any("flight from rest takes" in v for v in errors([0.5 * up, on]))


def test_a_hold_by_a_corner_of_its_leg_is_timed_on_either_part(shaped) -> None:  # type: ignore[no-untyped-def]
    """Stopped a report's resolution (``AIR_POINT_EPS``) from the corner between its leg's
    level part and the descent (hold-mode campaign scenario 83: 2 cm short of it, on the
    level part, its corner's item not yet reached), the point lies on both parts: the
    vehicle flies on to the corner and down (the level part's reading), or, had it turned
    the corner, straight down (the descent's). Either is a flight from rest there; the
    checker took the descent's alone and rejected the emulator's 0.993 s for 0.989 s.
    Quicker than the straight line, or slower than the way by the corner, stays an error."""
    h = simulate(shaped)
    d = shaped.mission.drones[0]
    seg = next(s for s in h.segments[0] if s.kind == "fly" and s.node0 and s.node1)
    shape = shaped.mission.legs.path(int(seg.node0), int(seg.node1))
    corner, tree = shape[2], shape[3]
    level = (corner - shape[1]) / np.linalg.norm(corner - shape[1])
    for rest in (corner - 0.02 * level, corner - np.array([0.0, 0.0, 0.03])):  # short; past
        def errors(leg: float, rest: np.ndarray = rest) -> list[str]:
            rep = check_history(_stopped_in_the_climb(h, 0, [leg], lambda _: rest)[0],
                                tol=1e-3)
            return [v for v in rep.violations if "drone 0 segment" in v]

        by_corner = float(d.travel_time(rest, corner) + d.travel_time(corner, tree))
        straight = float(d.travel_time(rest, tree))
        assert by_corner > straight + 0.002
        assert errors(by_corner) == [], rest
        assert errors(straight) == [], rest
        assert any("the leg takes" in v for v in errors(straight - 0.01)), rest
        assert any("the leg takes" in v for v in errors(by_corner + 0.01)), rest
