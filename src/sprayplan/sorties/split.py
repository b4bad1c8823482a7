"""Cutting tours into sorties: the fleet as kernel arrays, the optimal multi-sortie split
of a giant tour over the whole fleet (``split_tour``) or of each drone's own tour
(``split_each``), and the naive "fly until the battery or tank runs out" cut (a baseline)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .._kernels import frozen
from .._kernels.sorties import split_sorties
from ..mission import Mission

Sorties = list[list[list[int]]]  # sorties[drone][sortie] = [target, ...]


@dataclass(frozen=True)
class FleetArrays:
    """The fleet as the kernels see it (see _kernels/sorties.py)."""

    costs: np.ndarray  # (C, N, N)
    cls: np.ndarray  # (m,) motion class of each drone
    limit: np.ndarray  # (m,) sortie working-time limit, inf if none
    tank: np.ndarray  # (m,) litres, inf if none
    swap: np.ndarray  # (m,) seconds
    dose: np.ndarray  # (N,) litres per node, 0 at the base
    slack: np.ndarray  # (C,) how much cheaper than a direct return a detour home can be


def return_slack(cost: np.ndarray) -> float:
    """max over nodes a of cost[a, 0] minus the cheapest path from a to the base (node 0):
    0 when the costs keep the triangle inequality through the base. It bounds how much a
    sortie's cost can drop when a target is added at its end."""
    direct = np.asarray(cost[:, 0], dtype=np.float64)
    best = direct.copy()
    while True:  # Bellman-Ford on the dense graph; converges in a few rounds
        nxt = np.minimum(best, (cost + best[None, :]).min(axis=1))
        if np.array_equal(nxt, best):
            break
        best = nxt
    return float(max(0.0, float((direct - best).max())))


def fleet_arrays(mission: Mission) -> FleetArrays:
    reps, cls = mission.motion_classes()
    costs = frozen(np.ascontiguousarray(np.stack([np.asarray(mission.cost_matrix(k)) for k in reps])))
    d = mission.drones
    return FleetArrays(
        costs=costs,
        cls=np.asarray(cls, dtype=np.int64),
        limit=np.array([np.inf if x.sortie_limit is None else x.sortie_limit for x in d]),
        tank=np.array([np.inf if x.tank is None else x.tank for x in d]),
        swap=np.array([x.swap_time for x in d]),
        dose=np.concatenate([[0.0], np.asarray(mission.dose, dtype=np.float64)]),
        slack=np.array([return_slack(c) for c in costs]),
    )


def split_tour(
    mission: Mission, order: Sequence[int] | np.ndarray, fa: FleetArrays | None = None,
    lower: float = 0.0, rtol: float = 1e-9,
) -> tuple[float, Sorties]:
    """Cut a giant tour (target ids) into sorties and runs of sorties per drone, minimising
    the makespan over all such contiguous splits. (inf, []) when it cannot be covered."""
    fa = fleet_arrays(mission) if fa is None else fa
    tour = np.asarray(order, dtype=np.int64) + 1
    value, start, end, drone = split_sorties(fa.costs, fa.cls, fa.limit, fa.tank, fa.swap, tour,
                                             fa.dose, fa.slack, float(lower), float(rtol))
    if not np.isfinite(value):
        return float(value), []
    out: Sorties = [[] for _ in range(mission.m)]
    ids = np.asarray(order, dtype=np.int64)
    for a, b, k in zip(start, end, drone):
        out[int(k)].append([int(t) for t in ids[a:b]])
    return float(value), out


def sortie_cost(mission: Mission, fa: FleetArrays, drone: int, sortie: Sequence[int]) -> float:
    """Working time of one sortie flown by ``drone`` (flight + spray), from the cost matrix."""
    c = fa.costs[fa.cls[drone]]
    nodes = np.concatenate([[0], np.asarray(sortie, dtype=np.int64) + 1, [0]])
    return float(c[nodes[:-1], nodes[1:]].sum())


def working_times(mission: Mission, fa: FleetArrays, sorties: Sorties) -> list[float]:
    return [sum(sortie_cost(mission, fa, k, s) for s in ss) + fa.swap[k] * max(0, len(ss) - 1)
            for k, ss in enumerate(sorties)]


def cut_tours(mission: Mission, tours: Sequence[Sequence[int]]) -> Sorties:
    """The naive baseline: fly each drone's tour in order and go back to the base (for a
    swap) just before the next target would run the battery (less reserve) or the tank
    out. Targets no sortie of that drone can hold still get a sortie of their own."""
    fa = fleet_arrays(mission)
    out: Sorties = []
    for k, tour in enumerate(tours):
        c = fa.costs[fa.cls[k]]
        mine: list[list[int]] = []
        cur: list[int] = []
        t = 0.0  # cost so far from the base through cur (without the way back)
        load = 0.0
        for tgt in tour:
            node = tgt + 1
            prev = cur[-1] + 1 if cur else 0
            step = t + c[prev, node]
            if cur and (step + c[node, 0] > fa.limit[k] or load + fa.dose[node] > fa.tank[k]):
                mine.append(cur)
                cur, t, load = [], 0.0, 0.0
                step = c[0, node]
            cur.append(int(tgt))
            t = step
            load += fa.dose[node]
        if cur:
            mine.append(cur)
        out.append(mine)
    return out


def split_each(mission: Mission, tours: Sequence[Sequence[int]]) -> Sorties:
    """Each drone's own tour cut into sorties by the optimal split for that drone alone
    (``split_drone``, the order kept): how a sector method turns a sector's tour into
    sorties."""
    fa = fleet_arrays(mission)
    dose = np.asarray(mission.dose, dtype=np.float64)
    zero = np.zeros(mission.n)
    out: Sorties = []
    for k, tour in enumerate(tours):
        if not len(tour):
            out.append([])
            continue
        c = fa.costs[fa.cls[k]]
        value, _, sorties = split_drone(c, zero, dose, [int(t) for t in tour], c[0], 0.0,
                                        False, math.inf, math.inf, float(fa.limit[k]),
                                        float(fa.tank[k]), float(fa.swap[k]))
        if not math.isfinite(value):
            from ..errors import InfeasibleError

            raise InfeasibleError(f"drone {k}'s tour cannot be cut into sorties it can fly "
                                  "(a target beyond its endurance or tank)")
        out.append(sorties)
    return out


RTOL = 1e-9


def split_drone(
    times: np.ndarray, tau: np.ndarray, dose: np.ndarray, seq: list[int], row: np.ndarray,
    ready: float, airborne: bool, usable0: float, tank0: float, usable: float, cap: float,
    swap: float,
) -> tuple[float, list[int], list[list[int]]]:
    """Cut ``seq`` (target ids, in order) into an open first sortie (airborne only) and
    closed sorties, minimising the last landing time. ``times`` is the drone's leg-time
    matrix, ``row`` its leg times from the start to every node; ``usable0``/``tank0`` bound
    the open sortie's work (flight + hover seconds) and litres, ``usable``/``cap`` every
    closed one, ``swap`` is paid before every closed sortie but a base start's first.
    Returns (finish, first, sorties); finish is inf when some target fits no sortie.

    The one cut of a drone's tour into sorties: the re-planner's (open first sortie, real
    leg times) and ``split_each``'s (closed sorties over the cost matrix, spray folded in).
    Limits hold to a relative 1e-9.
    """
    n_seq = len(seq)
    x = np.asarray(seq, dtype=np.int64) + 1
    if n_seq == 0:
        return (ready + float(row[0]) if airborne else ready), [], []
    t_tau = tau[x - 1]
    lit = np.concatenate([[0.0], np.cumsum(dose[x - 1])])
    step = t_tau[:-1] + times[x[:-1], x[1:]]  # spray at x_q, then fly to x_{q+1}
    cum = np.concatenate([[0.0], np.cumsum(step)])
    out0 = times[0, x]
    home = times[x, 0]
    best = np.full(n_seq + 1, np.inf)
    arg = np.full(n_seq + 1, -2, dtype=np.int64)  # -1: the open sortie covers 0..j-1
    best[0] = ready + float(row[0]) if airborne else ready
    u_tol = usable * (1 + RTOL) + RTOL
    c_tol = cap * (1 + RTOL) + RTOL
    idx = np.arange(n_seq)
    for e in range(n_seq):
        j = e + 1
        i = idx[: e + 1]
        work = out0[i] + (cum[e] - cum[i]) + t_tau[e] + home[e]
        litres = lit[j] - lit[i]
        ok = (work <= u_tol) & (litres <= c_tol)
        pay = np.full(e + 1, swap)
        if not airborne:
            pay[0] = 0.0
        cand = np.where(ok, best[i] + pay + work, np.inf)
        q = e - int(np.argmin(cand[::-1]))  # the latest start among equals
        if cand[q] < best[j]:
            best[j] = float(cand[q])
            arg[j] = q
        if airborne:
            w0 = float(row[x[0]]) + float(cum[e]) + float(t_tau[e]) + float(home[e])
            if w0 <= usable0 * (1 + RTOL) + RTOL and lit[j] <= tank0 * (1 + RTOL) + RTOL \
                    and ready + w0 < best[j]:
                best[j] = ready + w0
                arg[j] = -1
    if not math.isfinite(best[n_seq]):
        return math.inf, [], []
    cuts: list[tuple[int, int]] = []
    end = n_seq
    first: list[int] = []
    while end > 0:
        begin = int(arg[end])
        if begin == -1:
            first = list(seq[:end])
            break
        cuts.append((begin, end))
        end = begin
    sorties = [list(seq[a:b]) for a, b in reversed(cuts)]
    return float(best[n_seq]), first, sorties
