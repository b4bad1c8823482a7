"""First-run compilation of the numba kernels, announced before it starts to take time.

numba compiles each kernel on its first call and caches the machine code on disk
(``cache=True``), so only the very first run on a machine (or after an upgrade) pays
tens of seconds. :func:`warm_up` runs the kernels a command will need on tiny inputs:
the method's (solvers.warm_up), the vehicle model's leg times (straight and transit legs),
the flight-height model's and the simulator's re-planner.
When that takes longer than a cached load would, ``announce`` is called once, early.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable

from .mission import Mission

log = logging.getLogger("sprayplan")

FIRST_RUN_MESSAGE = "compiling kernels (first run only, about 30 s)…"
ANNOUNCE_AFTER = 0.8  # seconds: loading cached kernels takes less

_DONE: set[str] = set()


def _tiny(heights: bool) -> Mission:
    from .heights import HeightModel

    return Mission.build([0, 0, 0], [[3, 1, 0], [1, 4, 2], [-2, 3, 1], [4, 4, 0], [-3, 1, 0],
                                     [0, 5, 1], [2, -1, 0], [-1, -2, 1]], drones=2,
                         heights=HeightModel() if heights else None)


def _vehicle_legs() -> None:
    from .fleet import Drone
    from .heights import HeightModel

    m = _tiny(heights=False)
    m = m.replace(drones=tuple(Drone(motion="vehicle") for _ in m.drones))
    m.time_matrix(0)
    m.replace(heights=HeightModel()).time_matrix(0)


def _heights() -> None:
    m = _tiny(heights=True)
    m.time_matrix(0)


def _simulator() -> None:
    from .plan import Plan
    from .sim import simulate
    from .sim.events import Event

    m = _tiny(heights=False)
    plan = Plan.from_sorties(m, [[[0, 1, 2, 3]], [[4, 5, 6, 7]]])
    simulate(plan, [Event(2.0, "fail", 0)], budget=0.01, rounds=1, seed=0)


def warm_up(method: str | None = None, *, heights: bool = False, simulator: bool = False,
            legs: bool = False, announce: Callable[[], None] | None = None) -> None:
    """Compile (or load from numba's cache) what a run needs, once per process: the
    kernels of ``method``, of the flight-height model when ``heights`` and of the
    re-planner when ``simulator``, and the vehicle leg times with any of them or ``legs``.
    ``announce()`` is called, from a timer thread, if this takes longer than loading cached
    kernels would."""
    from .solvers import warm_up as warm_method

    todo: list[tuple[str, Callable[[], None]]] = []
    if method is not None:
        todo.append((f"method:{method}", lambda: warm_method(method)))
    if heights:
        todo.append(("heights", _heights))
    if simulator:
        todo.append(("simulator", _simulator))
    if todo or legs:
        todo.append(("vehicle legs", _vehicle_legs))
    todo = [(k, f) for k, f in todo if k not in _DONE]
    if not todo:
        return
    timer = threading.Timer(ANNOUNCE_AFTER, announce) if announce is not None else None
    if timer is not None:
        timer.daemon = True
        timer.start()
    try:
        for key, run in todo:
            _DONE.add(key)
            try:
                run()
            except Exception:  # best effort: the real run reports any real problem
                log.debug("warm-up of %s failed", key, exc_info=True)
    finally:
        if timer is not None:
            timer.cancel()


__all__ = ["FIRST_RUN_MESSAGE", "warm_up"]
