"""Local-search kernels against their plain-Python twins on many random cases.

    python benchmarks/twin_check.py [--cases 2000] [--seed 0]

Three checks, each on ``--cases`` random instances (the unit tests run a few dozen):
- ``open-start``: ``local_search`` on routes that start at virtual nodes (a re-plan's
  drones in the air), each a copy of a node's costs plus an offset, so ties are common;
- ``closed``: ``local_search`` on closed routes, with and without an endurance limit;
- ``active``: ``local_search_active`` from a random set of active targets.
Prints, per check, how many cases gave routes different from the twin's.
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from sprayplan import Mission
from sprayplan._kernels import reference_memetic as ref
from sprayplan._kernels.local_search import local_search, local_search_active
from sprayplan._kernels.routes import load_routes
from sprayplan._kernels.split_fast import split_auto
from sprayplan.routing import neighbour_lists

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the tests' own case builder
from tests.twin_cases import open_start_case


def _cost(rng: np.random.Generator, n: int) -> np.ndarray:
    targets = rng.uniform(0, 20, size=(n, 3))
    targets[:, 2] = rng.uniform(0, 4, size=n)
    mission = Mission.build([10.0, -1.0, 0.0], targets, speed=float(rng.uniform(0.5, 3)),
                            spray_time=rng.uniform(0, 3, size=n))
    return np.array(mission.cost_matrix())


def open_start(rng: np.random.Generator) -> bool:
    n, a = int(rng.integers(2, 13)), int(rng.integers(1, 5))
    case = open_start_case(rng, _cost(rng, n), a)
    return case.got == case.want


def _closed_case(rng: np.random.Generator, n_max: int):
    n, m = int(rng.integers(2, n_max + 1)), int(rng.integers(1, 5))
    cost = _cost(rng, n)
    giant = rng.permutation(n).astype(np.int64) + 1
    limited = bool(rng.random() < 0.5)
    limit = float(np.max(cost[0, 1:]) * 2 + 0.4 * np.sum(cost[0, 1:]) / m) if limited else np.inf
    value, bounds = split_auto(cost, giant, m, limit)
    if not np.isfinite(value):
        return None
    start = [[int(x) for x in giant[bounds[r]:bounds[r + 1]]] for r in range(m)]
    neigh = neighbour_lists(cost, 5)
    order = rng.permutation(n).astype(np.int64) + 1
    return n, m, cost, giant, bounds, limit, start, neigh, order


def closed(rng: np.random.Generator) -> bool:
    case = _closed_case(rng, 14)
    if case is None:
        return True
    _n, m, cost, giant, bounds, limit, start, neigh, order = case
    arrays = load_routes(cost, giant, bounds, m)
    local_search(cost, neigh, *arrays, order, limit, 10**6)
    got = [[int(x) for x in arrays[0][r, 1 : arrays[1][r] + 1]] for r in range(m)]
    return got == ref.local_search(cost, neigh, start, list(order), limit)


def active(rng: np.random.Generator) -> bool:
    case = _closed_case(rng, 30)
    if case is None:
        return True
    n, m, cost, giant, bounds, limit, start, neigh, order = case
    mask = rng.random(n + 1) < 0.3
    mask[0] = False
    want = ref.local_search(cost, neigh, start, list(order), limit,
                            active=np.flatnonzero(mask).tolist())
    arrays = load_routes(cost, giant, bounds, m)
    local_search_active(cost, neigh, *arrays, order, limit, 10**6, mask)
    got = [[int(x) for x in arrays[0][r, 1 : arrays[1][r] + 1]] for r in range(m)]
    return got == want


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    print(f"# {' '.join(['python', *sys.argv])}")
    print(f"# {datetime.now(UTC):%Y-%m-%d %H:%M} UTC, {platform.node()}, "
          f"{platform.processor() or platform.machine()}, Python {platform.python_version()}")
    print(f"{'check':<12}{'cases':>8}{'differ':>8}{'seconds':>10}")
    failed = 0
    for name, fn in (("open-start", open_start), ("closed", closed), ("active", active)):
        rng = np.random.default_rng(args.seed)
        t0 = time.perf_counter()
        bad = sum(not fn(rng) for _ in range(args.cases))
        failed += bad
        print(f"{name:<12}{args.cases:>8}{bad:>8}{time.perf_counter() - t0:>10.1f}", flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
