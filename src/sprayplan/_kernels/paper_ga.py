"""The two genetic algorithms of the source paper, compiled.

- ``mtsp_ga``: the multi-chromosome GA of Király & Abonyi (2010) for the min-max mTSP
  (the paper's "conventional approach", Sec. III-A).
- ``tsp_ga``: the permutation GA of the MATLAB TSP GA family (the inner loop of the
  paper's hierarchical approach, Sec. III-B).

Randomness comes only from ``np.random.random()`` after ``np.random.seed(seed)``, so the
plain-Python twins in ``reference_paper_ga.py`` (drawing from ``np.random.RandomState(seed)``)
follow exactly the same stream. Integers are drawn as ``int(random() * k)``.

An mTSP individual is a giant sequence ``seq`` (n target nodes) plus route lengths ``lens``
(m); route r is ``seq[start_r : start_r + lens[r]]``. That is the multi-chromosome
representation (one gene sequence per salesman) stored back to back.
"""

from __future__ import annotations

import numpy as np
from numba import njit

GROUP = 8  # both GAs shuffle the population into groups of 8


@njit(cache=True)
def _randint(k: int) -> int:
    return int(np.random.random() * k)  # noqa: NPY002 (numba generator)


@njit(cache=True)
def _group_best(order: np.ndarray, fit: np.ndarray, grp: int) -> int:
    """The fittest member of group ``grp`` of the shuffled ``order`` (first on ties)."""
    best = order[grp * GROUP]
    for t in range(1, GROUP):
        cand = order[grp * GROUP + t]
        if fit[cand] < fit[best]:
            best = cand
    return best


@njit(cache=True)
def _shuffle(a: np.ndarray) -> None:
    for i in range(a.shape[0] - 1, 0, -1):
        j = _randint(i + 1)
        t = a[i]
        a[i] = a[j]
        a[j] = t


@njit(cache=True)
def _two_positions(length: int) -> tuple[int, int]:
    i = _randint(length)
    j = _randint(length)
    if i > j:
        return j, i
    return i, j


@njit(cache=True)
def _reverse(seq: np.ndarray, i: int, j: int) -> None:
    while i < j:
        t = seq[i]
        seq[i] = seq[j]
        seq[j] = t
        i += 1
        j -= 1


# ---------------------------------------------------------------------------
# min-max mTSP (Király & Abonyi 2010)
# ---------------------------------------------------------------------------


@njit(cache=True)
def route_costs(cost: np.ndarray, seq: np.ndarray, lens: np.ndarray, out: np.ndarray) -> None:
    """Closed-route cost (base -> route -> base) of every route into ``out``."""
    pos = 0
    for r in range(lens.shape[0]):
        length = lens[r]
        if length == 0:
            out[r] = 0.0
            continue
        c = cost[0, seq[pos]]
        for q in range(pos, pos + length - 1):
            c += cost[seq[q], seq[q + 1]]
        c += cost[seq[pos + length - 1], 0]
        out[r] = c
        pos += length


@njit(cache=True)
def mtsp_fitness(
    cost: np.ndarray, seq: np.ndarray, lens: np.ndarray, limit: float, penalty: float
) -> float:
    """max_p T_p plus ``penalty`` times the summed excess of the routes over ``limit``."""
    worst = 0.0
    excess = 0.0
    pos = 0
    for r in range(lens.shape[0]):
        length = lens[r]
        if length == 0:
            continue
        c = cost[0, seq[pos]]
        for q in range(pos, pos + length - 1):
            c += cost[seq[q], seq[q + 1]]
        c += cost[seq[pos + length - 1], 0]
        pos += length
        if c > worst:
            worst = c
        if c > limit:
            excess += c - limit
    return worst + penalty * excess


@njit(cache=True)
def _starts(lens: np.ndarray, starts: np.ndarray) -> None:
    s = 0
    for r in range(lens.shape[0]):
        starts[r] = s
        s += lens[r]


@njit(cache=True)
def _op_invert(seq: np.ndarray, lens: np.ndarray, starts: np.ndarray) -> None:
    # Király & Abonyi 2010, in-route mutation: invert a segment inside one salesman's route.
    m = lens.shape[0]
    eligible = 0
    for r in range(m):
        if lens[r] >= 2:
            eligible += 1
    if eligible == 0:
        return
    pick = _randint(eligible)
    r = 0
    for q in range(m):
        if lens[q] >= 2:
            if pick == 0:
                r = q
                break
            pick -= 1
    i, j = _two_positions(lens[r])
    _reverse(seq, starts[r] + i, starts[r] + j)


@njit(cache=True)
def _two_routes(m: int) -> tuple[int, int]:
    a = _randint(m)
    b = _randint(m - 1)
    if b >= a:
        b += 1
    return a, b


@njit(cache=True)
def _op_exchange(seq: np.ndarray, lens: np.ndarray, starts: np.ndarray) -> None:
    # Király & Abonyi 2010, cross-route "swap": exchange a segment between two salesmen,
    # taken at the same positions in both routes (route lengths are unchanged).
    m = lens.shape[0]
    if m < 2:
        return
    a, b = _two_routes(m)
    length = min(lens[a], lens[b])
    if length == 0:
        return
    i, j = _two_positions(length)
    for q in range(i, j + 1):
        t = seq[starts[a] + q]
        seq[starts[a] + q] = seq[starts[b] + q]
        seq[starts[b] + q] = t


@njit(cache=True)
def _op_slide(seq: np.ndarray, lens: np.ndarray, starts: np.ndarray, chosen: np.ndarray) -> None:
    # Király & Abonyi 2010, cross-route "slide": the last city of each chosen route moves to
    # the front of the next chosen route (cyclically); route lengths are unchanged.
    m = lens.shape[0]
    if m < 2:
        return
    k = 0
    for r in range(m):
        if lens[r] > 0 and np.random.random() < 0.5:  # noqa: NPY002
            chosen[k] = r
            k += 1
    if k < 2:
        nonempty = 0
        for r in range(m):
            if lens[r] > 0:
                nonempty += 1
        if nonempty < 2:
            return
        # fall back to two distinct non-empty routes, in route order
        a = _randint(nonempty)
        b = _randint(nonempty - 1)
        if b >= a:
            b += 1
        if a > b:
            a, b = b, a
        k = 0
        idx = 0
        for r in range(m):
            if lens[r] > 0:
                if idx == a or idx == b:
                    chosen[k] = r
                    k += 1
                idx += 1
    carry = seq[starts[chosen[k - 1]] + lens[chosen[k - 1]] - 1]
    for q in range(k):
        r = chosen[q]
        s = starts[r]
        last = seq[s + lens[r] - 1]
        for t in range(s + lens[r] - 1, s, -1):
            seq[t] = seq[t - 1]
        seq[s] = carry
        carry = last


@njit(cache=True)
def _op_crossover(
    seq: np.ndarray, lens: np.ndarray, starts: np.ndarray, buf: np.ndarray, min_tour: int
) -> None:
    # Király & Abonyi 2010, in-individual crossover: cut two routes of the same individual
    # and exchange their tails (route lengths change; each keeps >= min_tour cities).
    m = lens.shape[0]
    if m < 2:
        return
    a, b = _two_routes(m)
    if a > b:
        a, b = b, a
    la = lens[a]
    lb = lens[b]
    ca = -1
    cb = -1
    for _ in range(10):
        x = _randint(la + 1)
        y = _randint(lb + 1)
        if x + lb - y >= min_tour and y + la - x >= min_tour:
            ca = x
            cb = y
            break
    if ca < 0:
        return
    sa = starts[a]
    sb = starts[b]
    w = 0
    for r in range(m):
        if r == a:
            for q in range(sa, sa + ca):
                buf[w] = seq[q]
                w += 1
            for q in range(sb + cb, sb + lb):
                buf[w] = seq[q]
                w += 1
        elif r == b:
            for q in range(sb, sb + cb):
                buf[w] = seq[q]
                w += 1
            for q in range(sa + ca, sa + la):
                buf[w] = seq[q]
                w += 1
        else:
            for q in range(starts[r], starts[r] + lens[r]):
                buf[w] = seq[q]
                w += 1
    seq[:] = buf
    lens[a] = ca + lb - cb
    lens[b] = cb + la - ca
    _starts(lens, starts)


@njit(cache=True)
def _mtsp_offspring(
    t: int, seq: np.ndarray, lens: np.ndarray, starts: np.ndarray, buf: np.ndarray,
    chosen: np.ndarray, min_tour: int,
) -> None:
    """Offspring ``t`` (1..7) of a group's best; offspring 0 is the best itself."""
    _starts(lens, starts)
    if t == 1:
        _op_invert(seq, lens, starts)
    elif t == 2:
        _op_exchange(seq, lens, starts)
    elif t == 3:
        _op_slide(seq, lens, starts, chosen)
    elif t == 4:
        _op_crossover(seq, lens, starts, buf, min_tour)
    # later offspring combine a cross-route operator with an in-route inversion
    elif t == 5:
        _op_crossover(seq, lens, starts, buf, min_tour)
        _op_invert(seq, lens, starts)
    elif t == 6:
        _op_exchange(seq, lens, starts)
        _op_invert(seq, lens, starts)
    elif t == 7:
        _op_slide(seq, lens, starts, chosen)
        _op_invert(seq, lens, starts)


@njit(cache=True)
def mtsp_ga(
    cost: np.ndarray, pop: np.ndarray, lens: np.ndarray, limit: float, penalty: float,
    min_tour: int, generations: int, seed: int,
) -> tuple[np.ndarray, np.ndarray]:
    """Run ``generations`` generations in place on ``pop`` (P, n) and ``lens`` (P, m).

    Each generation shuffles the population into groups of 8; the best of each group
    survives unchanged and makes 7 offspring. Returns (best fitness after each generation,
    the final fitness of every individual). P must be a multiple of 8.
    """
    np.random.seed(seed)  # noqa: NPY002 (seeds numba's own generator)
    size, n = pop.shape
    m = lens.shape[1]
    fit = np.empty(size)
    for q in range(size):
        fit[q] = mtsp_fitness(cost, pop[q], lens[q], limit, penalty)
    new_pop = np.empty_like(pop)
    new_lens = np.empty_like(lens)
    order = np.arange(size)
    starts = np.empty(m, dtype=np.int64)
    chosen = np.empty(m, dtype=np.int64)
    buf = np.empty(n, dtype=pop.dtype)
    hist = np.empty(generations)
    for g in range(generations):
        _shuffle(order)
        for grp in range(size // GROUP):
            best = _group_best(order, fit, grp)
            for t in range(GROUP):
                dst = grp * GROUP + t
                new_pop[dst] = pop[best]
                new_lens[dst] = lens[best]
                if t > 0:
                    _mtsp_offspring(t, new_pop[dst], new_lens[dst], starts, buf, chosen, min_tour)
        pop[:] = new_pop
        lens[:] = new_lens
        low = np.inf
        for q in range(size):
            fit[q] = mtsp_fitness(cost, pop[q], lens[q], limit, penalty)
            if fit[q] < low:
                low = fit[q]
        hist[g] = low
    return hist, fit


# ---------------------------------------------------------------------------
# TSP from the base (the hierarchical approach's inner loop)
# ---------------------------------------------------------------------------


@njit(cache=True)
def tour_cost(cost: np.ndarray, tour: np.ndarray) -> float:
    """base -> tour -> base; 0 for an empty tour."""
    k = tour.shape[0]
    if k == 0:
        return 0.0
    c = cost[0, tour[0]]
    for q in range(k - 1):
        c += cost[tour[q], tour[q + 1]]
    return c + cost[tour[k - 1], 0]


@njit(cache=True)
def _tsp_mutate(kind: int, tour: np.ndarray) -> None:
    i, j = _two_positions(tour.shape[0])
    if kind == 0:  # flip: reverse the segment i..j
        _reverse(tour, i, j)
    elif kind == 1:  # swap: exchange the cities at i and j
        t = tour[i]
        tour[i] = tour[j]
        tour[j] = t
    else:  # slide: the segment i..j shifts left by one, the city at i goes to j
        t = tour[i]
        for q in range(i, j):
            tour[q] = tour[q + 1]
        tour[j] = t


@njit(cache=True)
def tsp_ga(
    cost: np.ndarray, nodes: np.ndarray, size: int, generations: int, stall: int, seed: int
) -> tuple[float, np.ndarray, int]:
    """Shortest closed tour from the base (node 0) through ``nodes`` by the permutation GA.

    Random initial permutations; groups of 8, the best of each kept, its 7 offspring made
    by flip, swap, slide and their combinations. Stops after ``generations`` or after
    ``stall`` generations without improvement (0: never). Returns (cost, tour, generations
    run).
    """
    np.random.seed(seed)  # noqa: NPY002 (seeds numba's own generator)
    k = nodes.shape[0]
    if k <= 1:
        return tour_cost(cost, nodes), nodes.copy(), 0
    pop = np.empty((size, k), dtype=nodes.dtype)
    fit = np.empty(size)
    for q in range(size):
        pop[q] = nodes
        _shuffle(pop[q])
        fit[q] = tour_cost(cost, pop[q])
    best_q = 0
    for q in range(1, size):
        if fit[q] < fit[best_q]:
            best_q = q
    best_cost = fit[best_q]
    best_tour = pop[best_q].copy()
    new_pop = np.empty_like(pop)
    order = np.arange(size)
    since = 0
    g = 0
    while g < generations:
        g += 1
        _shuffle(order)
        for grp in range(size // GROUP):
            best = _group_best(order, fit, grp)
            for t in range(GROUP):
                dst = grp * GROUP + t
                new_pop[dst] = pop[best]
                # offspring 1..3: flip, swap, slide; 4..7: their combinations
                if t == 1 or t == 4 or t == 5 or t == 7:
                    _tsp_mutate(0, new_pop[dst])
                if t == 2 or t == 4 or t == 6 or t == 7:
                    _tsp_mutate(1, new_pop[dst])
                if t == 3 or t == 5 or t == 6 or t == 7:
                    _tsp_mutate(2, new_pop[dst])
        pop[:] = new_pop
        improved = False
        for q in range(size):
            fit[q] = tour_cost(cost, pop[q])
            if fit[q] < best_cost:
                best_cost = fit[q]
                best_tour[:] = pop[q]
                improved = True
        if improved:
            since = 0
        else:
            since += 1
            if stall > 0 and since >= stall:
                break
    return best_cost, best_tour, g
