"""The ``estimate`` and ``calibrate`` commands (registered by sprayplan/cli.py)."""

from __future__ import annotations

import argparse
import json

from ..errors import InputError, Option
from .params import VehicleParams, format_params, read_vehicle_params, write_vehicle_params


def _vehicle(paths: list[str] | None) -> VehicleParams:
    return read_vehicle_params(paths or [])


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Add ``estimate`` and ``calibrate`` to the ``sprayplan`` sub-commands."""
    p = sub.add_parser(
        "estimate", help="predict the flight time of a mission file, per item, arm to disarm",
        description="Predict how long ArduCopter takes to fly MISSION (QGC WPL 110 .waypoints or a "
        "QGroundControl .plan): take-off, every leg (jerk-limited S-curves, a stop at every hold), "
        "holds in whole seconds, RTL or LAND, from arming to disarming.")
    p.add_argument("mission", help="mission file (.waypoints, .txt or .plan)")
    p.add_argument("--vehicle-params", action="append", metavar="FILE",
                   help="parameter file (.param/.parm, Mission Planner or QGroundControl); repeat "
                   "for several, later files win")
    p.add_argument("--end", choices=("auto", "rtl", "land"), default="auto",
                   help="end of the sortie: the mission's own RTL/LAND (auto, default), or replace "
                   "it with RTL or LAND")
    p.add_argument("--json", action="store_true", help="print the estimate as JSON")
    p.set_defaults(func=cmd_estimate)

    p = sub.add_parser(
        "calibrate", help="fit the vehicle model to flight logs (.BIN, .tlog)",
        description="Find the take-off, stop-to-stop legs and landing in ArduPilot DataFlash (.BIN) "
        "or MAVLink (.tlog) logs, fit the model's free parameters, print the residuals and write "
        "a parameter file for --vehicle-params.")
    p.add_argument("logs", nargs="+", metavar="LOG", help="DataFlash .BIN/.log or telemetry .tlog")
    p.add_argument("--vehicle-params", action="append", metavar="FILE",
                   help="parameter file(s) to start from (the logs' own parameters win)")
    p.add_argument("--fit", help="comma-separated parameter names to fit (default: what the logs "
                   "identify)")
    p.add_argument("--out", "-o", help="write the fitted parameters to this .param file")
    p.set_defaults(func=cmd_calibrate)


def estimate_lines(est: object) -> list[str]:
    from .estimate import Estimate

    assert isinstance(est, Estimate)
    lines = [f"{'seq':>4}  {'command':<22} {'start':>8} {'travel':>8} {'hold':>6} {'end':>8}  note"]
    for it in est.items:
        lines.append(f"{it.seq:>4}  {it.command:<22} {it.start:8.1f} {it.travel:8.1f} {it.hold:6.1f} "
                     f"{it.end:8.1f}  {it.note}")
    end = f"{est.end:.1f} s ({est.end_kind})" if est.end is not None else "none"
    lines.append(f"take-off {est.takeoff:.1f} s, {len(est.legs)} legs {sum(est.legs):.1f} s, "
                 f"holds {sum(est.holds):.1f} s, end {end}")
    lines.append(f"total (arm to disarm): {est.total:.1f} s" if est.end is not None
                 else f"total (arm to the last item): {est.total:.1f} s")
    return lines


def cmd_estimate(args: argparse.Namespace) -> int:
    import logging

    from .estimate import estimate
    from .missions import read_mission_file

    params = _vehicle(args.vehicle_params)
    est = estimate(read_mission_file(args.mission), params, end=args.end)
    if args.json:
        print(json.dumps(est.to_dict(), indent=1))
    else:
        print("\n".join(estimate_lines(est)))
    for w in est.warnings:
        logging.getLogger("sprayplan").warning(w)
    return 0


def cmd_calibrate(args: argparse.Namespace) -> int:
    import logging

    import numpy as np

    from .calibrate import calibrate
    from .logs import read_log

    base = _vehicle(args.vehicle_params)
    fit = None
    if args.fit is not None:
        fit = [n.strip().upper() for n in args.fit.split(",") if n.strip()]
        if not fit:
            raise InputError("give at least one parameter name", field=Option("fit"))
    flights = [read_log(p) for p in args.logs]
    cal = calibrate(flights, base, fit)
    names = {f.path: f"log{k + 1}" for k, f in enumerate(flights)}
    print("logs: " + ", ".join(f"{v} = {k}" for k, v in names.items()))
    print(f"{'log':<6} {'unit':<8} {'item':>5} {'measured':>9} {'before':>8} {'after':>8} {'resid':>7}")
    for u, b, a in zip(cal.units, cal.before, cal.after):
        print(f"{names[u.log]:<6} {u.kind:<8} {u.seq:>5} {u.measured:9.2f} {b:8.2f} {a:8.2f} "
              f"{a - u.measured:+7.2f}")
    m = np.array([u.measured for u in cal.units])
    for kind in ("takeoff", "leg", "end"):
        sel = np.array([u.kind == kind for u in cal.units])
        if sel.any():
            print(f"{kind:<8} mean |error| {np.mean(np.abs(cal.before - m)[sel]):.2f} s before, "
                  f"{np.mean(np.abs(cal.after - m)[sel]):.2f} s after ({int(sel.sum())} units)")
    for path, meas, b, a in cal.totals:
        print(f"{names[path]:<6} arm to disarm {meas:.1f} s: predicted {b:.1f} s before "
              f"({100 * (b / meas - 1):+.1f} %), {a:.1f} s after ({100 * (a / meas - 1):+.1f} %)")
    scale = cal.params.to_file_units()
    print("fitted: " + (", ".join(f"{n} = {scale[n]:.4g}" for n in cal.fitted) or "nothing"))
    for w in cal.warnings:
        logging.getLogger("sprayplan").warning(w)
    if args.out:
        header = ("vehicle parameters fitted by sprayplan calibrate on: " + ", ".join(args.logs)
                  + "\nfitted: " + ", ".join(cal.fitted))
        write_vehicle_params(args.out, cal.params, header=header)
        print(f"wrote {args.out}")
    else:
        print(format_params(cal.params), end="")
    return 0
