"""Sorties to drones of different types: a makespan schedule where a sortie's time depends
on the drone that flies it.

``durations[s, t]`` is sortie s's working time when flown by a drone of type t (inf when
that type cannot fly it: beyond its battery or tank). A drone k of type ``kind[k]`` that
flies sorties S works sum(durations[S, kind[k]]) + swap[k] x (|S| - 1). ``assign_mixed``
starts from the longest-processing-time rule (each sortie, longest first by its quickest
time, to the drone that would finish it first) and then moves or swaps single sorties
between the busiest drone and the others while that lowers the busiest drone's load
without raising the other's above it.
"""

from __future__ import annotations

import numpy as np


def mixed_loads(durations: np.ndarray, kind: np.ndarray, swap: np.ndarray,
                groups: list[list[int]]) -> np.ndarray:
    """Working time of each drone for sorties ``groups[drone]``."""
    return np.asarray([float(durations[g, kind[k]].sum()) + swap[k] * max(0, len(g) - 1)
                       for k, g in enumerate(groups)], dtype=np.float64)


def mixed_lpt(durations: np.ndarray, kind: np.ndarray, swap: np.ndarray) -> list[list[int]]:
    """Longest first (by the quickest type's time), each to the drone that finishes it
    earliest (ties: lower index). Raises ValueError when some sortie fits no drone."""
    m = len(kind)
    quickest = durations.min(axis=1)
    if not np.all(np.isfinite(quickest)):
        raise ValueError("a sortie fits no drone of the fleet")
    order = sorted(range(durations.shape[0]), key=lambda i: (-quickest[i], i))
    load = np.zeros(m)
    groups: list[list[int]] = [[] for _ in range(m)]
    for s in order:
        fin = load + np.where([bool(g) for g in groups], swap, 0.0) + durations[s, kind]
        k = int(np.argmin(fin))
        groups[k].append(s)
        load[k] = fin[k]
    return groups


def assign_mixed(durations: np.ndarray, kind: np.ndarray, swap: np.ndarray,
                 rounds: int = 10000) -> list[list[int]]:
    """Sortie indices per drone with a small makespan (see the module doc). Deterministic;
    each drone's sorties keep ascending index order."""
    d = np.asarray(durations, dtype=np.float64)
    kind = np.asarray(kind, dtype=np.int64)
    swap = np.asarray(swap, dtype=np.float64)
    groups = mixed_lpt(d, kind, swap)
    load = mixed_loads(d, kind, swap, groups)
    m = len(kind)
    for _ in range(rounds):
        top = int(np.argmax(load))
        mine = np.asarray(groups[top], dtype=np.int64)
        if mine.size == 0:
            break
        da = d[mine, kind[top]]
        lt = load[top] - da - (swap[top] if mine.size > 1 else 0.0)
        best, move = load[top] - 1e-9 * max(1.0, load[top]), None
        for k in range(m):
            if k == top:
                continue
            ak = d[mine, kind[k]]  # top's sorties flown by k
            lk = load[k] + ak + (swap[k] if groups[k] else 0.0)
            span = np.maximum(lt, lk)
            q = int(np.argmin(span))
            if span[q] < best:
                best, move = float(span[q]), (q, k, -1)
            if groups[k]:
                theirs = np.asarray(groups[k], dtype=np.int64)
                bt = d[theirs, kind[top]]  # k's sorties flown by top
                bk = d[theirs, kind[k]]
                new_top = load[top] - da[:, None] + bt[None, :]
                new_k = load[k] - bk[None, :] + ak[:, None]
                span2 = np.maximum(new_top, new_k)
                qa, qb = np.unravel_index(int(np.argmin(span2)), span2.shape)
                if span2[qa, qb] < best:
                    best, move = float(span2[qa, qb]), (int(qa), k, int(qb))
        if move is None:
            break
        a_pos, k, b_pos = move
        a = groups[top].pop(a_pos)
        groups[k].append(a)
        if b_pos >= 0:
            b = groups[k].pop(b_pos)
            groups[top].append(b)
        for q in (top, k):
            load[q] = float(d[groups[q], kind[q]].sum()) + swap[q] * max(0, len(groups[q]) - 1)
    return [sorted(g) for g in groups]

