from __future__ import annotations

import itertools
import os
import sys

import numpy as np
import pytest

from sprayplan import Mission
from sprayplan._kernels import frozen as _frozen


def random_mission(rng: np.random.Generator, n: int, m: int, *, tau: float | None = None,
                   endurance: float | None = None, span: float = 20.0) -> Mission:
    targets = rng.uniform(0, span, size=(n, 3))
    targets[:, 2] = rng.uniform(0, 4, size=n)
    spray = rng.uniform(0, 3, size=n) if tau is None else np.full(n, tau)
    return Mission.build(base=[span / 2, -1.0, 0.0], targets=targets, drones=m,
                         speed=float(rng.uniform(0.5, 3)), spray_time=spray, endurance=endurance)


def frozen(a: np.ndarray) -> np.ndarray:
    """A read-only copy of ``a``, as the solvers hand arrays to the kernels
    (``sprayplan._kernels.frozen``: a writable one would compile each kernel twice)."""
    return _frozen(np.array(a, copy=True))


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


def _kernel_signatures() -> dict[str, list[tuple]]:
    """Every compiled signature of every loaded sprayplan kernel (numba dispatcher)."""
    from numba.core.registry import CPUDispatcher

    out = {}
    for name, mod in list(sys.modules.items()):
        if not name.startswith("sprayplan._kernels") or mod is None:
            continue
        for attr, obj in vars(mod).items():
            if isinstance(obj, CPUDispatcher) and obj.py_func.__module__ == name and obj.signatures:
                out[f"{name.rsplit('.', 1)[-1]}.{attr}"] = list(obj.signatures)
    return out


def pytest_terminal_summary(terminalreporter) -> None:  # type: ignore[no-untyped-def]
    """With SPRAYPLAN_COMPILES=1: the kernels compiled for more than one signature in this
    process whose signatures differ only in their arrays' flags (read-only or layout): each
    such pair is a second compilation a test (or a caller) could spare by passing arrays as
    the solvers do (``frozen``). Literal specialisations (numba's own) are not counted."""
    if not os.environ.get("SPRAYPLAN_COMPILES"):
        return
    from numba import types

    def plain(t):  # type: ignore[no-untyped-def]
        if isinstance(t, types.Array):
            return ("array", str(t.dtype), t.ndim)
        if isinstance(t, types.Literal):
            return ("literal", str(types.unliteral(t)), repr(t.literal_value))
        return str(t)

    sigs = _kernel_signatures()
    twice = {}
    for k, v in sigs.items():
        groups: dict[tuple, int] = {}
        for sig in v:
            key = tuple(plain(t) for t in sig)
            groups[key] = groups.get(key, 0) + 1
        extra = sum(c - 1 for c in groups.values())
        if extra:
            twice[k] = extra
    write = terminalreporter.write_line
    write(f"numba: {sum(map(len, sigs.values()))} signatures of {len(sigs)} kernels compiled or "
          f"loaded; {sum(twice.values())} more than once for array flags alone")
    for k, c in sorted(twice.items(), key=lambda kv: -kv[1]):
        write(f"  {k}: {len(sigs[k])} signatures, {c} for flags alone")
