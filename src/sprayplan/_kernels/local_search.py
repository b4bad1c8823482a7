"""Granular local search on m closed routes for the min-max objective.

Moves (u a target, v one of u's k nearest targets), first improvement:
- between routes: 2-opt* (two ways, each creating the edge u-v); exchange of a segment of
  up to 3 targets starting (ending) at u with a segment of 0..2 targets after (before) v
  (3 targets only with 0),
  each segment in its better orientation; k2 = 0 is a relocation (or-opt between routes),
  k1 = k2 = 1 a swap, larger ones cross-exchanges; relocation of a segment into an empty route;
- within a route: 2-opt (two ways, each creating the edge u-v) and or-opt (a segment of up
  to 3 targets at u moved next to v, either orientation).

A move is accepted when it improves the lexicographic objective (makespan, total cost):
no route may end longer than the current makespan (ties within 1e-10 relative count as
equal: costs from prefix sums round differently from direct sums), and either the total
drops or the makespan drops; no route may exceed ``limit`` (the endurance).

Routes normally start at the base; a route may instead start at another node (an open
start: ``routes[r, 0]``, e.g. a re-plan's virtual node for a drone in the air). That
first node never moves: every move keeps position 0, and the one move that would reverse
a route's head (the second 2-opt*) is tried only on routes that start at the base. Every move is written as at
most 4 pieces (route, first position, last position, reversed) per new route, costed in
O(1) each from prefix sums and applied by copying; see ``routes.py`` for the arrays.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .routes import refresh_route


@njit(cache=True)
def _set(pc: np.ndarray, s: int, p: int, r: int, i: int, j: int, rev: int) -> None:
    pc[s, p, 0] = r
    pc[s, p, 1] = i
    pc[s, p, 2] = j
    pc[s, p, 3] = rev


@njit(cache=True)
def pieces_cost(cost: np.ndarray, routes: np.ndarray, pre: np.ndarray, pc: np.ndarray, s: int,
                cnt: int) -> float:
    """Cost of the route made of pieces pc[s, :cnt] (empty pieces, j < i, are skipped)."""
    total = 0.0
    last = -1
    for p in range(cnt):
        r = pc[s, p, 0]
        i = pc[s, p, 1]
        j = pc[s, p, 2]
        if j < i:
            continue
        first = routes[r, i]
        lst = routes[r, j]
        if pc[s, p, 3] == 1:
            first, lst = lst, first
        total += pre[r, j] - pre[r, i]
        if last >= 0:
            total += cost[last, first]
        last = lst
    return total


@njit(cache=True)
def _build(routes: np.ndarray, pc: np.ndarray, s: int, cnt: int, buf: np.ndarray) -> int:
    size = 0
    for p in range(cnt):
        r = pc[s, p, 0]
        i = pc[s, p, 1]
        j = pc[s, p, 2]
        if j < i:
            continue
        if pc[s, p, 3] == 1:
            for q in range(j, i - 1, -1):
                buf[s, size] = routes[r, q]
                size += 1
        else:
            for q in range(i, j + 1):
                buf[s, size] = routes[r, q]
                size += 1
    return size


@njit(cache=True)
def _apply(cost, routes, lens, pre, rcost, route_of, pos, pc, cnt0, cnt1, ra, rb, buf) -> None:
    size0 = _build(routes, pc, 0, cnt0, buf)
    size1 = _build(routes, pc, 1, cnt1, buf) if rb >= 0 else 0
    routes[ra, :size0] = buf[0, :size0]
    lens[ra] = size0 - 2
    refresh_route(cost, routes, lens, pre, rcost, route_of, pos, ra)
    if rb >= 0:
        routes[rb, :size1] = buf[1, :size1]
        lens[rb] = size1 - 2
        refresh_route(cost, routes, lens, pre, rcost, route_of, pos, rb)


@njit(cache=True)
def improves(rcost: np.ndarray, cur: float, ra: int, rb: int, na: float, nb: float,
             limit: float) -> bool:
    """Whether new costs na (route ra) and nb (route rb, or -1) improve (makespan, total);
    ``cur`` is the makespan, ``rcost.max()``."""
    if na > limit or nb > limit:
        return False
    eps = 1e-10 * cur
    nm = na if na > nb else nb
    if nm > cur + eps:  # a tie with the makespan is not a rise (prefix sums round)
        return False
    old = rcost[ra] + (rcost[rb] if rb >= 0 else 0.0)
    if na + nb < old - eps:
        return True
    # the makespan can only drop below cur if ra or rb holds it (cur is rcost.max())
    if nm >= cur - eps or (rcost[ra] < cur and (rb < 0 or rcost[rb] < cur)):
        return False
    other = 0.0
    for r in range(rcost.shape[0]):
        if r != ra and r != rb and rcost[r] > other:
            other = rcost[r]
    if other > nm:
        nm = other
    return nm < cur - eps


@njit(cache=True)
def _best_rev(cost, routes, pre, pc, s, cnt, p) -> float:
    """Cost of route s with piece p in its better orientation (pc is left set to it)."""
    pc[s, p, 3] = 0
    c0 = pieces_cost(cost, routes, pre, pc, s, cnt)
    if pc[s, p, 2] <= pc[s, p, 1]:
        return c0
    pc[s, p, 3] = 1
    c1 = pieces_cost(cost, routes, pre, pc, s, cnt)
    if c1 < c0 - 1e-9 * abs(c0):  # reverse only for a real gain, not rounding noise
        return c1
    pc[s, p, 3] = 0
    return c0


@njit(cache=True)
def _segment_in(cost, routes, pre, r, x, y, t, f, g) -> float:
    """Cost change of route r when its targets between positions x and y (exclusive) give
    way to the segment of route t from position f to g (g < f: empty; either orientation,
    the better one; its inner cost counted as ``pieces_cost`` does)."""
    left = routes[r, x]
    right = routes[r, y]
    out = pre[r, x] - pre[r, y]
    if g < f:
        return out + cost[left, right]
    first = routes[t, f]
    last = routes[t, g]
    fwd = cost[left, first] + cost[last, right]
    rev = cost[left, last] + cost[first, right]
    return out + pre[t, g] - pre[t, f] + (fwd if fwd < rev else rev)


@njit(cache=True)
def _exchange_may_improve(cost, routes, pre, rcost, cur, h, a, b, s1, e1, s2, e2, a_top,
                          b_top) -> bool:
    """False only when the exchange of A[s1..e1] and B[s2..e2] cannot pass ``improves``
    in any orientation: neither does the total drop nor can the makespan (which needs
    every route of the two that holds it to get shorter). A cheap necessary test, with
    ``h`` of room for rounding, so that it never drops a move the full test would take."""
    da = _segment_in(cost, routes, pre, a, s1 - 1, e1 + 1, b, s2, e2)
    db = _segment_in(cost, routes, pre, b, s2 - 1, e2 + 1, a, s1, e1)
    if da + db < -h:
        return True
    if not (a_top or b_top):
        return False
    return (not a_top or da < -h) and (not b_top or db < -h)


@njit(cache=True)
def _try_inter(cost, routes, lens, pre, rcost, route_of, pos, limit, cur, u, v, pc, buf) -> bool:
    a = route_of[u]
    b = route_of[v]
    pu = pos[u]
    pv = pos[v]
    la = lens[a]
    lb = lens[b]
    # 2-opt*, u followed by v: A' = A[..u] + B[v..], B' = B[..pred v] + A[succ u..]
    _set(pc, 0, 0, a, 0, pu, 0)
    _set(pc, 0, 1, b, pv, lb + 1, 0)
    _set(pc, 1, 0, b, 0, pv - 1, 0)
    _set(pc, 1, 1, a, pu + 1, la + 1, 0)
    na = pieces_cost(cost, routes, pre, pc, 0, 2)
    nb = pieces_cost(cost, routes, pre, pc, 1, 2)
    if improves(rcost, cur, a, b, na, nb, limit):
        _apply(cost, routes, lens, pre, rcost, route_of, pos, pc, 2, 2, a, b, buf)
        return True
    # 2-opt*, u then v backwards: A' = A[..u] + rev B[..v], B' = rev A[succ u..] + B[succ v..];
    # only when B starts at the base (open starts keep their first node, see the module doc)
    if routes[b, 0] == 0:
        _set(pc, 0, 0, a, 0, pu, 0)
        _set(pc, 0, 1, b, 0, pv, 1)
        _set(pc, 1, 0, a, pu + 1, la + 1, 1)
        _set(pc, 1, 1, b, pv + 1, lb + 1, 0)
        na = pieces_cost(cost, routes, pre, pc, 0, 2)
        nb = pieces_cost(cost, routes, pre, pc, 1, 2)
        if improves(rcost, cur, a, b, na, nb, limit):
            _apply(cost, routes, lens, pre, rcost, route_of, pos, pc, 2, 2, a, b, buf)
            return True
    # segment exchanges: S1 of A at u (k1 targets), S2 of B next to v (k2 targets)
    h = 5e-11 * cur  # half the tie tolerance of ``improves``: room for rounding
    a_top = rcost[a] >= cur
    b_top = rcost[b] >= cur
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
                    # B' = B[..v] + S1 + B[after S2..];  A' = A[..before S1] + S2 + A[after S1..]
                    _set(pc, 1, 0, b, 0, pv, 0)
                    _set(pc, 1, 1, a, s1, e1, 0)
                    _set(pc, 1, 2, b, e2 + 1, lb + 1, 0)
                else:
                    s2, e2 = pv - k2, pv - 1
                    if s2 < 1:
                        break
                    _set(pc, 1, 0, b, 0, s2 - 1, 0)
                    _set(pc, 1, 1, a, s1, e1, 0)
                    _set(pc, 1, 2, b, pv, lb + 1, 0)
                if not _exchange_may_improve(cost, routes, pre, rcost, cur, h, a, b, s1, e1, s2,
                                             e2, a_top, b_top):
                    continue
                _set(pc, 0, 0, a, 0, s1 - 1, 0)
                _set(pc, 0, 1, b, s2, e2, 0)
                _set(pc, 0, 2, a, e1 + 1, la + 1, 0)
                nb = _best_rev(cost, routes, pre, pc, 1, 3, 1)
                if nb > cur * (1 + 1e-10) or nb > limit:
                    continue
                na = _best_rev(cost, routes, pre, pc, 0, 3, 1)
                if improves(rcost, cur, a, b, na, nb, limit):
                    _apply(cost, routes, lens, pre, rcost, route_of, pos, pc, 3, 3, a, b, buf)
                    return True
    return False


@njit(cache=True)
def _try_empty(cost, routes, lens, pre, rcost, route_of, pos, limit, cur, u, e, pc, buf) -> bool:
    """Move a segment of up to 3 targets starting at u into the empty route e."""
    a = route_of[u]
    pu = pos[u]
    la = lens[a]
    for k1 in range(1, 4):
        e1 = pu + k1 - 1
        if e1 > la:
            break
        _set(pc, 0, 0, a, 0, pu - 1, 0)
        _set(pc, 0, 1, a, e1 + 1, la + 1, 0)
        _set(pc, 1, 0, e, 0, 0, 0)
        _set(pc, 1, 1, a, pu, e1, 0)
        _set(pc, 1, 2, e, 1, 1, 0)
        na = pieces_cost(cost, routes, pre, pc, 0, 2)
        nb = pieces_cost(cost, routes, pre, pc, 1, 3)
        if improves(rcost, cur, a, e, na, nb, limit):
            _apply(cost, routes, lens, pre, rcost, route_of, pos, pc, 2, 3, a, e, buf)
            return True
    return False


@njit(cache=True)
def _two_opt_delta(cost, routes, pre, a, i, j) -> float:
    """Cost change of route a when the targets at positions i + 1..j are reversed."""
    return (cost[routes[a, i], routes[a, j]] + cost[routes[a, i + 1], routes[a, j + 1]]
            - (pre[a, i + 1] - pre[a, i]) - (pre[a, j + 1] - pre[a, j]))


@njit(cache=True)
def _or_delta(cost, routes, pre, a, s, e, q) -> float:
    """Cost change of route a when its targets s..e move between positions q and q + 1
    (q < s - 1 or q > e), in the better orientation."""
    p = routes[a, s - 1]
    nx = routes[a, e + 1]
    x = routes[a, q]
    y = routes[a, q + 1]
    first = routes[a, s]
    last = routes[a, e]
    fwd = cost[x, first] + cost[last, y]
    rev = cost[x, last] + cost[first, y]
    return (cost[p, nx] + (fwd if fwd < rev else rev) - (pre[a, s] - pre[a, s - 1])
            - (pre[a, e + 1] - pre[a, e]) - (pre[a, q + 1] - pre[a, q]))


@njit(cache=True)
def _try_intra(cost, routes, lens, pre, rcost, route_of, pos, limit, cur, u, v, pc, buf) -> bool:
    a = route_of[u]
    pu = pos[u]
    pv = pos[v]
    la = lens[a]
    i = min(pu, pv)
    j = max(pu, pv)
    # a move within one route passes ``improves`` only if the route gets shorter (by more
    # than the tie tolerance): moves whose direct change is not below -h are not costed
    h = 5e-11 * cur
    # 2-opt: reverse (i, j] or [i, j), making a_i and a_j adjacent
    if j > i + 1:
        for t in range(2):  # reverse (i, j] (t = 0) or [i, j)
            if _two_opt_delta(cost, routes, pre, a, i - t, j - t) >= -h:
                continue
            _set(pc, 0, 0, a, 0, i - t, 0)
            _set(pc, 0, 1, a, i + 1 - t, j - t, 1)
            _set(pc, 0, 2, a, j + 1 - t, la + 1, 0)
            na = pieces_cost(cost, routes, pre, pc, 0, 3)
            if improves(rcost, cur, a, -1, na, 0.0, limit):
                _apply(cost, routes, lens, pre, rcost, route_of, pos, pc, 3, 0, a, -1, buf)
                return True
    # or-opt: a segment of k targets starting (side 0) or ending (side 1) at u, next to v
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
            for t in range(2):
                q = pv if t == 0 else pv - 1  # insert between positions q and q + 1
                if q <= s - 2:
                    _set(pc, 0, 0, a, 0, q, 0)
                    _set(pc, 0, 1, a, s, e, 0)
                    _set(pc, 0, 2, a, q + 1, s - 1, 0)
                    _set(pc, 0, 3, a, e + 1, la + 1, 0)
                    seg = 1
                elif q >= e + 1:
                    _set(pc, 0, 0, a, 0, s - 1, 0)
                    _set(pc, 0, 1, a, e + 1, q, 0)
                    _set(pc, 0, 2, a, s, e, 0)
                    _set(pc, 0, 3, a, q + 1, la + 1, 0)
                    seg = 2
                else:
                    continue
                if _or_delta(cost, routes, pre, a, s, e, q) >= -h:
                    continue
                na = _best_rev(cost, routes, pre, pc, 0, 4, seg)
                if improves(rcost, cur, a, -1, na, 0.0, limit):
                    _apply(cost, routes, lens, pre, rcost, route_of, pos, pc, 4, 0, a, -1, buf)
                    return True
    return False


@njit(cache=True)
def _mark_changed(routes, lens, r, succ, pred, active) -> None:
    """Activate the targets of route r whose predecessor or successor changed."""
    for i in range(1, lens[r] + 1):
        x = routes[r, i]
        if succ[x] != routes[r, i + 1] or pred[x] != routes[r, i - 1]:
            succ[x] = routes[r, i + 1]
            pred[x] = routes[r, i - 1]
            active[x] = True


@njit(cache=True)
def unique_top(rcost: np.ndarray, cur: float) -> int:
    """The route that alone holds the makespan ``cur`` (every other one shorter by more
    than the tie tolerance of ``improves``), else -1."""
    eps = 1e-10 * cur
    top = -1
    for r in range(rcost.shape[0]):
        if rcost[r] >= cur - eps:
            if top >= 0:
                return -1
            top = r
    return top


@njit(cache=True)
def _mark_new_top(routes, lens, rcost, cur, top, active) -> int:
    """Activate every target of the longest route when it has just become the only one to
    hold the makespan (``top`` was the last one): only then can moves that shorten it at
    the cost of a longer total pass ``improves`` where they did not. Returns the new top."""
    r = unique_top(rcost, cur)
    if r >= 0 and r != top:
        for i in range(1, lens[r] + 1):
            active[routes[r, i]] = True
    return r


@njit(cache=True)
def local_search(cost: np.ndarray, neigh: np.ndarray, routes: np.ndarray, lens: np.ndarray,
                 pre: np.ndarray, rcost: np.ndarray, route_of: np.ndarray, pos: np.ndarray,
                 order: np.ndarray, limit: float, max_moves: int) -> int:
    """Improve the routes in place until no move helps (or max_moves); returns moves made.

    ``order`` is the sequence in which targets u are scanned in every pass; ``neigh[u]``
    lists u's candidate partners v. After a pass with improvements, the next pass scans
    only the targets whose predecessor or successor changed since their last scan (don't-
    look bits), plus the longest route's whenever a move leaves a new route alone at the
    top (see ``_mark_new_top``); the search ends only after a full pass without
    improvement, so the result is a true local optimum.
    """
    active = np.zeros(cost.shape[0], dtype=np.bool_)
    return _search(cost, neigh, routes, lens, pre, rcost, route_of, pos, order, limit,
                   max_moves, active, True)


@njit(cache=True)
def local_search_active(cost: np.ndarray, neigh: np.ndarray, routes: np.ndarray,
                        lens: np.ndarray, pre: np.ndarray, rcost: np.ndarray,
                        route_of: np.ndarray, pos: np.ndarray, order: np.ndarray, limit: float,
                        max_moves: int, active: np.ndarray) -> int:
    """Like ``local_search``, but scans only the targets marked in ``active`` (and, as moves
    are made, those they activate) and stops when none is left: no closing full pass, so
    the cost follows the size of the change, not of the field. ``active`` is consumed."""
    return _search(cost, neigh, routes, lens, pre, rcost, route_of, pos, order, limit,
                   max_moves, active, False)


@njit(cache=True)
def local_search_near(cost: np.ndarray, neigh: np.ndarray, routes: np.ndarray,
                      lens: np.ndarray, pre: np.ndarray, rcost: np.ndarray,
                      route_of: np.ndarray, pos: np.ndarray, order: np.ndarray, limit: float,
                      max_moves: int, active: np.ndarray) -> int:
    """Like ``local_search_active``, but a new longest route is not activated as a whole:
    the scan stays near the change (on long routes, re-scanning the longest route costs
    far more than the moves it finds)."""
    return _search(cost, neigh, routes, lens, pre, rcost, route_of, pos, order, limit,
                   max_moves, active, False, False)


@njit(cache=True)
def _search(cost, neigh, routes, lens, pre, rcost, route_of, pos, order, limit, max_moves,
            active, full, longest=True) -> int:
    size = cost.shape[0]
    succ = np.full(size, -1, dtype=np.int64)
    pred = np.full(size, -1, dtype=np.int64)
    state = _begin(routes, lens, rcost, active, full, succ, pred)
    return _resume(cost, neigh, routes, lens, pre, rcost, route_of, pos, order, limit,
                   max_moves, 1 << 62, active, succ, pred, state, longest)


# a paused search: its fields in ``state`` (see ``search_state``)
FULL, CLOSING, AT, IMPROVED, TOP, DONE, SCANS = 0, 1, 2, 3, 4, 5, 6


@njit(cache=True)
def _begin(routes, lens, rcost, active, full, succ, pred) -> np.ndarray:
    """Record every target's links (activating all of them for a full search)."""
    for r in range(routes.shape[0]):
        if full:
            _mark_changed(routes, lens, r, succ, pred, active)
        else:  # record the links without activating anyone
            for i in range(1, lens[r] + 1):
                x = routes[r, i]
                succ[x] = routes[r, i + 1]
                pred[x] = routes[r, i - 1]
    state = np.zeros(7, dtype=np.int64)
    state[FULL] = state[CLOSING] = 1 if full else 0
    state[TOP] = unique_top(rcost, rcost.max())  # the longest route, as last seen alone on top
    return state


@njit(cache=True)
def search_state(routes: np.ndarray, lens: np.ndarray, rcost: np.ndarray,
                 size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The start of a ``local_search`` to be run in parts by ``local_search_resume``:
    (state, active, succ, pred); ``state[DONE]`` becomes 1 once the search has ended,
    ``state[SCANS]`` counts the targets scanned."""
    active = np.zeros(size, dtype=np.bool_)
    succ = np.full(size, -1, dtype=np.int64)
    pred = np.full(size, -1, dtype=np.int64)
    return _begin(routes, lens, rcost, active, True, succ, pred), active, succ, pred


@njit(cache=True)
def local_search_resume(cost: np.ndarray, neigh: np.ndarray, routes: np.ndarray,
                        lens: np.ndarray, pre: np.ndarray, rcost: np.ndarray,
                        route_of: np.ndarray, pos: np.ndarray, order: np.ndarray, limit: float,
                        max_moves: int, max_scans: int, state: np.ndarray, active: np.ndarray,
                        succ: np.ndarray, pred: np.ndarray) -> int:
    """Go on with the ``local_search`` paused in (state, active, succ, pred), from
    ``search_state``, for at most ``max_scans`` targets scanned (each: all its candidate
    moves) and ``max_moves`` moves; returns the moves made. Calls in turn, on routes left
    as the last call left them, make exactly the moves of one ``local_search`` call."""
    return _resume(cost, neigh, routes, lens, pre, rcost, route_of, pos, order, limit,
                   max_moves, max_scans, active, succ, pred, state, True)


@njit(cache=True)
def _resume(cost, neigh, routes, lens, pre, rcost, route_of, pos, order, limit, max_moves,
            max_scans, active, succ, pred, state, longest) -> int:
    m = routes.shape[0]
    pc = np.zeros((2, 4, 4), dtype=np.int64)
    buf = np.zeros((2, routes.shape[1]), dtype=np.int64)
    full = state[FULL] == 1
    closing = state[CLOSING] == 1  # whether the search must end on a full pass without improvement
    at = state[AT]
    improved = state[IMPROVED] == 1
    top = state[TOP]
    moves = 0
    scans = 0
    cur = rcost.max()
    while state[DONE] == 0:
        paused = False
        while at < order.shape[0]:
            u = order[at]
            if not full and not active[u]:
                at += 1
                continue
            if moves >= max_moves or scans >= max_scans:
                paused = True
                break
            scans += 1
            at += 1
            active[u] = False
            for q in range(neigh.shape[1]):
                v = neigh[u, q]
                ru = route_of[u]
                rv = route_of[v]
                if ru == rv:
                    done = _try_intra(cost, routes, lens, pre, rcost, route_of, pos, limit, cur,
                                      u, v, pc, buf)
                else:
                    done = _try_inter(cost, routes, lens, pre, rcost, route_of, pos, limit, cur,
                                      u, v, pc, buf)
                if done:
                    moves += 1
                    improved = True
                    cur = rcost.max()
                    _mark_changed(routes, lens, ru, succ, pred, active)
                    if rv != ru:
                        _mark_changed(routes, lens, rv, succ, pred, active)
                    if longest:
                        top = _mark_new_top(routes, lens, rcost, cur, top, active)
            for e in range(m):
                if lens[e] == 0:
                    ru = route_of[u]
                    if _try_empty(cost, routes, lens, pre, rcost, route_of, pos, limit, cur, u,
                                  e, pc, buf):
                        moves += 1
                        improved = True
                        cur = rcost.max()
                        _mark_changed(routes, lens, ru, succ, pred, active)
                        _mark_changed(routes, lens, e, succ, pred, active)
                        if longest:
                            top = _mark_new_top(routes, lens, rcost, cur, top, active)
                    break
        if paused:
            break
        at = 0
        if not improved:
            if full or not closing:
                state[DONE] = 1
            full = True
        else:
            full = False
        improved = False
    state[FULL] = 1 if full else 0
    state[AT] = at
    state[IMPROVED] = 1 if improved else 0
    state[TOP] = top
    state[SCANS] += scans
    return moves
