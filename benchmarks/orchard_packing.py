"""Why the orchard plan flies more sorties than the bound: how full the split's sorties are.

On the orchard block of ``benchmarks/orchard.py`` (uniform T40 fleet) every giant tour
below is cut by the split the sparse path starts from (``large/solve.py``'s
``split_giant``: least total work + swaps, each stop's turn as flown), and the table
gives its sorties, its total work + swaps and each sortie's slack (battery limit less its
work): the mean, the median, the 90th percentile and how many sorties have room for one
more tree (a tree's hold and in-row leg). Tours:

- ``rows``, ``rows flipped``: the row tour (``strips.strip_order``), first row either way;
- ``rows flipped, fewest``: that tour cut with the swap weighted 1000 x (the fewest sorties
  that tour allows);
- ``hilbert``: the Hilbert-curve tour;
- ``bands B``: the rows cut into bands B m wide, each band's row pieces flown
  boustrophedon (sorties of two or more short row pieces: a turn at each row end);
- ``rows, switched at k``: the row tour with the rows from k on flown the other way (the
  row ends joined on the other side above k); the best k.

Then the bound's sorties and their mean work (``large/bound.py``): the bound packs the
work continuously, a plan only whole trees.

    python benchmarks/orchard_packing.py [--n 20000] [--m 10] [--seed 0]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from orchard import ROW_GAP, orchard  # type: ignore[import-not-found]

FEWEST = 1000.0  # swap weight of the "fewest sorties" split


def main() -> None:
    from sprayplan.large import solve as S
    from sprayplan.large.bound import sortie_bound
    from sprayplan.large.costs import sparse_costs
    from sprayplan.large.strips import row_direction, strip_order

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=20000)
    ap.add_argument("--m", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    mission = orchard(args.n, args.m, args.seed)
    lim = S.fleet_limits(mission)
    sc = sparse_costs(mission, 0, S.K)
    turns = S.turn_model(mission)
    pts = np.asarray(mission.flight_points)
    xy, base = pts[1:, :2], pts[0, :2]
    nearest = np.asarray(sc.near)[:, 0]
    tree = float(np.asarray(sc.cost)[:, 0].mean())  # hold + in-row leg, s
    print(f"orchard n = {mission.n}, m = {mission.m}: battery {lim.limit:g} s a sortie, "
          f"swap {lim.swap:g} s; a tree and its in-row leg {tree:.1f} s")
    print(f"{'tour':<26} {'sorties':>7} {'work + swaps s':>15} {'slack mean':>10} "
          f"{'median':>7} {'p90':>6} {'room for a tree':>16}")

    def row(name: str, tour: np.ndarray, swap: float | None = None) -> float:
        lm = lim if swap is None else S.Limits(lim.limit, lim.tank, swap)
        _, cut, dur = S.split_giant(sc, tour.astype(np.int64), lm, total=True, turns=turns)
        d = np.asarray(dur)
        total = float(d.sum()) + lim.swap * len(cut)
        sl = lim.limit - d
        print(f"{name:<26} {len(cut):7d} {total:15.1f} {sl.mean():10.2f} "
              f"{np.median(sl):7.2f} {np.percentile(sl, 90):6.2f} "
              f"{int((sl >= tree).sum()):16d}")
        return total

    t0 = time.perf_counter()
    row("rows", strip_order(xy, nearest, base))
    flipped = strip_order(xy, nearest, base, flip=True)
    row("rows flipped", flipped)
    row("rows flipped, fewest", flipped, FEWEST * lim.swap)
    row("hilbert", S.hilbert_order(xy))
    u_dir = row_direction(xy, nearest)
    w_dir = np.array([-u_dir[1], u_dir[0]])
    u, w = xy @ u_dir, xy @ w_dir
    line = np.rint((w - w.min()) / ROW_GAP).astype(np.int64)  # the tree's row
    for width in (27.0, 54.0, 108.0, 212.0):
        band = np.floor((u - u.min()) / width).astype(np.int64)
        order = np.where(band % 2 == 0, line, -line)
        way = np.where(line % 2 == 0, 1.0, -1.0)
        row(f"bands {width:g} m", np.lexsort((way * u, order, band)))
    best: tuple[float, int] | None = None
    for k in range(1, int(line.max()) + 1):
        way = np.where(line % 2 == 0, 1.0, -1.0) * np.where(line >= k, -1.0, 1.0)
        tour = np.lexsort((way * u, line)).astype(np.int64)
        _, cut, dur = S.split_giant(sc, tour, lim, total=True, turns=turns)
        total = float(np.sum(dur)) + lim.swap * len(cut)
        if best is None or total < best[0]:
            best = (total, k)
    if best is not None:
        k = best[1]
        way = np.where(line % 2 == 0, 1.0, -1.0) * np.where(line >= k, -1.0, 1.0)
        row(f"rows, switched at {k}", np.lexsort((way * u, line)))
    b = sortie_bound(mission)
    print(f"bound: {b['sorties']:.0f} sorties, {b['total_work'] / b['sorties']:.1f} s of work "
          f"each on average (the battery {lim.limit:g} s)")
    print(f"({time.perf_counter() - t0:.1f} s)")


if __name__ == "__main__":
    main()
