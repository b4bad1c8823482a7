"""A lower bound on the makespan of tank- and battery-limited sorties, in O(n k) memory.

Horizontally a drone flies at most v1 (its mission speed) on every leg but the return to
the base, and at most v2 >= v1 on that (RTL_SPEED under the vehicle model). With r a
point's horizontal distance from the base, a leg moving |dr| away from or towards the base
(at most its horizontal length h) takes |dr| / v + its *excess* x >= 0 (for the vehicle
model, the stops' S-curves and delays; a leg along a row across the way out has little
dr, so its excess is almost its whole time). A sortie R flies a take-off leg, |R| - 1
legs between its targets and a return leg; r goes from 0 to R's farthest target
(horizontally ``far``) and back to 0, so the legs move at least ``far`` away from the
base (the take-off and legs between, at most v1) and ``far`` back (at most v2), and its
flight time is at least

    far (1 / v1 + 1 / v2) + x_first + x_land + (excess of the legs between targets)

with x_first / x_land the least excess of any take-off / return leg. A leg out of target
i to another target has excess at least xo_i: exact over i's neighbour list, and for the
targets beyond it (all at least ``radius[i]`` away in 3D) a floor from the leg model
(``far_floors``). By degrees the legs between R's targets weigh more: each inner target
meets two of them, at least its two least (xo_i, x2_i), each end one, so they sum to at
least sum over R of (xo + x2) / 2 less half of x2 at both ends; with each end's own
take-off / landing excess that is, over all sorties, sum (xo + x2) / 2 plus the S least
(take-off excess - x2 / 2) and the S least (landing excess - x2 / 2). The sum over
sorties of ``far`` is at least a Haimovich-Rinnooy Kan staircase over the targets by
distance, with weights summing to at most 1 per sortie (``reach_of``): dose / tank (the
tank) or a target's share of the work over the room a sortie that far leaves (the
battery), the best of several such weights; and at least the sum of a ``ladder``: each
of those battery and tank limits says a sortie reaching ``far`` holds targets whose u
(their work or dose) sum to at most cap(far) = room - kappa far, nonincreasing in far,
so its k-th farthest sortie reaches at least the distance g_k at which the targets,
farthest first, pass the rooms cap(g_1) + ... + cap(g_(k-1)) (by induction on k: a
plan's k - 1 farthest sorties, each at least g_j away, hold no more). Counted in whole
targets (a sortie holds at most the most targets whose least u fit in cap(far)) the
ladder keeps the sorties' integrality: the rooms no longer fill with fractions of a
target; and for a unit t, a sortie of q targets has sum u >= q t - (its targets' sum of
(t - u)+), whose sum over all sorties is known, which bounds how many targets k sorties
of known rooms hold (``_held``) when the u differ. Every ladder bounds every plan's k-th
farthest sortie, so the k-th step is the farthest of them, and the plan has at least as
many sorties as the longest ladder. So the total work W(S) of S sorties is bounded for
every S, and the makespan is at least the least (W(S) + (S - m) swap) / m over the S that
the tank (S tank >= litres), the battery (S limit >= W(S), the weights' sums, the
ladders' lengths) and the targets (S <= n) allow. The plain degree bound (hold + least
out-leg of every target + S least take-offs) is taken when larger.

Under the vehicle model a known route charges each stop its real heading change, down
to ``Mission.turn_saving`` below the matrices' 90°. The plain and out-leg forms take that
saving off every leg; the degree count charges each target the turn its leg out makes
(``turn_table``: for every pair of neighbour-list legs in and out, the turn between them;
the most saving where a leg leaves the list), so only stops whose neighbours line up
straight ahead save it all (``_charges``).

``far_floors`` rests on one property of the leg model, which tests check on a grid: a
leg's time does not drop when its horizontal length or its height change grows.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .. import motion as vehicle_motion
from ..mission import Mission
from ..motion import turns as vehicle_turns
from .costs import neighbour_times, top_speed


def _leg_model(mission: Mission, drone: int) -> Callable[..., np.ndarray] | None:
    """Time of a straight leg between two targets from (horizontal, climb, descent), or
    None under a height model (legs then depend on the crowns under them)."""
    if mission.heights is not None:
        return None
    d = mission.drones[drone]
    if d.flies_vehicle:
        p = d.vehicle
        assert p is not None

        def vehicle(h: np.ndarray, up: np.ndarray, dn: np.ndarray) -> np.ndarray:
            with np.errstate(divide="ignore", invalid="ignore"):
                return np.asarray(vehicle_motion.leg_time(p, d.speed, h, up, dn, straight=True))
        return vehicle

    def paper(h: np.ndarray, up: np.ndarray, dn: np.ndarray) -> np.ndarray:
        if not d.vertical_model:
            return np.sqrt(h * h + (up - dn) ** 2) / d.speed
        return h / d.speed + up / (d.climb_speed or d.speed) + dn / (d.descent_speed or d.speed)
    return paper


def far_floors(mission: Mission, drone: int, radii: np.ndarray, v1: np.ndarray,
               cells: int = 3000, rises: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """For each radius R, floors on the time (n,) and on the excess t - h / v (n, len(v1))
    for each speed in ``v1``, of every leg between two targets at a 3D distance of at
    least R.

    Such a leg's horizontal length h is at most the targets' horizontal diameter and its
    height change dz at most their height range. Those ranges are cut into cells, h
    geometrically and dz evenly; in a cell [h0, h1] x [z0, z1] a leg takes at least
    f(h0, z0) (the model being monotone in both, climbing or descending), has an excess
    of at least f(h0, z0) - h1 / v, and is at most hypot(h1, z1) long, so only the cells
    at least R long count for R. Without a leg model (a height model) the time floor is
    R / top speed and the excess floor 0."""
    radii = np.asarray(radii, dtype=np.float64)
    f = _leg_model(mission, drone)
    time_floor = radii / top_speed(mission, drone)
    v1 = np.atleast_1d(np.asarray(v1, dtype=np.float64))
    excess = np.zeros((radii.shape[0], v1.shape[0]))
    pts = np.asarray(mission.flight_points[1:], dtype=np.float64)
    positive = radii[radii > 0]
    if f is None or positive.size == 0 or pts.shape[0] < 2:
        return time_floor, excess
    h_span = float(np.linalg.norm(np.ptp(pts[:, :2], axis=0))) * (1 + 1e-9) + 1e-9
    z_span = float(np.ptp(pts[:, 2])) * (1 + 1e-9) + 1e-9
    lo = min(float(positive.min()), h_span) * 1e-2
    h_edges = np.concatenate([[0.0], np.geomspace(lo, max(h_span, lo * (1 + 1e-6)), cells)])
    z_edges = np.linspace(0.0, z_span, rises + 1)
    h0, z0 = np.meshgrid(h_edges[:-1], z_edges[:-1], indexing="ij")
    h1, z1 = np.meshgrid(h_edges[1:], z_edges[1:], indexing="ij")
    zero = np.zeros_like(h0)
    t = np.minimum(f(h0, z0, zero), f(h0, zero, z0)).ravel()  # climbing or descending
    t = np.where(np.isnan(t), 0.0, t)
    x = t[:, None] - h1.ravel()[:, None] / v1[None, :]
    longest = np.hypot(h1, z1).ravel()
    order = np.argsort(longest, kind="stable")
    longest = longest[order]
    suffix_t = np.minimum.accumulate(t[order][::-1])[::-1]  # cells at least that long
    suffix_x = np.maximum(np.minimum.accumulate(x[order][::-1], axis=0)[::-1], 0.0)
    g = np.searchsorted(longest, radii, side="left")  # the first cell that long
    ok = (radii > 0) & (g < longest.size)
    gi = g[ok]
    time_floor[ok] = np.maximum(time_floor[ok], suffix_t[gi])
    excess[ok] = suffix_x[gi]
    # no leg is longer than the longest cell: beyond it, nothing to bound (no such leg)
    far = (radii > 0) & (g >= longest.size)
    time_floor[far] = np.inf
    excess[far] = np.inf
    return time_floor, excess


def radial_lengths(h0: np.ndarray, near: np.ndarray) -> np.ndarray:
    """(n, k): how far each neighbour-list leg i -> near[i, q] moves away from or towards
    the base, |h0[near] - h0[i]| (``h0``: horizontal distances from the base), at most the
    leg's horizontal length (the triangle inequality)."""
    return np.abs(h0[near] - h0[:, None])


def speeds(mission: Mission, drone: int) -> tuple[float, float]:
    """(v1, v2): the top horizontal speed on legs to targets, and on legs to the base."""
    d = mission.drones[drone]
    v1 = float(d.speed)
    if d.flies_vehicle and d.end == "rtl":
        assert d.vehicle is not None
        return v1, max(v1, float(d.vehicle.rtl_speed))
    return v1, v1


def reach_of(w: np.ndarray, h: np.ndarray) -> float:
    """A lower bound on the sum over sorties of their farthest distance, when every
    sortie's weights ``w`` sum to at most 1: with targets by distance ``h`` descending,
    those before the first whose cumulated weight passes k span at least k + 1 sorties,
    each at least that far (k = 0, 1, ...)."""
    order = np.argsort(-h, kind="stable")
    cum = np.cumsum(w[order])
    units = np.arange(math.ceil(float(cum[-1]) - 1e-12)) if cum.size else np.zeros(0)
    at = np.searchsorted(cum, units * (1 + 1e-12) + 1e-12, side="right")
    at = at[at < cum.size]
    return float(h[order][at].sum())


def ladder(u: np.ndarray, h: np.ndarray, room: float, kappa: float, count: bool,
           extra: np.ndarray | None = None) -> np.ndarray | None:
    """The far distances g_1 >= g_2 >= ... that the k-th farthest sortie of every plan
    reaches at least, when a sortie reaching ``far`` holds targets whose ``u`` sum to at
    most cap(far) = room - kappa far (``count``: holds at most the largest number of
    targets whose least ``u`` fit in that); None when some sortie could hold nothing.

    Greedily: g_1 is the farthest target; with C_k = cap(g_1) + ... + cap(g_k), g_(k+1)
    is the distance of the first target (farthest first) at which the cumulated u (a
    count: the number of targets) passes C_k. Induction: a plan's k farthest sorties reach
    f_j >= g_j, so they hold at most C_k (cap does not grow with far); the targets up to
    that one (all at least g_(k+1) away) pass it, so one of them flies in a later sortie,
    which reaches g_(k+1): the plan has a (k+1)-th sortie and f_(k+1) >= g_(k+1).
    ``extra`` (fractional only): the k sorties' rooms are less by at least extra[k - 1]
    in all (their first and last targets differ: the k least of those ends' excess).

    Counted, the k sorties also hold at most ``_held`` targets for each unit t in
    ``UNITS`` (quantiles of u): a sortie of q targets has sum u >= q t - D_j, D_j its
    targets' sum of (t - u)+, and the D_j add up to at most D over all targets."""
    order = np.argsort(-h, kind="stable")
    hs = h[order]
    n = hs.size
    prefix = np.cumsum(np.sort(u)) if count else np.cumsum(u[order])
    units = np.quantile(u, UNITS) if count and n else np.zeros(0)
    units = units[units > 0]
    budget = np.maximum(units[:, None] - u[None, :], 0.0).sum(axis=1) / units \
        * (1 + 1e-9) + 1e-9 if units.size else units
    caps: list[float] = []
    out: list[float] = []
    covered, p = 0.0, 0
    while p < n:
        if len(out) >= n:
            return None
        g = float(hs[p])
        cap = (room - kappa * g) * (1 + 1e-9) + 1e-9
        if count:
            fit = int(np.searchsorted(prefix, cap, side="right"))
            if fit == 0:
                return None
            covered += fit
            caps.append(cap)
            p = int(covered)
            if units.size:
                p = min(p, int(_held(np.asarray(caps)[None, :] / units[:, None], budget).min()))
        else:
            if cap <= 2e-9:
                return None
            covered += cap
            less = 0.0 if extra is None else float(extra[len(out)])
            p = max(p, int(np.searchsorted(prefix, (covered - less) * (1 + 1e-12),
                                           side="right")))
        out.append(g)
    return np.asarray(out)


UNITS = (0.05, 0.1, 0.2, 0.35, 0.5)  # quantiles of u: the units of the counted ladder
COUNTED = 4  # ladders counted in whole targets: those of the strongest fractional ones


def _held(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per row of ``a`` (r, k), the most sum floor(a_j + x_j) over x >= 0 with
    sum x <= b (r,): each a_j's next whole unit costs 1 - frac(a_j), every one after that
    1 (the cheapest first)."""
    a = np.atleast_2d(a)
    b = np.atleast_1d(np.asarray(b, dtype=np.float64))
    spent = np.cumsum(np.sort(1.0 - (a - np.floor(a)), axis=1), axis=1)
    base = np.floor(a).sum(axis=1).astype(np.int64)
    bought = (spent <= b[:, None]).sum(axis=1)
    rest = np.floor(np.maximum(b - spent[:, -1], 0.0)).astype(np.int64)
    return base + bought + np.where(bought == a.shape[1], rest, 0)


def _ceil(x: float) -> int:
    return max(1, math.ceil(x - 1e-9 * max(1.0, abs(x))))


SCALES = (1.0, 1.25, 1.5, 2.0, 3.0, 5.0)  # speeds v / v1 tried in the decomposition


def _smallest_sums(x: np.ndarray, n: int) -> np.ndarray:
    """(n,): the sum of the s smallest of ``x`` for s = 1..n."""
    return np.cumsum(np.sort(x))[:n]


def _two_least(x: np.ndarray, floor: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per row, the least and second least of ``x`` (n, k) and ``floor`` (every entry
    beyond the row is at least ``floor``)."""
    xs = np.sort(x, axis=1)
    a = np.minimum(xs[:, 0], floor)
    second = xs[:, 1] if xs.shape[1] > 1 else np.full(x.shape[0], np.inf)
    b = np.maximum(np.minimum(second, floor), a)
    return a, np.where(np.isfinite(b), b, a)  # no second leg: never an inner target


def turn_table(mission: Mission, drone: int, near: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray] | None:
    """The turn term (seconds beyond the matrices' 90 degrees, ``motion.turns``) of the
    leg out of each target i: (n, k, k) arriving from neighbour p and leaving to
    neighbour s (inf where p = s), and (n, k) arriving from the base; None when no turn
    is known (the paper's model). Where a leg of the pair is vertical (no heading) it is
    the most any turn saves."""
    save = mission.turn_saving(drone)[0]
    if save <= 0:
        return None
    pts = np.asarray(mission.flight_points[:, :2], dtype=np.float64)
    kk = near.shape[1]
    d = pts[near + 1] - pts[1:, None, :]  # (n, k, 2): i -> neighbour
    moving = np.hypot(d[..., 0], d[..., 1]) > vehicle_turns.HORIZONTAL_EPS
    hd = vehicle_turns.headings(d[..., 0], d[..., 1])
    db = pts[1:] - pts[0]
    from_base = np.hypot(db[:, 0], db[:, 1]) > vehicle_turns.HORIZONTAL_EPS
    hb = vehicle_turns.headings(db[:, 0], db[:, 1])  # the take-off's heading into i

    def extra(turn: np.ndarray, known: np.ndarray) -> np.ndarray:
        return np.where(known, save * (turn / 90.0 - 1.0), -save)

    pair = extra(vehicle_turns.turn_between(hd[:, :, None] + 180.0, hd[:, None, :]),
                 moving[:, :, None] & moving[:, None, :])
    pair[:, np.arange(kk), np.arange(kk)] = np.inf
    base = extra(vehicle_turns.turn_between(hb[:, None], hd), from_base[:, None] & moving)
    return pair, base


def _charges(e: np.ndarray, far: np.ndarray, turns: tuple[np.ndarray, np.ndarray] | None,
             save: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per target, floors (>= 0) on its share of a sortie's legs between targets, from
    each leg's excess ``e`` (n, k) over the neighbour list and ``far`` beyond it: as an
    inner target (c2), as the first (cf: arriving from the base) and as the last (cl: the
    return has no turn), with cl <= cf + cl <= c2 (a one-target sortie's
    c2 + (cf - c2) + (cl - c2) is then at most 0).

    A leg i -> s with its turn term u at i takes e + u >= 0 beyond its length at the top
    speed (never quicker than that): i gets max(e / 2 + u, 0) of it, s the rest, at least
    max(0, min(e / 2, e - save)) whatever u (u >= -save); so a target's share is that of
    the leg in plus the one of the leg out with the turn between them."""
    half = 0.5 * e
    hf = 0.5 * far
    if turns is None:
        a, b = _two_least(e, far)
        c2, cf = 0.5 * (a + b), 0.5 * a
        return c2, cf, cf
    pair, base = turns
    inn = np.maximum(np.minimum(half, e - save), 0.0)  # (n, k): the leg in from each
    in_far = np.maximum(np.minimum(hf, far - save), 0.0)
    out_far = np.maximum(hf - save, 0.0)  # a leg out beyond the list, any turn
    c2 = np.full(e.shape[0], np.inf)
    for r in range(0, e.shape[0], 4096):  # (rows, k, k) at a time
        sl = slice(r, r + 4096)
        out = np.maximum(half[sl, None, :] + pair[sl], 0.0)
        c2[sl] = (inn[sl, :, None] + out).min(axis=(1, 2))
    in_near = inn.min(axis=1)
    out_near = np.maximum(half - save, 0.0).min(axis=1)
    c2 = np.minimum.reduce([c2, in_near + out_far, in_far + out_near, in_far + out_far])
    cf = np.minimum(np.maximum(half + base, 0.0).min(axis=1), out_far)
    cl = np.minimum(in_near, in_far)
    return c2, np.minimum(cf, c2 - cl), cl


def sortie_bound(mission: Mission, k: int = 16) -> dict[str, float]:
    """The sorties bound and its parts (``_sortie_bound``), cached per mission."""
    return dict(mission._cached(("sortie bound", k), lambda: _sortie_bound(mission, k)))


def _sortie_bound(mission: Mission, k: int) -> dict[str, float]:
    """The parts of the bound (see the module doc) for a uniform fleet: ``total_work`` W,
    ``sorties`` S, ``farthest`` (the hardest single target's sortie), ``makespan``, and
    its decomposition at the bound's S: ``hold``, ``ends`` (take-off and landing legs
    beyond their radial part), ``between`` (legs between targets beyond theirs),
    ``radial`` (the sum over sorties of far (1 / v + 1 / v2)), ``swaps`` and ``scale``
    (the speed factor of that decomposition: legs between targets at ``scale`` v1, the
    take-off and landing at ``ends_scale`` x their speed, the radial part ``kappa`` per
    metre of far), ``by_degrees`` (1.0 when the legs' degree
    count below gives it).

    The decomposition t = h / v + excess holds for any v at least the top horizontal
    speed; a higher v moves time from the radial part into the excess, so the bound is
    the best over ``SCALES``. The legs between a sortie's q targets are bounded two ways:
    each target's least leg out (all but the last), or by degrees: the q - 2 inner
    targets each meet two legs, at least their two least, and the two ends one (the
    sortie's first and last targets then carry their own take-off / landing excess, the
    S least of those over all targets for S sorties). W is a function of S; the bound is
    the least makespan over every S that the battery, the tank and the targets allow;
    ``least_work`` is the least W(S) over them (every plan works at least that)."""
    d = mission.drones[0]
    n, m = mission.n, mission.m
    pts = np.asarray(mission.flight_points)
    near, radius, fwd, back = neighbour_times(mission, 0, k)
    v1, v2 = speeds(mission, 0)
    save, save_home = mission.turn_saving(0)  # a known turn may beat the matrices' 90°
    leg90 = np.minimum(fwd, back)
    leg = leg90 - save
    turns = turn_table(mission, 0, near)
    tgt = np.arange(1, n + 1)
    zero = np.zeros(n, dtype=np.int64)
    up = mission.leg_times(0, zero, tgt)  # take-off legs
    home = mission.leg_times(0, tgt, zero) - save_home  # return legs
    h0 = np.hypot(*(pts[1:, :2] - pts[0, :2]).T)
    dr = radial_lengths(h0, near)
    scales = np.asarray(SCALES)
    # finer floors where they add up over many targets; a few ms on small fields
    far_t, far_x90 = far_floors(mission, 0, radius, v1 * scales, cells=min(3000, max(96, 4 * n)))
    far_t, far_x = far_t - save, np.maximum(far_x90 - save, 0.0)
    hold = np.asarray(mission.hold_time)
    first = float(up.min())
    inter = np.minimum(leg.min(axis=1), far_t)  # least leg out of i to another target
    out_time = np.minimum(inter, home)
    limit = d.sortie_limit
    tank_w = mission.dose / d.tank if d.tank is not None and d.tank > 0 else None
    # a sortie works at least sum(hold + inter) - max inter + least take-off + least return
    room = None if limit is None else limit - first - float(home.min()) + float(inter.max())
    lim_w = (hold + inter) / room if room is not None and room > 0 else None
    weights = [w for w in (tank_w, lim_w) if w is not None]
    # (u, room, kappa): every sortie reaching far holds targets whose u sum to at most
    # room - kappa far (``ladder``)
    caps: list[tuple[np.ndarray, float, float, np.ndarray | None]] = []
    if tank_w is not None and d.tank is not None:
        caps.append((np.broadcast_to(np.asarray(mission.dose, dtype=np.float64), (n,)),
                     float(d.tank), 0.0, None))
    if lim_w is not None:
        assert room is not None
        caps.append((hold + inter, room, 0.0, None))
    s_all = np.arange(1, n + 1, dtype=np.float64)  # every possible number of sorties
    # per part: (total over targets, [per S: the sortie ends' part], scale index, radial?,
    # [per S: the take-off and landing legs' own part, for the decomposition])
    ends = s_all * (first + float(home.min()))
    parts: list[tuple[float, np.ndarray, int, bool, np.ndarray]] = [
        (float(inter.sum()), s_all * (first + float(home.min()) - float(inter.max())), -1,
         False, ends),
        (float(out_time.sum()), s_all * first, -1, False, s_all * first)]
    xf1, xl1 = up - h0 / v1, home - h0 / v2  # take-off / landing excess at their speeds
    kap = 1.0 / (v1 * scales) + 1.0 / (v2 * scales)
    # the ends at their own speeds, the legs between at v1 sc: out and back to `far` each
    # at the faster of the speeds on its way
    kap_mixed = 1.0 / (v1 * scales) + 1.0 / np.maximum(v1 * scales, v2)
    for c, sc in enumerate(scales):
        xo, _ = _two_least(leg - dr / (v1 * sc), far_x[:, c])
        xo = np.maximum(xo, 0.0)
        # by degrees: a target's half of its two legs between targets and its own turn
        c2, cf, cl = _charges(np.maximum(leg90 - dr / (v1 * sc), 0.0), far_x90[:, c],
                              turns, save)
        xf = up - h0 / (v1 * sc)  # take-off / landing excess per target
        xl = home - h0 / (v2 * sc)
        x_first = max(float(xf.min()), 0.0)
        x_land = max(float(xl.min()), 0.0)
        kappa = 1.0 / (v1 * sc) + 1.0 / (v2 * sc)
        pair = c2
        ef, el = xf + cf - c2, xl + cl - c2
        if limit is not None:
            # a sortie holding i works at least sum(hold + xo) - max xo + x_first + x_land
            # + h_i kappa, so sum over it of (hold + xo) / room_i is at most 1
            a = limit - x_first - x_land + float(xo.max())
            rm = a - h0 * kappa
            if rm.min() > 0:
                weights.append((hold + xo) / rm)
                caps.append((hold + xo, a, kappa, None))
            # by degrees: sum(hold + pair) + least ef + least el + h_i kappa
            a = limit - float(ef.min()) - float(el.min())
            rm = a - h0 * kappa
            if rm.min() > 0:
                weights.append((hold + pair) / rm)
                caps.append((hold + pair, a, kappa, _smallest_sums(ef - ef.min(), n)
                             + _smallest_sums(el - el.min(), n)))
            a = limit - float((xf1 + cf - c2).min()) - float((xl1 + cl - c2).min())
            rm = a - h0 * float(kap_mixed[c])
            if rm.min() > 0:
                weights.append((hold + pair) / rm)
                e1, e2 = xf1 + cf - c2, xl1 + cl - c2
                caps.append((hold + pair, a, float(kap_mixed[c]),
                             _smallest_sums(e1 - e1.min(), n) + _smallest_sums(e2 - e2.min(), n)))
        # the legs out of R's targets: each at least xo_i, but the last is the return
        # (at least x_land): sum xo - max xo + x_land, or sum min(xo_i, x_land)
        ends = s_all * (x_first + x_land)
        parts.append((float(xo.sum()), s_all * (x_first + x_land - float(xo.max())), c, True,
                      ends))
        parts.append((float(np.minimum(xo, x_land).sum()), s_all * x_first, c, True,
                      s_all * x_first))
        parts.append((float(pair.sum()), _smallest_sums(ef, n) + _smallest_sums(el, n), c,
                      True, _smallest_sums(xf, n) + _smallest_sums(xl, n)))
        parts.append((float(pair.sum()), _smallest_sums(xf1 + cf - c2, n)
                      + _smallest_sums(xl1 + cl - c2, n), len(scales) + c, True,
                      _smallest_sums(xf1, n) + _smallest_sums(xl1, n)))
    # the sum over sorties of `far`, at least (every weight family sums to <= 1 a sortie)
    reach = max([reach_of(w, h0) for w in weights], default=float(h0.max()))
    need = max([_ceil(float(w.sum())) for w in weights], default=1)
    # the k-th farthest sortie reaches the farthest of every ladder's k-th step
    frac = [(c, g) for c in caps if (g := ladder(c[0], h0, c[1], c[2], False, c[3])) is not None]
    frac.sort(key=lambda cg: -float(cg[1].sum()))
    steps = [g for _, g in frac]  # counted: the strongest few (each ~0.1 s on 20k targets)
    steps += [g for (u, a, kp, _), _ in frac[:COUNTED]
              if (g := ladder(u, h0, a, kp, True)) is not None]
    if steps:
        top = np.zeros(max(g.size for g in steps))
        for g in steps:
            top[:g.size] = np.maximum(top[:g.size], g)
        reach = max(reach, float(top.sum()))
        need = max(need, top.size)
    if d.tank:
        need = max(need, _ceil(mission.total_dose / d.tank))
    kap = np.concatenate([kap, kap_mixed])  # index c: scale c; len(scales) + c: mixed
    works = np.stack([a + e + (reach * kap[c] if radial else 0.0)
                      for a, e, c, radial, _ in parts]) + float(hold.sum())
    win = np.argmax(works, axis=0)
    work = works[win, np.arange(n)]
    ok = s_all >= need
    if limit is not None and limit > 0:
        ok &= s_all * limit * (1 + 1e-12) >= work  # S sorties hold all the work
    farthest = float((hold + up + home).max()) if mission.heights is None and \
        not d.flies_vehicle else float((hold + h0 * (1.0 / v1 + 1.0 / v2)).max())
    swaps = np.maximum(0.0, s_all - m) * d.swap_time
    if not ok.any():  # no S fits: the limits themselves are infeasible; the least S then
        ok[-1] = True
    span = np.where(ok, (work + swaps) / m, np.inf)
    s = int(np.argmin(span))
    makespan = max(float(span[s]), farthest)
    _, _, c, radial, pure = parts[int(win[s])]
    by_degrees = float(int(win[s]) >= 2 and (int(win[s]) - 2) % 4 >= 2)
    sc = float(scales[c % len(scales)]) if c >= 0 else 0.0
    ends_scale = sc if c < len(scales) else 1.0
    rad = reach * float(kap[c]) if radial else 0.0
    between = float(work[s]) - float(hold.sum()) - rad - float(pure[s])
    return {"total_work": float(work[s]), "sorties": float(s + 1), "farthest": farthest,
            "makespan": makespan, "hold": float(hold.sum()), "ends": float(pure[s]),
            "between": between, "radial": rad, "swaps": float(swaps[s]), "scale": sc,
            "ends_scale": ends_scale, "kappa": float(kap[c]) if radial else 0.0,
            "by_degrees": by_degrees, "least_work": float(work[ok].min())}


def large_lower_bound(mission: Mission) -> float:
    """The sparse sorties bound on the makespan (uniform fleet)."""
    return sortie_bound(mission)["makespan"]


@dataclass(frozen=True)
class DegreeTerms:
    """One motion class's by-degrees floors at each speed scale c (``SCALES``): a sortie
    R of it works at least sum over R of ``share[c]`` + far(R) ``kappa[c]`` + ``ends[c]``
    (``ends``: the least take-off and the least landing adjustment; see ``sortie_bound``)."""

    share: np.ndarray  # (c, n): hold + the target's share of the legs between targets
    ends: np.ndarray  # (c,)
    kappa: np.ndarray  # (c,)
    h0: np.ndarray  # (n,): horizontal distance from the base


def degree_terms(mission: Mission, drone: int, k: int = 16) -> DegreeTerms:
    """The by-degrees terms of ``sortie_bound`` for ``drone``'s motion class (its legs,
    speeds and turns; no limit or tank)."""
    n = mission.n
    pts = np.asarray(mission.flight_points)
    near, radius, fwd, back = neighbour_times(mission, drone, k)
    v1, v2 = speeds(mission, drone)
    save, save_home = mission.turn_saving(drone)
    turns = turn_table(mission, drone, near)
    tgt = np.arange(1, n + 1)
    zero = np.zeros(n, dtype=np.int64)
    up = mission.leg_times(drone, zero, tgt)
    home = mission.leg_times(drone, tgt, zero) - save_home
    h0 = np.hypot(*(pts[1:, :2] - pts[0, :2]).T)
    dr = radial_lengths(h0, near)
    scales = np.asarray(SCALES)
    _, far_x = far_floors(mission, drone, radius, v1 * scales, cells=min(3000, max(96, 4 * n)))
    hold = np.asarray(mission.hold_time)
    share, ends = [], []
    for c, sc in enumerate(scales):
        c2, cf, cl = _charges(np.maximum(np.minimum(fwd, back) - dr / (v1 * sc), 0.0),
                              far_x[:, c], turns, save)
        xf, xl = up - h0 / (v1 * sc), home - h0 / (v2 * sc)
        share.append(hold + c2)
        ends.append(float((xf + cf - c2).min()) + float((xl + cl - c2).min()))
    return DegreeTerms(np.asarray(share), np.asarray(ends),
                       1.0 / (v1 * scales) + 1.0 / (v2 * scales), h0)
