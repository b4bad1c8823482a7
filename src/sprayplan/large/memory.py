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

# dense (n + 1)^2 float64 arrays at the peak of a solve: 40-42 measured for greedy,
# conventional and hierarchical at n = 2000 (one motion class, orchard field, vehicle
# model; the sorties phase and the dense bounds included), 46 for two classes
MATRICES = 40
PER_CLASS = 6  # more for each further motion class


class TooLargeError(InfeasibleError):
    """The dense matrices of a method would not fit in the memory available."""


def dense_bytes(mission: Mission) -> int:
    """Bytes of the dense matrices a dense method holds for ``mission``."""
    classes = len(mission.motion_classes()[0])
    return (MATRICES + PER_CLASS * (classes - 1)) * (mission.n + 1) ** 2 * 8


def _system_bytes() -> int | None:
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


def _address_space_left() -> int | None:
    """What this process's address-space limit (``ulimit -v``) still allows, if it has one."""
    try:
        import resource

        soft = resource.getrlimit(resource.RLIMIT_AS)[0]
        if soft == resource.RLIM_INFINITY:
            return None
        with open("/proc/self/statm", encoding="ascii") as f:
            used = int(f.read().split()[0]) * int(os.sysconf("SC_PAGE_SIZE"))
        return max(0, int(soft) - used)
    except (ImportError, OSError, ValueError, IndexError):
        return None


def available_bytes() -> int | None:
    """Memory a solve can still take: the system's without swapping (``MemAvailable``),
    and no more than this process's address-space limit leaves; None when unknown."""
    known = [x for x in (_system_bytes(), _address_space_left()) if x is not None]
    return min(known) if known else None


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
