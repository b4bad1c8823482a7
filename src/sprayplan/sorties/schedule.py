"""Sorties to drones: a makespan schedule on identical drones with swap times.

A drone that flies sorties S works sum(duration) + swap x (|S| - 1). ``assign`` starts
from the longest-processing-time rule (each sortie, longest first, to the drone that
would finish it first) and then moves or swaps single sorties between the busiest drone
and the others while that lowers the makespan (or keeps it and lowers the busiest
drone's load).
"""

from __future__ import annotations

import heapq
from collections.abc import Sequence

import numpy as np


def loads(durations: Sequence[float], groups: Sequence[Sequence[int]], swap: float) -> list[float]:
    """Working time of each drone for sorties ``groups[drone]`` (indices into durations)."""
    return [sum(durations[i] for i in g) + swap * max(0, len(g) - 1) for g in groups]


def lpt(durations: Sequence[float], m: int, swap: float) -> list[list[int]]:
    """Longest first, each to the drone that finishes it earliest (ties: lower index)."""
    order = sorted(range(len(durations)), key=lambda i: (-durations[i], i))
    heap = [(0.0, k) for k in range(m)]
    groups: list[list[int]] = [[] for _ in range(m)]
    for i in order:
        t, k = heapq.heappop(heap)
        groups[k].append(i)
        heapq.heappush(heap, (t + durations[i] + (swap if len(groups[k]) > 1 else 0.0), k))
    return groups


def assign(durations: Sequence[float], m: int, swap: float,
           rounds: int = 10000) -> list[list[int]]:
    """Sortie indices per drone with a small makespan (LPT, then moves and swaps from the
    busiest drone). Deterministic; each drone's sorties keep ascending index order."""
    groups = lpt(durations, m, swap)
    d = np.asarray(durations, dtype=np.float64)
    load = np.asarray(loads(durations, groups, swap))
    for _ in range(rounds):
        top = int(np.argmax(load))
        mine = np.asarray(groups[top], dtype=np.int64)
        if mine.size == 0:
            break
        da = d[mine]
        lt = load[top] - da - (swap if mine.size > 1 else 0.0)  # top without sortie a
        best_span, best_gain, move = load[top], 0.0, None
        for k in range(m):
            if k == top:
                continue
            lk = load[k] + da + (swap if groups[k] else 0.0)  # k with sortie a
            span = np.maximum(lt, lk)
            q = int(np.argmin(span))
            if span[q] < best_span - 1e-9:
                best_span, best_gain, move = float(span[q]), float(da[q]), ("move", q, k, -1)
            if groups[k]:
                db = d[np.asarray(groups[k], dtype=np.int64)]
                diff = da[:, None] - db[None, :]  # what top sheds, k takes on
                span2 = np.maximum(load[top] - diff, load[k] + diff)
                span2 = np.where(diff > 0, span2, np.inf)
                qa, qb = np.unravel_index(int(np.argmin(span2)), span2.shape)
                if span2[qa, qb] < best_span - 1e-9:
                    best_span = float(span2[qa, qb])
                    best_gain = float(diff[qa, qb])
                    move = ("swap", int(qa), k, int(qb))
        if move is None:
            break
        kind, a_pos, k, b_pos = move
        a = groups[top].pop(a_pos)
        if kind == "move":
            groups[k].append(a)
        else:
            b = groups[k].pop(b_pos)
            groups[k].append(a)
            groups[top].append(b)
        load[top] = loads(durations, [groups[top]], swap)[0]
        load[k] = loads(durations, [groups[k]], swap)[0]
        del best_gain
    return [sorted(g) for g in groups]
