"""Vehicle-model time matrices: the leg-time kernel against its numpy twin, side by side.

    python benchmarks/leg_times.py [--n 500,1000,2000,3000]

The fleet benchmark's T40 mission (``fleet_mission(n, 2)``: vehicle model, straight legs)
and the same field under the default height model (transit legs: climb, level, descent).
For each, "legs" times ``sprayplan.motion.leg_time`` (the kernel) and
``reference_leg_time`` (the numpy twin) on the (n + 1)² legs of the matrix, the geometry
built beforehand; "matrix" times the whole ``Mission.leg_time(0)`` (geometry, transit
altitudes, take-off and end phases included) with each. "max rel" and "same bits" compare
the two matrices. One run each, in this process; the load average is printed around it.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

from sprayplan import motion as vehicle_motion
from sprayplan.heights import HeightModel
from sprayplan.mission import Mission
from sprayplan.motion.model import leg_time, reference_leg_time


def _timed(f):  # type: ignore[no-untyped-def]
    t0 = time.perf_counter()
    out = f()
    return time.perf_counter() - t0, out


def _matrix(m: Mission, twin: bool) -> tuple[float, np.ndarray]:
    saved = vehicle_motion.leg_time
    vehicle_motion.leg_time = reference_leg_time if twin else saved  # type: ignore[assignment]
    try:
        with np.errstate(divide="ignore", invalid="ignore"):
            return _timed(lambda: np.asarray(m.leg_time(0)))  # type: ignore[no-any-return]
    finally:
        vehicle_motion.leg_time = saved  # type: ignore[assignment]


def row(name: str, m: Mission) -> str:
    d = m.drones[0]
    p = d.vehicle
    assert p is not None
    _, _, h, up, dn, _ = m._leg_shape(None, None)
    straight = m.heights is None
    t_np, _ = _timed(lambda: reference_leg_time(p, d.speed, h, up, dn, straight=straight))
    t_k, _ = _timed(lambda: leg_time(p, d.speed, h, up, dn, straight=straight))
    m_np, slow = _matrix(m, twin=True)
    m_k, fast = _matrix(m, twin=False)
    rel = float(np.max(np.abs(fast - slow) / np.maximum(np.abs(slow), 1e-300)))
    same = float(np.mean(fast == slow))
    return (f"{name:<8} {m.n:>5} {h.size / 1e6:>7.2f} {t_np:>9.2f} {t_k:>9.2f} {t_np / t_k:>6.1f}x "
            f"{m_np:>9.2f} {m_k:>9.2f} {m_np / m_k:>6.1f}x {rel:>9.1e} {100 * same:>8.2f}%")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", default="500,1000,2000,3000")
    args = ap.parse_args()
    sys.path.insert(0, os.path.dirname(__file__))
    from fleet import fleet_mission

    tiny = fleet_mission(20, 2)  # compile (or load) the kernels outside the timings
    tiny.time_matrix(0)
    tiny.replace(heights=HeightModel()).time_matrix(0)
    print(f"load average before: {' '.join(f'{x:.1f}' for x in os.getloadavg())}")
    print(f"{'legs':<8} {'n':>5} {'M legs':>7} {'numpy s':>9} {'kernel s':>9} {'gain':>7} "
          f"{'matrix np':>9} {'matrix k':>9} {'gain':>7} {'max rel':>9} {'same bits':>9}")
    for n in (int(v) for v in args.n.split(",")):
        m = fleet_mission(n, 2)
        print(row("straight", m), flush=True)
        print(row("heights", m.replace(heights=HeightModel())), flush=True)
    print(f"load average after: {' '.join(f'{x:.1f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
