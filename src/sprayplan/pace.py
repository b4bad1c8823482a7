"""How fast this process runs now, and big arrays without the huge-page hint.

A time limit is on the wall clock, but on a shared machine a process gets only part of a
core: ``Pace`` measures that share (wall seconds per CPU second since it started), so
``solve`` keeps back for the work after its search what that work takes at this pace.

numpy asks the kernel for transparent huge pages on every array of 4 MiB or more
(``madvise``); where the kernel must compact memory to find them (a long-running shared
machine) each fresh n x n matrix costs several times its computation (at n = 2150 a
first 37 MB matrix: about 0.1 s of CPU with the hint, 0.02 s without), so ``small_pages``
turns the hint off while a solve runs and restores it after.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np

SLOWEST = 20.0  # the largest slowdown believed (a stalled clock reads as this)


class Pace:
    """Wall and CPU clocks from construction."""

    def __init__(self) -> None:
        self.wall = time.perf_counter()
        self.cpu = time.process_time()

    def slowdown(self) -> float:
        """Wall seconds per CPU second of this process so far, in [1, ``SLOWEST``]
        (1 until a millisecond of CPU time has passed)."""
        cpu = time.process_time() - self.cpu
        if cpu < 1e-3:
            return 1.0
        return min(SLOWEST, max(1.0, (time.perf_counter() - self.wall) / cpu))


@contextmanager
def small_pages() -> Iterator[None]:
    """numpy's huge-page hint off inside the block (where this numpy has the switch)."""
    core = getattr(np, "_core", None) or getattr(np, "core", None)
    switch = getattr(getattr(core, "multiarray", None), "_set_madvise_hugepage", None)
    if switch is None:
        yield
        return
    before = switch(False)
    try:
        yield
    finally:
        switch(before)


class PacedDeadline:
    """A stop at wall-clock ``end`` (``time.perf_counter()`` seconds) less ``cpu`` CPU
    seconds of work still to do after it, at the pace ``pace`` measures at each check (so
    a process whose share of a core shrinks during the search stops sooner)."""

    def __init__(self, end: float, cpu: float, pace: Pace) -> None:
        self.end = float(end)
        self.cpu = float(cpu)
        self.pace = pace
        self.start = time.perf_counter()

    def remaining(self) -> float:
        """Seconds left to search."""
        return max(0.0, self.end - time.perf_counter() - self.cpu * self.pace.slowdown())

    def __call__(self, best: float) -> bool:
        return self.remaining() <= 0.0

    def fraction(self) -> float | None:
        left = self.remaining()
        if left <= 0.0:
            return 1.0
        spent = time.perf_counter() - self.start
        return min(1.0, spent / (spent + left))
