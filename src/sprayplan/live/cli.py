"""``sprayplan fly``: the command's arguments and handler (cli.py only registers it)."""

from __future__ import annotations

import argparse
import sys
import threading
from pathlib import Path
from typing import Any

from ..errors import InputError, Option
from ..structured import load_data


def _vehicle(text: str) -> tuple[int, str]:
    k, sep, addr = text.partition("=")
    if not sep or not k.strip().isdigit() or int(k) < 1 or not addr.strip():
        raise argparse.ArgumentTypeError(f"expected DRONE=CONNECTION (drones from 1), e.g. "
                                         f"1=udp:127.0.0.1:14550, got {text!r}")
    return int(k), addr.strip()


def parse_vehicles_file(text: str, file: str) -> dict[int, str]:
    """A vehicles file: JSON ``{"vehicles": {"1": "udp:127.0.0.1:14550", ...}}`` (drones
    numbered from 1), or lines ``1 udp:127.0.0.1:14550`` (``#`` starts a comment)."""
    out: dict[int, str] = {}
    if text.lstrip().startswith("{"):
        data = load_data(text, file)
        table = data.get("vehicles") if isinstance(data, dict) else None
        if not isinstance(table, dict):
            raise InputError('expected {"vehicles": {"1": "udp:HOST:PORT", ...}}', file=file,
                             field="vehicles")
        for k, v in table.items():
            if not str(k).isdigit() or int(k) < 1 or not isinstance(v, str) or not v:
                raise InputError(f"bad entry {k!r}: {v!r} (drone numbers from 1, connection "
                                 "strings)", file=file, field=f"vehicles.{k}")
            out[int(k)] = v
        return out
    for row, line in enumerate(text.splitlines(), start=1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.replace("=", " ").split()
        if len(parts) != 2 or not parts[0].isdigit() or int(parts[0]) < 1:
            raise InputError(f"expected 'DRONE CONNECTION', got {line!r}", file=file, row=row)
        out[int(parts[0])] = parts[1]
    return out


def add_parser(sub: Any, number: Any) -> None:
    p = sub.add_parser(
        "fly", help="fly a plan on MAVLink vehicles, watching them and re-planning in flight",
        description="Upload each drone's sorties to its vehicle (verified by reading them "
        "back), arm and start them on confirmation (or --auto), follow them, and re-plan the "
        "trees left when a drone fails, loses its link or runs low on battery. Writes "
        "flight-log.json (sprayplan.timeline/1) and, as it flies, live.jsonl for the map "
        "page's live view (sprayplan serve --live OUT/live.jsonl).")
    p.add_argument("plan", help="plan file (plan.json of a geo survey)")
    p.add_argument("--vehicle", action="append", default=[], type=_vehicle,
                   metavar="DRONE=CONNECTION",
                   help="drone DRONE (from 1) at a pymavlink connection: udp:127.0.0.1:14550 "
                   "(listen where the vehicle sends), tcp:127.0.0.1:5760 (connect); repeatable")
    p.add_argument("--vehicles", help="vehicles file: lines 'DRONE CONNECTION' or JSON "
                   '{"vehicles": {"1": "udp:127.0.0.1:14550"}}')
    p.add_argument("--auto", action="store_true",
                   help="arm and start without asking (default: ask the operator each time)")
    p.add_argument("--link-timeout", type=number, default=5.0,
                   help="seconds of silence after which a drone counts as lost (default 5)")
    p.add_argument("--gcs-failsafe", type=number, default=5.0,
                   help="seconds a vehicle that lost its link flies on before its own failsafe "
                   "takes it home (FS_GCS_TIMEOUT; default 5; inf: none): the trees it could "
                   "spray meanwhile go to no other drone until its fate is known")
    p.add_argument("--home-tolerance", type=number, default=5.0,
                   help="metres a vehicle's home may lie from the plan's base (default 5)")
    p.add_argument("--time-scale", type=number, default=1.0,
                   help="the controller's clock runs this many times faster than real time "
                   "(for a sped-up emulator; 1 for real vehicles)")
    p.add_argument("--budget", type=number, default=0.1,
                   help="in-flight re-plan budget, s (default 0.1)")
    from ..cli import seed_arg

    p.add_argument("--seed", type=seed_arg, default=0, help="re-plan seed")
    p.add_argument("--upload", choices=("splice", "hold"), default="splice",
                   help="new missions in flight: splice (uploaded while it flies, changing "
                        "only later items; default) or hold (stop, upload, resume)")
    p.add_argument("--out", default="sprayplan-out/fly", help="output folder")
    e = p.add_argument_group("mission items (as the exporter writes them)")
    e.add_argument("--frame", default="relative", choices=["relative", "amsl"])
    e.add_argument("--sprayer", default="servo", choices=["servo", "sprayer"])
    e.add_argument("--servo", type=int, default=9)
    e.add_argument("--pwm-on", type=int, default=1900)
    e.add_argument("--pwm-off", type=int, default=1100)
    e.add_argument("--takeoff-clearance", type=number, default=10.0)
    e.add_argument("--crown-radius", type=number, default=2.0)
    e.add_argument("--crown-margin", type=number, default=1.0)
    p.set_defaults(func=cmd_fly)


def _stdin_commands(queue: Any) -> None:
    try:
        for line in sys.stdin:
            queue.put(line)
    except (OSError, ValueError):  # no terminal (or a closed one): no operator commands
        return


def cmd_fly(args: argparse.Namespace) -> int:
    from ..export.items import ExportOptions
    from ..formats import FORMATS, Output
    from ..io import atomic, read_plan, read_text
    from ..sim.check import check_history
    from ..sim.output import coverage_line
    from .clock import ScaledClock
    from .control import FlyOptions, MissionControl
    from .feed import LiveFeed
    from .link import LinkError

    plan = read_plan(args.plan)
    m = plan.mission
    vehicles: dict[int, str] = {}
    if args.vehicles:
        vehicles.update(parse_vehicles_file(read_text(args.vehicles), args.vehicles))
    for k, addr in args.vehicle:
        vehicles[k] = addr
    bad = sorted(k for k in vehicles if k > m.m)
    if bad:
        raise InputError(f"drone {bad[0]} does not exist: the plan has {m.m} drones",
                         field=Option("vehicle"))
    missing = [k for k in range(1, m.m + 1) if k not in vehicles]
    if missing:
        raise InputError(f"no connection for drone(s) {', '.join(map(str, missing))}: give "
                         "--vehicle K=CONNECTION for each", field=Option("vehicle"))
    for name in ("link_timeout", "home_tolerance", "time_scale", "budget"):
        if not getattr(args, name) > 0:
            raise InputError(f"{name.replace('_', ' ')} must be > 0",
                             field=Option(name))
    if not args.gcs_failsafe >= 0:
        raise InputError("gcs failsafe must be >= 0", field=Option("gcs_failsafe"))
    export = ExportOptions(frame=args.frame, sprayer=args.sprayer, servo=args.servo,
                           pwm_on=args.pwm_on, pwm_off=args.pwm_off,
                           takeoff_clearance=args.takeoff_clearance,
                           crown_radius=args.crown_radius, crown_margin=args.crown_margin)
    opts = FlyOptions(auto=args.auto, link_timeout=args.link_timeout,
                      home_tolerance=args.home_tolerance, budget=args.budget, seed=args.seed,
                      upload=args.upload, gcs_failsafe=args.gcs_failsafe)

    def confirm(k: int, up: Any) -> bool:
        print(f"drone {k + 1}: mission of {len(up.targets)} trees uploaded and verified. "
              "Arm and start? [y/N] ", end="", flush=True)
        return sys.stdin.readline().strip().lower() in ("y", "yes")

    out = Path(args.out)
    feed = LiveFeed(out / "live.jsonl", m)
    try:
        mc = MissionControl(plan, {k - 1: a for k, a in vehicles.items()}, export=export,
                            options=opts, clock=ScaledClock(args.time_scale), confirm=confirm,
                            feed=feed)
    except LinkError as e:
        feed.close()
        raise InputError(str(e), field=Option("vehicle")) from None
    print(f"live view: sprayplan serve --live {out / 'live.jsonl'}", file=sys.stderr)
    if args.auto:
        threading.Thread(target=_stdin_commands, args=(mc.commands,), daemon=True).start()
        print("type 'fail K' and Enter to take drone K out", file=sys.stderr)
    try:
        history = mc.run()
    except KeyboardInterrupt:
        history = mc.history()
        print("sprayplan: interrupted; the vehicles keep flying their missions",
              file=sys.stderr)
    finally:
        mc.close()
    report = check_history(history, tol=1e-3)
    log = FORMATS["timeline"].render(Output(history.plan, history=history, report=report))
    atomic.write_bytes(out / "flight-log.json", log)
    feed.close({"t": history.completion, "summary": coverage_line(history, report),
                "ok": report.ok, "unserved": list(history.unserved)})
    print(coverage_line(history, report))
    for v in report.violations[:10]:
        print(f"  check: {v}")
    print(f"wrote {out / 'flight-log.json'}")
    return 0 if report.ok else 1
