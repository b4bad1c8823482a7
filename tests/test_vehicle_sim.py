"""The simulator flies the vehicle model: a failure-free run is the plan's schedule, and
drones hit by an event mid-leg finish the leg on the model's time before re-planning."""

from __future__ import annotations

import numpy as np
import pytest

from sprayplan.sim import Event, check_history, simulate
from sprayplan.sim.events import random_events

from .sim_cases import field, plan_for

BUDGET = {"budget": 30.0, "rounds": 8}  # rounds bind, never the clock


@pytest.fixture(scope="module")
def vehicle():
    return plan_for(field(n=20, motion="vehicle"))


@pytest.fixture(scope="module")
def vehicle_limited():
    free = field(n=24, motion="vehicle")
    work = plan_for(free).makespan
    trip = float(free.round_trip_time(0).max())
    return plan_for(field(n=24, motion="vehicle", swap_time=20.0,
                          endurance=max(0.5 * work, 1.3 * trip)))


def _ok(h):
    rep = check_history(h)
    assert rep.violations == []
    assert rep.lost == [] and rep.doubled == []


@pytest.mark.parametrize("which", ["vehicle", "vehicle_limited"])
def test_failure_free_vehicle_run_is_the_schedule(which, request):
    p = request.getfixturevalue(which)
    assert p.mission.motion == "vehicle"
    h = simulate(p)
    _ok(h)
    got = {s.target: s for s in h.sprays}
    for v in p.schedule():
        assert got[v.target].t == pytest.approx(v.arrive, abs=1e-9)
        assert got[v.target].end == pytest.approx(v.depart, abs=1e-9)
        # the hold flown is the whole seconds kept of the spray time
        assert v.depart - v.arrive == pytest.approx(float(p.mission.hold_time[v.target]))
    assert h.completion == pytest.approx(p.makespan, rel=1e-12)
    if which == "vehicle_limited":
        assert any(len(r.sorties) > 1 for r in p.routes)


def test_a_vehicle_drone_finishes_its_leg_before_the_re_plan(vehicle):
    t = 0.37 * vehicle.makespan
    h = simulate(vehicle, [Event(t, "fail", 0)], **BUDGET)
    _ok(h)
    # a leg cut at the event is finished, not re-flown from the air: every leg that ends at
    # a node took the model's time from the node it left, with the real turn there (from
    # the leg before it)
    mis = vehicle.mission
    legs = 0
    for k, segs in enumerate(h.segments):
        before = None
        for s in segs:
            if s.kind != "fly" or s.node1 is None or k == 0:
                continue
            origin = s.leg_from if s.leg_from is not None else s.node0
            begin = s.started if s.started is not None else s.t0
            assert origin is not None
            path = [origin, s.node1] if before is None or origin == 0 else [before, origin, s.node1]
            want = float(mis.route_leg_times(k, path)[-1])
            assert s.t1 - begin == pytest.approx(want, rel=1e-9)
            assert abs(want - float(mis.time_matrix(k)[origin, s.node1])) <= 0.5 * 0.85 + 1e-9
            before = origin if origin != s.node1 else before  # a leg of no length: no turn
            legs += 1
    assert legs > vehicle.mission.n // 2
    assert len(h.sprayed) == vehicle.mission.n


@pytest.mark.parametrize("seed", range(3))
def test_random_events_on_vehicle_plans_keep_the_history_sound(vehicle_limited, seed):
    events = random_events(np.random.default_rng(seed), vehicle_limited.mission.m,
                           vehicle_limited.makespan)
    _ok(simulate(vehicle_limited, events, seed=seed, **BUDGET))


def _home_by_rtl(h, k, rise, rtl_dur=None, **change):
    """History h with drone k's last leg home replaced by a climb of ``rise`` m cut in the
    air and a flight home from there (an RTL unless ``change`` says otherwise)."""
    import dataclasses

    from sprayplan.sim import fleet_view as fv

    segs = [list(s) for s in h.segments]
    last = segs[k][-1]
    assert last.kind == "fly" and last.node1 == 0 and last.node0 not in (0, None)
    q = last.p0 + np.array([0.0, 0.0, rise])
    climb = 2.0 * float(h.plan.mission.drones[k].travel_time(last.p0, q))
    cut = dataclasses.replace(last, t1=last.t0 + climb, p1=q, node1=None,
                              battery1=last.battery0 - climb)
    dur = fv.rtl_time(h.plan.mission, k, q) if rtl_dur is None else rtl_dur
    home = dataclasses.replace(last, t0=cut.t1, t1=cut.t1 + dur, p0=q, node0=None,
                               battery0=cut.battery1, battery1=cut.battery1 - dur,
                               started=cut.t1, rtl=True)
    home = dataclasses.replace(home, **change)
    segs[k][-1:] = [cut, home]
    return dataclasses.replace(h, segments=segs)


def test_checker_takes_an_rtl_from_the_air_on_the_rtl_time_only(vehicle):
    """A live drone sent home mid-leg flies the vehicle's RTL from where it is: the checker
    times it by the RTL model; a straight leg from the air, or a wrong time, stays an error."""
    from sprayplan.sim import fleet_view as fv

    h = simulate(vehicle)
    _ok(h)
    m = vehicle.mission
    k = 1
    _ok(_home_by_rtl(h, k, 3.0))
    q = h.segments[k][-1].p0 + np.array([0.0, 0.0, 3.0])
    rtl = fv.rtl_time(m, k, q)
    # the RTL climbs to RTL_ALT, loiters and lands: longer than the straight line home
    assert rtl > float(m.drones[k].travel_time(q, m.flight_points[0])) + 5.0
    straight = _home_by_rtl(h, k, 3.0, rtl_dur=float(m.drones[k].travel_time(
        q, m.flight_points[0])), rtl=False)
    assert any("flies straight from a point in the air" in v
               for v in check_history(straight).violations)
    fast = _home_by_rtl(h, k, 3.0, rtl_dur=0.8 * rtl)
    assert any("the leg takes" in v for v in check_history(fast).violations)
    x = int(h.segments[k][-1].node0)
    elsewhere = _home_by_rtl(h, k, 3.0, node1=x, p1=m.flight_points[x])
    assert any("RTL" in v for v in check_history(elsewhere).violations)
