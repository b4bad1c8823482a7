"""Fleet model: leg times with vertical speeds, sortie limits, presets, multi-sortie plans."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sprayplan import Mission, solve
from sprayplan.bounds import lower_bound, sorties_needed
from sprayplan.errors import InfeasibleError, InputError, PlanValidationError
from sprayplan.fleet import PRESETS, Drone, fleet_from_dict, parse_fleet, preset
from sprayplan.heights import HeightModel
from sprayplan.plan import Plan
from sprayplan.sorties import cut_tours, fleet_arrays, rebalance, split_tour, working_times
from sprayplan.validate import check, validate

from .fleet_cases import brute_force_fleet, tiny_fleet_mission


def _sortie_time(mission: Mission, k: int, sortie: list[int]) -> float:
    nodes = [0, *(t + 1 for t in sortie), 0]
    return sum(float(mission.leg_time(k, a, b)) for a, b in itertools.pairwise(nodes)) \
        + float(mission.spray_time[sortie].sum())


# --- leg times ---------------------------------------------------------------------------

def test_vertical_time_is_climb_or_descent_rate_and_the_potential_form():
    d = Drone(speed=5.0, climb_speed=2.0, descent_speed=4.0)
    a, b = np.array([0.0, 0.0, 0.0]), np.array([3.0, 4.0, 6.0])
    assert float(d.travel_time(a, b)) == pytest.approx(5 / 5 + 6 / 2)
    assert float(d.travel_time(b, a)) == pytest.approx(5 / 5 + 6 / 4)
    dz = np.array([-3.0, 0.0, 2.5])
    pot = np.abs(dz) * (1 / 2 + 1 / 4) / 2 + dz * (1 / 2 - 1 / 4) / 2
    assert np.allclose(d.vertical_time(dz), pot)
    # without vertical speeds the paper's straight 3D leg, exactly
    plain = Drone(speed=5.0)
    assert float(plain.travel_time(a, b)) == np.sqrt(25 + 36) / 5


@settings(max_examples=40, deadline=None)
@given(st.integers(2, 7), st.integers(0, 2**31 - 1), st.booleans())
def test_closed_sorties_take_the_same_time_both_ways(n, seed, heights):
    rng = np.random.default_rng(seed)
    d = Drone(speed=float(rng.uniform(1, 8)), climb_speed=float(rng.uniform(0.2, 3)),
              descent_speed=float(rng.uniform(0.2, 3)))
    targets = rng.uniform(0, 30, size=(n, 3))
    targets[:, 2] = rng.uniform(0, 10, size=n)
    mission = Mission.build([0, 0, 0], targets, drones=[d], spray_time=rng.uniform(0, 2, n),
                            heights=HeightModel(corridor=2.0) if heights else None)
    sortie = [int(t) for t in rng.permutation(n)]
    fwd = _sortie_time(mission, 0, sortie)
    back = _sortie_time(mission, 0, sortie[::-1])
    assert fwd == pytest.approx(back, rel=1e-9)
    # the symmetric cost matrix gives the closed sortie's working time exactly
    c = np.asarray(mission.cost_matrix(0))
    assert np.array_equal(c, c.T)
    nodes = [0, *(t + 1 for t in sortie), 0]
    assert sum(c[a, b] for a, b in itertools.pairwise(nodes)) == pytest.approx(fwd, rel=1e-9)
    # legs themselves are not symmetric when heights differ
    t = np.asarray(mission.time_matrix(0))
    if d.climb_speed != d.descent_speed and not heights:
        assert not np.allclose(t, t.T)


def test_time_matrix_cache_distinguishes_vertical_speeds():
    pts = [[10, 0, 5], [0, 10, 0]]
    a = Drone(speed=2.0)
    b = Drone(speed=2.0, climb_speed=0.5)
    mission = Mission.build([0, 0, 0], pts, drones=[a, b])
    assert not mission.uniform_fleet
    assert not np.allclose(mission.time_matrix(0), mission.time_matrix(1))
    assert float(mission.time_matrix(1)[0, 1]) == pytest.approx(10 / 2 + 5 / 0.5)


# --- drones, presets, fleet files ----------------------------------------------------------

def test_presets_carry_their_figures():
    t40 = preset("T40")
    assert (t40.tank, t40.endurance, t40.preset) == (40.0, 420.0, "t40")
    assert all(p.sources for p in PRESETS.values())
    assert preset("t40", reserve=30).sortie_limit == 390.0
    with pytest.raises(InputError, match="unknown drone preset"):
        preset("t1000")


@pytest.mark.parametrize("kw, match", [
    ({"reserve": 10}, "needs an endurance"),
    ({"endurance": 60, "reserve": 60}, "less than the endurance"),
    ({"tank": 0}, "tank"),
    ({"swap_time": -1}, "swap time"),
    ({"climb_speed": float("nan")}, "climb speed"),
])
def test_bad_drone_fields(kw, match):
    with pytest.raises(InputError, match=match):
        Drone(**kw)


def test_fleet_files_json_and_yaml():
    text = '{"defaults": {"swap_time": 90}, "drones": [{"preset": "t40", "count": 2}, ' \
           '{"speed": 5, "endurance": 600, "tank": 20, "name": "small"}]}'
    fleet = parse_fleet(text, "fleet.json")
    assert len(fleet) == 3 and fleet[0] == fleet[1]
    assert fleet[0].tank == 40 and fleet[0].swap_time == 90 and fleet[2].swap_time == 90
    yaml_text = "drones:\n  - preset: t20p\n    reserve: 30\n  - t40\n"
    fy = parse_fleet(yaml_text, "fleet.yaml")
    assert [d.preset for d in fy] == ["t20p", "t40"] and fy[0].reserve == 30
    with pytest.raises(InputError, match="no drones"):
        parse_fleet('{"drones": []}', "f.json")
    with pytest.raises(InputError, match="unknown drone field 'tonk'") as e:
        fleet_from_dict([{"tonk": 3}], file="f.json")
    assert "drones[0].tonk" in str(e.value)
    with pytest.raises(InputError, match=r"f.json.*drones\[1\].tank"):
        fleet_from_dict([{"speed": 2}, {"tank": -2}], file="f.json")


def test_empty_fleet_is_an_input_error():
    with pytest.raises(InputError, match="no drones"):
        Mission.build([0, 0, 0], [[1, 1, 0]], drones=[])


# --- infeasible missions name the tree -------------------------------------------------------

def test_tree_out_of_battery_range_is_named():
    m = Mission.build([0, 0, 0], [[10, 0, 0], [300, 0, 0]], drones=2, endurance=120, reserve=20,
                      ids=["a", "far-tree"])
    with pytest.raises(InfeasibleError, match=r"far-tree.*endurance less reserve"):
        solve(m, "greedy")


def test_tree_dose_over_every_tank_is_named():
    m = Mission.build([0, 0, 0], [[10, 0, 0], [20, 0, 0]], drones=[Drone(tank=2), Drone(tank=3)],
                      dose=[1.0, 3.5], ids=["ok", "thirsty"])
    with pytest.raises(InfeasibleError, match=r"thirsty.*3.5 L.*largest 3 L"):
        solve(m, "greedy")


def test_mixed_fleet_where_no_single_drone_can_serve_a_tree():
    far_small = Drone(speed=10.0, endurance=100.0, tank=1.0)  # reaches, cannot carry
    big_slow = Drone(speed=1.0, endurance=100.0, tank=10.0)  # carries, cannot reach
    m = Mission.build([0, 0, 0], [[5, 0, 0], [200, 0, 0]], drones=[far_small, big_slow],
                      dose=[0.5, 2.0], ids=["near", "orchard-7"])
    with pytest.raises(InfeasibleError, match="no drone can serve target orchard-7"):
        m.check_feasible()


# --- the validator ------------------------------------------------------------------------

def test_validator_checks_tank_reserve_and_swaps():
    d = Drone(speed=1.0, endurance=50.0, reserve=10.0, tank=2.0, swap_time=7.0)
    m = Mission.build([0, 0, 0], [[10, 0, 0], [-10, 0, 0], [0, 15, 0]], drones=[d],
                      dose=[1.0, 1.5, 0.5])
    ok = Plan.from_sorties(m, [[[0], [1], [2]]])
    validate(ok)
    assert ok.metrics.working_time[0] == pytest.approx(20 + 20 + 30 + 2 * 7)
    assert ok.metrics.swap_time[0] == pytest.approx(14)
    # two trees in one sortie: 2.5 L in a 2 L tank
    over_tank = Plan.from_sorties(m, [[[0, 1], [2]]])
    assert any("2.500 L, over the 2.000 L tank" in v for v in check(over_tank))
    # 0 then 2: 10 + 18.03 + 15 = 43 s: within the 50 s endurance but over 40 s (reserve)
    over_reserve = Plan.from_sorties(m, [[[0, 2], [1]]])
    msgs = check(over_reserve)
    assert any("over the 40.000 s endurance less the 10.000 s reserve" in v for v in msgs)
    # a file that reports working times without the swaps is caught
    with pytest.raises(PlanValidationError, match="reported drone 0 working time"):
        validate(ok, {"working_time": [70.0]})
    with pytest.raises(PlanValidationError, match="reported drone 0 sortie 2 time"):
        validate(ok, {"sortie_times": [[20.0, 20.0, 31.0]]})


def test_schedule_waits_the_swap_time_between_sorties():
    d = Drone(speed=2.0, endurance=100.0, swap_time=30.0)
    m = Mission.build([0, 0, 0], [[10, 0, 0], [-10, 0, 0]], drones=[d], spray_time=1.0)
    plan = Plan.from_sorties(m, [[[0], [1]]])
    v = plan.schedule()
    assert v[0].arrive == pytest.approx(5) and v[0].depart == pytest.approx(6)
    assert v[1].arrive == pytest.approx(11 + 30 + 5)
    st_ = plan.sortie_schedule()
    assert [(s.takeoff, s.landing) for s in st_] == [pytest.approx((0, 11)), pytest.approx((41, 52))]
    assert plan.metrics.makespan == pytest.approx(52)


# --- exact split, bound and solver against brute force --------------------------------------------

@settings(max_examples=25, deadline=None)
@given(st.integers(1, 5), st.integers(1, 2), st.integers(0, 2**31 - 1), st.booleans(),
       st.booleans())
def test_split_over_all_orders_finds_the_brute_force_optimum(n, m, seed, mixed, vertical):
    rng = np.random.default_rng(seed)
    mission = tiny_fleet_mission(rng, n, m, mixed=mixed, vertical=vertical)
    try:
        mission.check_feasible()
    except InfeasibleError:
        return
    best = brute_force_fleet(mission)
    assert math.isfinite(best)
    fa = fleet_arrays(mission)
    found = math.inf
    for perm in itertools.permutations(range(n)):
        value, sorties = split_tour(mission, list(perm), fa, rtol=1e-12)
        if math.isfinite(value):
            plan = Plan.from_sorties(mission, sorties)
            validate(plan)
            assert plan.metrics.makespan == pytest.approx(value, rel=1e-9, abs=1e-9)
            found = min(found, value)
    assert found == pytest.approx(best, rel=1e-7)
    lb = lower_bound(mission)
    assert lb <= best * (1 + 1e-9)
    result = solve(mission, "greedy")
    validate(result.plan)
    assert result.plan.metrics.makespan >= best * (1 - 1e-9)


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 9), st.integers(1, 3), st.integers(0, 2**31 - 1), st.booleans(),
       st.booleans())
def test_split_kernel_matches_its_twin(n, m, seed, mixed, heights):
    from sprayplan._kernels import reference_sorties
    from sprayplan._kernels.sorties import split_sorties

    rng = np.random.default_rng(seed)
    mission = tiny_fleet_mission(rng, n, m, mixed=mixed, heights=heights)
    fa = fleet_arrays(mission)
    tour = rng.permutation(n).astype(np.int64) + 1
    v, start, end, drone = split_sorties(fa.costs, fa.cls, fa.limit, fa.tank, fa.swap, tour,
                                         fa.dose, fa.slack, 0.0, 1e-10)
    tv, tw = reference_sorties.split_sorties(list(fa.costs), list(fa.cls), list(fa.limit),
                                             list(fa.tank), list(fa.swap), list(tour),
                                             list(fa.dose), list(fa.slack), 0.0, 1e-10)
    if math.isinf(tv):
        assert math.isinf(v)
        return
    assert v == pytest.approx(tv, rel=1e-12)
    assert [tuple(int(x) for x in t) for t in zip(start, end, drone)] == tw


def test_sorties_needed_and_swaps_in_the_bound():
    # 4 trees of 1 L each, 2 L tanks, 2 drones: at least 2 sorties, no swap forced
    pts = [[10, 0, 0], [11, 0, 0], [-10, 0, 0], [-11, 0, 0]]
    m2 = Mission.build([0, 0, 0], pts, drones=2, tank=2.0, swap_time=100.0, dose=1.0)
    assert sorties_needed(m2) == 2
    # one drone with 1 L tanks: 4 sorties, so 3 swaps of 100 s are forced
    m1 = Mission.build([0, 0, 0], pts, drones=1, tank=1.0, swap_time=100.0, dose=1.0)
    assert sorties_needed(m1) == 4
    assert lower_bound(m1) >= 300.0
    plan = solve(m1, "greedy").plan
    assert len(plan.routes[0].sorties) == 4
    assert plan.metrics.makespan == pytest.approx(20 + 22 + 20 + 22 + 3 * 100)


# --- single-sortie missions are planned as before ---------------------------------------------

def test_single_sortie_missions_unchanged(rng):
    from sprayplan.io import mission_to_dict, plan_to_dict
    from sprayplan.solvers.greedy import nearest_neighbour_order, split_order

    targets = rng.uniform(0, 50, size=(30, 3))
    for endurance in (None, 1e4):
        m = Mission.build([0, 0, 0], targets, drones=3, speed=2.0, spray_time=1.0,
                          endurance=endurance)
        result = solve(m, "greedy")
        value, tours = split_order(m, nearest_neighbour_order(m.cost_matrix(0)))
        assert result.plan.tours == tours
        assert result.plan.metrics.makespan == pytest.approx(value, rel=1e-12)
        d = plan_to_dict(result.plan)
        assert "fleet" not in d["mission"] and "dose" not in d["mission"]
        assert "swap_time" not in d["drones"][0]
        assert set(mission_to_dict(m)) >= {"drones", "speed", "endurance"}


# --- baseline and sortie moves ---------------------------------------------------------------

def test_cut_tours_and_rebalance_give_valid_plans(rng):
    d = Drone(speed=3.0, endurance=80.0, reserve=5.0, tank=3.0, swap_time=20.0)
    targets = rng.uniform(0, 40, size=(40, 3))
    m = Mission.build([0, 0, 0], targets, drones=[d, d, d], spray_time=0.5, dose=0.4)
    tours = [list(range(0, 25)), list(range(25, 35)), list(range(35, 40))]
    cut = cut_tours(m, tours)
    plan = Plan.from_sorties(m, cut)
    validate(plan)
    assert [t for ss in cut for s in ss for t in s] == list(range(40))
    fa = fleet_arrays(m)
    better = rebalance(m, cut, fa)
    validate(Plan.from_sorties(m, better))
    assert max(working_times(m, fa, better)) <= max(working_times(m, fa, cut)) + 1e-9
    assert max(working_times(m, fa, better)) < max(working_times(m, fa, cut))  # tour 0 is long


def test_mixed_fleet_plans_respect_each_drones_limits(rng):
    fast_small = Drone(speed=6.0, endurance=60.0, tank=1.0, swap_time=15.0, name="fast")
    slow_big = Drone(speed=2.0, endurance=200.0, tank=5.0, swap_time=40.0, name="big")
    targets = rng.uniform(0, 60, size=(60, 3))
    m = Mission.build([0, 0, 0], targets, drones=[fast_small, slow_big, fast_small],
                      spray_time=0.3, dose=0.2)
    result = solve(m, "greedy")
    plan = validate(result.plan)
    for r in plan.routes:
        d = m.drones[r.drone]
        for s in r.sorties:
            assert float(m.dose[list(s)].sum()) <= d.tank + 1e-9
            assert _sortie_time(m, r.drone, list(s)) <= d.endurance + 1e-6
    assert plan.lower_bound is not None and plan.lower_bound <= plan.metrics.makespan


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 12), st.integers(0, 2**31 - 1))
def test_two_opt_kernel_matches_its_twin_and_never_lengthens(n, seed):
    from sprayplan._kernels import reference_sorties
    from sprayplan._kernels.sorties import two_opt_closed

    rng = np.random.default_rng(seed)
    mission = tiny_fleet_mission(rng, n, 1)
    c = np.asarray(mission.cost_matrix(0))
    route = rng.permutation(n).astype(np.int64) + 1
    got = two_opt_closed(c, route)
    assert list(got) == reference_sorties.two_opt_closed(c.tolist(), route)
    assert sorted(got) == sorted(route)

    def length(r):
        nodes = [0, *r, 0]
        return sum(c[a, b] for a, b in itertools.pairwise(nodes))

    assert length(got) <= length(route) + 1e-9


def test_split_each_cuts_every_drone_tour_optimally_for_that_drone():
    from sprayplan.sorties import improve_sorties, split_each

    rng = np.random.default_rng(7)
    mission = tiny_fleet_mission(rng, 5, 2, mixed=True)
    mission.check_feasible()
    tours = [[0, 1, 2], [3, 4]]
    try:
        sorties = split_each(mission, tours)
    except InfeasibleError:
        return
    plan = validate(Plan.from_sorties(mission, sorties))
    assert [t for s in sorties[0] for t in s] == [0, 1, 2]
    # no cut of drone 0's order is better than the split's
    best = math.inf
    for mask in range(4):
        cuts = [0] + [q + 1 for q in range(2) if mask >> q & 1] + [3]
        cand = [[tours[0][a:b] for a, b in itertools.pairwise(cuts)], sorties[1]]
        if not check(Plan.from_sorties(mission, cand)):
            best = min(best, Plan.from_sorties(mission, cand).metrics.working_time[0])
    assert plan.metrics.working_time[0] == pytest.approx(best, rel=1e-8)
    better = improve_sorties(mission, sorties)
    validate(Plan.from_sorties(mission, better))


@pytest.mark.parametrize("method", ["memetic", "hierarchical", "conventional", "greedy"])
def test_every_method_plans_sorties_within_each_drones_limits(method):
    from sprayplan import MaxIterations

    rng = np.random.default_rng(11)
    fast_small = Drone(speed=6.0, endurance=60.0, reserve=5.0, tank=1.0, swap_time=15.0)
    slow_big = Drone(speed=3.0, endurance=200.0, tank=5.0, swap_time=40.0, climb_speed=1.0)
    targets = rng.uniform(0, 50, size=(40, 3))
    targets[:, 2] = rng.uniform(0, 5, size=40)
    for fleet in ((fast_small, fast_small), (fast_small, slow_big, fast_small)):
        m = Mission.build([0, 0, 0], targets, drones=fleet, spray_time=0.3, dose=0.2)
        result = solve(m, method, stop=MaxIterations(30), seed=1)
        plan = validate(result.plan)
        assert sum(len(r.sorties) for r in plan.routes) >= sorties_needed(m) >= 2
        for r in plan.routes:
            d = m.drones[r.drone]
            for s in r.sorties:
                assert float(m.dose[list(s)].sum()) <= d.tank + 1e-9
                assert _sortie_time(m, r.drone, list(s)) <= d.sortie_limit + 1e-6
        assert plan.lower_bound <= plan.metrics.makespan


def test_multi_sortie_memetic_is_deterministic_and_beats_the_naive_cut():
    from sprayplan import MaxIterations
    from sprayplan.demo import demo_mission
    from sprayplan.sorties import relaxed

    base = demo_mission(n=150, drones=2)
    d = Drone(speed=2.0, endurance=120.0, reserve=10.0, tank=3.0, swap_time=20.0)
    m = base.replace(drones=(d, d), dose=np.full(base.n, 0.1), spray_time=np.full(base.n, 0.5))
    a = solve(m, "memetic", stop=MaxIterations(40), seed=3)
    b = solve(m, "memetic", stop=MaxIterations(40), seed=3)
    assert a.plan.routes == b.plan.routes
    validate(a.plan)
    single = solve(relaxed(m), "memetic", stop=MaxIterations(20), seed=3).plan
    naive = validate(Plan.from_sorties(m, cut_tours(m, single.tours)))
    assert a.makespan <= naive.metrics.makespan * (1 + 1e-9)


def test_fleet_capacity_bound_by_hand():
    from sprayplan.bounds import fleet_capacity_bound

    d = Drone(speed=1.0, endurance=110.0, reserve=10.0, swap_time=10.0)
    one = Mission.build([0, 0, 0], [[1, 0, 0]], drones=[d])
    # 250 s of work in sorties of at most 100 s: 3 sorties and 2 swaps, T = 250 + 20
    assert fleet_capacity_bound(one, 250.0) == pytest.approx(270.0, rel=1e-9)
    two = one.replace(drones=(d, d))
    # two drones: 125 s each in 2 sorties, one swap each: T = 135
    assert fleet_capacity_bound(two, 250.0) == pytest.approx(135.0, rel=1e-9)
    # tanks: 10 L in 2 L tanks = 5 sorties of >= 2 s (round trip to the tree) + 4 swaps
    tanked = Mission.build([0, 0, 0], [[1, 0, 0]], drones=[Drone(speed=1.0, tank=2.0,
                                                                 swap_time=10.0)], dose=10.0)
    assert fleet_capacity_bound(tanked, 1.0) == pytest.approx(5 * 2 + 4 * 10, rel=1e-9)


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 40), st.integers(0, 2**31 - 1), st.booleans())
def test_travel_matrix_is_travel_time_of_every_pair_bit_for_bit(n, seed, vertical):
    rng = np.random.default_rng(seed)
    d = Drone(speed=float(rng.uniform(1, 8)),
              climb_speed=float(rng.uniform(0.2, 3)) if vertical else None,
              descent_speed=float(rng.uniform(0.2, 3)) if vertical else None)
    p = rng.uniform(-1e4, 1e4, size=(n, 3)) * rng.choice([1e-3, 1.0, 7.3], size=(n, 1))
    full = d.travel_matrix(p)
    assert full.shape == (n, n)
    assert np.array_equal(full, d.travel_time(p[:, None, :], p[None, :, :]))
