"""Plain-Python twin of ``oropt.or_opt_route``: the same scan and candidate order, but
every candidate route is built as a list and costed from scratch."""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

from .reference_memetic import route_cost


def moved(route: Sequence[int], s: int, e: int, q: int, rev: bool) -> list[int]:
    """``route`` with route[s..e] moved between positions q and q + 1 (reversed if rev)."""
    seg = list(route[s : e + 1])
    if rev:
        seg.reverse()
    out: list[int] = []
    for i, x in enumerate(route):
        if s <= i <= e:
            continue
        out.append(x)
        if i == q:
            out.extend(seg)
    return out


def or_opt_route(cost: np.ndarray, neigh: np.ndarray, route: Sequence[int], maxlen: int,
                 start: int = 0, active: Iterable[int] | None = None
                 ) -> tuple[list[int], set[int]]:
    """The targets of the improved route (``route`` lists the targets only; it starts at
    ``start`` and ends at the base) and the targets whose links moves changed. Without
    ``active``, the full search; with it, the search from those targets."""
    cur = [start, *route, 0]
    ln = len(route)
    touched: set[int] = set()
    if ln < 3:
        return list(route), touched
    nodes = list(route)
    closing = active is None
    todo = set(nodes) if active is None else set(active) & set(nodes)
    full = closing
    while True:
        improved = False
        for u in nodes:
            if u not in todo:
                continue
            todo.discard(u)
            for v in (int(x) for x in neigh[u]):
                if v not in cur[1:-1]:
                    continue
                pu, pv = cur.index(u), cur.index(v)
                base = route_cost(cost, cur)
                best, choice, tie = -1e-10 * base, None, 1e-12 * base
                for side in range(2):
                    for k in range(maxlen):
                        s, e = (pv, pv + k) if side == 0 else (pv - k, pv)
                        if e > ln or s < 1 or s <= pu <= e:
                            break
                        for place in range(2):
                            q = pu if place == 0 else pu - 1
                            if s - 1 <= q <= e:
                                continue
                            rev = (side == 1) if place == 0 else (side == 0)
                            d = route_cost(cost, moved(cur, s, e, q, rev)) - base
                            if d < best - tie:
                                best, choice = d, (s, e, q, rev)
                if choice is not None:
                    s, e, q, rev = choice
                    ends = {cur[s - 1], cur[e + 1], cur[q], cur[q + 1], cur[s], cur[e]}
                    cur = moved(cur, s, e, q, rev)
                    ends -= {0, start}
                    todo |= ends
                    touched |= ends
                    improved = True
        if improved:
            full = False
        elif full or not closing:
            break
        else:
            full = True
            todo = set(nodes)
    return cur[1:-1], touched
