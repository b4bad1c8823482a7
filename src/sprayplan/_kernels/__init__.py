"""Compiled kernels. They see only numpy arrays and scalars, never sprayplan objects.

Conventions shared by every kernel:
- ``cost`` is an (N, N) float64 matrix; node 0 is the base, target ``i`` is node ``i + 1``.
- A tour or giant tour is an int64 array of node ids (never containing 0).
- Each kernel has a plain-Python twin in ``reference.py``; tests compare the two.
"""

from typing import TypeVar

import numpy as np

A = TypeVar("A", bound=np.ndarray)


def frozen(a: A) -> A:
    """``a`` made read-only in place (for a fresh array no one writes again) and returned.

    numba compiles a kernel once per argument type, and a read-only array is another type
    than a writable one: the mission's matrices are read-only, so every array a kernel only
    reads is passed read-only too, and each kernel (with every kernel it calls) is compiled
    once, not twice."""
    a.setflags(write=False)
    return a
