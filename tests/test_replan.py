"""The re-planner: the exact sortie cut against brute force, the open-start local search
against its twin, and re-plans that keep their promises."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sprayplan._kernels import reference_memetic as ref
from sprayplan.sim import Start, replan
from sprayplan.sorties.split import split_drone

from .conftest import random_mission
from .sim_cases import field, limited_field, plan_for
from .twin_cases import open_start_case

seeds = st.integers(0, 2**31 - 1)


def _brute_cut(times, tau, dose, seq, row, ready, airborne, u0, l0, u, cap, swap):
    """Every way to cut seq into an open first sortie and closed ones."""
    n = len(seq)
    best = math.inf
    for j0 in range(n + 1) if airborne else [0]:
        first = seq[:j0]
        rest = seq[j0:]
        if airborne:
            nodes = [x + 1 for x in first] + [0]
            w = float(row[nodes[0]]) + sum(float(times[a, b]) for a, b in itertools.pairwise(nodes))
            w += float(tau[first].sum()) if first else 0.0
            if first and (w > u0 or dose[first].sum() > l0):
                continue
            clock = ready + w
        else:
            clock = ready
        for cuts in itertools.product([0, 1], repeat=max(len(rest) - 1, 0)):
            bounds = [0] + [i + 1 for i, c in enumerate(cuts) if c] + [len(rest)]
            t = clock
            ok = True
            for q, (a, b) in enumerate(itertools.pairwise(bounds)):
                if b <= a:
                    continue
                s = rest[a:b]
                nodes = [0] + [x + 1 for x in s] + [0]
                w = sum(float(times[x, y]) for x, y in itertools.pairwise(nodes)) + float(tau[s].sum())
                if w > u or dose[s].sum() > cap:
                    ok = False
                    break
                t += (swap if (airborne or q > 0) else 0.0) + w
            if ok:
                best = min(best, t)
    return best


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 6), seeds, st.booleans(), st.booleans())
def test_sortie_cut_is_optimal(n_seq, seed, airborne, tanked):
    rng = np.random.default_rng(seed)
    mission = random_mission(rng, 8, 1)
    times = np.asarray(mission.time_matrix(0))
    tau = mission.spray_time
    dose = rng.uniform(0.5, 2, size=8) if tanked else np.zeros(8)
    seq = [int(x) for x in rng.permutation(8)[:n_seq]]
    row = times[int(rng.integers(1, 9))] if airborne else times[0]
    trip = mission.round_trip_time(0)
    u = float(trip.max()) * float(rng.uniform(1.0, 2.5))
    cap = float(dose.max() * rng.uniform(1.0, 3.0)) if tanked else math.inf
    u0 = float(rng.uniform(0, u))
    l0 = float(rng.uniform(0, cap)) if tanked else math.inf
    args = (times, tau, dose, seq, row, 5.0, airborne, u0, l0, u, cap, 7.0)
    got, first, sorties = split_drone(*args)
    want = _brute_cut(*args)
    assert got == pytest.approx(want, rel=1e-12)
    assert first + [x for s in sorties for x in s] == seq
    assert airborne or first == []


@settings(max_examples=60, deadline=None)
@given(st.integers(2, 12), st.integers(1, 4), seeds)
def test_open_start_local_search_matches_its_twin(n, a, seed):
    # start nodes copy a node's costs plus an offset, so equal-cost moves (ties) are common
    rng = np.random.default_rng(seed)
    mission = random_mission(rng, n, 1)
    c = open_start_case(rng, np.asarray(mission.cost_matrix()), a)
    cost, starts, tours, got = c.cost, c.starts, c.tours, c.got
    assert got == c.want
    assert [int(c.routes[r, 0]) for r in range(a)] == starts  # every start stays first
    for r in range(a):
        assert c.rcost[r] == pytest.approx(ref.route_cost(cost, [starts[r], *got[r], 0]), rel=1e-12)
    assert sorted(x for t in got for x in t) == list(range(1, n + 1))
    before = [ref.route_cost(cost, [s, *t, 0]) for s, t in zip(starts, tours, strict=True)]
    assert c.rcost.max() <= max(before) + 1e-9


def _starts(mission, t, seqs, airborne=None):
    out = []
    for k, seq in enumerate(seqs):
        d = mission.drones[k]
        e = math.inf if d.endurance is None else d.endurance
        if airborne and k in airborne:
            p = np.asarray(airborne[k], dtype=np.float64)
            out.append(Start(k, t, None, p, 0.5 * e, math.inf, 1.0, list(seq), t))
        else:
            out.append(Start(k, t, 0, np.asarray(mission.base), e, math.inf, 1.0, list(seq), t))
    return out


def test_replan_covers_every_target_once_and_warm_start_never_hurts():
    mission = field(n=40, m=3)
    plan = plan_for(mission)
    starts = _starts(mission, 0.0, plan.tours)
    res = replan(mission, 0.0, starts, list(range(mission.n)), budget=30, rounds=20, seed=1)
    got = sorted(x for p in res.plans for x in p.targets)
    assert got == list(range(mission.n)) and res.unserved == []
    assert res.makespan <= plan.makespan * (1 + 1e-9)  # the warm start is a candidate
    # the same re-plan from scratch (no warm start) also covers everything
    cold = replan(mission, 0.0, _starts(mission, 0.0, [[], [], []]), list(range(mission.n)),
                  budget=30, rounds=20, seed=1)
    assert sorted(x for p in cold.plans for x in p.targets) == list(range(mission.n))


def test_replan_low_battery_drone_flies_home_first():
    mission = limited_field()
    plan = plan_for(mission)
    far = mission.flight_points[1 + int(np.argmax(mission.round_trip_time(0)))]
    starts = _starts(mission, 10.0, plan.tours, airborne={0: far})
    home = float(mission.drones[0].travel_time(far, mission.base))
    starts[0].battery = home * 1.05  # just enough to get home
    res = replan(mission, 10.0, starts, list(range(mission.n)), budget=30, rounds=10, seed=0)
    p0 = res.plans[0]
    assert p0.first == [] and p0.home_first
    assert sorted(x for p in res.plans for x in p.targets) == list(range(mission.n))
