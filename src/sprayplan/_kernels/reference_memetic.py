"""Plain-Python twins of the memetic solver's kernels, for tests.

They follow the kernels' rules (same candidate order, same acceptance) but are written
with Python lists and cost every candidate route from scratch, so a test that compares
them checks the kernels' prefix-sum bookkeeping and in-place moves.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np
from scipy.sparse.csgraph import minimum_spanning_tree


def route_cost(cost: np.ndarray, route: Sequence[int]) -> float:
    """Cost of a node list that starts and ends at the base."""
    total = 0.0
    for a, b in zip(route[:-1], route[1:]):
        total += float(cost[a, b])
    return total


# split ----------------------------------------------------------------------------------------
def split_bisect(cost: np.ndarray, tour: Sequence[int], m: int, limit: float) -> float:
    """Twin of ``split_fast.split_bisect``: the smallest segment cost that lets the greedy
    cut the (monotone) tour into at most m routes, found by binary search on the sorted
    list of all segment costs."""
    n = len(tour)
    if n == 0:
        return 0.0

    def seg(i: int, j: int) -> float:  # tour[i..j] inclusive
        return route_cost(cost, [0, *tour[i : j + 1], 0])

    def feasible(b: float) -> bool:
        i, k = 0, 0
        while i < n:
            k += 1
            if k > m or seg(i, i) > b:
                return False
            j = i
            while j + 1 < n and seg(i, j + 1) <= b:
                j += 1
            i = j + 1
        return True

    values = sorted({seg(i, j) for i in range(n) for j in range(i, n) if seg(i, j) <= limit})
    lo, hi = 0, len(values) - 1
    if not values or not feasible(values[-1]):
        return math.inf
    while lo < hi:
        mid = (lo + hi) // 2
        if feasible(values[mid]):
            hi = mid
        else:
            lo = mid + 1
    return values[lo]


# construction, crossover, distance ----------------------------------------------------------
def nearest_neighbour(cost: np.ndarray, start: int) -> list[int]:
    size = cost.shape[0]
    free = set(range(1, size)) - {start}
    out = [start] if start > 0 else []
    cur = start
    while free:
        nxt = min(free, key=lambda v: (float(cost[cur, v]), v))
        free.remove(nxt)
        out.append(nxt)
        cur = nxt
    return out


def order_crossover(p1: Sequence[int], p2: Sequence[int], a: int, b: int) -> list[int]:
    n = len(p1)
    child: list[int | None] = [None] * n
    child[a : b + 1] = list(p1[a : b + 1])
    kept = set(p1[a : b + 1])
    rest = [x for x in (list(p2[b + 1 :]) + list(p2[: b + 1])) if x not in kept]
    slots = [(b + 1 + q) % n for q in range(n) if child[(b + 1 + q) % n] is None]
    for s, x in zip(slots, rest):
        child[s] = x
    return [int(x) for x in child if x is not None]


def broken_pairs(routes1: Sequence[Sequence[int]], routes2: Sequence[Sequence[int]]) -> int:
    """Edges (target -> next, and base -> first target) of solution 1 missing from solution 2."""
    def edges(routes: Sequence[Sequence[int]]) -> set[frozenset[int]]:
        out = set()
        for r in routes:
            nodes = [0, *r, 0]
            for a, b in zip(nodes[:-1], nodes[1:]):
                out.add(frozenset((a, b)))
        return out

    e2 = edges(routes2)
    broken = 0
    for r in routes1:
        if not r:
            continue
        nodes = [0, *r, 0]
        for a, b in zip(nodes[:-1], nodes[1:]):
            if frozenset((a, b)) not in e2:
                broken += 1
    return broken


# tree bound ---------------------------------------------------------------------------------
def mtree_value(cost: np.ndarray, pi: np.ndarray, k: int, twice: bool) -> float:
    """Twin of ``mtree.mtree_value`` using scipy's minimum spanning tree."""
    size = cost.shape[0]
    n = size - 1
    w = cost[1:, 1:] + pi[1:, None] + pi[None, 1:]
    shift = 1.0 - float(w.min())  # scipy reads zero entries as missing edges
    mst = minimum_spanning_tree(w + shift).tocoo()
    weights = sorted(float(x) - shift for x in mst.data)
    total = sum(weights[: max(n - k, 0)])
    w0 = sorted(float(cost[0, v] + pi[v]) for v in range(1, size))
    total += 2 * sum(w0[: min(k, n)]) if twice else sum(w0[: min(2 * k, n)])
    return total - 2 * float(pi[1:].sum())


# local search ------------------------------------------------------------------------------------
class _State:
    def __init__(self, cost: np.ndarray, routes: list[list[int]], limit: float,
                 starts: Sequence[int] | None = None) -> None:
        self.cost = cost
        starts = [0] * len(routes) if starts is None else list(starts)
        self.r = [[s, *t, 0] for s, t in zip(starts, routes, strict=True)]
        self.c = [route_cost(cost, t) for t in self.r]
        self.limit = limit

    def where(self, node: int) -> tuple[int, int]:
        for k, t in enumerate(self.r):
            if node in t[1:-1]:
                return k, t.index(node)
        raise KeyError(node)

    def improves(self, cur: float, a: int, b: int, na: float, nb: float) -> bool:
        if na > self.limit or nb > self.limit:
            return False
        eps = 1e-10 * cur
        nm = max(na, nb)
        if nm > cur + eps:
            return False
        old = self.c[a] + (self.c[b] if b >= 0 else 0.0)
        if na + nb < old - eps:
            return True
        other = max([0.0] + [c for k, c in enumerate(self.c) if k not in (a, b)])
        return max(nm, other) < cur - eps

    def oriented(self, head: list[int], seg: list[int], tail: list[int]) -> tuple[float, list[int]]:
        c0 = route_cost(self.cost, head + seg + tail)
        if len(seg) < 2:
            return c0, head + seg + tail
        c1 = route_cost(self.cost, head + seg[::-1] + tail)
        if c1 < c0 - 1e-9 * abs(c0):  # as the kernel: a real gain, not rounding noise
            return c1, head + seg[::-1] + tail
        return c0, head + seg + tail

    def set(self, k: int, route: list[int]) -> None:
        self.r[k] = route
        self.c[k] = route_cost(self.cost, route)

    def inter(self, cur: float, u: int, v: int) -> bool:
        a, pu = self.where(u)
        b, pv = self.where(v)
        ra, rb = self.r[a], self.r[b]
        la, lb = len(ra) - 2, len(rb) - 2
        moves = [(ra[: pu + 1] + rb[pv:], rb[:pv] + ra[pu + 1 :])]
        if rb[0] == 0:  # reversing B's head is only allowed when B starts at the base
            moves.append((ra[: pu + 1] + rb[: pv + 1][::-1], ra[pu + 1 :][::-1] + rb[pv + 1 :]))
        for na_r, nb_r in moves:
            if self.improves(cur, a, b, route_cost(self.cost, na_r), route_cost(self.cost, nb_r)):
                self.set(a, na_r)
                self.set(b, nb_r)
                return True
        for side in range(2):
            for k1 in range(1, 4):
                if side == 0:
                    s1, e1 = pu, pu + k1 - 1
                    if e1 > la:
                        break
                else:
                    s1, e1 = pu - k1 + 1, pu
                    if s1 < 1:
                        break
                for k2 in range(3 if k1 < 3 else 1):
                    if side == 0:
                        s2, e2 = pv + 1, pv + k2
                        if e2 > lb:
                            break
                        nb, nb_r = self.oriented(rb[: pv + 1], ra[s1 : e1 + 1], rb[e2 + 1 :])
                    else:
                        s2, e2 = pv - k2, pv - 1
                        if s2 < 1:
                            break
                        nb, nb_r = self.oriented(rb[:s2], ra[s1 : e1 + 1], rb[pv:])
                    if nb > cur * (1 + 1e-10) or nb > self.limit:
                        continue
                    na, na_r = self.oriented(ra[:s1], rb[s2 : e2 + 1], ra[e1 + 1 :])
                    if self.improves(cur, a, b, na, nb):
                        self.set(a, na_r)
                        self.set(b, nb_r)
                        return True
        return False

    def empty(self, cur: float, u: int, e: int) -> bool:
        a, pu = self.where(u)
        ra = self.r[a]
        for k1 in range(1, 4):
            e1 = pu + k1 - 1
            if e1 > len(ra) - 2:
                break
            na_r, ne_r = ra[:pu] + ra[e1 + 1 :], [self.r[e][0], *ra[pu : e1 + 1], 0]
            if self.improves(cur, a, e, route_cost(self.cost, na_r), route_cost(self.cost, ne_r)):
                self.set(a, na_r)
                self.set(e, ne_r)
                return True
        return False

    def intra(self, cur: float, u: int, v: int) -> bool:
        a, pu = self.where(u)
        _, pv = self.where(v)
        r = self.r[a]
        la = len(r) - 2
        i, j = min(pu, pv), max(pu, pv)
        if j > i + 1:
            for new in (r[: i + 1] + r[i + 1 : j + 1][::-1] + r[j + 1 :],
                        r[:i] + r[i:j][::-1] + r[j:]):
                if self.improves(cur, a, -1, route_cost(self.cost, new), 0.0):
                    self.set(a, new)
                    return True
        for side in range(2):
            for k in range(1, 4):
                if side == 1 and k == 1:
                    continue
                if side == 0:
                    s, e = pu, pu + k - 1
                    if e > la:
                        break
                else:
                    s, e = pu - k + 1, pu
                    if s < 1:
                        break
                if s <= pv <= e:
                    break
                seg = r[s : e + 1]
                for q in (pv, pv - 1):
                    if q <= s - 2:
                        # the kernel orients the segment inside the full route
                        c0 = r[: q + 1] + seg + r[q + 1 : s] + r[e + 1 :]
                        c1 = r[: q + 1] + seg[::-1] + r[q + 1 : s] + r[e + 1 :]
                    elif q >= e + 1:
                        c0 = r[:s] + r[e + 1 : q + 1] + seg + r[q + 1 :]
                        c1 = r[:s] + r[e + 1 : q + 1] + seg[::-1] + r[q + 1 :]
                    else:
                        continue
                    new, na = c0, route_cost(self.cost, c0)
                    if len(seg) > 1 and route_cost(self.cost, c1) < na - 1e-9 * abs(na):
                        new, na = c1, route_cost(self.cost, c1)
                    if self.improves(cur, a, -1, na, 0.0):
                        self.set(a, new)
                        return True
        return False


def local_search(cost: np.ndarray, neigh: np.ndarray, routes: list[list[int]], order: Sequence[int],
                 limit: float, starts: Sequence[int] | None = None,
                 active: Iterable[int] | None = None, longest: bool = True) -> list[list[int]]:
    """Twin of ``local_search.local_search``: returns the improved routes (node lists);
    ``starts`` gives each route's first node (default: the base). With ``active`` (target
    ids), the twin of ``local_search.local_search_active``: only those targets and the ones
    that moves activate are scanned, and there is no closing full pass; with ``longest``
    False as well, of ``local_search.local_search_near`` (a route newly alone at the top is
    not activated as a whole)."""
    st = _State(cost, routes, limit, starts)
    m = len(routes)
    links: dict[int, tuple[int, int]] = {}
    todo: set[int] = set()
    closing = active is None

    def mark(k: int) -> None:
        t = st.r[k]
        for i in range(1, len(t) - 1):
            if links.get(t[i]) != (t[i - 1], t[i + 1]):
                links[t[i]] = (t[i - 1], t[i + 1])
                todo.add(t[i])

    def unique_top() -> int:
        cur = max(st.c)
        tops = [k for k, c in enumerate(st.c) if c >= cur - 1e-10 * cur]
        return tops[0] if len(tops) == 1 else -1

    top = unique_top()

    def mark_top() -> None:  # a route newly alone at the top: all its targets
        nonlocal top
        if not longest:
            return
        new = unique_top()
        if new >= 0 and new != top:
            todo.update(st.r[new][1:-1])
        top = new

    for k in range(m):
        mark(k)
    if not closing:
        todo = {int(x) for x in active or ()}
    cur = max(st.c)
    full = closing
    while True:
        improved = False
        for u in order:
            if not full and u not in todo:
                continue
            todo.discard(u)
            for v in neigh[u]:
                ru, rv = st.where(u)[0], st.where(int(v))[0]
                done = st.intra(cur, u, int(v)) if ru == rv else st.inter(cur, u, int(v))
                if done:
                    improved = True
                    cur = max(st.c)
                    mark(ru)
                    mark(rv)
                    mark_top()
            for e in range(m):
                if len(st.r[e]) == 2:
                    ru = st.where(u)[0]
                    if st.empty(cur, u, e):
                        improved = True
                        cur = max(st.c)
                        mark(ru)
                        mark(e)
                        mark_top()
                    break
        if not improved:
            if full or not closing:
                break
            full = True
        else:
            full = False
    return [t[1:-1] for t in st.r]
