"""Plain-Python twins of ``split_sparse.split_turned`` and of ``cvrp``'s neighbourhood, for tests.

``improving_move`` scans the same granular neighbourhood as ``cvrp.try_node`` on sorties
held as plain lists, rebuilding each candidate's sorties explicitly: at a local optimum
of the kernel it must find nothing. ``turns`` everywhere is the kernels' (xy, delay,
home) or None (no turn terms); a sortie's turn terms are computed from its list.
"""

from __future__ import annotations

import math


def _bend(p, x, q, delay):
    """Seconds beyond the mean turn of a stop at x between moves p -> x -> q (points)."""
    d1 = (x[0] - p[0], x[1] - p[1])
    d2 = (q[0] - x[0], q[1] - x[1])
    if math.hypot(*d1) <= 1e-6 or math.hypot(*d2) <= 1e-6:
        return 0.0
    cos = (d1[0] * d2[0] + d1[1] * d2[1]) / (math.hypot(*d1) * math.hypot(*d2))
    turn = math.degrees(math.acos(max(-1.0, min(1.0, cos))))
    return delay * (turn - 90.0) / 180.0


def sortie_turns(s, turns):
    """The turn terms of sortie ``s`` (a list of targets): the mean over its two
    directions of the real turns' difference from the mean turn (the first stop turns
    from the take-off heading, the return only when ``home``)."""
    if turns is None or not s:
        return 0.0
    xy, delay, home = turns
    if delay == 0.0:
        return 0.0
    b = xy[len(xy) - 1]
    pts = [b, *(xy[t] for t in s), b]

    def one_way(p):
        k = len(p) - 2  # stops
        t = sum(_bend(p[i - 1], p[i], p[i + 1], delay) for i in range(1, k))
        return t + (home * _bend(p[k - 1], p[k], p[k + 1], delay) if home else 0.0)

    return 0.5 * (one_way(pts) + one_way(pts[::-1]))


def split_total(tour, legs, base, dose, limit, tank, swap, rtol, turns=None):
    """Least total work + swaps over the cuts of ``tour``; (total, sortie starts)."""
    n = len(tour)
    best = [math.inf] * (n + 1)
    arg = [-1] * (n + 1)
    best[0] = 0.0
    lim = limit * (1 + rtol) + rtol
    cap = tank * (1 + rtol) + rtol
    for j in range(1, n + 1):
        for i in range(j):
            load = sum(dose[t] for t in tour[i:j])
            work = base[tour[i]] + sum(legs[q] for q in range(i, j - 1)) + base[tour[j - 1]] \
                + sortie_turns(list(tour[i:j]), turns)
            if load <= cap and work <= lim and best[i] + work + swap < best[j]:
                best[j] = best[i] + work + swap
                arg[j] = i
    if not math.isfinite(best[n]):
        return math.inf, []
    starts = []
    e = n
    while e > 0:
        e = arg[e]
        starts.append(e)
    return best[n], starts[::-1]


def _leg(a, b, near, ncost, base):
    """Cost of a leg between targets (None = the base); None when unknown."""
    if a is None and b is None:
        return 0.0
    if a is None:
        return float(base[b])
    if b is None:
        return float(base[a])
    if a == b:
        return 0.0
    for q, v in enumerate(near[a]):
        if v == b:
            return float(ncost[a][q])
    for q, v in enumerate(near[b]):
        if v == a:
            return float(ncost[b][q])
    return None


def sortie_work(s, near, ncost, base, turns=None):
    """Work of one sortie (a list of targets), or None when some leg is unknown."""
    if not s:
        return 0.0
    nodes = [None, *s, None]
    total = 0.0
    for a, b in zip(nodes[:-1], nodes[1:]):
        c = _leg(a, b, near, ncost, base)
        if c is None:
            return None
        total += c
    return total + sortie_turns(s, turns)


def _value(sorties, near, ncost, base, dose, limit, tank, swap, rtol, turns):
    total = 0.0
    for s in sorties:
        w = sortie_work(s, near, ncost, base, turns)
        if w is None:
            return None
        if s:
            if w > limit * (1 + rtol) + rtol or sum(dose[t] for t in s) > tank * (1 + rtol) + rtol:
                return None
            total += w + swap
    return total


def improving_move(sorties, near, ncost, base, dose, limit, tank, swap, rtol=1e-9, turns=None):
    """The first (kind, u, v) move of the granular neighbourhood that lowers total work +
    swaps, or None. ``sorties``: lists of targets."""
    where = {t: (r, q) for r, s in enumerate(sorties) for q, t in enumerate(s)}
    now = _value(sorties, near, ncost, base, dose, limit, tank, swap, rtol, turns)
    assert now is not None
    for u in sorted(where):
        for v in near[u]:
            if v < 0:
                continue
            ru, qu = where[u]
            rv, qv = where[v]
            cands = []
            for side in (0, 1):  # relocate u after / before v
                new = [list(s) for s in sorties]
                new[ru].remove(u)
                at = new[rv].index(v) + (1 - side)
                new[rv].insert(at, u)
                if new != sorties:
                    cands.append(("relocate", new))
            if ru != rv:
                new = [list(s) for s in sorties]
                new[ru][qu], new[rv][qv] = v, u
                cands.append(("swap", new))
                new = [list(s) for s in sorties]
                a, b = sorties[ru], sorties[rv]
                new[ru] = a[:qu + 1] + b[qv:]
                new[rv] = b[:qv] + a[qu + 1:]
                cands.append(("2-opt*", new))
                for far in (False, True):  # crossed: the heads joined at u - v, the
                    new = [list(s) for s in sorties]  # tails at their near or far ends
                    new[ru] = a[:qu + 1] + b[:qv + 1][::-1]
                    new[rv] = a[qu + 1:] + b[qv + 1:][::-1] if far else \
                        a[qu + 1:][::-1] + b[qv + 1:]
                    cands.append(("2-opt*x", new))
            else:
                new = [list(s) for s in sorties]
                lo, hi = (qu + 1, qv) if qu < qv else (qv, qu - 1)
                if hi > lo:
                    new[ru][lo:hi + 1] = new[ru][lo:hi + 1][::-1]
                    cands.append(("2-opt", new))
            for kind, new in cands:
                val = _value(new, near, ncost, base, dose, limit, tank, swap, rtol, turns)
                if val is not None and val < now - 1e-7:
                    return kind, u, v
    return None


def best_relocation(sorties, drone_of, near, ncost, base, dose, limit, tank, swap, top,
                    rtol=1e-9, turns=None):
    """The twin of ``_kernels/balance.best_relocation`` on lists: (span, u, v, side) of
    the move of a target of drone ``top`` (not alone in its sortie) next to a neighbour v
    in another drone's sortie (side 0: after v, 1: before) with the least larger load of
    the two drones; loads recomputed from scratch. (inf, None, None, None) when none."""
    def loads(ss):
        out = {}
        for r, s in enumerate(ss):
            if s:
                d = drone_of[r]
                out[d] = out.get(d, -swap) + sortie_work(s, near, ncost, base, turns) + swap
        return out

    where = {t: r for r, s in enumerate(sorties) for t in s}
    best = (math.inf, None, None, None)
    now = loads(sorties)
    for u in sorted(t for r, s in enumerate(sorties) if drone_of[r] == top and len(s) > 1
                    for t in s):
        ru = where[u]
        for v in near[u]:
            if v < 0:
                continue
            rv = where[v]
            if drone_of[rv] == top or rv == ru:
                continue
            for side in (0, 1):
                new = [list(s) for s in sorties]
                new[ru].remove(u)
                new[rv].insert(new[rv].index(v) + (1 - side), u)
                w = sortie_work(new[rv], near, ncost, base, turns)
                w_u = sortie_work(new[ru], near, ncost, base, turns)
                if w is None or w_u is None or w_u > limit * (1 + rtol) + rtol:
                    continue
                if w > limit * (1 + rtol) + rtol or \
                        sum(dose[t] for t in new[rv]) > tank * (1 + rtol) + rtol:
                    continue
                got = loads(new)
                span = max(got[top], got[drone_of[rv]])
                if span < best[0] - 1e-9:
                    best = (span, u, v, side)
    del now
    return best
