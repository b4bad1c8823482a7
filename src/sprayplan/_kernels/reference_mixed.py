"""Plain-Python twins of the mixed-fleet kernels (``split_routes.py``), for tests."""

from __future__ import annotations

import numpy as np


def fewest_routes(legs: np.ndarray, base: np.ndarray, limit: float,
                  rtol: float) -> tuple[int, np.ndarray]:
    """As ``_kernels.split_routes.fewest_routes``, by the O(n^2) dynamic programme (ties:
    the latest start)."""
    n = len(base)
    lim = limit * (1.0 + rtol) + rtol
    big = n + 1
    count = [0] + [big] * n
    back = [-1] * (n + 1)
    prefix = [0.0] * n
    for q in range(1, n):
        prefix[q] = prefix[q - 1] + float(legs[q - 1])
    for j in range(1, n + 1):
        end = prefix[j - 1] + float(base[j - 1])
        for i in range(j - 1, -1, -1):
            if count[i] >= big:
                continue
            # route [i, j) works (base[i] - prefix[i]) + end, compared as the kernel does
            if float(base[i]) - prefix[i] <= lim - end and count[i] + 1 < count[j]:
                count[j] = count[i] + 1
                back[j] = i
    if count[n] >= big:
        return 0, np.zeros(0, dtype=np.int64)
    starts = []
    e = n
    while e > 0:
        e = back[e]
        starts.append(e)
    return count[n], np.asarray(starts[::-1], dtype=np.int64)
