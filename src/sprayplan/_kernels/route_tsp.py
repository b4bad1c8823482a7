"""Iterated local search for the TSP of one long route, on its own small cost matrix.

A route of L targets is solved as a closed tour of its N = L + 1 nodes (local node 0 is
the base, local node i the route's i-th target; costs symmetric, as
``mission.cost_matrix`` is). The tour is an array with each node's position; the tour is
a cycle, so a 2-opt move reverses whichever side of it is shorter (O(segment)), which
may flip the array's direction: moves are written as "remove edges a-b and c-d (b after
a, d after c), add a-c and b-d", which is the same on either side.

Local search (first improvement, from a queue of active nodes, don't-look bits being
the nodes out of the queue), on k nearest-neighbour candidate lists:
- 2-opt, both ways round from node a (creating an edge a-c for a listed neighbour c);
- or-opt: a segment of 1 to 3 nodes that starts at a moved next to a listed neighbour c
  of a (between c and either of its tour neighbours), either orientation; written as two
  2-opt moves (three when the segment keeps its orientation).

The iterated search kicks with a segment exchange ("double bridge" on a cycle: two
adjacent segments of 1 to ``window`` nodes swap places, a 3-change the local search
cannot undo in one move), searches again from the six nodes at the new edges, and keeps
the result when it is no longer than before (else restores the tour). Kicks come as
random integers from the caller, so the same integers give the same tour.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def sub_matrix(cost: np.ndarray, nodes: np.ndarray) -> np.ndarray:
    """The cost matrix of ``nodes`` (global node ids) among themselves."""
    size = nodes.shape[0]
    out = np.empty((size, size), dtype=np.float64)
    for i in range(size):
        row = cost[nodes[i]]
        for j in range(size):
            out[i, j] = row[nodes[j]]
    return out


@njit(cache=True)
def near_lists(d: np.ndarray, k: int) -> np.ndarray:
    """The k nearest other nodes of every node, nearest first (ties by index)."""
    size = d.shape[0]
    k = min(k, size - 1)
    out = np.empty((size, k), dtype=np.int64)
    for i in range(size):
        row = d[i].copy()
        row[i] = np.inf
        order = np.argsort(row, kind="mergesort")
        out[i] = order[:k]
    return out


@njit(cache=True)
def tour_cost(d: np.ndarray, tour: np.ndarray) -> float:
    """Cost of the closed tour."""
    size = tour.shape[0]
    total = 0.0
    for i in range(size):
        total += d[tour[i], tour[(i + 1) % size]]
    return total


@njit(cache=True)
def _reverse(tour, pos, i, j) -> None:
    """Reverse the cyclic path from position i forward to position j, or the rest of the
    cycle when that is shorter (the same cycle either way)."""
    size = tour.shape[0]
    length = (j - i) % size + 1
    if 2 * length > size:
        i, j = (j + 1) % size, (i - 1) % size
        length = size - length
    for t in range(length // 2):
        a = (i + t) % size
        b = (j - t) % size
        x = tour[a]
        y = tour[b]
        tour[a] = y
        tour[b] = x
        pos[y] = a
        pos[x] = b


@njit(cache=True)
def _succ(tour, pos, x) -> int:
    return tour[(pos[x] + 1) % tour.shape[0]]


@njit(cache=True)
def _pred(tour, pos, x) -> int:
    return tour[(pos[x] - 1) % tour.shape[0]]


@njit(cache=True)
def _move2(tour, pos, a, b, c, d) -> None:
    """Remove edges a-b and c-d, where b follows a and d follows c in one of the tour's
    two directions; add a-c and b-d."""
    if _succ(tour, pos, a) == b:
        _reverse(tour, pos, pos[b], pos[c])
    else:
        _reverse(tour, pos, pos[c], pos[b])


@njit(cache=True)
def _push(queue, inq, state, x) -> None:
    """Append x to the circular queue unless it is in it (state: head, count)."""
    if inq[x]:
        return
    size = queue.shape[0]
    queue[(state[0] + state[1]) % size] = x
    state[1] += 1
    inq[x] = True


@njit(cache=True)
def _try_2opt(d, neigh, tour, pos, a, eps) -> float:
    for way in range(2):
        b = _succ(tour, pos, a) if way == 0 else _pred(tour, pos, a)
        dab = d[a, b]
        for t in range(neigh.shape[1]):
            c = neigh[a, t]
            g1 = dab - d[a, c]
            if g1 <= eps:
                break
            e = _succ(tour, pos, c) if way == 0 else _pred(tour, pos, c)
            if c == b or e == a:
                continue
            gain = g1 + d[c, e] - d[b, e]
            if gain > eps:
                if way == 0:
                    _move2(tour, pos, a, b, c, e)
                else:
                    _move2(tour, pos, b, a, e, c)
                return gain
    return 0.0


@njit(cache=True)
def _try_oropt(d, neigh, tour, pos, a, eps, ends) -> float:
    """The first improving or-opt move of a segment that starts at a; the nodes at its
    new edges go to ``ends``."""
    size = tour.shape[0]
    for seglen in range(1, 4):
        if size < seglen + 3:
            break
        for way in range(2):
            e = a
            for _ in range(seglen - 1):
                e = _succ(tour, pos, e) if way == 0 else _pred(tour, pos, e)
            s1 = a if way == 0 else e  # the segment s1..s2 in the array's direction
            s2 = e if way == 0 else a
            p = _pred(tour, pos, s1)
            n = _succ(tour, pos, s2)
            g1 = d[p, s1] + d[s2, n] - d[p, n]
            if g1 <= eps:
                continue
            for t in range(neigh.shape[1]):
                c = neigh[a, t]
                if d[a, c] >= g1:
                    break
                if (pos[c] - pos[s1]) % size < seglen:
                    continue  # c is in the segment
                best = eps
                bx = -1
                by = -1
                bfwd = False
                for gap in range(2):
                    x = c if gap == 0 else _pred(tour, pos, c)
                    y = _succ(tour, pos, c) if gap == 0 else c
                    if x == s2 or y == s1 or x == n or y == p:
                        continue
                    base = g1 + d[x, y]
                    fwd = base - d[x, s1] - d[s2, y]
                    rev = base - d[x, s2] - d[s1, y]
                    if fwd > best:
                        best = fwd
                        bx = x
                        by = y
                        bfwd = True
                    if rev > best:
                        best = rev
                        bx = x
                        by = y
                        bfwd = False
                if bx >= 0:
                    _move2(tour, pos, p, s1, bx, by)
                    _move2(tour, pos, p, bx, n, s2)
                    if bfwd:
                        _move2(tour, pos, bx, s2, s1, by)
                    ends[0] = p
                    ends[1] = n
                    ends[2] = bx
                    ends[3] = by
                    ends[4] = s1
                    ends[5] = s2
                    return best
    return 0.0


@njit(cache=True)
def _improve(d, neigh, tour, pos, queue, inq, state, eps) -> float:
    """Local search from the queued nodes until the queue is empty; returns the gain."""
    size = tour.shape[0]
    ends = np.empty(6, dtype=np.int64)
    total = 0.0
    while state[1] > 0:
        a = queue[state[0]]
        state[0] = (state[0] + 1) % size
        state[1] -= 1
        inq[a] = False
        b0 = _succ(tour, pos, a)
        b1 = _pred(tour, pos, a)
        gain = _try_2opt(d, neigh, tour, pos, a, eps)
        if gain > 0.0:
            # the nodes of the two removed edges: a, its old neighbours and theirs
            _push(queue, inq, state, a)
            _push(queue, inq, state, b0)
            _push(queue, inq, state, b1)
            for x in (b0, b1):
                _push(queue, inq, state, _succ(tour, pos, x))
                _push(queue, inq, state, _pred(tour, pos, x))
            for x in (a,):
                _push(queue, inq, state, _succ(tour, pos, x))
                _push(queue, inq, state, _pred(tour, pos, x))
            total += gain
            continue
        gain = _try_oropt(d, neigh, tour, pos, a, eps, ends)
        if gain > 0.0:
            _push(queue, inq, state, a)
            for t in range(6):
                _push(queue, inq, state, ends[t])
            total += gain
    return total


@njit(cache=True)
def tsp_ils(d: np.ndarray, neigh: np.ndarray, tour: np.ndarray, kicks: np.ndarray,
            window: int) -> float:
    """Improve the closed ``tour`` (all N nodes of ``d``) in place: local search, then one
    kick per row of ``kicks`` (three non-negative random integers: where, and the two
    segment lengths), each followed by a local search from its ends and kept when the
    tour is no longer. Returns the tour's cost (recomputed)."""
    size = tour.shape[0]
    if size < 4:
        return tour_cost(d, tour)
    pos = np.empty(size, dtype=np.int64)
    for i in range(size):
        pos[tour[i]] = i
    queue = np.empty(size, dtype=np.int64)
    inq = np.zeros(size, dtype=np.bool_)
    state = np.zeros(2, dtype=np.int64)
    cur = tour_cost(d, tour)
    eps = 1e-12 * cur
    for i in range(size):
        _push(queue, inq, state, tour[i])
    cur -= _improve(d, neigh, tour, pos, queue, inq, state, eps)
    bak = tour.copy()
    bakpos = pos.copy()
    seg = np.empty(size, dtype=np.int64)
    for k in range(kicks.shape[0]):
        w = min(window, (size - 2) // 2)
        i = kicks[k, 0] % size
        l1 = 1 + kicks[k, 1] % w
        l2 = 1 + kicks[k, 2] % w
        # tour[i] | A = i+1..i+l1 | B = i+l1+1..i+l1+l2 | tour[i+l1+l2+1]: swap A and B
        a0 = tour[(i + 1) % size]
        a1 = tour[(i + l1) % size]
        b0 = tour[(i + l1 + 1) % size]
        b1 = tour[(i + l1 + l2) % size]
        before = tour[i]
        after = tour[(i + l1 + l2 + 1) % size]
        delta = (d[before, b0] + d[b1, a0] + d[a1, after]
                 - d[before, a0] - d[a1, b0] - d[b1, after])
        for t in range(l2):
            seg[t] = tour[(i + l1 + 1 + t) % size]
        for t in range(l1):
            seg[l2 + t] = tour[(i + 1 + t) % size]
        for t in range(l1 + l2):
            q = (i + 1 + t) % size
            tour[q] = seg[t]
            pos[seg[t]] = q
        for x in (before, a0, a1, b0, b1, after):
            _push(queue, inq, state, x)
        new = cur + delta - _improve(d, neigh, tour, pos, queue, inq, state, eps)
        if new <= cur:
            cur = new
            bak[:] = tour
            bakpos[:] = pos
        else:
            tour[:] = bak
            pos[:] = bakpos
    return tour_cost(d, tour)
