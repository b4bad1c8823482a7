"""Target moves between the drones of a mixed fleet with limits, of any two types.

The busiest drone gives targets to another drone: one of its sorties is cut in two where
it flies (its first or its last targets go, or all of them), and the piece that goes is
flown by the receiving drone as a new sortie, timed on that drone's type (its own speed,
turns and end, ``mixed.split_part``'s costs) and kept within that type's battery and
tank. Of all such moves the one that most lowers the larger load of the two drones is
made, while that is below the busiest drone's load. A fleet whose sorties are all full
(tank- or battery-limited) cannot be evened out by moving single targets into other
sorties (``mixed.balanced_types``): these moves give the drones with fewer sorties a
part-filled one, which the balance then fills.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._kernels.split_sparse import tour_turns
from ..mission import Mission
from .costs import SparseCosts
from .solve import RTOL

MAX_MOVES = 400  # moves at most


@dataclass
class Terms:
    """A sortie's cost terms on one type, as ``mixed._cut`` counts them: per position the
    base leg, the turn as an inner stop, as the first or the last stop, as a lone target;
    per leg its cost."""

    legs: np.ndarray
    base: np.ndarray
    inner: np.ndarray
    first: np.ndarray
    last: np.ndarray
    single: np.ndarray

    def piece(self, a: int, b: int) -> Terms:
        return Terms(self.legs[a:b - 1], self.base[a:b], self.inner[a:b], self.first[a:b],
                     self.last[a:b], self.single[a:b])

    def works(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Working time of the pieces [a, b) (positions, b > a)."""
        path = np.concatenate([[0.0], np.cumsum(self.legs + self.inner[1:])])
        return self.base[a] + self.base[b - 1] + np.where(
            b - a == 1, self.single[a],
            path[b - 1] - path[a] - self.inner[b - 1] + self.first[a] + self.last[b - 1])


def all_terms(mission: Mission, kd: Any, sc: SparseCosts,
              sorties: list[np.ndarray]) -> list[Terms]:
    """Every sortie's terms on type ``kd`` (one leg call and one turn pass for all)."""
    from .mixed import part_turns

    tour = np.concatenate(sorties).astype(np.int64)
    legs = np.asarray(sc.legs(tour[:-1], tour[1:])) if len(tour) > 1 else np.zeros(0)
    xy, delay, home = part_turns(mission, kd, tour)
    if delay == 0.0:
        z = np.zeros(len(tour))
        inner = first = last = single = z
    else:
        inner, first, last, single = tour_turns(np.arange(len(tour), dtype=np.int64), xy,
                                                delay, home)
    base = np.asarray(sc.base)[tour]
    out, at = [], 0
    for s in sorties:
        b = at + len(s)
        out.append(Terms(legs[at:b - 1], base[at:b], inner[at:b], first[at:b], last[at:b],
                         single[at:b]))
        at = b
    return out


def type_moves(mission: Mission, kinds: list[Any], costs: list[SparseCosts],
               per_drone: list[list[list[int]]], max_moves: int = MAX_MOVES
               ) -> tuple[float, list[list[list[int]]]]:
    """(makespan, sorties per drone) after the moves of the module doc (``kinds``: the
    fleet's ``mixed.DroneType`` list; every drone timed on its type)."""
    m = mission.m
    kind = np.zeros(m, dtype=np.int64)
    for t, kd in enumerate(kinds):
        kind[list(kd.drones)] = t
    swap = np.asarray([d.swap_time for d in mission.drones], dtype=np.float64)
    dose = np.asarray(mission.dose, dtype=np.float64)
    lim = np.asarray([kd.limit * (1 + RTOL) + RTOL for kd in kinds])
    cap = np.asarray([kd.tank * (1 + RTOL) + RTOL for kd in kinds])
    seqs: list[np.ndarray] = []
    groups: list[list[int]] = []
    for k in range(m):
        groups.append([])
        for s in per_drone[k]:
            if len(s):
                groups[k].append(len(seqs))
                seqs.append(np.asarray(s, dtype=np.int64))
    if not seqs:
        return 0.0, [list(x) for x in per_drone]
    terms = [all_terms(mission, kd, costs[t], seqs) for t, kd in enumerate(kinds)]
    whole = [[float(tm.works(np.asarray([0]), np.asarray([len(s)]))[0])
              for tm, s in zip(terms[t], seqs)] for t in range(len(kinds))]

    def load_of(k: int) -> float:
        g = groups[k]
        return sum(whole[kind[k]][i] for i in g) + swap[k] * max(0, len(g) - 1)

    load = np.asarray([load_of(k) for k in range(m)])
    for _ in range(max_moves):
        p = int(np.argmax(load))
        a_t = int(kind[p])
        takers = [j for j in range(m) if j != p and
                  load[j] + (swap[j] if groups[j] else 0.0) < load[p] * (1 - 1e-12)]
        if not takers:
            break
        best: tuple[float, tuple[int, int, int, int] | None] = (load[p] * (1 - 1e-12), None)
        for i in groups[p]:
            n_i = len(seqs[i])
            cum = np.concatenate([[0.0], np.cumsum(dose[seqs[i]])])
            c = np.arange(1, n_i)
            # kept on p: [0, c) or [c, n); whole move: nothing kept
            keep = [terms[a_t][i].works(np.zeros_like(c), c),
                    terms[a_t][i].works(c, np.full_like(c, n_i))]
            gone_load = [cum[n_i] - cum[c], cum[c]]
            left = load[p] - whole[a_t][i]
            for t in range(len(kinds)):
                tm = terms[t][i]
                gone = [tm.works(c, np.full_like(c, n_i)), tm.works(np.zeros_like(c), c)]
                for side in (0, 1):
                    ok = (gone[side] <= lim[t]) & (gone_load[side] <= cap[t]) & \
                        (keep[side] <= lim[a_t])
                    if not ok.any():
                        continue
                    new_p = left + keep[side]
                    for j in takers:
                        if kind[j] != t:
                            continue
                        new_j = load[j] + (swap[j] if groups[j] else 0.0) + gone[side]
                        span = np.where(ok, np.maximum(new_p, new_j), np.inf)
                        q = int(np.argmin(span))
                        if span[q] < best[0]:
                            best = (float(span[q]), (i, j, side, int(c[q])))
                if whole[t][i] <= lim[t] and cum[n_i] <= cap[t]:
                    new_p0 = left - (swap[p] if len(groups[p]) > 1 else 0.0)
                    for j in takers:
                        if kind[j] == t:
                            span0 = max(new_p0, load[j] + (swap[j] if groups[j] else 0.0)
                                        + whole[t][i])
                            if span0 < best[0]:
                                best = (float(span0), (i, j, 2, 0))
        if best[1] is None:
            break
        i, j, side, cut = best[1]
        groups[p].remove(i)
        if side == 2:
            groups[j].append(i)
        else:
            n_i = len(seqs[i])
            kept, gone_span = ((0, cut), (cut, n_i)) if side == 0 else ((cut, n_i), (0, cut))
            for span_ab, k in ((kept, p), (gone_span, j)):
                a, b = span_ab
                seqs.append(seqs[i][a:b])
                for t in range(len(kinds)):
                    terms[t].append(terms[t][i].piece(a, b))
                    whole[t].append(float(terms[t][-1].works(np.asarray([0]),
                                                             np.asarray([b - a]))[0]))
                groups[k].append(len(seqs) - 1)
        load[p], load[j] = load_of(p), load_of(j)
    out = [[seqs[i].tolist() for i in g] for g in groups]
    return float(load.max()), out
