"""Target moves between sorties on sparse costs: granular local search and ruin-and-recreate.

A solution is a set of sorties (routes) over targets 0..n-1. Route r has its own depot
node n + r; ``succ``/``pred`` link every route into a cycle through its depot. A leg's
cost is known when it touches a depot (``base``), or when one end is in the other's
neighbour list (``near``/``ncost``); a move that needs an unknown leg is not tried. The
legs of the current solution are kept in ``legc`` (node -> its successor), so every
evaluation is exact. Objective: total work of the sorties + ``swap`` per non-empty sortie,
each within ``limit`` (work) and ``tank`` (litres).

Moves for a target u and each neighbour v: relocate u after or before v; swap u and v
(different sorties); 2-opt* (u's head + v's tail, v's head + u's tail); 2-opt within a
sortie. ``route_*`` arrays are rebuilt for a sortie after every move that touches it.
"""

from __future__ import annotations

import numpy as np
from numba import njit

UNKNOWN = -1.0


@njit(cache=True)
def leg(a: int, b: int, n: int, near: np.ndarray, ncost: np.ndarray, base: np.ndarray) -> float:
    """Cost of leg a -> b (symmetric); UNKNOWN when neither end lists the other."""
    if a >= n:
        if b >= n:
            return 0.0
        return base[b]
    if b >= n:
        return base[a]
    if a == b:
        return 0.0
    k = near.shape[1]
    for q in range(k):
        if near[a, q] == b:
            return ncost[a, q]
    for q in range(k):
        if near[b, q] == a:
            return ncost[b, q]
    return UNKNOWN


@njit(cache=True)
def rebuild(r: int, n: int, succ: np.ndarray, pred: np.ndarray, route: np.ndarray,
            pos: np.ndarray, legc: np.ndarray, cumw: np.ndarray, cuml: np.ndarray,
            rwork: np.ndarray, rload: np.ndarray, rsize: np.ndarray, dose: np.ndarray,
            near: np.ndarray, ncost: np.ndarray, base: np.ndarray) -> None:
    """Recompute route r's bookkeeping by walking it from its depot (legs must be known)."""
    d = n + r
    x = d
    w = 0.0
    load = 0.0
    p = 0
    route[d] = r
    pos[d] = 0
    cumw[d] = 0.0
    cuml[d] = 0.0
    while True:
        y = succ[x]
        pred[y] = x
        legc[x] = leg(x, y, n, near, ncost, base)
        w += legc[x]
        if y == d:
            break
        p += 1
        load += dose[y]
        route[y] = r
        pos[y] = p
        cumw[y] = w
        cuml[y] = load
        x = y
    rwork[r] = w
    rload[r] = load
    rsize[r] = p


@njit(cache=True)
def _fits(work: float, load: float, limit: float, tank: float, rtol: float) -> bool:
    return work <= limit * (1.0 + rtol) + rtol and load <= tank * (1.0 + rtol) + rtol


@njit(cache=True)
def _reverse(a: int, b: int, succ: np.ndarray, pred: np.ndarray) -> None:
    """Reverse the chain a .. b (a before b in one route): p -> a .. b -> s becomes
    p -> b .. a -> s."""
    p = pred[a]
    s = succ[b]
    x = a
    while True:
        nx = succ[x]
        succ[x] = pred[x]
        pred[x] = nx
        if x == b:
            break
        x = nx
    succ[p] = b
    pred[b] = p
    succ[a] = s
    pred[s] = a


@njit(cache=True)
def try_node(u: int, n: int, succ: np.ndarray, pred: np.ndarray, route: np.ndarray,
             pos: np.ndarray, legc: np.ndarray, cumw: np.ndarray, cuml: np.ndarray,
             rwork: np.ndarray, rload: np.ndarray, rsize: np.ndarray, dose: np.ndarray,
             near: np.ndarray, ncost: np.ndarray, base: np.ndarray, limit: float,
             tank: float, swap: float, rtol: float) -> bool:
    """Apply the first improving move of target u (True) or do nothing (False)."""
    eps = 1e-9
    k = near.shape[1]
    ru = route[u]
    pu = pred[u]
    su = succ[u]
    c_pu_su = leg(pu, su, n, near, ncost, base)
    for q in range(k):
        v = near[u, q]
        if v < 0:
            continue
        c_uv = ncost[u, q]
        rv = route[v]
        pv = pred[v]
        sv = succ[v]
        same = ru == rv
        # relocate u after v, then before v
        for side in range(2):
            a = v if side == 0 else pv
            b = sv if side == 0 else v
            if a == u or b == u or c_pu_su < 0.0:
                continue
            c_au = c_uv if side == 0 else leg(a, u, n, near, ncost, base)
            c_ub = leg(u, b, n, near, ncost, base) if side == 0 else c_uv
            if c_au < 0.0 or c_ub < 0.0:
                continue
            d_rm = c_pu_su - legc[pu] - legc[u]
            d_in = c_au + c_ub - legc[a]
            if same:
                gain = -(d_rm + d_in)
                if gain > eps and _fits(rwork[ru] + d_rm + d_in, rload[ru], limit, tank, rtol):
                    succ[pu] = su
                    pred[su] = pu
                    succ[a] = u
                    pred[u] = a
                    succ[u] = b
                    pred[b] = u
                    rebuild(ru, n, succ, pred, route, pos, legc, cumw, cuml, rwork, rload,
                            rsize, dose, near, ncost, base)
                    return True
            else:
                gain = -(d_rm + d_in) + (swap if rsize[ru] == 1 else 0.0)
                # (without the triangle inequality a removal can lengthen u's sortie)
                if gain > eps and _fits(rwork[rv] + d_in, rload[rv] + dose[u], limit, tank,
                                        rtol) and _fits(rwork[ru] + d_rm, 0.0, limit, tank,
                                                        rtol):
                    succ[pu] = su
                    pred[su] = pu
                    succ[a] = u
                    pred[u] = a
                    succ[u] = b
                    pred[b] = u
                    rebuild(ru, n, succ, pred, route, pos, legc, cumw, cuml, rwork, rload,
                            rsize, dose, near, ncost, base)
                    rebuild(rv, n, succ, pred, route, pos, legc, cumw, cuml, rwork, rload,
                            rsize, dose, near, ncost, base)
                    return True
        if not same:
            # swap u and v
            if su != v and sv != u:
                c1 = leg(pu, v, n, near, ncost, base)
                c2 = leg(v, su, n, near, ncost, base)
                c3 = leg(pv, u, n, near, ncost, base)
                c4 = leg(u, sv, n, near, ncost, base)
                if c1 >= 0.0 and c2 >= 0.0 and c3 >= 0.0 and c4 >= 0.0:
                    du = c1 + c2 - legc[pu] - legc[u]
                    dv = c3 + c4 - legc[pv] - legc[v]
                    if -(du + dv) > eps and \
                            _fits(rwork[ru] + du, rload[ru] - dose[u] + dose[v], limit, tank,
                                  rtol) and \
                            _fits(rwork[rv] + dv, rload[rv] - dose[v] + dose[u], limit, tank,
                                  rtol):
                        succ[pu] = v
                        pred[v] = pu
                        succ[v] = su
                        pred[su] = v
                        succ[pv] = u
                        pred[u] = pv
                        succ[u] = sv
                        pred[sv] = u
                        rebuild(ru, n, succ, pred, route, pos, legc, cumw, cuml, rwork, rload,
                                rsize, dose, near, ncost, base)
                        rebuild(rv, n, succ, pred, route, pos, legc, cumw, cuml, rwork,
                                rload, rsize, dose, near, ncost, base)
                        return True
            # 2-opt*: u's head + v's tail (from v), v's head (to pv) + u's tail (from su)
            c_pv_su = leg(pv, su, n, near, ncost, base)
            if c_pv_su >= 0.0:
                du_ = n + ru
                dv_ = n + rv
                tail_u_w = 0.0 if su == du_ else rwork[ru] - cumw[su]
                tail_u_l = rload[ru] - cuml[u]
                tail_v_w = rwork[rv] - cumw[v]
                tail_v_l = rload[rv] - cuml[pv]
                wa = cumw[u] + c_uv + tail_v_w
                la = cuml[u] + tail_v_l
                wb = cumw[pv] + c_pv_su + tail_u_w
                lb = cuml[pv] + tail_u_l
                gain = rwork[ru] + rwork[rv] - wa - wb
                if pv == dv_ and su == du_:  # v's sortie ends up empty: one swap fewer
                    gain += swap
                if gain > eps and _fits(wa, la, limit, tank, rtol) and \
                        _fits(wb, lb, limit, tank, rtol):
                    # last nodes of both tails
                    last_u = pred[du_]
                    last_v = pred[dv_]
                    succ[u] = v
                    pred[v] = u
                    succ[last_v] = du_
                    pred[du_] = last_v
                    if su == du_:
                        succ[pv] = dv_
                        pred[dv_] = pv
                    else:
                        succ[pv] = su
                        pred[su] = pv
                        succ[last_u] = dv_
                        pred[dv_] = last_u
                    rebuild(ru, n, succ, pred, route, pos, legc, cumw, cuml, rwork, rload,
                            rsize, dose, near, ncost, base)
                    rebuild(rv, n, succ, pred, route, pos, legc, cumw, cuml, rwork, rload,
                            rsize, dose, near, ncost, base)
                    return True
        else:
            # 2-opt within the sortie, making the leg u - v
            if pos[u] < pos[v]:
                if su != v:
                    c2 = leg(su, sv, n, near, ncost, base)
                    if c2 >= 0.0:
                        delta = c_uv + c2 - legc[u] - legc[v]
                        if -delta > eps and _fits(rwork[ru] + delta, rload[ru], limit, tank,
                                                  rtol):
                            _reverse(su, v, succ, pred)
                            rebuild(ru, n, succ, pred, route, pos, legc, cumw, cuml, rwork,
                                    rload, rsize, dose, near, ncost, base)
                            return True
            else:
                if sv != u:
                    c2 = leg(pv, pu, n, near, ncost, base)
                    if c2 >= 0.0:
                        delta = c_uv + c2 - legc[pv] - legc[pu]
                        if -delta > eps and _fits(rwork[ru] + delta, rload[ru], limit, tank,
                                                  rtol):
                            _reverse(v, pu, succ, pred)
                            rebuild(ru, n, succ, pred, route, pos, legc, cumw, cuml, rwork,
                                    rload, rsize, dose, near, ncost, base)
                            return True
    return False


@njit(cache=True)
def local_search(order: np.ndarray, max_moves: int, n: int, succ: np.ndarray,
                 pred: np.ndarray, route: np.ndarray, pos: np.ndarray, legc: np.ndarray,
                 cumw: np.ndarray, cuml: np.ndarray, rwork: np.ndarray, rload: np.ndarray,
                 rsize: np.ndarray, dose: np.ndarray, near: np.ndarray, ncost: np.ndarray,
                 base: np.ndarray, limit: float, tank: float, swap: float,
                 rtol: float) -> tuple[int, bool]:
    """Sweep the targets of ``order`` until a whole sweep improves nothing (converged) or
    ``max_moves`` moves were made. Returns (moves made, converged)."""
    moves = 0
    while True:
        improved = False
        for t in range(order.shape[0]):
            u = order[t]
            while try_node(u, n, succ, pred, route, pos, legc, cumw, cuml, rwork, rload, rsize,
                           dose, near, ncost, base, limit, tank, swap, rtol):
                improved = True
                moves += 1
                if moves >= max_moves:
                    return moves, False
        if not improved:
            return moves, True


@njit(cache=True)
def ruin_recreate(seed: int, size: int, n: int, succ: np.ndarray, pred: np.ndarray,
                  route: np.ndarray, pos: np.ndarray, legc: np.ndarray, cumw: np.ndarray,
                  cuml: np.ndarray, rwork: np.ndarray, rload: np.ndarray, rsize: np.ndarray,
                  dose: np.ndarray, near: np.ndarray, ncost: np.ndarray, base: np.ndarray,
                  limit: float, tank: float, swap: float, rtol: float,
                  out: np.ndarray, key: np.ndarray, sign: float) -> tuple[int, int]:
    """Remove up to ``size`` targets around a random one (breadth-first over the neighbour
    lists; a target is removed only when its two neighbours' leg is known and its sortie
    stays within the limit), then insert
    each again, in random order (``sign`` 0) or by ascending ``sign`` x ``key`` (say,
    along the rows: sequences rebuilt in their order), at its cheapest feasible place
    next to a neighbour, or into an empty sortie. The reinserted targets are written to
    ``out``; returns (removed, reinserted): fewer reinserted means no empty sortie was
    left (the caller undoes it)."""
    np.random.seed(seed)  # noqa: NPY002 (seeds numba's own generator)
    k = near.shape[1]
    r_count = rwork.shape[0]
    removed = np.zeros(n, dtype=np.bool_)
    lst = np.empty(size, dtype=np.int64)
    m = 0
    start = np.random.randint(0, n)  # noqa: NPY002
    queue = np.empty(size * (k + 1) + 1, dtype=np.int64)
    qh = 0
    qt = 0
    queue[qt] = start
    qt += 1
    seen = np.zeros(n, dtype=np.bool_)
    seen[start] = True
    while qh < qt and m < size:
        u = queue[qh]
        qh += 1
        pu = pred[u]
        su = succ[u]
        c = leg(pu, su, n, near, ncost, base)
        if c >= 0.0 and _fits(rwork[route[u]] + c - legc[pu] - legc[u], 0.0, limit, tank,
                              rtol):
            succ[pu] = su
            pred[su] = pu
            r = route[u]
            removed[u] = True
            lst[m] = u
            m += 1
            rebuild(r, n, succ, pred, route, pos, legc, cumw, cuml, rwork, rload, rsize, dose,
                    near, ncost, base)
        for q in range(k):
            v = near[u, q]
            if v >= 0 and not seen[v] and qt < queue.shape[0]:
                seen[v] = True
                queue[qt] = v
                qt += 1
    # reinsert in random order, or sorted by the key
    for t in range(m - 1, 0, -1):
        j = np.random.randint(0, t + 1)  # noqa: NPY002
        tmp = lst[t]
        lst[t] = lst[j]
        lst[j] = tmp
    if sign != 0.0 and m > 1:
        by = np.argsort(sign * key[lst[:m]], kind="mergesort")
        lst[:m] = lst[:m][by]
    cnt = 0
    for t in range(m):
        u = lst[t]
        best = np.inf
        ba = -1
        bb = -1
        for q in range(k):
            v = near[u, q]
            if v < 0 or removed[v]:
                continue
            rv = route[v]
            if rload[rv] + dose[u] > tank * (1.0 + rtol) + rtol:
                continue
            for side in range(2):
                a = v if side == 0 else pred[v]
                b = succ[v] if side == 0 else v
                c_au = ncost[u, q] if side == 0 else leg(a, u, n, near, ncost, base)
                c_ub = leg(u, b, n, near, ncost, base) if side == 0 else ncost[u, q]
                if c_au < 0.0 or c_ub < 0.0:
                    continue
                d = c_au + c_ub - legc[a]
                if d < best and rwork[rv] + d <= limit * (1.0 + rtol) + rtol:
                    best = d
                    ba = a
                    bb = b
        if ba < 0 or best > 2.0 * base[u] + swap:
            for r in range(r_count):  # a sortie of its own, in the first empty slot
                if rsize[r] == 0:
                    ba = n + r
                    bb = n + r
                    break
        if ba < 0:
            continue  # no slot left: the caller keeps slots free, so this does not happen
        succ[ba] = u
        pred[u] = ba
        succ[u] = bb
        pred[bb] = u
        rv = route[ba]
        rebuild(rv, n, succ, pred, route, pos, legc, cumw, cuml, rwork, rload, rsize, dose,
                near, ncost, base)
        removed[u] = False
        out[cnt] = u
        cnt += 1
    return m, cnt
