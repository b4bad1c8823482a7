"""A giant tour along the field's rows: targets cut into strips across the dominant
direction of their nearest-neighbour legs, each strip flown end to end, boustrophedon.

In an orchard the nearest neighbour of a tree is the next one in its row, so the strips
are the rows and a split of this tour cuts sorties that fly along rows (the least legs
between trees); on fields without rows the strips are bands twice the typical
nearest-neighbour distance wide (the strip method for tours). ``Rows`` holds the
targets' places along the two strip tours, for the windows of sorties that the searches
cut anew (``pick_window``, ``joined``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .balance import members


def row_direction(xy: np.ndarray, nearest: np.ndarray) -> np.ndarray:
    """The unit vector (2,) along which the legs to each point's nearest neighbour mostly
    run (their angles doubled and averaged: a leg and its reverse count alike)."""
    d = xy[nearest] - xy
    ang = np.arctan2(d[:, 1], d[:, 0])
    z = np.exp(2j * ang).sum()
    a = 0.5 * float(np.angle(z)) if abs(z) > 0 else 0.0
    return np.array([np.cos(a), np.sin(a)])


def strip_order(xy: np.ndarray, nearest: np.ndarray, start: np.ndarray,
                flip: bool = False) -> np.ndarray:
    """Indices of the points ``xy`` (n, 2) strip by strip, boustrophedon, from the strip
    nearest ``start`` (2,); ``nearest[i]`` is point i's nearest other point. The first
    strip runs along the row direction, or against it with ``flip``."""
    n = xy.shape[0]
    if n < 2:
        return np.arange(n, dtype=np.int64)
    u_dir = row_direction(xy, nearest)
    w_dir = np.array([-u_dir[1], u_dir[0]])
    u, w = xy @ u_dir, xy @ w_dir
    step = float(np.median(np.linalg.norm(xy[nearest] - xy, axis=1)))
    if step <= 0:
        step = float(max(np.ptp(w), 1e-9)) / max(1.0, np.sqrt(n))
    by_w = np.argsort(w, kind="stable")
    ws = w[by_w]
    cut = np.flatnonzero(np.diff(ws) > step) + 1  # a gap wider than the typical leg
    label = np.zeros(n, dtype=np.int64)
    strip = 0
    for lo, hi in zip(np.r_[0, cut], np.r_[cut, n]):
        width = ws[hi - 1] - ws[lo]
        bands = max(1, int(np.ceil(width / (2.0 * step) - 1e-9)))
        if bands == 1:
            label[by_w[lo:hi]] = strip
        else:
            part = np.minimum(((ws[lo:hi] - ws[lo]) / width * bands).astype(np.int64), bands - 1)
            label[by_w[lo:hi]] = strip + part
        strip += bands
    if abs(float(start @ w_dir) - ws[-1]) < abs(float(start @ w_dir) - ws[0]):
        label = strip - 1 - label  # begin at the strip on the start's side
    sign = np.where(label % 2 == 0, 1.0, -1.0) * (-1.0 if flip else 1.0)
    return np.lexsort((sign * u, label)).astype(np.int64)


@dataclass
class Rows:
    """Targets along the field's rows: their positions on the two strip tours
    (``strip_order`` one way and the other), the first's order and each target's place in
    it, targets per sortie."""

    ranks: tuple[np.ndarray, np.ndarray]
    by_rank: np.ndarray
    place: np.ndarray
    reach: int


def rows_of(xy: np.ndarray, nearest: np.ndarray, start: np.ndarray, sorties: int) -> Rows:
    """``Rows`` of the points ``xy`` (``strip_order``'s arguments) flown in ``sorties``."""
    n = xy.shape[0]
    ranks = []
    for flip in (False, True):
        r = np.empty(n, dtype=np.float64)
        r[strip_order(xy, nearest, start, flip)] = np.arange(n)
        ranks.append(r)
    by_rank = np.argsort(ranks[0], kind="stable")
    return Rows((ranks[0], ranks[1]), by_rank, np.argsort(by_rank, kind="stable"),
                max(1, n // max(1, sorties)))


def pick_window(sol: Any, rows: Rows, rng: np.random.Generator, most: int
                ) -> tuple[list[int], np.ndarray | None]:
    """A random window of ``sol``'s sorties along the rows (up to ``most`` sorties' reach
    either side of a random target), in row order, and the rank to join their targets by
    (None: as they fly; else either strip tour's)."""
    at = int(rows.place[int(rng.integers(0, len(rows.place)))])
    span = int(rng.integers(1, most + 1)) * rows.reach
    routes = np.unique(sol.route[rows.by_rank[max(0, at - span):at + span]])
    rank0 = rows.ranks[0]
    order = routes[np.argsort([float(np.mean(rank0[members(sol, int(r))])) for r in routes],
                              kind="stable")].tolist()
    way = int(rng.integers(0, 3))
    return order, None if way == 0 else rows.ranks[way - 1]


def joined(sol: Any, routes: list[int], rank: np.ndarray | None) -> np.ndarray:
    """The targets of ``sol``'s sorties ``routes``: in ascending ``rank``, or (None) each
    sortie as it flies, in the given order."""
    ids = np.asarray([t for r in routes for t in members(sol, r)], dtype=np.int64)
    return ids if rank is None else ids[np.argsort(rank[ids], kind="stable")]
