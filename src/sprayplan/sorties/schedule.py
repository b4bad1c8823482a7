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
    d = list(durations)
    load = loads(d, groups, swap)
    for _ in range(rounds):
        top = max(range(m), key=lambda k: (load[k], -k))
        # (new makespan of the pair, -gain, move)
        best: tuple[float, float, tuple[str, int, int, int] | None] = (load[top], 0.0, None)
        for k in range(m):
            if k == top:
                continue
            for a_pos, a in enumerate(groups[top]):
                # move a to k
                lt = load[top] - d[a] - (swap if len(groups[top]) > 1 else 0.0)
                lk = load[k] + d[a] + (swap if groups[k] else 0.0)
                cand = (max(lt, lk), -(load[top] - lt), ("move", a_pos, k, -1))
                if cand[0] < best[0] - 1e-9:
                    best = cand
                for b_pos, b in enumerate(groups[k]):
                    if d[b] >= d[a]:
                        continue
                    lt2 = load[top] - d[a] + d[b]
                    lk2 = load[k] - d[b] + d[a]
                    cand = (max(lt2, lk2), -(d[a] - d[b]), ("swap", a_pos, k, b_pos))
                    if cand[0] < best[0] - 1e-9:
                        best = cand
        move = best[2]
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
        load[top] = loads(d, [groups[top]], swap)[0]
        load[k] = loads(d, [groups[k]], swap)[0]
    return [sorted(g) for g in groups]
