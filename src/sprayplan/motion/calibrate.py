"""Fit the vehicle model to flight logs: take-off, stop-to-stop legs and the end of each sortie.

Each log gives the mission it flew and when every item started and completed. The estimate walk
(estimate.py) predicts the same units with a set of parameters; ``scipy.optimize.least_squares``
moves the free parameters to minimise the squared differences in seconds. Only what the logs
identify is fitted: the per-stop delay needs a leg, the take-off delay a take-off, its climb rate
take-offs to two altitudes, the landing delay an end, and the acceleration and jerk limits (only
when a log does not carry them) legs of several lengths.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError, Option
from .estimate import Estimate, estimate
from .logs import FlightLog
from .params import PARAM_NAMES, VehicleParams, params_from_values

log = logging.getLogger("sprayplan")

FITTABLE = ("SPRAYPLAN_STOP_DELAY", "SPRAYPLAN_TURN_DELAY", "SPRAYPLAN_TKOFF_DELAY", "SPRAYPLAN_TKOFF_SPEED",
            "SPRAYPLAN_LAND_DELAY", "WPNAV_ACCEL", "WPNAV_JERK", "WPNAV_ACCEL_Z")
_LOWER = {"WPNAV_ACCEL": 0.05, "WPNAV_JERK": 0.05, "WPNAV_ACCEL_Z": 0.05, "SPRAYPLAN_TKOFF_SPEED": 0.1}
_UPPER = {"WPNAV_ACCEL": 10.0, "WPNAV_JERK": 20.0, "WPNAV_ACCEL_Z": 5.0, "SPRAYPLAN_TKOFF_SPEED": 10.0}


@dataclass(frozen=True)
class Unit:
    """One measured duration: a take-off, a leg (departure to arrival, no hold) or an end."""

    log: str
    kind: str  # takeoff, leg or end
    seq: int  # mission item it ends at
    measured: float


@dataclass
class Calibration:
    """The fitted parameters and every unit's measured and predicted durations."""

    params: VehicleParams
    fitted: tuple[str, ...]
    units: list[Unit]
    before: np.ndarray
    after: np.ndarray
    totals: list[tuple[str, float, float, float]]  # log, measured, before, after (arm to disarm)
    warnings: list[str] = field(default_factory=list)


def _log_params(flight: FlightLog, base: VehicleParams) -> VehicleParams:
    return params_from_values({k: v for k, v in flight.params.items() if not k.startswith("SPRAYPLAN_")},
                              base, flight.path)


def measured_units(flight: FlightLog, est: Estimate) -> list[Unit]:
    """The take-off, legs and end the log timed, matched with the estimate's items."""
    nav = [it for it in est.items if it.kind in ("takeoff", "stop", "pass", "delay", "end")]
    seqs = [it.seq for it in nav]
    out: list[Unit] = []
    prev_done: float | None = None
    for k, it in enumerate(nav):
        done = flight.completion(it.seq, seqs[k + 1:]) if it.kind != "end" else flight.disarm
        if it.kind == "takeoff":
            start = flight.item_start.get(it.seq, flight.arm)
            if done is not None and start is not None:
                out.append(Unit(flight.path, "takeoff", it.seq, done - start))
        elif it.kind == "stop" and it.travel > 0 and done is not None and prev_done is not None:
            out.append(Unit(flight.path, "leg", it.seq, done - prev_done - it.hold))
        elif it.kind == "end" and done is not None and prev_done is not None:
            out.append(Unit(flight.path, "end", it.seq, done - prev_done))
        if it.kind != "pass" and done is not None:
            prev_done = done
        elif it.kind != "pass":
            prev_done = None
    return out


def _predicted(est: Estimate, units: list[Unit]) -> np.ndarray:
    by_seq = {it.seq: it for it in est.items}
    return np.array([by_seq[u.seq].travel for u in units])


def identifiable(units: list[Unit], flights: list[FlightLog], est: list[Estimate]) -> list[str]:
    """The parameters these units identify (see the module docstring)."""
    legs = [u for u in units if u.kind == "leg"]
    alts = {round(float(e.items[0].note.split()[1]), 0) for e in est
            if e.items and e.items[0].kind == "takeoff"}
    names = []
    if legs:
        names.append("SPRAYPLAN_STOP_DELAY")
    if len(legs) >= 4:
        names.append("SPRAYPLAN_TURN_DELAY")
    if any(u.kind == "takeoff" for u in units):
        names.append("SPRAYPLAN_TKOFF_DELAY")
        if len(alts) >= 2 and max(alts) - min(alts) >= 2:
            names.append("SPRAYPLAN_TKOFF_SPEED")
    if any(u.kind == "end" for u in units):
        names.append("SPRAYPLAN_LAND_DELAY")
    if len({round(u.measured, 1) for u in legs}) >= 3:
        for n in ("WPNAV_ACCEL", "WPNAV_JERK"):
            if not all(n in f.params for f in flights):
                names.append(n)
    return names


def calibrate(flights: Sequence[FlightLog], base: VehicleParams | None = None,
              fit: Sequence[str] | None = None) -> Calibration:
    """Fit the free parameters on the logs (``fit``: names to fit; None: what the logs identify)."""
    from scipy.optimize import least_squares

    base = base if base is not None else VehicleParams()
    flights = list(flights)
    warnings: list[str] = []
    per_log = []
    for f in flights:
        if f.mission is None:
            raise InputError("the log holds no mission (no CMD or MISSION_ITEM messages)", file=f.path)
        p = _log_params(f, base)
        est = estimate(f.mission, p)
        units = measured_units(f, est)
        if not units:
            raise InputError("no timed take-off, leg or end found in the log", file=f.path)
        per_log.append((f, p, units, est))
    units = [u for _, _, us, _ in per_log for u in us]
    names = list(fit) if fit is not None else identifiable(units, flights, [e for *_, e in per_log])
    for n in names:
        if n not in FITTABLE:
            raise InputError(f"cannot fit {n!r}; choose from {', '.join(FITTABLE)}", field=Option("fit"))
    if "SPRAYPLAN_TKOFF_SPEED" in names and base.SPRAYPLAN_TKOFF_SPEED == 0:
        base = base.replace(SPRAYPLAN_TKOFF_SPEED=base.WPNAV_SPEED_UP)
        per_log = [(f, p.replace(SPRAYPLAN_TKOFF_SPEED=p.WPNAV_SPEED_UP), us, e) for f, p, us, e in per_log]

    def predict(x: np.ndarray) -> tuple[np.ndarray, list[float]]:
        out, totals = [], []
        for f, p, us, _ in per_log:
            q = p.replace(**dict(zip(names, (float(v) for v in x))))
            est = estimate(f.mission, q)  # type: ignore[arg-type]
            out.append(_predicted(est, us))
            totals.append(est.total)
        return np.concatenate(out), totals

    measured = np.array([u.measured for u in units])
    x0 = np.array([getattr(per_log[0][1], n) for n in names], dtype=float)
    before, totals_before = predict(x0)
    if names:
        lo = np.array([_LOWER.get(n, 0.0) for n in names])
        hi = np.array([_UPPER.get(n, 120.0) for n in names])
        res = least_squares(lambda x: predict(x)[0] - measured, np.clip(x0, lo, hi), bounds=(lo, hi),
                            diff_step=1e-4, x_scale=np.maximum(np.abs(x0), 0.1), xtol=1e-10,
                            ftol=1e-10, gtol=1e-10)
        x = res.x
    else:
        x = x0
    after, totals_after = predict(x)
    fitted = per_log[0][1].replace(**dict(zip(names, (float(v) for v in x))))
    totals = [(f.path, float(f.disarm - f.arm), tb, ta)  # type: ignore[operator]
              for (f, *_), tb, ta in zip(per_log, totals_before, totals_after)]
    for name in PARAM_NAMES:
        vals = {getattr(p, name) for _, p, _, _ in per_log}
        if len(vals) > 1 and name not in names:
            warnings.append(f"{name} differs between the logs; the file keeps the first log's value")
    return Calibration(fitted, tuple(names), units, before, after, totals, warnings)
