"""Will a method's dense n x n matrices fit? A fail-fast check before a solve.

The paper's methods (and greedy) work on dense (n + 1) x (n + 1) float64 matrices: the
time, cost and lower-bound matrices of every motion class, and the temporaries their
construction needs. On a large field these outgrow the machine's memory long before a
plan appears, so ``check_dense`` refuses the solve at once, in one line that names the
method, the field size and the memory needed, and points to memetic (whose large-field
path builds no such matrix).
"""

from __future__ import annotations

import os

from ..errors import InfeasibleError, Option, mention
from ..mission import Mission

MATRICES = 6  # dense square float64 arrays alive at once per motion class, at most


class TooLargeError(InfeasibleError):
    """The dense matrices of a method would not fit in the memory available."""


def dense_bytes(mission: Mission) -> int:
    """Bytes of the dense matrices a dense method holds for ``mission``."""
    classes = len(mission.motion_classes()[0])
    return MATRICES * classes * (mission.n + 1) ** 2 * 8


def available_bytes() -> int | None:
    """Memory the system can give without swapping (``MemAvailable``), None when unknown."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return None


def _gb(x: float) -> str:
    return f"{x / 2**30:.1f} GB"


def check_dense(mission: Mission, method: str) -> None:
    """Raise ``TooLargeError`` when ``method``'s dense matrices for ``mission`` would not
    fit in the memory available (see the module doc)."""
    need = dense_bytes(mission)
    have = available_bytes()
    if have is None or need <= have:
        return
    raise TooLargeError(
        f"the {method} method at n = {mission.n} targets needs about {_gb(need)} for its "
        f"dense n x n matrices, more than the {_gb(have)} of memory available; use "
        f"{mention('method')} memetic, which plans large fields without them",
        field=Option("method"))
