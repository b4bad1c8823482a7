"""Plain-Python twin of ``route_tsp.tsp_ils``: the same scan, candidate order, moves and
kicks, with the tour as a list and every candidate tour built and costed from scratch."""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence

import numpy as np


def cycle_cost(d: np.ndarray, tour: Sequence[int]) -> float:
    """Cost of the closed tour."""
    return sum(float(d[tour[i], tour[(i + 1) % len(tour)]]) for i in range(len(tour)))


def reversed_path(tour: list[int], i: int, j: int) -> list[int]:
    """``tour`` with the cyclic path from position i to j reversed, or the rest of the
    cycle when that is shorter."""
    size = len(tour)
    length = (j - i) % size + 1
    if 2 * length > size:
        i, j, length = (j + 1) % size, (i - 1) % size, size - length
    out = list(tour)
    idx = [(i + t) % size for t in range(length)]
    for q, x in zip(idx, reversed([tour[q] for q in idx]), strict=True):
        out[q] = x
    return out


def move2(tour: list[int], a: int, b: int, c: int, e: int) -> list[int]:
    """Remove a-b and c-e (b after a, e after c, one direction), add a-c and b-e."""
    size = len(tour)
    pos = {x: q for q, x in enumerate(tour)}
    if tour[(pos[a] + 1) % size] == b:
        return reversed_path(tour, pos[b], pos[c])
    return reversed_path(tour, pos[c], pos[b])


def _nb(tour: list[int], x: int, way: int) -> int:
    q = tour.index(x)
    return tour[(q + (1 if way == 0 else -1)) % len(tour)]


def _try_2opt(d, neigh, tour, a, eps):
    base = cycle_cost(d, tour)
    for way in range(2):
        b = _nb(tour, a, way)
        for c in (int(x) for x in neigh[a]):
            if d[a, b] - d[a, c] <= eps:
                break
            e = _nb(tour, c, way)
            if c == b or e == a:
                continue
            new = move2(tour, a, b, c, e) if way == 0 else move2(tour, b, a, e, c)
            gain = base - cycle_cost(d, new)
            if gain > eps:
                return gain, new
    return 0.0, tour


def _try_oropt(d, neigh, tour, a, eps):
    size = len(tour)
    base = cycle_cost(d, tour)
    for seglen in range(1, 4):
        if size < seglen + 3:
            break
        for way in range(2):
            e = a
            for _ in range(seglen - 1):
                e = _nb(tour, e, way)
            s1, s2 = (a, e) if way == 0 else (e, a)
            p, n = _nb(tour, s1, 1), _nb(tour, s2, 0)
            g1 = d[p, s1] + d[s2, n] - d[p, n]
            if g1 <= eps:
                continue
            seg = {tour[(tour.index(s1) + t) % size] for t in range(seglen)}
            for c in (int(x) for x in neigh[a]):
                if d[a, c] >= g1:
                    break
                if c in seg:
                    continue
                best, choice = eps, None
                for gap in range(2):
                    x, y = (c, _nb(tour, c, 0)) if gap == 0 else (_nb(tour, c, 1), c)
                    if x == s2 or y == s1 or x == n or y == p:
                        continue
                    step = move2(move2(tour, p, s1, x, y), p, x, n, s2)  # reversed
                    fwd = move2(step, x, s2, s1, y)
                    for cand in (fwd, step):
                        gain = base - cycle_cost(d, cand)
                        if gain > best:
                            best, choice = gain, (cand, (p, n, x, y, s1, s2))
                if choice is not None:
                    return best, choice[0], choice[1]
    return 0.0, tour, ()


def improve(d: np.ndarray, neigh: np.ndarray, tour: list[int], queue: deque[int],
            eps: float) -> list[int]:
    """Local search from the queued nodes until the queue is empty."""
    while queue:
        a = queue.popleft()
        b0, b1 = _nb(tour, a, 0), _nb(tour, a, 1)
        gain, new = _try_2opt(d, neigh, tour, a, eps)
        if gain > 0:
            tour = new
            push = [a, b0, b1]
            for x in (b0, b1, a):
                push += [_nb(tour, x, 0), _nb(tour, x, 1)]
        else:
            gain, new, ends = _try_oropt(d, neigh, tour, a, eps)
            if gain <= 0:
                continue
            tour = new
            push = [a, *ends]
        for x in push:
            if x not in queue:
                queue.append(x)
    return tour


def tsp_ils(d: np.ndarray, neigh: np.ndarray, tour: Sequence[int], kicks: np.ndarray,
            window: int) -> tuple[list[int], float]:
    """The improved tour and its cost (see ``route_tsp.tsp_ils``)."""
    cur_tour = [int(x) for x in tour]
    size = len(cur_tour)
    if size < 4:
        return cur_tour, cycle_cost(d, cur_tour)
    eps = 1e-12 * cycle_cost(d, cur_tour)
    cur_tour = improve(d, neigh, cur_tour, deque(cur_tour), eps)
    for k0, k1, k2 in (tuple(int(v) for v in row) for row in kicks):
        w = min(window, (size - 2) // 2)
        i, l1, l2 = k0 % size, 1 + k1 % w, 1 + k2 % w
        at = [(i + 1 + t) % size for t in range(l1 + l2)]
        vals = [cur_tour[q] for q in at]
        kicked = list(cur_tour)
        for q, x in zip(at, vals[l1:] + vals[:l1], strict=True):
            kicked[q] = x
        ends = [cur_tour[i], vals[0], vals[l1 - 1], vals[l1], vals[-1],
                cur_tour[(i + l1 + l2 + 1) % size]]
        new = improve(d, neigh, kicked, deque(dict.fromkeys(ends)), eps)
        if cycle_cost(d, new) <= cycle_cost(d, cur_tour):
            cur_tour = new
    return cur_tour, cycle_cost(d, cur_tour)
