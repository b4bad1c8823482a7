"""The one entry point to every planning method: :func:`solve`.

The pipeline: the lower bound, then the method's single-sortie search (each method module
in ``METHODS`` has ``NAME``, a frozen ``Params``, ``run`` and the kind of sorties phase it
takes, ``SORTIES``), then the sorties phase (sorties/search.py), which plans the relaxed
mission and cuts sorties when batteries, tanks or a mixed fleet need them; then the
validation of the plan.
"""

from __future__ import annotations

import dataclasses
import importlib
import logging
import time
from typing import Any

import numpy as np

from ..bounds import lower_bound
from ..mission import Mission
from ..pace import Pace, PacedDeadline, small_pages
from ..plan import Plan
from ..sorties.repair import fit_true_times
from ..validate import validate
from .base import (
    Deadline,
    FirstOf,
    MaxIterations,
    MaxRuntime,
    NoImprovement,
    Progress,
    ProgressEvent,
    Result,
    Stop,
)
from .params import FromFile

# method name -> module implementing ``Params`` and ``run``
METHODS: dict[str, str] = {
    "greedy": "sprayplan.solvers.greedy",
    "memetic": "sprayplan.solvers.memetic",
    "conventional": "sprayplan.solvers.conventional",
    "hierarchical": "sprayplan.solvers.hierarchical",
}
log = logging.getLogger("sprayplan")

DEFAULT_METHOD = "memetic"


def method_params(method: str) -> type[FromFile]:
    """The frozen params dataclass of a method (``method_params("memetic").from_file(path)``
    reads its knobs from a TOML file)."""
    params: type[FromFile] = _module(method).Params
    return params


def default_stop(method: str, mission: Mission, params: Any = None) -> Stop | None:
    """The method's own budget when no stop and no time limit is given (None: it has none,
    and stops when its search ends).

    Parameters
    ----------
    method : str
        A key of ``METHODS``.
    mission : Mission
        The mission to plan (budgets may grow with its size).
    params : the method's Params, optional
        Its knobs (the defaults when None).
    """
    mod = _module(method)
    if not hasattr(mod, "default_stop"):
        return None
    stop: Stop = mod.default_stop(mission, params if params is not None else mod.Params())
    return stop


def _module(method: str) -> Any:
    if method not in METHODS:
        known = ", ".join(sorted(METHODS))
        raise ValueError(f"unknown method {method!r} (known: {known})")
    return importlib.import_module(METHODS[method])


_WARM: set[str] = set()
_TINY = [[3, 1, 0], [1, 4, 0], [-2, 3, 1], [4, 4, 0], [-3, 1, 0], [0, 5, 1], [2, -1, 0],
         [-1, -2, 1]]


def _warm_missions() -> list[Mission]:
    """Tiny missions that take every path a solve can: one sortie per drone; and sorties
    (endurance, tank, swaps) for a mixed fleet with vertical speeds under a height model,
    whose legs break the triangle inequality."""
    from ..fleet import Drone
    from ..heights import HeightModel

    single = Mission.build([0, 0, 0], _TINY, drones=2)
    tall = np.array(_TINY, dtype=np.float64) * [4.0, 4.0, 0.0] + [0.0, 0.0, 6.0]
    tall[::2, 2] += 9.0
    a = Drone(speed=3.0, endurance=80.0, tank=2.5, swap_time=5.0, climb_speed=1.5,
              descent_speed=2.0)
    b = Drone(speed=2.0, endurance=60.0, tank=2.0, swap_time=8.0)
    sorties = Mission.build([0, 0, 0], tall, drones=[a, b], spray_time=1.0, dose=0.5,
                            heights=HeightModel())
    return [single, sorties]


def _warm_large() -> list[Mission]:
    """Tiny uniform-fleet sortie missions for the large-field path (paper and vehicle)."""
    from ..fleet import Drone

    out = []
    for motion in ("paper", "vehicle"):
        d = Drone(speed=3.0, endurance=200.0, tank=1.5, swap_time=5.0, motion=motion)
        out.append(Mission.build([0, 0, 0], np.array(_TINY, dtype=np.float64) * 3.0,
                                 drones=[d, d], spray_time=1.0, dose=0.5))
    return out


def _warm_mixed() -> list[Mission]:
    """Tiny missions for the large-field path of mixed fleets: with limits (two types of
    two motion classes) and without any (one route per drone)."""
    from ..fleet import Drone

    pts = np.array(_TINY, dtype=np.float64) * 3.0
    out = []
    for motion in ("paper", "vehicle"):
        a = Drone(speed=3.0, endurance=200.0, tank=1.5, swap_time=5.0, motion=motion)
        b = Drone(speed=2.0, endurance=150.0, tank=1.0, swap_time=8.0, motion=motion)
        out.append(Mission.build([0, 0, 0], pts, drones=[a, b, b], spray_time=1.0, dose=0.5))
        out.append(Mission.build([0, 0, 0], pts, drones=[Drone(speed=3.0, motion=motion)] * 2,
                                 spray_time=1.0))
    return out


def warm_up(method: str) -> None:
    """Compile (or load from numba's cache) every kernel a solve with ``method`` can reach,
    once per process, so that compilation does not eat into a solve's time limit: the
    method on tiny single- and multi-sortie missions (the large-field phases switched on
    for them), then their lower bounds and validation."""
    if method in _WARM:
        return
    _WARM.add(method)
    mod = _module(method)
    t0 = time.perf_counter()
    params = mod.Params()
    names = {f.name for f in dataclasses.fields(params)}
    if "ils_from" in names:  # the large-field phase, on a tiny field
        params = dataclasses.replace(params, ils_from=1)
    if "route_tsp_from" in names:  # the TSP phase of long routes, on a tiny field's short ones
        params = dataclasses.replace(params, route_tsp_from=1, near_from=1)
    for tiny in _warm_missions():
        try:
            for p in {params, mod.Params()}:
                result = _plan(mod, tiny, p, MaxIterations(4), 0, None, None)
            if "bounds" not in _WARM:
                lower_bound(tiny)
            validate(result.plan)
        except Exception:  # best effort: the real solve reports any real problem
            log.debug("warm-up of %s failed", method, exc_info=True)
    if mod.SORTIES == "search":  # the large-field path's kernels, on a tiny field
        try:
            from ..large.bound import sortie_bound
            from ..large.bound_mixed import mixed_bound
            from ..large.mixed import search as mixed_search
            from ..large.solve import search as sparse_search

            for tiny in _warm_large():
                sparse_search(tiny, method=mod.NAME, stop=MaxIterations(4), seed=0,
                              progress=None, initial=None)
                sortie_bound(tiny)
            for tiny in _warm_mixed():
                mixed_search(tiny, method=mod.NAME, stop=MaxIterations(4), seed=0,
                             progress=None, initial=None)
                mixed_bound(tiny)
        except Exception:
            log.debug("warm-up of the large-field path failed", exc_info=True)
    _WARM.add("bounds")
    took = time.perf_counter() - t0
    if took > 3.0:
        log.info("compiled the %s kernels in %.0f s (first run only: they are cached now)",
                 method, took)


def solve(
    mission: Mission,
    method: str = DEFAULT_METHOD,
    *,
    time_limit: float | None = None,
    seed: int = 0,
    params: Any = None,
    stop: Stop | None = None,
    progress: Progress | None = None,
    initial: Plan | None = None,
) -> Result:
    """Plan ``mission`` with ``method``; the returned plan is validated and carries a lower bound.

    ``time_limit`` (seconds) bounds the whole call but the one-off kernel warm-up: the
    feasibility check (it builds the leg times), the lower bound, the search and the
    validation; ``stop`` bounds the search. Without
    either, each method uses its own default budget. The same seed with an
    iteration-bounded stop gives the same plan; a wall-clock limit can cut the search at
    different points on different machines.
    """
    from ..warmup import warm_up as warm_up_all

    mod = _module(method)
    # compile first (once per process), so that the limit counts only this mission's work
    warm_up(method)
    warm_up_all(heights=mission.heights is not None, legs=mission.motion == "vehicle")
    with small_pages():  # fresh n x n matrices without the costly huge-page hint
        return _solve(mod, mission, time_limit, seed, params, stop, progress, initial)


def _solve(mod: Any, mission: Mission, time_limit: float | None, seed: int, params: Any,
           stop: Stop | None, progress: Progress | None, initial: Plan | None) -> Result:
    pace = Pace()
    t0 = pace.wall
    mission.check_feasible()  # it builds the leg times
    if not (mod.SORTIES == "search" and (large_field(mission) or large_mixed(mission))):
        from ..large.memory import check_dense

        check_dense(mission, mod.NAME)  # a dense method: fail now if it cannot fit
    if params is None:
        params = mod.Params()
    elif not isinstance(params, mod.Params):
        raise TypeError(f"params for {mod.NAME!r} must be {mod.Params.__name__}")
    # the time limit bounds the whole call: the bound gets a share of it (its ascents stop
    # early on large fields), the search what is left less the time to check the plan
    bound = lower_bound(mission, None if time_limit is None else t0 + BOUND_SHARE * time_limit)
    runtime = None
    if time_limit is not None:
        runtime = PacedDeadline(t0 + time_limit, finish_cpu(mission), pace)
    criteria = [c for c in (stop, runtime) if c is not None]
    crit: Stop | None = criteria[0] if len(criteria) == 1 else FirstOf(*criteria) if criteria else None
    setup = time.perf_counter() - t0  # seconds before the search (stats["setup_time"])
    result = _plan(mod, mission, params, crit, int(seed), progress, initial)
    result.stats["setup_time"] = setup
    # every sortie in its quicker direction, then within its battery by the real turns
    result.plan = fit_true_times(result.plan.oriented()).with_lower_bound(bound)
    validate(result.plan)
    result.runtime = time.perf_counter() - t0
    return result


def large_field(mission: Mission) -> bool:
    """True when the sparse large-field path plans ``mission`` (large.py's threshold, a
    uniform fleet with batteries or tanks)."""
    from ..large import is_large

    return is_large(mission) and mission.has_limits


def large_mixed(mission: Mission) -> bool:
    """True when the sparse path for mixed fleets or fleets without limits plans
    ``mission`` (large/mixed.py)."""
    from ..large import is_large_mixed

    return is_large_mixed(mission)


def _plan(mod: Any, mission: Mission, params: Any, stop: Stop | None, seed: int,
          progress: Progress | None, initial: Plan | None) -> Result:
    """The method's single-sortie search, then the sorties phase it takes."""
    from ..sorties import search

    def single(m: Mission, st: Stop | None, init: Plan | None) -> Result:
        out: Result = mod.run(m, params=params, stop=st, seed=seed, progress=progress,
                              initial=init)
        return out

    if stop is None:
        stop = default_stop(mod.NAME, mission, params)
    if mod.SORTIES == "search" and large_field(mission):  # no n x n matrix: the sparse path
        from ..large.solve import search as sparse_search

        return sparse_search(mission, method=mod.NAME, stop=stop or MaxIterations(2000),
                             seed=seed, progress=progress, initial=initial)
    if mod.SORTIES == "search" and large_mixed(mission):  # mixed fleet or no limits
        from ..large.mixed import search as mixed_search

        return mixed_search(mission, method=mod.NAME, stop=stop or MaxIterations(2000),
                            seed=seed, progress=progress, initial=initial)
    return search.plan(mod.SORTIES, mission, method=mod.NAME, single=single, stop=stop,
                       seed=seed, progress=progress, initial=initial)


BOUND_SHARE = 0.2  # of a time limit, at most, for the lower bound


def finish_reserve(mission: Mission, slowdown: float = 1.0) -> float:
    """Seconds kept back from a time limit for the search's last step and for building and
    validating the plan: ``finish_cpu`` at the process's pace (``slowdown``: wall seconds
    per CPU second; ``PacedDeadline`` measures it at each check of the search)."""
    return slowdown * finish_cpu(mission)


def finish_cpu(mission: Mission) -> float:
    """CPU seconds to keep for the work after the search: twice ``FINISH_CPU``'s estimate."""
    base, per_target = FINISH_CPU["vehicle" if mission.motion == "vehicle" else "paper"]
    return 2.0 * (base + per_target * mission.n)


# CPU seconds after the search, (fixed, per target), by motion model: at n = 150, 2150
# and 5000 (paper) and 450 (vehicle, sorties) about 0.003, 0.034, 0.05 and 0.011 s, up to
# three times that when a process checks its first plan that large; the fixed part also
# covers the search's last step and the wait for the CPU under load
FINISH_CPU = {"paper": (0.004, 3e-5), "vehicle": (0.008, 6e-5)}


__all__ = [
    "DEFAULT_METHOD",
    "METHODS",
    "Deadline",
    "FirstOf",
    "MaxIterations",
    "MaxRuntime",
    "NoImprovement",
    "Progress",
    "ProgressEvent",
    "Result",
    "Stop",
    "default_stop",
    "method_params",
    "solve",
]
