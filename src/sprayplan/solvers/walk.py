"""The acceptance of the memetic ILS walk on large fields: route costs sorted longest first.

With many routes, the min-max optimum has most routes close to the makespan; a step that
shortens one of them leaves the makespan as it was. Compared longest first, the sorted
route costs count such a step as progress (and refuse one that lengthens a longer route),
so the walk heads to where several long routes have slack at once.
"""

from __future__ import annotations

import numpy as np

RTOL = 1e-9  # relative to the longest route: differences below it are ties


def sorted_no_worse(new: np.ndarray, cur: np.ndarray) -> bool:
    """True when the route costs ``new``, sorted longest first, are lexicographically at
    most ``cur`` sorted so (ties within RTOL of the longest of ``cur``)."""
    a = np.sort(np.asarray(new, dtype=np.float64))[::-1]
    b = np.sort(np.asarray(cur, dtype=np.float64))[::-1]
    if a.size != b.size:
        raise ValueError("sorted_no_worse: as many routes in both")
    if a.size == 0:
        return True
    d = a - b
    differ = np.flatnonzero(np.abs(d) > RTOL * max(abs(float(b[0])), 1.0))
    return differ.size == 0 or bool(d[differ[0]] < 0)
