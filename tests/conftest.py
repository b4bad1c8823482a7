from __future__ import annotations

import itertools

import numpy as np
import pytest

from sprayplan import Mission


def random_mission(rng: np.random.Generator, n: int, m: int, *, tau: float | None = None,
                   endurance: float | None = None, span: float = 20.0) -> Mission:
    targets = rng.uniform(0, span, size=(n, 3))
    targets[:, 2] = rng.uniform(0, 4, size=n)
    spray = rng.uniform(0, 3, size=n) if tau is None else np.full(n, tau)
    return Mission.build(base=[span / 2, -1.0, 0.0], targets=targets, drones=m,
                         speed=float(rng.uniform(0.5, 3)), spray_time=spray, endurance=endurance)


def frozen(a: np.ndarray) -> np.ndarray:
    """``a`` as the solvers hand their matrices to the kernels: read-only (Mission's cost and
    time matrices are). numba compiles a kernel once per argument type and a writable array
    is another type, so a test passing one would compile the kernel, and every kernel it
    calls, a second time."""
    a = np.array(a, copy=True)
    a.setflags(write=False)
    return a


def brute_force_split(cost: np.ndarray, tour: list[int], m: int, limit: float = np.inf) -> float:
    """Optimal min-max over every way to cut ``tour`` (node ids) into at most m pieces."""
    n = len(tour)
    best = np.inf
    for k in range(1, min(m, n) + 1):
        for cuts in itertools.combinations(range(1, n), k - 1):
            bounds = (0, *cuts, n)
            worst = 0.0
            for a, b in itertools.pairwise(bounds):
                seg = [0, *tour[a:b], 0]
                c = sum(cost[seg[q], seg[q + 1]] for q in range(len(seg) - 1))
                if c > limit:
                    worst = np.inf
                    break
                worst = max(worst, c)
            best = min(best, worst)
    return float(best)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)
