"""The simulator: failure-free runs reproduce the plan, events are handled, the history
checker holds and catches tampering."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from sprayplan.sim import Event, check_history, flown_plan, simulate
from sprayplan.sim.engine import Spray
from sprayplan.sim.events import random_events
from sprayplan.sim.output import timeline_dict
from sprayplan.validate import validate

from .sim_cases import field, limited_field, plan_for

BUDGET = dict(budget=30.0, rounds=8)  # rounds bind, never the clock: runs repeat exactly


@pytest.fixture(scope="module")
def plan():
    return plan_for(field())


@pytest.fixture(scope="module")
def limited():
    return plan_for(limited_field())


@pytest.fixture(scope="module")
def tall():
    return plan_for(field(heights=True))


def _ok(h):
    rep = check_history(h)
    assert rep.violations == []
    assert rep.lost == [] and rep.doubled == []
    return rep


@pytest.mark.parametrize("which", ["plan", "limited", "tall"])
def test_failure_free_run_reproduces_schedule_and_metrics(which, request):
    p = request.getfixturevalue(which)
    h = simulate(p)
    _ok(h)
    got = {s.target: s for s in h.sprays}
    sched = p.schedule()
    assert len(got) == len(sched) == p.mission.n
    for v in sched:
        s = got[v.target]
        assert s.drone == v.drone
        assert s.t == pytest.approx(v.arrive, abs=1e-9) and s.end == pytest.approx(v.depart, abs=1e-9)
    assert h.completion == pytest.approx(p.makespan, rel=1e-12)
    for k, segs in enumerate(h.segments):
        if segs:
            assert segs[-1].t1 == pytest.approx(p.metrics.working_time[k], rel=1e-12)
            assert segs[-1].node1 == 0
    assert h.replans == [] and h.unserved == []
    if which == "limited":
        assert any(len(r.sorties) > 1 for r in p.routes)
        assert sum(s.kind == "swap" for segs in h.segments for s in segs) == \
            sum(len(r.sorties) - 1 for r in p.routes if r.sorties)


def _spraying_at(p, drone):
    """A time in the middle of one of the drone's sprays, about halfway through its work."""
    vs = [v for v in p.schedule() if v.drone == drone and v.depart > v.arrive]
    v = vs[len(vs) // 2]
    return v, 0.5 * (v.arrive + v.depart)


@pytest.mark.parametrize("which", ["plan", "tall"])
def test_failure_in_the_air_mid_spray(which, request):
    p = request.getfixturevalue(which)
    v, t = _spraying_at(p, 1)
    h = simulate(p, [Event(t, "fail", 1)], **BUDGET)
    _ok(h)
    assert h.failed == {1: t}
    assert all(s.end <= t for s in h.sprays if s.drone == 1)
    assert (v.target, 1, t) in h.aborted  # the unfinished spray did not count...
    again = [s for s in h.sprays if s.target == v.target]
    assert len(again) == 1 and again[0].drone != 1 and again[0].t > t  # ...and was redone
    assert len(h.sprayed) == p.mission.n
    assert h.segments[1][-1].t1 == t and h.segments[1][-1].node1 != 0
    assert len(h.replans) == 1 and h.replans[0].makespan == pytest.approx(h.completion, rel=1e-9)
    assert "in the air" in h.events[0]["message"]


def test_failure_in_the_air_mid_leg_starts_the_others_where_they_are(plan):
    t = 0.37 * plan.makespan
    h = simulate(plan, [Event(t, "fail", 0)], **BUDGET)
    _ok(h)
    # the survivors re-planned from points in the air: a leg that starts at no node
    open_legs = [s for k in (1, 2) for s in h.segments[k] if s.kind == "fly" and s.node0 is None
                 and s.t0 == t]
    assert open_legs
    assert h.replans[0].makespan == pytest.approx(h.completion, rel=1e-9)


def test_failure_at_the_base(plan, limited):
    h = simulate(plan, [Event(0.0, "fail", 2)], **BUDGET)
    _ok(h)
    assert h.segments[2] == [] and len(h.sprayed) == plan.mission.n
    assert "at the base" in h.events[0]["message"]
    assert h.completion > plan.makespan  # two drones do the work of three
    # during a battery swap between two sorties
    swaps = [s for s in simulate(limited).segments[0] if s.kind == "swap"]
    if swaps and swaps[0].t1 > swaps[0].t0:
        t = 0.5 * (swaps[0].t0 + swaps[0].t1)
    else:
        t = next(s.t1 for s in simulate(limited).segments[0] if s.node1 == 0)
    h = simulate(limited, [Event(t, "fail", 0)], **BUDGET)
    _ok(h)
    assert "at the base" in h.events[0]["message"]
    assert len(h.sprayed) == limited.mission.n


def test_low_battery_turns_home_and_keeps_the_battery(limited):
    k = 0
    first = next(s for s in simulate(limited).segments[k] if s.node1 == 0)  # first landing
    t = 0.5 * first.t1
    h = simulate(limited, [Event(t, "battery", k, 2.5)], **BUDGET)
    rep = _ok(h)
    assert rep.reserve_breaches == []
    land = next(s for s in h.segments[k] if s.node1 == 0 and s.t1 > t)
    assert land.t1 < first.t1  # it turned home earlier than planned
    assert land.battery1 >= -1e-9
    assert len(h.sprayed) == limited.mission.n
    # every later sortie of the drone fits its battery at 2.5 times the drain
    assert all(s.battery1 >= -1e-9 for s in h.segments[k])


def test_battery_too_weak_to_get_home_crashes_the_drone(limited):
    k = 0
    first = next(s for s in simulate(limited).segments[k] if s.node1 == 0)
    h = simulate(limited, [Event(0.9 * first.t1, "battery", k, 40.0)], **BUDGET)
    _ok(h)
    assert k in h.failed and any(e["type"] == "depleted" for e in h.events)
    assert len(h.sprayed) + len(h.unserved) == limited.mission.n


def test_all_drones_failing_reports_unserved_targets(plan):
    t = [0.2 * plan.makespan, 0.3 * plan.makespan, 0.4 * plan.makespan]
    h = simulate(plan, [Event(t[k], "fail", k) for k in range(3)], **BUDGET)
    _ok(h)
    assert h.unserved, "targets were left"
    assert sorted(h.sprayed + h.unserved) == list(range(plan.mission.n))
    assert h.replans[-1].unserved == h.unserved
    assert any(e["type"] == "unserved" for e in h.events)


def test_unreachable_targets_are_unserved_not_lost(limited):
    # the two survivors' batteries drain so fast that the far targets are out of reach
    h = simulate(limited, [Event(1.0, "fail", 0), Event(1.0, "battery", 1, 3.0),
                           Event(1.0, "battery", 2, 3.0)], **BUDGET)
    _ok(h)
    assert h.unserved and sorted(h.sprayed + h.unserved) == list(range(limited.mission.n))


def test_late_join(limited):
    h = simulate(limited, [Event(0.3 * limited.makespan, "join", 2)], **BUDGET)
    _ok(h)
    first = min(s.t0 for s in h.segments[2])
    assert first >= 0.3 * limited.makespan
    assert len(h.sprayed) == limited.mission.n and h.replans[0].t == 0.0


def test_same_seed_same_history(limited):
    rng = np.random.default_rng(5)
    events = random_events(rng, 3, limited.makespan)
    events.append(Event(0.5 * limited.makespan, "fail", 1))

    def run():
        d = timeline_dict(simulate(limited, events, seed=3, **BUDGET))
        for r in d["replans"]:
            r.pop("latency")
        for e in d["events"]:
            e.pop("latency", None)
            e["message"] = e["message"].rsplit(",", 1)[0]
        return json.dumps(d, sort_keys=True)

    assert run() == run()
    assert random_events(np.random.default_rng(9), 4, 100.0) == \
        random_events(np.random.default_rng(9), 4, 100.0)


def test_checker_catches_double_lost_and_battery(limited):
    h = simulate(limited, [Event(0.4 * limited.makespan, "fail", 1)], **BUDGET)
    _ok(h)
    s = h.sprays[3]
    bad = dataclasses.replace(h, sprays=[*h.sprays, Spray(s.target, s.drone, s.t, s.end)])
    assert check_history(bad).doubled == [s.target]
    bad = dataclasses.replace(h, sprays=[x for x in h.sprays if x.target != s.target])
    assert check_history(bad).lost == [s.target]
    bad = dataclasses.replace(h, unserved=[s.target])
    assert check_history(bad).violations
    # a drone whose battery drained faster than its segments admit
    bad = dataclasses.replace(h, factors=[[(0.0, 5.0)], *h.factors[1:]])
    assert any("battery" in v for v in check_history(bad).violations)
    # an unserved target a survivor could have reached is lost
    h2 = simulate(limited, [Event(0.2 * limited.makespan, "fail", k) for k in range(3)], **BUDGET)
    x = h2.unserved[0]
    bad = dataclasses.replace(h2, failed={0: h2.failed[0], 1: h2.failed[1]})
    assert x in check_history(bad).lost


def test_fleet_model_reserve_tank_and_swaps():
    p = plan_for(limited_field(reserve=6.0, tank=5.0, swap_time=20.0, dose=0.8))
    assert any(len(r.sorties) > 2 for r in p.routes)
    h = simulate(p)
    _ok(h)
    assert h.completion == pytest.approx(p.makespan, rel=1e-12)  # swaps included
    swaps = [s for segs in h.segments for s in segs if s.kind == "swap"]
    assert swaps and all(s.t1 - s.t0 == pytest.approx(20.0) for s in swaps)
    k = 0
    first = next(s for s in h.segments[k] if s.node1 == 0)
    h = simulate(p, [Event(0.5 * first.t1, "battery", k, 1.8),
                     Event(0.6 * first.t1, "fail", 1)], **BUDGET)
    rep = _ok(h)
    assert rep.reserve_breaches == []  # every landing keeps the 6 s reserve
    for segs in h.segments:
        assert all(s.tank1 >= -1e-9 for s in segs)
        assert all(s.battery1 >= 6.0 - 1e-6 for s in segs if s.kind == "fly" and s.node1 == 0)
    assert len(h.sprayed) == p.mission.n


# tampering with single segments: each rule of the checker names what was changed

@pytest.fixture(scope="module")
def swapping():
    return plan_for(limited_field(reserve=6.0, tank=5.0, swap_time=20.0, dose=0.8))


def _tamper(h, k, i, **change):
    """A copy of history h with segment i of drone k changed."""
    segs = [list(s) for s in h.segments]
    segs[k][i] = dataclasses.replace(segs[k][i], **change)
    return dataclasses.replace(h, segments=segs)


def _violations(h):
    return check_history(h).violations


def _delayed(h, k, i, gap):
    """History h with drone k's segments from i on (and their sprays) ``gap`` s later."""
    t = h.segments[k][i].t0
    segs = [list(s) for s in h.segments]
    segs[k] = segs[k][:i] + [dataclasses.replace(
        s, t0=s.t0 + gap, t1=s.t1 + gap, started=None if s.started is None else s.started + gap)
        for s in segs[k][i:]]
    sprays = [dataclasses.replace(s, t=s.t + gap, end=s.end + gap)
              if s.drone == k and s.t >= t else s for s in h.sprays]
    return dataclasses.replace(h, segments=segs, sprays=sprays)


def test_checker_catches_a_hover_gap_in_the_air(plan):
    h = simulate(plan)
    k = 0
    i = next(i for i, s in enumerate(h.segments[k]) if s.kind == "spray" and i > 2)
    t = h.segments[k][i].t0
    gap = 50.0
    bad = _delayed(h, k, i, gap)
    # the drone hovered 50 s at the tree, and nothing else changed: one violation, that one
    assert _violations(bad) == [
        f"drone {k} segment {i} (spray {t + gap:.2f}-{bad.segments[k][i].t1:.2f} s) starts at "
        f"{t + gap:.3f} s in the air, the previous one ended at {t:.3f} s"]
    # a gap on the ground (before a sortie) is allowed: the same shift from a takeoff passes
    p = plan_for(limited_field())
    h = simulate(p)
    i = next(i for i, s in enumerate(h.segments[k]) if s.kind == "fly" and s.node0 == 0 and i)
    t = h.segments[k][i].t0
    assert _violations(_delayed(h, k, i, gap)) == []


def test_checker_catches_a_leg_moved_to_another_tree(plan):
    h = simulate(plan)
    fp = np.asarray(plan.mission.flight_points)
    k = 0
    i, s = next((i, s) for i, s in enumerate(h.segments[k])
                if s.kind == "fly" and s.node0 not in (None, 0) and s.node1 not in (None, 0))
    other = next(j for j in range(1, plan.mission.n + 1) if j not in (s.node0, s.node1))
    # the start point moved to another tree, the leg still says it leaves its node
    v = _violations(_tamper(h, k, i, p0=fp[other]))
    where = f"drone {k} segment {i} (fly {s.t0:.2f}-{s.t1:.2f} s)"
    assert any(x.startswith(f"{where} leaves node {s.node0} from") for x in v)
    assert any(x.startswith(f"{where} starts at (") for x in v)
    # the whole start moved (node and point): it does not start where the spray before ended
    v = _violations(_tamper(h, k, i, p0=fp[other], node0=other))
    assert f"{where} starts at node {other}, the previous one ended at node {s.node0}" in v
    # a spray moved off its tree
    j = next(j for j, x in enumerate(h.segments[k]) if x.kind == "spray")
    v = _violations(_tamper(h, k, j, p0=fp[other], p1=fp[other]))
    assert any("is not at the spray point" in x for x in v)


def test_checker_catches_a_swap_that_lasts_neither_its_time_nor_until_the_failure(swapping):
    k = 0
    sw = next(s for s in simulate(swapping).segments[k] if s.kind == "swap")
    t = 0.5 * (sw.t0 + sw.t1)
    h = simulate(swapping, [Event(t, "fail", k)], **BUDGET)
    _ok(h)
    last = h.segments[k][-1]
    assert last.kind == "swap" and last.t1 == t and last.t1 - last.t0 < 20.0
    i = len(h.segments[k]) - 1
    want = (f"drone {k} segment {i} (swap {last.t0:.2f}-{t - 3:.2f} s) lasts "
            f"{t - 3 - last.t0:.3f} s: not the 20.000 s swap time, nor cut short by the "
            "drone's failure")
    assert _violations(_tamper(h, k, i, t1=t - 3)) == [want]
    # the same swap, the failure 3 s later than the history says
    bad = dataclasses.replace(h, failed={**h.failed, k: t + 3})
    assert any("nor cut short by the drone's failure" in x for x in _violations(bad))
    # a swap cut short with no failure at all
    bad = dataclasses.replace(h, failed={})
    assert any("nor cut short by the drone's failure" in x for x in _violations(bad))


def _mid_leg(p, k):
    """A time in the middle of a leg of drone k between two trees."""
    s = next(s for s in simulate(p).segments[k][4:]
             if s.kind == "fly" and s.node0 not in (None, 0) and s.node1 not in (None, 0))
    return s, 0.5 * (s.t0 + s.t1)


def test_checker_catches_a_leg_cut_in_the_air_with_the_wrong_duration(plan):
    k = 0
    leg, t = _mid_leg(plan, k)
    h = simulate(plan, [Event(t, "fail", k)], **BUDGET)
    _ok(h)
    i = len(h.segments[k]) - 1
    cut = h.segments[k][i]
    assert cut.kind == "fly" and cut.node1 is None and cut.t1 == t
    fp = np.asarray(plan.mission.flight_points)
    where = f"drone {k} segment {i} (fly {cut.t0:.2f}-{cut.t1:.2f} s)"
    # it had reached the next tree by half the leg's time
    v = _violations(_tamper(h, k, i, p1=fp[leg.node1]))
    assert v == [f"{where}: a leg cut in the air after {t - cut.t0:.3f} s has flown "
                 f"{leg.t1 - leg.t0:.3f} s of it"]
    # it stopped before the crash, where it was then (battery too): a gap in the air
    early = cut.t1 - 0.5 * (cut.t1 - cut.t0)
    pos = cut.at(early)[0]
    v = _violations(_tamper(h, k, i, t1=early, p1=pos, battery1=cut.battery1 + t - early))
    assert v == [f"drone {k}'s history ends in the air at {early:.3f} s, but it failed at "
                 f"{t:.3f} s"]
    # the survivors re-planned from the air: a cut that is not where its time puts it
    k2, j = next((k2, j) for k2 in (1, 2) for j, s in enumerate(h.segments[k2])
                 if s.kind == "fly" and s.node1 is None)
    s = h.segments[k2][j]
    far = s.p0 + 1.5 * (s.p1 - s.p0)
    bad = _tamper(_tamper(h, k2, j, p1=far), k2, j + 1, p0=far)
    assert any(x.startswith(f"drone {k2} segment {j} ") and "has flown" in x
               for x in _violations(bad))


def test_checker_catches_a_cut_leg_off_its_path_with_heights(tall):
    k = 0
    leg, t = _mid_leg(tall, k)
    h = simulate(tall, [Event(t, "battery", k, 1.2)], **BUDGET)
    _ok(h)
    i = next(i for i, s in enumerate(h.segments[k]) if s.kind == "fly" and s.node1 is None)
    rest = h.segments[k][i + 1]
    assert rest.leg_from == leg.node0 and rest.node1 == leg.node1 and rest.t0 == t
    fp = np.asarray(tall.mission.flight_points)
    moved = fp[leg.node1]  # the cut put at the leg's end, half way through its time
    v = _violations(_tamper(_tamper(h, k, i, p1=moved), k, i + 1, p0=moved))
    assert len(v) == 1 and v[0].startswith(
        f"drone {k} segment {i}: the leg from node {leg.node0} to {leg.node1}, cut "
        f"{t - leg.t0:.3f} s after it began, is at")
    # the rest of the leg taken as the rest of another leg
    v = _violations(_tamper(h, k, i + 1, leg_from=leg.node1))
    assert any("that the previous segment was not flying" in x for x in v)
    # the cut leg dropped: the rest hangs in the air after the previous segment
    segs = [list(s) for s in h.segments]
    del segs[k][i]
    v = _violations(dataclasses.replace(h, segments=segs))
    assert any("that the previous segment was not flying" in x for x in v)


@pytest.mark.parametrize("which", ["plan", "limited", "tall", "swapping"])
def test_untampered_random_histories_pass(which, request):
    p = request.getfixturevalue(which)
    cuts = 0
    for seed in range(8):
        rng = np.random.default_rng(seed)
        events = random_events(rng, p.mission.m, p.makespan)
        events += [Event(float(rng.uniform(0, p.makespan)), "battery", int(rng.integers(0, 3)),
                         float(rng.uniform(1.0, 1.3))) for _ in range(2)]
        h = simulate(p, events, seed=seed, **BUDGET)
        rep = check_history(h)
        assert rep.violations == [] and rep.lost == [] and rep.doubled == [], (seed, events)
        cuts += sum(s.kind == "fly" and s.node1 is None for segs in h.segments for s in segs)
        if which == "tall":
            cuts += sum(s.leg_from is not None for segs in h.segments for s in segs)
    assert cuts > 8  # the runs cut legs in the air


def test_flown_plan_of_a_failure_free_run_is_the_plan(plan):
    h = simulate(plan, [], **BUDGET)
    assert [r.sorties for r in flown_plan(h).routes] == [r.sorties for r in plan.routes]


def test_flown_plan_lists_what_each_drone_finished_once(limited):
    h = simulate(limited, [Event(0.4 * limited.metrics.makespan, "fail", 0)], **BUDGET)
    _ok(h)
    assert h.unserved == []
    flown = validate(flown_plan(h))  # every target exactly once, by the drone that sprayed it
    for r in flown.routes:
        assert sorted(r.targets) == sorted(s.target for s in h.sprays if s.drone == r.drone)
    assert flown.routes[0].targets != limited.routes[0].targets  # drone 0 stopped early
