"""Lower bounds on the makespan of any valid plan.

All bounds rest on two facts about the arc cost c (mission.cost_matrix: flight time plus
half the spray time at each end, so a closed route's summed cost is its working time):
c obeys the triangle inequality (Euclidean flight times plus node terms), and a drone
without work may take some of another's. Hence an optimal plan can be taken to use
exactly k = min(m, n) non-empty routes, and makespan >= (total cost of k routes) / k.
"""

from __future__ import annotations

import math
import time
import weakref
from collections.abc import Callable

import numpy as np

from ._kernels import frozen
from ._kernels.mtree import mtree_value
from ._kernels.tours import nearest_neighbour
from .mission import Mission

clock = time.perf_counter  # the deadlines' clock (tests give a slow one)

# mission -> (bounds by name, whether every ascent ran to its end)
_CACHE: weakref.WeakKeyDictionary[Mission, tuple[dict[str, float], bool]] = \
    weakref.WeakKeyDictionary()


def farthest_round_trip(mission: Mission) -> float:
    """Some drone must fly to the hardest target and back: max_i min_k (round trip + spray).

    Uses ``Mission.round_trip_floor``, the round trip itself for straight legs and the
    shortest closed walk when legs may break the triangle inequality (a height model).
    """
    reps, _ = mission.motion_classes()
    trips = np.min([mission.round_trip_floor(k) for k in reps], axis=0)
    return float(trips.max())


def _least(mission: Mission, kind: str) -> np.ndarray:
    """Per leg, the least time (``kind`` "time": flight; "cost": the cost matrix) any drone
    needs: the fastest drone's matrix when drones differ only in speed, else the
    elementwise minimum over the motion classes (with vertical speeds or the vehicle model,
    ``Mission.lower_time_matrix``)."""
    reps, _ = mission.motion_classes()
    if all(not mission.drones[k].vertical_model and not mission.drones[k].flies_vehicle
           for k in reps):
        fastest = int(np.argmax([d.speed for d in mission.drones]))
        return np.asarray(mission.time_matrix(fastest) if kind == "time"
                          else mission.cost_matrix(fastest))
    out: np.ndarray | None = None
    for k in reps:
        t = np.asarray(mission.lower_time_matrix(k) if kind == "time"
                       else mission.lower_cost_matrix(k))
        out = t if out is None else np.minimum(out, t)
    assert out is not None
    return frozen(out)  # fresh or the mission's own: read-only either way (one signature)


def spanning_tree_bound(mission: Mission) -> float:
    """(MST flight time of base + targets + total spray) / m.

    The m routes together form a connected graph through every node, so their summed
    flight time is at least the minimum spanning tree's.
    """
    t = np.asarray(_least(mission, "time"))
    return (mst_weight(np.minimum(t, t.T)) + float(mission.hold_time.sum())) / mission.m


def mst_weight(w: np.ndarray) -> float:
    """Weight of a minimum spanning tree of the complete graph with weights ``w`` (Prim,
    O(N^2)). Zero weights are edges like any other (coincident targets); scipy's sparse
    MST would read them as missing edges."""
    size = w.shape[0]
    if size < 2:
        return 0.0
    inside = np.zeros(size, dtype=bool)
    inside[0] = True
    dist = np.array(w[0], dtype=np.float64)
    dist[0] = np.inf
    total = 0.0
    for _ in range(size - 1):
        j = int(np.argmin(dist))
        total += float(dist[j])
        inside[j] = True
        dist = np.minimum(dist, w[j])
        dist[inside] = np.inf
    return total


def _fastest_cost(mission: Mission) -> np.ndarray:
    return _least(mission, "cost")


def _nn_tour_cost(cost: np.ndarray) -> float:
    """Cost of a nearest-neighbour tour from the base (an upper-bound estimate for the ascent)."""
    return _nn_tour(cost)[0]


def _nn_tour(cost: np.ndarray) -> tuple[float, np.ndarray]:
    """(cost, nodes 0, targets..., 0) of the nearest-neighbour tour from the base."""
    nodes = np.concatenate([[0], nearest_neighbour(cost, 0), [0]]).astype(np.int64)
    total = 0.0
    for leg in cost[nodes[:-1], nodes[1:]].tolist():  # summed in tour order
        total += leg
    return total, nodes


def routes_cost(cost: np.ndarray, k: int, tour: tuple[float, np.ndarray]) -> float:
    """The total cost of k closed routes through every target: ``tour`` (its cost and
    nodes, as ``_nn_tour``) cut back to the base at its k - 1 cheapest places. No
    ascent's bound on k routes exceeds it (a real plan's cost, the primal of the ascent)."""
    total, nodes = tour
    a, b = nodes[1:-2], nodes[2:-1]  # consecutive targets: a cut between them
    if k <= 1 or a.size == 0:
        return total
    detour = cost[a, 0] + cost[0, b] - cost[a, b]
    return total + float(np.sort(detour)[: k - 1].sum())


def ascent_iterations(n: int) -> int:
    """Subgradient steps: 300 on small fields, fewer on large ones (each step is O(n^2))."""
    return int(np.clip(4e8 / max(n, 1) ** 2, 20, 300))


def subgradient_ascent(cost: np.ndarray, k: int, twice: bool, iterations: int,
                       upper: float, start: np.ndarray | None = None,
                       deadline: float | None = None) -> float:
    """The best value of ``mtree_value`` found by Polyak-step subgradient ascent on the penalties.

    Every evaluated value is a valid bound on the total cost of k closed routes, so the
    maximum is too; ``upper`` (a rough total of some solution) only sets the step size.
    ``start`` gives the first penalties (default zero). After the first step, the ascent
    also ends at ``deadline`` (``time.perf_counter()`` seconds), with a weaker bound.
    """
    size = cost.shape[0]
    pi = np.zeros(size) if start is None else np.array(start, dtype=np.float64)
    degree = np.zeros(size, dtype=np.int64)
    best = -np.inf
    lam, stall = 2.0, 0
    for step_no in range(iterations):
        if step_no and deadline is not None and clock() >= deadline:
            break
        value = mtree_value(cost, pi, k, twice, degree)
        if value > best * (1 + 1e-9) + 1e-12:
            best, stall = value, 0
        else:
            stall += 1
            if stall >= 10:
                lam, stall = lam / 2, 0
                if lam < 1e-5:
                    break
        g = (degree[1:] - 2).astype(np.float64)
        gg = float(g @ g)
        if gg == 0.0:
            break  # every target has degree 2: the skeleton is optimal for these penalties
        step = lam * max(upper - value, 1e-3 * abs(value)) / gg
        pi[1:] += step * g
    return float(best)


def _spray_start(mission: Mission) -> np.ndarray:
    """Penalties -τ/2 cancel the spray terms of the cost, so the first tree is the flight-time
    tree plus Σ τ (which is never below the spanning-tree bound)."""
    return -0.5 * np.asarray(mission.node_spray_time)


def held_karp_bound(mission: Mission, deadline: float | None = None,
                    tour: float | None = None) -> float:
    """(Held–Karp 1-tree bound of a tour through base and targets) / m.

    The m routes joined at the base and shortcut form one tour, so their total cost (flight
    + spray) is at least the TSP optimum, which is at least the 1-tree bound with penalties.
    The cost matrix carries τ, so this is (TSP bound / v + Σ τ) / m.
    """
    cost = _fastest_cost(mission)
    if mission.n < 2:
        return farthest_round_trip(mission) / mission.m
    if tour is None:
        tour = _nn_tour_cost(cost)
    hk = subgradient_ascent(cost, 1, False, ascent_iterations(mission.n), tour,
                            _spray_start(mission), deadline)
    return hk / mission.m


def m_tree_bound(mission: Mission, deadline: float | None = None,
                 tour: float | None = None) -> float:
    """(Lagrangian bound on the total of k = min(m, n) routes) / k; the base has degree 2k.

    Tighter than the 1-tree when the base is far from the targets: every route pays the
    trip out and back, which the k-route skeleton counts k times.
    """
    cost = _fastest_cost(mission)
    k = min(mission.m, mission.n)
    if tour is None:
        tour = _nn_tour_cost(cost)
    upper = tour + 2.0 * (k - 1) * float(np.median(cost[0, 1:]))
    value = subgradient_ascent(cost, k, True, ascent_iterations(mission.n), upper,
                               _spray_start(mission), deadline)
    return value / k


def sorties_needed(mission: Mission, work: float | None = None) -> int:
    """A lower bound on the number of sorties of any plan whose total work (flight + spray,
    no swaps) is at least ``work``:
    max(1, ceil(total dose / largest tank), ceil(work / longest sortie limit)).

    Every sortie carries at most the largest tank and works at most the longest
    endurance less reserve, and all sorties together carry every dose and do all the work.
    ``work`` defaults to the best total-work bound of ``bounds``.
    """
    if work is None:
        work = total_work_bound(bounds(mission), mission)
    need = 1
    tanks = [d.tank for d in mission.drones if d.tank is not None]
    if len(tanks) == mission.m:
        need = max(need, _ceil(mission.total_dose / max(tanks)))
    limits = [d.sortie_limit for d in mission.drones if d.sortie_limit is not None]
    if len(limits) == mission.m:
        need = max(need, _ceil(work / max(limits)))
    return need


def multi_sortie_bound(mission: Mission, work: float) -> float:
    """(W + (S - m) * least swap time) / m, with W a bound on the total work and
    S = ``sorties_needed(mission, W)``.

    At most m sorties (one per drone) can go without a swap before them; each other
    sortie follows a swap of at least the smallest swap time in the fleet. Valid for mixed
    fleets: every figure uses the most favourable drone.
    """
    s = sorties_needed(mission, work)
    swap = min(d.swap_time for d in mission.drones)
    return (work + max(0, s - mission.m) * swap) / mission.m


def _work_capacity(t: float, limit: float | None, swap: float) -> float:
    """Most work (flight + spray) one drone can do within t seconds: with c sorties it does
    at most min(c x limit, t - (c - 1) x swap); the best c is next to (t + swap) / (limit + swap)."""
    if limit is None:
        return t
    if t <= 0:
        return 0.0
    c_star = (t + swap) / (limit + swap)
    best = 0.0
    for c in {max(1, math.floor(c_star)), max(1, math.ceil(c_star))}:
        best = max(best, min(c * limit, t - (c - 1) * swap))
    return best


def _sortie_capacity(t: float, shortest: float, swap: float) -> float:
    """Most sorties one drone can fly within t seconds, each at least ``shortest`` long."""
    if t < shortest:
        return 0.0
    if shortest + swap <= 0:
        return math.inf
    return float(math.floor((t + swap) / (shortest + swap) + 1e-12))


def _least_t(ok: Callable[[float], bool], hi: float) -> float:
    """The least t in [0, hi] with ok(t) (ok monotone; ok(hi) assumed), by bisection."""
    lo = 0.0
    if ok(lo):
        return 0.0
    for _ in range(200):
        if hi - lo <= 1e-12 * max(1.0, hi):
            break
        mid = 0.5 * (lo + hi)
        if ok(mid):
            hi = mid
        else:
            lo = mid
    return lo


def fleet_capacity_bound(mission: Mission, work: float) -> float:
    """The least T by which the fleet can do ``work`` seconds of flight + spray and carry
    every litre, drone by drone: drone k does at most max_c min(c L_k, T - (c - 1) s_k) work
    (c sorties of at most L_k = endurance less reserve, a swap s_k before all but the
    first) and carries at most Q_k per sortie it can fly in T (each at least its shortest
    round trip long). Both totals must reach the mission's: two necessary conditions,
    so the larger of the two least T is a lower bound on the makespan."""
    drones = mission.drones
    if work <= 0:
        return 0.0
    hi = work + sum((work / d.sortie_limit + 1) * (d.swap_time + d.sortie_limit)
                    for d in drones if d.sortie_limit is not None) + 1.0
    t_work = _least_t(lambda t: sum(_work_capacity(t, d.sortie_limit, d.swap_time)
                                    for d in drones) >= work * (1 - 1e-12), hi)
    t_dose = 0.0
    litres = mission.total_dose
    if litres > 0 and all(d.tank is not None for d in drones):
        shortest = [float(np.min(mission.round_trip_floor(k))) for k in range(mission.m)]
        hi2 = max(shortest) + (litres / min(d.tank or 1.0 for d in drones) + 1) * (
            max(shortest) + max(d.swap_time for d in drones))

        def carries(t: float) -> bool:
            return sum((d.tank or 0.0) * _sortie_capacity(t, shortest[k], d.swap_time)
                       for k, d in enumerate(drones)) >= litres * (1 - 1e-12)

        t_dose = _least_t(carries, hi2)
    return max(t_work, t_dose)


def total_work_bound(values: dict[str, float], mission: Mission) -> float:
    """The best bound on the total work of all routes that the per-drone bounds imply."""
    k = min(mission.m, mission.n)
    w = [values[name] * mission.m for name in ("spanning_tree", "held_karp") if name in values]
    if "m_tree" in values:
        w.append(values["m_tree"] * k)
    if not w:  # a large field's bounds: the sorties bound's least total work (one type)
        from .large import one_type
        from .large.bound import sortie_bound

        w.append(sortie_bound(mission)["least_work"] if mission.n >= 2 and mission.has_limits
                 and one_type(mission) else float(mission.hold_time.sum()))
    return max(w)


def _ceil(x: float) -> int:
    """ceil, forgiving float noise just above an integer (so 40.0000000001 L / 40 L is 1)."""
    return max(1, math.ceil(x - 1e-9 * max(1.0, abs(x))))


def bounds(mission: Mission, deadline: float | None = None) -> dict[str, float]:
    """Every bound by name (cached per mission object).

    With a ``deadline`` (``time.perf_counter()`` seconds) the two subgradient ascents share
    the time left and stop there: the bounds stay valid, only weaker. A cut-short result
    is cached too (later calls with a deadline reuse it; a call without one recomputes;
    ``deadline=math.inf`` takes what is cached, else computes in full).
    """
    if mission in _CACHE:
        values, complete = _CACHE[mission]
        if complete or deadline is not None:
            return dict(values)
    from .solvers import large_field, large_mixed

    if large_field(mission):  # no n x n matrix: the sparse sorties bound
        from .large.bound import large_lower_bound

        _CACHE[mission] = ({"large_sorties": large_lower_bound(mission)}, True)
        return dict(_CACHE[mission][0])
    if large_mixed(mission):  # nor for a mixed fleet or one without limits
        from .large.bound_mixed import mixed_bound

        _CACHE[mission] = (mixed_bound(mission), True)
        return dict(_CACHE[mission][0])
    from .large import one_type

    out = {"round_trip": farthest_round_trip(mission)}
    if mission.n <= 2000:  # dominated by the 1-tree below, and O(n^2) Python steps
        out["spanning_tree"] = spanning_tree_bound(mission)
    # priced at the fastest drone's speed, which no route can beat
    cost = _fastest_cost(mission)
    tour = _nn_tour(cost) if mission.n >= 2 else None
    k = min(mission.m, mission.n)
    # an ascent whose value cannot pass the bounds at hand (a real plan's cost caps it)
    # is skipped when no work bound below needs its value: the best bound stays the same
    floor = max(out.values()) * (1 + 1e-9) if not mission.has_limits else -math.inf
    half = None if deadline is None else 0.5 * (clock() + deadline)
    complete = True
    if tour is None or tour[0] / mission.m > floor:
        out["held_karp"] = held_karp_bound(mission, half, None if tour is None else tour[0])
        complete = half is None or clock() < half
    if tour is None or routes_cost(cost, k, tour) / k > max(floor, out.get("held_karp", 0.0)):
        out["m_tree"] = m_tree_bound(mission, deadline, None if tour is None else tour[0])
        complete = complete and (deadline is None or clock() < deadline)
    if mission.has_limits:
        work = total_work_bound(out, mission)
        out["multi_sortie"] = multi_sortie_bound(mission, work)
        out["fleet_capacity"] = fleet_capacity_bound(mission, work)
        if one_type(mission) and mission.n >= 2:  # radial sorties bound (a neighbour each)
            from .large.bound import large_lower_bound

            out["sorties"] = large_lower_bound(mission)
    _CACHE[mission] = (out, complete)
    return dict(out)


def lower_bound(mission: Mission, deadline: float | None = None) -> float:
    """The best of the bounds above (see :func:`bounds` for ``deadline``)."""
    return max(bounds(mission, deadline).values())
