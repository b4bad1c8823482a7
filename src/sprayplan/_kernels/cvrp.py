"""Target moves between sorties on sparse costs: granular local search and ruin-and-recreate.

A solution is a set of sorties (routes) over targets 0..n-1. Route r has its own depot
node n + r; ``succ``/``pred`` link every route into a cycle through its depot. A leg's
cost is known when it touches a depot (``base``), or when one end is in the other's
neighbour list (``near``/``ncost``); a move that needs an unknown leg is not tried. The
legs of the current solution are kept in ``legc`` (node -> its successor), so every
evaluation is exact.

Turns: the leg costs charge every stop the matrices' mean turn (90 degrees); a stop whose
neighbours are known charges ``delay`` x (turn - 90) / 180 more (``turn_at``, kept per
target in ``turnc``; ``delay`` 0: no turn term). A sortie's work is then the mean of the
times of its two directions as the vehicle flies them (the first stop turns from the
take-off heading; the return turns only when ``home`` is 1, under a height model), so
it holds in whichever direction the sortie is flown. ``xy`` holds the targets' flight
points (x, y) and the base's in row n. Objective: total work of the sorties + ``swap``
per non-empty sortie, each within ``limit`` (work) and ``tank`` (litres).

Moves for a target u and each neighbour v: relocate u after or before v; swap u and v
(different sorties); 2-opt* (u's head + v's tail, v's head + u's tail) and crossed
(u's head + v's head reversed, the tails joined at their near or far ends: hairpins
along neighbouring rows, or two sorties merged); 2-opt within a sortie. ``route_*``
arrays are rebuilt for a sortie after every move that touches it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

UNKNOWN = -1.0
FLAT = 1e-6  # m: a shorter horizontal move is vertical (no turn), as motion/turns.py reads it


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
def bend(a: int, x: int, b: int, xy: np.ndarray, delay: float) -> float:
    """Seconds beyond the mean turn that a stop at point x takes between the moves a -> x
    and x -> b (rows of ``xy``); 0 when either move is vertical."""
    dx1 = xy[x, 0] - xy[a, 0]
    dy1 = xy[x, 1] - xy[a, 1]
    dx2 = xy[b, 0] - xy[x, 0]
    dy2 = xy[b, 1] - xy[x, 1]
    if math.hypot(dx1, dy1) <= FLAT or math.hypot(dx2, dy2) <= FLAT:
        return 0.0
    turn = math.degrees(math.atan2(abs(dx1 * dy2 - dy1 * dx2), dx1 * dx2 + dy1 * dy2))
    return delay * (turn - 90.0) / 180.0


@njit(cache=True)
def turn_at(a: int, x: int, b: int, n: int, xy: np.ndarray, delay: float, home: float) -> float:
    """The turn term of target x's stop between nodes a and b (ids >= n: the base), as a
    sortie's mean over its two directions: an inner stop its turn, an end stop half its
    turn from or to the base (all of it when the return turns too), a lone target only the
    return's turn; 0 for a depot."""
    if x >= n or delay == 0.0:
        return 0.0
    a_end = a >= n
    b_end = b >= n
    if a_end and b_end:
        return home * bend(n, x, n, xy, delay) if home != 0.0 else 0.0
    w = bend(n if a_end else a, x, n if b_end else b, xy, delay)
    if a_end or b_end:
        return 0.5 * (1.0 + home) * w
    return w


@njit(cache=True)
def rebuild(r: int, n: int, succ: np.ndarray, pred: np.ndarray, route: np.ndarray,
            pos: np.ndarray, legc: np.ndarray, turnc: np.ndarray, cumw: np.ndarray,
            cuml: np.ndarray, rwork: np.ndarray, rload: np.ndarray, rsize: np.ndarray,
            dose: np.ndarray, near: np.ndarray, ncost: np.ndarray, base: np.ndarray,
            xy: np.ndarray, delay: float, home: float) -> None:
    """Recompute route r's bookkeeping by walking it from its depot (legs must be known):
    ``cumw[x]`` is the work up to x (its legs, and the turns before x), ``cuml[x]`` the
    litres up to and with x."""
    d = n + r
    x = d
    w = 0.0
    load = 0.0
    p = 0
    route[d] = r
    pos[d] = 0
    cumw[d] = 0.0
    cuml[d] = 0.0
    turnc[d] = 0.0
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
        turnc[y] = turn_at(x, y, succ[y], n, xy, delay, home)
        w += turnc[y]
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
    _link(p, b, succ, pred)
    _link(a, s, succ, pred)


@njit(cache=True)
def _link(a: int, b: int, succ: np.ndarray, pred: np.ndarray) -> None:
    succ[a] = b
    pred[b] = a


@njit(cache=True)
def _put(u: int, a: int, b: int, succ: np.ndarray, pred: np.ndarray) -> None:
    """Link u between a and b."""
    _link(a, u, succ, pred)
    _link(u, b, succ, pred)


@njit(cache=True)
def _walk(buf: np.ndarray, q: int, x: int, stop: int, step: np.ndarray) -> int:
    """Append x, step[x], ... up to (without) stop to buf from q; the new end."""
    while x != stop:
        buf[q] = x
        q += 1
        x = step[x]
    return q


@njit(cache=True)
def _chain(d: int, buf: np.ndarray, lo: int, hi: int, succ: np.ndarray) -> None:
    """Make sortie d the targets buf[lo:hi] in order (pred follows in rebuild)."""
    prev = d
    for i in range(lo, hi):
        succ[prev] = buf[i]
        prev = buf[i]
    succ[prev] = d


@njit(cache=True)
def removal_turns(u: int, n: int, succ: np.ndarray, pred: np.ndarray, turnc: np.ndarray,
                  xy: np.ndarray, delay: float, home: float) -> float:
    """Change of the turn terms of u's sortie when u leaves it."""
    if delay == 0.0:
        return 0.0
    pu = pred[u]
    su = succ[u]
    return (turn_at(pred[pu], pu, su, n, xy, delay, home) - turnc[pu]
            + turn_at(pu, su, succ[su], n, xy, delay, home) - turnc[su] - turnc[u])


@njit(cache=True)
def insertion_turns(u: int, a: int, b: int, n: int, succ: np.ndarray, pred: np.ndarray,
                    turnc: np.ndarray, xy: np.ndarray, delay: float, home: float) -> float:
    """Change of the turn terms of a sortie when u (from elsewhere) goes between a and
    b = succ[a]."""
    if delay == 0.0:
        return 0.0
    return (turn_at(pred[a], a, u, n, xy, delay, home) - turnc[a]
            + turn_at(a, u, b, n, xy, delay, home)
            + turn_at(u, b, succ[b], n, xy, delay, home) - turnc[b])


@njit(cache=True)
def _moved(x: int, u: int, pu: int, su: int, a: int, b: int, n: int, succ: np.ndarray,
           pred: np.ndarray, xy: np.ndarray, delay: float, home: float) -> float:
    """The turn term at x once u moves from between pu and su to between a and b."""
    if x >= n:
        return 0.0
    if x == u:
        return turn_at(a, u, b, n, xy, delay, home)
    p = u if x == b else (pu if x == su else pred[x])
    s = u if x == a else (su if x == pu else succ[x])
    return turn_at(p, x, s, n, xy, delay, home)


@njit(cache=True)
def _relocation_turns(u: int, a: int, b: int, n: int, succ: np.ndarray, pred: np.ndarray,
                      turnc: np.ndarray, xy: np.ndarray, delay: float, home: float) -> float:
    """Change of the turn terms when u moves between a and b = succ[a] in its own sortie."""
    if delay == 0.0:
        return 0.0
    pu = pred[u]
    su = succ[u]
    t = 0.0
    for x in (pu, su, u):
        t += _moved(x, u, pu, su, a, b, n, succ, pred, xy, delay, home) - turnc[x]
    if a != su:
        t += _moved(a, u, pu, su, a, b, n, succ, pred, xy, delay, home) - turnc[a]
    if b != pu:
        t += _moved(b, u, pu, su, a, b, n, succ, pred, xy, delay, home) - turnc[b]
    return t


@njit(cache=True)
def _turn_change(x: int, p: int, s: int, n: int, turnc: np.ndarray, xy: np.ndarray,
                 delay: float, home: float) -> float:
    return turn_at(p, x, s, n, xy, delay, home) - turnc[x]


@njit(cache=True)
def _cross(u: int, v: int, c_uv: float, n: int, succ: np.ndarray, pred: np.ndarray,
           route: np.ndarray, pos: np.ndarray, legc: np.ndarray, turnc: np.ndarray,
           cumw: np.ndarray, cuml: np.ndarray, rwork: np.ndarray, rload: np.ndarray,
           rsize: np.ndarray, dose: np.ndarray, near: np.ndarray, ncost: np.ndarray,
           base: np.ndarray, xy: np.ndarray, delay: float, home: float, limit: float,
           tank: float, swap: float, rtol: float) -> bool:
    """The crossed 2-opt* of u and v (other sorties), applied when it gains: u's head +
    v's head reversed (the leg u - v), and the two tails joined either at their near
    ends (u's tail reversed + v's tail, the leg su - sv) or at their far ends (u's tail +
    v's tail reversed, the leg between the sorties' last targets), whichever gains more.
    Two sorties along neighbouring rows become two hairpins; both heads or both tails
    whole: the two sorties merged into one (one swap fewer)."""
    ru = route[u]
    rv = route[v]
    du_ = n + ru
    dv_ = n + rv
    su = succ[u]
    sv = succ[v]
    wa = cumw[u] + c_uv + cumw[v] + turn_at(pred[u], u, v, n, xy, delay, home) \
        + turn_at(u, v, pred[v], n, xy, delay, home)
    la = cuml[u] + cuml[v]
    lb = rload[ru] - cuml[u] + rload[rv] - cuml[v]
    if not _fits(wa, la, limit, tank, rtol) or lb > tank * (1.0 + rtol) + rtol:
        return False
    now = rwork[ru] + rwork[rv] - wa
    if su == du_ and sv == dv_:  # the second sortie ends up empty
        now += swap
    best = 1e-9
    way = 0
    c_ss = leg(su, sv, n, near, ncost, base)
    if c_ss >= 0.0:  # near ends joined
        tail_u = 0.0 if su == du_ else rwork[ru] - cumw[su] - turnc[su]
        tail_v = 0.0 if sv == dv_ else rwork[rv] - cumw[sv] - turnc[sv]
        wb = tail_u + c_ss + tail_v + turn_at(succ[su], su, sv, n, xy, delay, home) \
            + turn_at(su, sv, succ[sv], n, xy, delay, home)
        if now - wb > best and _fits(wb, lb, limit, tank, rtol):
            best = now - wb
            way = 1
    lu = pred[du_]
    lv = pred[dv_]
    if su != du_ and sv != dv_:  # far ends joined
        c_ll = leg(lu, lv, n, near, ncost, base)
        if c_ll >= 0.0:
            # the tails' legs and inner turns, without their base legs and end turns
            mid_u = 0.0 if su == lu else cumw[lu] - cumw[su] - turnc[su]
            mid_v = 0.0 if sv == lv else cumw[lv] - cumw[sv] - turnc[sv]
            wb = base[su] + mid_u + c_ll + mid_v + base[sv]
            if su == lu:
                wb += turn_at(du_, su, lv, n, xy, delay, home)
            else:
                wb += turn_at(du_, su, succ[su], n, xy, delay, home) \
                    + turn_at(pred[lu], lu, lv, n, xy, delay, home)
            if sv == lv:
                wb += turn_at(dv_, sv, lu, n, xy, delay, home)
            else:
                wb += turn_at(dv_, sv, succ[sv], n, xy, delay, home) \
                    + turn_at(pred[lv], lv, lu, n, xy, delay, home)
            if now - wb > best and _fits(wb, lb, limit, tank, rtol):
                best = now - wb
                way = 2
    if way == 0:
        return False
    buf = np.empty(rsize[ru] + rsize[rv], dtype=np.int64)
    q = _walk(buf, 0, succ[du_], su, succ)  # u's head, then v's head backwards
    q = _walk(buf, q, v, dv_, pred)
    mid = q
    if way == 1:  # u's tail backwards, then v's tail
        q = _walk(buf, q, lu, u, pred)
        q = _walk(buf, q, sv, dv_, succ)
    else:  # u's tail, then v's tail backwards
        q = _walk(buf, q, su, du_, succ)
        q = _walk(buf, q, lv, v, pred)
    _chain(du_, buf, 0, mid, succ)
    _chain(dv_, buf, mid, q, succ)
    rebuild(ru, n, succ, pred, route, pos, legc, turnc, cumw, cuml, rwork, rload, rsize,
            dose, near, ncost, base, xy, delay, home)
    rebuild(rv, n, succ, pred, route, pos, legc, turnc, cumw, cuml, rwork, rload, rsize,
            dose, near, ncost, base, xy, delay, home)
    return True


@njit(cache=True)
def try_node(u: int, n: int, succ: np.ndarray, pred: np.ndarray, route: np.ndarray,
             pos: np.ndarray, legc: np.ndarray, turnc: np.ndarray, cumw: np.ndarray,
             cuml: np.ndarray, rwork: np.ndarray, rload: np.ndarray, rsize: np.ndarray,
             dose: np.ndarray, near: np.ndarray, ncost: np.ndarray, base: np.ndarray,
             xy: np.ndarray, delay: float, home: float, limit: float, tank: float,
             swap: float, rtol: float) -> bool:
    """Apply the first improving move of target u (True) or do nothing (False)."""
    eps = 1e-9
    k = near.shape[1]
    ru = route[u]
    pu = pred[u]
    su = succ[u]
    c_pu_su = leg(pu, su, n, near, ncost, base)
    t_rm = removal_turns(u, n, succ, pred, turnc, xy, delay, home)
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
                delta = d_rm + d_in + _relocation_turns(u, a, b, n, succ, pred, turnc, xy,
                                                         delay, home)
                if -delta > eps and _fits(rwork[ru] + delta, rload[ru], limit, tank, rtol):
                    _link(pu, su, succ, pred)
                    _put(u, a, b, succ, pred)
                    rebuild(ru, n, succ, pred, route, pos, legc, turnc, cumw, cuml, rwork,
                            rload, rsize, dose, near, ncost, base, xy, delay, home)
                    return True
            else:
                d_rm += t_rm
                d_in += insertion_turns(u, a, b, n, succ, pred, turnc, xy, delay, home)
                gain = -(d_rm + d_in) + (swap if rsize[ru] == 1 else 0.0)
                # (without the triangle inequality a removal can lengthen u's sortie)
                if gain > eps and _fits(rwork[rv] + d_in, rload[rv] + dose[u], limit, tank,
                                        rtol) and _fits(rwork[ru] + d_rm, 0.0, limit, tank,
                                                        rtol):
                    _link(pu, su, succ, pred)
                    _put(u, a, b, succ, pred)
                    rebuild(ru, n, succ, pred, route, pos, legc, turnc, cumw, cuml, rwork,
                            rload, rsize, dose, near, ncost, base, xy, delay, home)
                    rebuild(rv, n, succ, pred, route, pos, legc, turnc, cumw, cuml, rwork,
                            rload, rsize, dose, near, ncost, base, xy, delay, home)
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
                    if delay != 0.0:
                        du += (_turn_change(pu, pred[pu], v, n, turnc, xy, delay, home)
                               + turn_at(pu, v, su, n, xy, delay, home) - turnc[u]
                               + _turn_change(su, v, succ[su], n, turnc, xy, delay, home))
                        dv += (_turn_change(pv, pred[pv], u, n, turnc, xy, delay, home)
                               + turn_at(pv, u, sv, n, xy, delay, home) - turnc[v]
                               + _turn_change(sv, u, succ[sv], n, turnc, xy, delay, home))
                    if -(du + dv) > eps and \
                            _fits(rwork[ru] + du, rload[ru] - dose[u] + dose[v], limit, tank,
                                  rtol) and \
                            _fits(rwork[rv] + dv, rload[rv] - dose[v] + dose[u], limit, tank,
                                  rtol):
                        _put(v, pu, su, succ, pred)
                        _put(u, pv, sv, succ, pred)
                        rebuild(ru, n, succ, pred, route, pos, legc, turnc, cumw, cuml, rwork,
                                rload, rsize, dose, near, ncost, base, xy, delay, home)
                        rebuild(rv, n, succ, pred, route, pos, legc, turnc, cumw, cuml, rwork,
                                rload, rsize, dose, near, ncost, base, xy, delay, home)
                        return True
            # 2-opt*: u's head + v's tail (from v), v's head (to pv) + u's tail (from su)
            c_pv_su = leg(pv, su, n, near, ncost, base)
            if c_pv_su >= 0.0:
                du_ = n + ru
                dv_ = n + rv
                tail_u_w = 0.0 if su == du_ else rwork[ru] - cumw[su] - turnc[su]
                tail_u_l = rload[ru] - cuml[u]
                tail_v_w = rwork[rv] - cumw[v] - turnc[v]
                tail_v_l = rload[rv] - cuml[pv]
                wa = cumw[u] + c_uv + tail_v_w
                la = cuml[u] + tail_v_l
                wb = cumw[pv] + c_pv_su + tail_u_w
                lb = cuml[pv] + tail_u_l
                if delay != 0.0:
                    wa += (turn_at(pu, u, v, n, xy, delay, home)
                           + turn_at(u, v, sv, n, xy, delay, home))
                    wb += (turn_at(pred[pv], pv, su, n, xy, delay, home)
                           + turn_at(pv, su, succ[su], n, xy, delay, home))
                gain = rwork[ru] + rwork[rv] - wa - wb
                if pv == dv_ and su == du_:  # v's sortie ends up empty: one swap fewer
                    gain += swap
                if gain > eps and _fits(wa, la, limit, tank, rtol) and \
                        _fits(wb, lb, limit, tank, rtol):
                    # last nodes of both tails
                    last_u = pred[du_]
                    last_v = pred[dv_]
                    _link(u, v, succ, pred)
                    _link(last_v, du_, succ, pred)
                    if su == du_:
                        _link(pv, dv_, succ, pred)
                    else:
                        _link(pv, su, succ, pred)
                        _link(last_u, dv_, succ, pred)
                    rebuild(ru, n, succ, pred, route, pos, legc, turnc, cumw, cuml, rwork,
                            rload, rsize, dose, near, ncost, base, xy, delay, home)
                    rebuild(rv, n, succ, pred, route, pos, legc, turnc, cumw, cuml, rwork,
                            rload, rsize, dose, near, ncost, base, xy, delay, home)
                    return True
            if _cross(u, v, c_uv, n, succ, pred, route, pos, legc, turnc, cumw, cuml, rwork,
                      rload, rsize, dose, near, ncost, base, xy, delay, home, limit, tank,
                      swap, rtol):
                return True
        else:
            # 2-opt within the sortie, making the leg u - v
            if pos[u] < pos[v]:
                if su != v:
                    c2 = leg(su, sv, n, near, ncost, base)
                    if c2 >= 0.0:
                        delta = c_uv + c2 - legc[u] - legc[v]
                        if delay != 0.0:  # su .. v reversed: u -> v .. su -> sv
                            delta += (_turn_change(u, pu, v, n, turnc, xy, delay, home)
                                      + _turn_change(v, u, pv, n, turnc, xy, delay, home)
                                      + _turn_change(su, succ[su], sv, n, turnc, xy, delay,
                                                     home)
                                      + _turn_change(sv, su, succ[sv], n, turnc, xy, delay,
                                                     home))
                        if -delta > eps and _fits(rwork[ru] + delta, rload[ru], limit, tank,
                                                  rtol):
                            _reverse(su, v, succ, pred)
                            rebuild(ru, n, succ, pred, route, pos, legc, turnc, cumw, cuml,
                                    rwork, rload, rsize, dose, near, ncost, base, xy, delay,
                                    home)
                            return True
            else:
                if sv != u:
                    c2 = leg(pv, pu, n, near, ncost, base)
                    if c2 >= 0.0:
                        delta = c_uv + c2 - legc[pv] - legc[pu]
                        if delay != 0.0:  # v .. pu reversed: pv -> pu .. v -> u
                            delta += (_turn_change(pv, pred[pv], pu, n, turnc, xy, delay, home)
                                      + _turn_change(pu, pv, pred[pu], n, turnc, xy, delay,
                                                     home)
                                      + _turn_change(v, succ[v], u, n, turnc, xy, delay, home)
                                      + _turn_change(u, v, su, n, turnc, xy, delay, home))
                        if -delta > eps and _fits(rwork[ru] + delta, rload[ru], limit, tank,
                                                  rtol):
                            _reverse(v, pu, succ, pred)
                            rebuild(ru, n, succ, pred, route, pos, legc, turnc, cumw, cuml,
                                    rwork, rload, rsize, dose, near, ncost, base, xy, delay,
                                    home)
                            return True
    return False


@njit(cache=True)
def local_search(order: np.ndarray, max_moves: int, n: int, succ: np.ndarray,
                 pred: np.ndarray, route: np.ndarray, pos: np.ndarray, legc: np.ndarray,
                 turnc: np.ndarray, cumw: np.ndarray, cuml: np.ndarray, rwork: np.ndarray,
                 rload: np.ndarray, rsize: np.ndarray, dose: np.ndarray, near: np.ndarray,
                 ncost: np.ndarray, base: np.ndarray, xy: np.ndarray, delay: float,
                 home: float, limit: float, tank: float, swap: float,
                 rtol: float) -> tuple[int, bool]:
    """Sweep the targets of ``order`` until a whole sweep improves nothing (converged) or
    ``max_moves`` moves were made. Returns (moves made, converged)."""
    moves = 0
    while True:
        improved = False
        for t in range(order.shape[0]):
            u = order[t]
            while try_node(u, n, succ, pred, route, pos, legc, turnc, cumw, cuml, rwork, rload,
                           rsize, dose, near, ncost, base, xy, delay, home, limit, tank, swap,
                           rtol):
                improved = True
                moves += 1
                if moves >= max_moves:
                    return moves, False
        if not improved:
            return moves, True


@njit(cache=True)
def ruin_recreate(seed: int, size: int, n: int, succ: np.ndarray, pred: np.ndarray,
                  route: np.ndarray, pos: np.ndarray, legc: np.ndarray, turnc: np.ndarray,
                  cumw: np.ndarray, cuml: np.ndarray, rwork: np.ndarray, rload: np.ndarray,
                  rsize: np.ndarray, dose: np.ndarray, near: np.ndarray, ncost: np.ndarray,
                  base: np.ndarray, xy: np.ndarray, delay: float, home: float, limit: float,
                  tank: float, swap: float, rtol: float, out: np.ndarray, key: np.ndarray,
                  sign: float) -> tuple[int, int]:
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
        if c >= 0.0 and _fits(rwork[route[u]] + c - legc[pu] - legc[u]
                              + removal_turns(u, n, succ, pred, turnc, xy, delay, home), 0.0,
                              limit, tank, rtol):
            _link(pu, su, succ, pred)
            r = route[u]
            removed[u] = True
            lst[m] = u
            m += 1
            rebuild(r, n, succ, pred, route, pos, legc, turnc, cumw, cuml, rwork, rload, rsize,
                    dose, near, ncost, base, xy, delay, home)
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
                d = c_au + c_ub - legc[a] + insertion_turns(u, a, b, n, succ, pred, turnc, xy,
                                                            delay, home)
                if d < best and rwork[rv] + d <= limit * (1.0 + rtol) + rtol:
                    best = d
                    ba = a
                    bb = b
        if ba < 0 or best > 2.0 * base[u] + turn_at(n, u, n, n, xy, delay, home) + swap:
            for r in range(r_count):  # a sortie of its own, in the first empty slot
                if rsize[r] == 0:
                    ba = n + r
                    bb = n + r
                    break
        if ba < 0:
            continue  # no slot left: the caller keeps slots free, so this does not happen
        _put(u, ba, bb, succ, pred)
        rv = route[ba]
        rebuild(rv, n, succ, pred, route, pos, legc, turnc, cumw, cuml, rwork, rload, rsize,
                dose, near, ncost, base, xy, delay, home)
        removed[u] = False
        out[cnt] = u
        cnt += 1
    return m, cnt

