"""Or-3opt within one route: a segment of any length (up to ``maxlen``) moved elsewhere in
its route, in either orientation.

This is the 3-opt family that keeps the tour's direction outside the segment (the pure
3-opt move and its two variants with the segment reversed); with 2-opt (in
``local_search.py``) it covers the moves that matter on long routes. Candidates are
granular: every move creates an edge u-v between a target u and one of its listed
neighbours v on the same route, v being the first or the last target of the moved
segment, which goes in right after or right before u:

- after u, forward:   ... u v .. e next(u) ...
- after u, reversed:  ... u v .. s next(u) ...   (v ends the segment s..v)
- before u, reversed: ... prev(u) e .. v u ...
- before u, forward:  ... prev(u) s .. v u ...   (v ends the segment s..v)

Costs must be symmetric (a segment costs the same both ways), as ``mission.cost_matrix``
is. The route's first node (position 0: the base or an open start) never moves. For each
pair (u, v) the best of all those moves is made if it shortens the route; targets whose
links changed are scanned again (don't-look bits); a full search ends on a pass over the
whole route that finds nothing (a local optimum), one from given targets when none of
them is left (its cost follows the size of the change, not of the route). A shorter
route never breaks the makespan or the endurance.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .routes import refresh_route


@njit(cache=True)
def _delta(cost, route, s, e, q, rev) -> float:
    """Change of cost when route[s..e] moves between positions q and q + 1 (q < s - 1 or
    q > e), reversed when ``rev``."""
    p = route[s - 1]
    nx = route[e + 1]
    a = route[q]
    b = route[q + 1]
    first = route[s]
    last = route[e]
    removed = cost[p, first] + cost[last, nx] + cost[a, b]
    if rev:
        return cost[p, nx] + cost[a, last] + cost[first, b] - removed
    return cost[p, nx] + cost[a, first] + cost[last, b] - removed


@njit(cache=True)
def _move(routes, lens, r, s, e, q, rev, buf) -> None:
    """Rewrite route r with route[s..e] moved between q and q + 1 (reversed when rev)."""
    n_last = lens[r] + 1
    size = 0
    for i in range(n_last + 1):
        if s <= i <= e:
            continue
        buf[size] = routes[r, i]
        size += 1
        if i == q:
            if rev:
                for k in range(e, s - 1, -1):
                    buf[size] = routes[r, k]
                    size += 1
            else:
                for k in range(s, e + 1):
                    buf[size] = routes[r, k]
                    size += 1
    routes[r, : size] = buf[:size]


@njit(cache=True)
def or_opt_route(cost: np.ndarray, neigh: np.ndarray, routes: np.ndarray, lens: np.ndarray,
                 pre: np.ndarray, rcost: np.ndarray, route_of: np.ndarray, pos: np.ndarray,
                 r: int, maxlen: int, max_moves: int, active: np.ndarray, touched: np.ndarray,
                 full: bool) -> int:
    """Improve route r in place by or-3opt moves (the arrays are those of ``routes.py``);
    returns the moves made.

    With ``full``, every target of the route is scanned and the search ends on a full pass
    that finds nothing (or at ``max_moves``). Otherwise only the targets marked in
    ``active`` (consumed) and those that moves activate are scanned. Either way the
    targets whose links a move changed are marked in ``touched``."""
    ln = lens[r]
    nodes = routes[r, 1 : ln + 1].copy()
    if ln < 3:
        for x in nodes:
            active[x] = False
        return 0
    if full:
        for x in nodes:
            active[x] = True
    closing = full
    buf = np.zeros(ln + 2, dtype=np.int64)
    route = routes[r]
    moves = 0
    while moves < max_moves:
        improved = False
        for u in nodes:
            if not active[u]:
                continue
            active[u] = False
            for t in range(neigh.shape[1]):
                v = neigh[u, t]
                if route_of[v] != r:
                    continue
                pu = pos[u]
                pv = pos[v]
                best = -1e-10 * rcost[r]
                tie = 1e-12 * rcost[r]  # moves of equal gain (e.g. the same tour) keep the first
                bs = -1
                be = -1
                bq = -1
                brev = False
                for side in range(2):  # 0: the segment starts at v; 1: it ends at v
                    for k in range(maxlen):
                        if side == 0:
                            s = pv
                            e = pv + k
                            if e > ln or s <= pu <= e:
                                break
                        else:
                            s = pv - k
                            e = pv
                            if s < 1 or s <= pu <= e:
                                break
                        for place in range(2):  # 0: after u; 1: before u
                            q = pu if place == 0 else pu - 1
                            if s - 1 <= q <= e:
                                continue
                            # v must touch u: after u, v comes first; before u, v comes last
                            rev = (side == 1) if place == 0 else (side == 0)
                            d = _delta(cost, route, s, e, q, rev)
                            if d < best - tie:
                                best = d
                                bs = s
                                be = e
                                bq = q
                                brev = rev
                if bs >= 0:
                    ends = (route[bs - 1], route[be + 1], route[bq], route[bq + 1],
                            route[bs], route[be])
                    _move(routes, lens, r, bs, be, bq, brev, buf)
                    refresh_route(cost, routes, lens, pre, rcost, route_of, pos, r)
                    for x in ends:
                        if x != 0 and route_of[x] == r:
                            active[x] = True
                            touched[x] = True
                    moves += 1
                    improved = True
                    if moves >= max_moves:
                        return moves
        if improved:
            full = False
        elif full or not closing:
            break
        else:  # end on a full pass without improvement: a local optimum
            full = True
            for x in nodes:
                active[x] = True
    for x in nodes:
        active[x] = False
    return moves
