"""The ``sprayplan`` command: parse arguments, read, solve, validate, write. No logic of its own."""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from . import __version__, formats
from .errors import InfeasibleError, InputError, Option, PlanValidationError, SprayplanError
from .fleet import PRESETS, parse_fleet
from .heights import HeightModel
from .interrupt import Interrupt
from .io import (
    read_mission,
    read_text,
    warn_hold_rounding,
)
from .io._values import number, point
from .io.output_set import check_out_dir, output_set
from .mission import Mission
from .options import OPTION_NAMES, MissionOptions, apply
from .report import mission_line, summary_dict, summary_table
from .solvers import (
    DEFAULT_METHOD,
    METHODS,
    FirstOf,
    MaxIterations,
    ProgressEvent,
    Result,
    Stop,
    default_stop,
    method_params,
    solve,
)
from .warmup import FIRST_RUN_MESSAGE, warm_up

log = logging.getLogger("sprayplan")


class ProgressBar:
    """A tqdm bar on stderr driven by solver progress events (hidden when stderr is no TTY)."""

    def __init__(self, enabled: bool) -> None:
        self.enabled = enabled
        self.bar: Any = None

    def __call__(self, event: ProgressEvent) -> None:
        if not self.enabled:
            return
        if self.bar is None:
            import shutil

            from tqdm import tqdm

            cols = shutil.get_terminal_size().columns
            self.bar = tqdm(total=1000, file=sys.stderr, disable=None, leave=False,
                            ncols=cols if cols >= 40 else 80,
                            desc=event.method, bar_format="{desc} {bar} {percentage:3.0f}% "
                            "[{elapsed}<{remaining}]{postfix}")
        if event.fraction is not None:
            self.bar.n = int(1000 * event.fraction)
        self.bar.set_postfix_str(f"best {event.best:.2f} s", refresh=False)
        self.bar.refresh()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    return v


def seed_arg(text: str) -> int:
    """An argparse type: a random seed, an integer >= 0."""
    v = _positive_int(text)
    if v < 0:
        raise argparse.ArgumentTypeError(f"a seed must be an integer >= 0, got {v}")
    return v


def _float(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None


def add_mission_options(p: argparse.ArgumentParser, drones_required: bool = False) -> None:
    g = p.add_argument_group("mission")
    g.add_argument("--drones", "-m", type=_positive_int, required=drones_required,
                   help="number of quadcopters (default 1, or the mission file's; demo: 3)")
    g.add_argument("--base", help="base station X,Y[,Z] in metres (needed for a target CSV); "
                   "LAT,LON[,ALT] for a geo survey")
    g.add_argument("--speed", type=_float, help="cruise speed V_fly in m/s (default 1)")
    g.add_argument("--spray-time", type=_float, help="spray (hover) time tau per target, s (default 0, or "
                   "the file's)")
    g.add_argument("--endurance", type=_float,
                   help="flight + hover time one battery gives per sortie (T_lim), s "
                   "(default: unlimited)")
    f = p.add_argument_group(
        "fleet, batteries and tanks",
        "A drone flies as many sorties as it needs: each within its endurance less the "
        "reserve and within its tank, with --swap-time on the ground between two.")
    f.add_argument("--preset", help="drone model for every drone: " + ", ".join(
        f"{k} ({v.description})" for k, v in sorted(PRESETS.items())) + "; see "
        "'sprayplan presets'. --speed, --endurance etc. override its figures")
    f.add_argument("--fleet", help="fleet file (JSON, or YAML: .yaml/.yml) for a mixed fleet: "
                   '{"drones": [{"preset": "t40", "count": 2}, {"speed": 5, "endurance": 600, '
                   '"tank": 20, "swap_time": 90}]}')
    f.add_argument("--motion", default="vehicle", choices=["vehicle", "paper"],
                   help="leg-time model: vehicle (the flight controller's stop-to-stop "
                   "S-curves, take-off, RTL/LAND, whole-second holds; default) or paper "
                   "(constant-speed straight legs, the source paper's)")
    f.add_argument("--vehicle-params", action="append", default=[], metavar="FILE.param",
                   help="ArduPilot parameter file (Mission Planner/QGC) for the vehicle model; "
                   "repeatable, later files win")
    f.add_argument("--reserve", type=_float, help="seconds of endurance kept back per sortie")
    f.add_argument("--tank", type=_float, help="spray tank capacity, litres")
    f.add_argument("--swap-time", type=_float,
                   help="battery swap and refill time at the base between sorties, s")
    f.add_argument("--climb-speed", type=_float, help="vertical climb rate, m/s")
    f.add_argument("--descent-speed", type=_float, help="vertical descent rate, m/s")
    f.add_argument("--dose", type=_float,
                   help="litres per target (a dose column in the file wins)")
    f.add_argument("--flow-rate", type=_float, help="pump flow, L/min: spray time = dose / "
                   "flow rate where spray times are not given")


def add_geo_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group(
        "geo surveys and flight heights",
        "A CSV with lat/lon columns, or x/y with --crs, a .geojson or a .kml is a geo survey: "
        "--base is then LAT,LON[,ALT] (or X,Y[,Z] in the survey's CRS), ALT in metres AMSL.")
    g.add_argument("--crs", help="CRS of the survey's x/y columns, e.g. EPSG:2154")
    g.add_argument("--base-crs", help="CRS of --base when it is neither lat/lon nor in --crs")
    g.add_argument("--columns", help="map fields to the file's names, e.g. "
                   "x=x_l93,y=y_l93,ground_alt=ground_z_m,height=height_m,id=tree_no "
                   "(fields: id, lat, lon, x, y, alt, ground_alt, height, spray_time, dose, "
                   "crs)")
    g.add_argument("--spray-height", type=_float,
                   help="spray this far above each crown top, m (default 2.5)")
    g.add_argument("--clearance", type=_float,
                   help="transit this far above the highest crown under a leg, m (default 5)")
    g.add_argument("--corridor", type=_float,
                   help="trees within this horizontal distance of a leg count as under it, m "
                   "(default 3)")
    e = p.add_argument_group("flight-software exports (geo surveys)")
    e.add_argument("--export", help="comma-separated: qgc (QGroundControl .plan), wpl (MAVLink "
                   "QGC WPL 110 .waypoints), geojson, kml; or all. One .plan/.waypoints per "
                   "drone and sortie")
    e.add_argument("--frame", default="relative", choices=["relative", "amsl", "terrain"],
                   help="altitude frame of the waypoints (default relative to the base)")
    e.add_argument("--sprayer", default="servo", choices=["servo", "sprayer"],
                   help="switch the pump with DO_SET_SERVO (default) or DO_SPRAYER")
    e.add_argument("--servo", type=int, default=9, help="servo output of the pump (default 9)")
    e.add_argument("--pwm-on", type=int, default=1900, help="PWM for pump on, us (default 1900)")
    e.add_argument("--pwm-off", type=int, default=1100, help="PWM for pump off, us (default 1100)")
    e.add_argument("--end", default="rtl", choices=["rtl", "land"],
                   help="end each sortie with return-to-launch (default) or a landing at the base")
    e.add_argument("--firmware", default="ardupilot", choices=["ardupilot", "px4"],
                   help="firmwareType of the .plan files (default ardupilot)")
    e.add_argument("--takeoff-clearance", type=_float, default=10.0,
                   help="take off to, and fly the legs from and to the base at, no less than "
                   "this height above the base, m (default 10)")
    e.add_argument("--crown-radius", type=_float, default=2.0,
                   help="crown radius of trees the survey gives none for (crown_radius or "
                   "crown_diameter column), m (default 2)")
    e.add_argument("--crown-margin", type=_float, default=1.0,
                   help="no exported leg may pass closer than this to a crown or the ground, m "
                   "(default 1)")
    e.add_argument("--unsafe-trees", default="refuse", choices=["refuse", "skip"],
                   help="a tree whose spray column passes closer than --crown-margin to a "
                   "taller crown: refuse the export (default), or skip such trees before "
                   "planning (listed in plan.json)")
    e.add_argument("--dem", help="GeoTIFF of ground altitudes (m AMSL) for the ground between "
                   "the trees: the clearance check and --frame terrain use it")
    e.add_argument("--max-items", type=int, help="mission items the vehicle stores (default "
                   "718 for ardupilot, counting home; 500 for px4)")


def _height_model(args: argparse.Namespace) -> HeightModel | None:
    given = {k: getattr(args, k) for k in ("spray_height", "clearance", "corridor")
             if getattr(args, k, None) is not None}
    if not given:
        return None
    for k, v in given.items():
        if v < 0:
            raise InputError(f"{k.replace('_', ' ')} must be >= 0, got {v:g}",
                             field=Option(k))
    return HeightModel(**given)


def _base_values(text: str) -> tuple[float, ...]:
    """--base as 2 or 3 numbers (a missing altitude stays missing, for geo surveys)."""
    parts = text.replace(";", ",").split(",")
    if len(parts) not in (2, 3):
        raise InputError(f"expected two or three comma-separated numbers, got {text!r}",
                         field=Option("base"))
    return tuple(number(p, file=None, row=None, field=Option("base")) for p in parts)


def add_solver_options(p: argparse.ArgumentParser, time_limit: float | None = None) -> None:
    g = p.add_argument_group("solver")
    g.add_argument("--method", default=DEFAULT_METHOD, choices=sorted(METHODS),
                   help=f"planning method (default {DEFAULT_METHOD})")
    g.add_argument("--time-limit", type=_float, default=None,
                   help="search time limit, s (default: "
                   + (f"{time_limit:g} s unless --iterations is given)" if time_limit is not None
                      else "the method's own budget)"))
    p.set_defaults(default_time_limit=time_limit)
    g.add_argument("--iterations", type=int, metavar="N",
                   help="stop after N search iterations: the same seed then gives the same "
                   "plan on any machine (a time limit cuts the search wherever the clock is)")
    g.add_argument("--seed", type=seed_arg, default=0, help="random seed (default 0)")
    g.add_argument("--params", metavar="FILE.toml",
                   help="the method's knobs (its Params fields) from a TOML file, e.g. "
                   "population = 30; knobs left out keep their defaults")
    g.add_argument("--out", default="sprayplan-out", help="output folder (default sprayplan-out)")
    g.add_argument("--dry-run", action="store_true",
                   help="read and check the input and the output folder, plan nothing")
    g.add_argument("--json", action="store_true",
                   help="print the summary as JSON (drones and sorties from 1) on stdout")
    g.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    g.add_argument("--quiet", "-q", action="store_true",
                   help="print nothing but errors (no summary, no warnings)")


def _check_solver_args(args: argparse.Namespace) -> None:
    if args.time_limit is not None and not 0 <= args.time_limit < math.inf:
        raise InputError(f"time limit must be a number of seconds >= 0, got {args.time_limit}",
                         field=Option("time_limit"))
    if getattr(args, "iterations", None) is not None and args.iterations < 1:
        raise InputError(f"iterations must be >= 1, got {args.iterations}",
                         field=Option("iterations"))


def _mission_options(args: argparse.Namespace, **extra: Any) -> MissionOptions:
    """The flags as MissionOptions: a flag sets the option its dest names; ``extra``
    (options read from several flags or parsed: base, heights) and the fleet file as
    read. The rules are in sprayplan.options."""
    values = {k: v for k, v in vars(args).items()
              if k in OPTION_NAMES and k not in ("base", "fleet") and v is not None}
    fleet = parse_fleet(read_text(args.fleet), args.fleet) if args.fleet else None
    return MissionOptions(**values | extra, fleet=fleet)


def _flags(parser: argparse.ArgumentParser) -> dict[str, str]:
    """Option name -> its flag ("spray_time" -> "--spray-time"), from every command's
    parser: how the command line names the options that errors name."""
    out: dict[str, str] = {}
    stack = [parser]
    while stack:
        p = stack.pop()
        for a in p._actions:
            if isinstance(a, argparse._SubParsersAction):
                stack.extend(a.choices.values())
            elif a.option_strings:
                out.setdefault(a.dest, max(a.option_strings, key=len))
    return out


OUTPUT_NAMES = tuple(formats.output_names("plan"))  # plan.json, plan.csv, routes.png


def _say(args: argparse.Namespace, text: str) -> None:
    """A note for the person at the terminal (stderr; none with --quiet)."""
    if not getattr(args, "quiet", False):
        print(f"sprayplan: {text}", file=sys.stderr, flush=True)


def _stop(args: argparse.Namespace, mission: Mission, interrupt: Interrupt,
          params: Any = None) -> Stop:
    """Ctrl-C, plus --iterations, plus (without --time-limit) the method's own budget."""
    criteria: list[Stop] = [interrupt]
    if args.iterations is not None:
        criteria.append(MaxIterations(args.iterations))
    elif args.time_limit is None:
        # the method's own budget applies only when no stop is given: build it here
        own = default_stop(args.method, mission, params)
        if own is not None:
            criteria.append(own)
    return FirstOf(*criteria)


def plan_and_write(mission: Mission, args: argparse.Namespace) -> Result | None:
    """Check the output folder and options, solve (Ctrl-C ends the search and keeps the
    best plan), validate, write plan.json, plan.csv and routes.png (and the requested
    exports) as one set, print the summary. With --dry-run, only the checks."""
    exports, options = _export_request(args, mission)
    params = method_params(args.method).from_file(args.params) if args.params else None
    out = Path(args.out)
    check_out_dir(out, OUTPUT_NAMES)
    if args.time_limit is None and args.iterations is None:
        args.time_limit = args.default_time_limit  # demo: 5 s
    mission.check_feasible()
    if args.dry_run:
        if args.json:
            print(json.dumps({"mission": mission_line(mission), "ok": True}))
        elif not args.quiet:
            print(mission_line(mission))
            print(f"input is fine; nothing planned (--dry-run); would write to {out}")
        return None
    interrupt = Interrupt()
    bar = ProgressBar(enabled=not (args.no_progress or args.quiet))

    def first_ctrl_c() -> None:
        bar.close()
        _say(args, "stopping the search: the best plan so far will be written "
             "(Ctrl-C again to abort)")

    with interrupt.catching(on_first=first_ctrl_c):
        warm_up(args.method, heights=mission.heights is not None,
                announce=lambda: _say(args, FIRST_RUN_MESSAGE))
        budget = (f"{args.iterations} iterations" if args.iterations is not None else
                  f"time limit {args.time_limit:g} s" if args.time_limit is not None else
                  "the method's own budget")
        _say(args, f"planning {mission.n} targets for {mission.m} drone"
             f"{'s' if mission.m != 1 else ''} with {args.method} ({budget}, seed "
             f"{args.seed}); Ctrl-C stops and keeps the best plan")
        try:
            result = solve(mission, args.method, time_limit=args.time_limit, seed=args.seed,
                           params=params, progress=bar,
                           stop=_stop(args, mission, interrupt, params))
        finally:
            bar.close()
        solver = {"method": result.method, "seed": result.seed, "runtime": result.runtime,
                  "time_limit": args.time_limit, "iterations": result.iterations}
        if args.iterations is not None:
            solver["max_iterations"] = args.iterations
        if params is not None:
            solver["params"] = params.to_dict()
        if interrupt.flag:
            solver["interrupted"] = True
        output = formats.Output(result.plan, solver, options,
                                title=f"{mission.name or 'mission'}, {result.method}")
        with output_set(out) as tmp:  # all files or none
            # exports first: a plan that cannot be flown safely stops here
            exported = [out / p.name for p in formats.write_files(output, exports, tmp)]
            formats.write_files(output, [f.key for f in formats.of("plan", geo=False)], tmp)
    _warn_idle(result)
    files = [out / n for n in OUTPUT_NAMES] + exported
    if args.json:
        print(json.dumps(summary_dict(result, files=[str(f) for f in files],
                                      interrupted=interrupt.flag), indent=1))
    elif not args.quiet:
        print(summary_table(result))
        print("wrote " + ", ".join(str(out / n) for n in OUTPUT_NAMES))
        if exported:
            print(f"exported {len(exported)} files to {out}: "
                  + ", ".join(p.name for p in exported[:6])
                  + (f" and {len(exported) - 6} more" if len(exported) > 6 else ""))
    if interrupt.flag:
        print(f"sprayplan: interrupted; wrote the best plan so far to {out / 'plan.json'}",
              file=sys.stderr)
        raise _Interrupted
    return result


class _Interrupted(Exception):
    """The search was cut short by Ctrl-C, and its best plan written (exit 130)."""


def _warn_idle(result: Result) -> None:
    idle = [r.drone + 1 for r in result.plan.routes if not r.sorties]
    if idle:
        mission = result.plan.mission
        names = ", ".join(str(k) for k in idle)
        log.warning("drone%s %s ha%s nothing to do (%d targets for %d drones); the spread "
                    "counts only the drones that fly", "s" if len(idle) > 1 else "", names,
                    "ve" if len(idle) > 1 else "s", mission.n, mission.m)


def _export_request(args: argparse.Namespace, mission: Mission) -> tuple[list[str], Any]:
    """The export formats and options, checked before solving (so bad options fail fast)."""
    if not getattr(args, "export", None):
        return [], None
    from .export import ExportOptions, read_dem
    from .export.items import check_exportable
    from .plan import Plan

    keys = formats.parse_formats(args.export)

    options = ExportOptions(frame=args.frame, sprayer=args.sprayer, servo=args.servo,
                            pwm_on=args.pwm_on, pwm_off=args.pwm_off, end=args.end,
                            firmware=args.firmware, takeoff_clearance=args.takeoff_clearance,
                            crown_radius=args.crown_radius, crown_margin=args.crown_margin,
                            max_items=args.max_items,
                            dem=read_dem(args.dem) if args.dem else None)
    check_exportable(Plan.from_sorties(mission, []), options)
    if options.dem is not None:
        from .export.items import check_dem

        check_dem(mission, options.dem)
    return keys, options


def cmd_plan(args: argparse.Namespace) -> int:
    options = _mission_options(args, base=_base_values(args.base) if args.base else None,
                               heights=_height_model(args))
    _check_solver_args(args)
    check_out_dir(args.out, OUTPUT_NAMES)
    text = read_text(args.targets)  # read once: the reader and the warnings share it
    mission = read_mission(args.targets, options, text=text)
    warn_hold_rounding(mission, str(args.targets))
    mission.check_feasible()  # an infeasible mission is reported alone
    _warn_assumed(mission, args, options.whole_fleet, text)
    plan_and_write(mission, args)
    return 0


def _warn_dose_without_flow(mission: Mission, args: argparse.Namespace) -> None:
    if args.spray_time is None and np.any(mission.dose) and not np.any(mission.spray_time):
        log.warning("doses are given but no flow rate: that is 0 s of spraying per target; "
                    "give --flow-rate L/min (spray time = dose / flow rate) or --spray-time")


def _warn_assumed(mission: Mission, args: argparse.Namespace, whole: bool, text: str) -> None:
    """Name the defaults a plain target file leaves to sprayplan (a mission JSON says them)."""
    _warn_dose_without_flow(mission, args)
    if Path(args.targets).suffix.lower() == ".json":
        return
    parts: list[str] = []
    if args.drones is None and not args.fleet:
        parts.append("1 drone")
    if args.speed is None and not whole:
        parts.append(f"a cruise speed of {mission.drones[0].speed:g} m/s")
    if (args.spray_time is None and args.flow_rate is None and not np.any(mission.spray_time)
            and not np.any(mission.dose)  # doses without a flow rate have their own warning
            and "spray_time" not in _header_fields(args.targets, text)):
        parts.append("0 s of spraying per target")
    if parts:
        said = parts[0] if len(parts) == 1 else ", ".join(parts[:-1]) + " and " + parts[-1]
        log.warning("assuming %s (set %s)", said, ", ".join(
            f for f, p in (("--drones", "drone"), ("--speed", "speed"),
                           ("--spray-time", "spraying")) if any(p in x for x in parts)))


def _header_fields(path: str, text: str) -> list[str]:
    """The lower-case column names of a CSV target file's ``text`` (none for other files)."""
    if Path(path).suffix.lower() != ".csv":
        return []
    from .io import csv_header

    return [c.lower() for c in csv_header(text)]


def cmd_demo(args: argparse.Namespace) -> int:
    from .demo import demo_mission, write_sample_inputs

    if args.write_inputs:
        check_out_dir(args.write_inputs, field=Option("write_inputs"))
        written = write_sample_inputs(args.write_inputs)
        if not args.quiet:
            print("wrote " + ", ".join(str(p) for p in written))
        return 0
    options = _mission_options(args)
    _check_solver_args(args)
    check_out_dir(args.out, OUTPUT_NAMES)
    if args.n < 1:
        raise InputError(f"n must be >= 1, got {args.n}", field=Option("n"))
    if args.area <= 0:
        raise InputError("area must be > 0", field=Option("area"))
    mission = demo_mission(
        n=args.n, seed=args.field_seed, area=args.area, relief=args.relief,
        drones=3 if args.drones is None else args.drones,
        speed=1.0 if args.speed is None else args.speed,
        spray_time=0.0 if args.spray_time is None else args.spray_time,
        endurance=args.endurance,
    )
    if args.base:
        mission = mission.replace(base=point(args.base, field=Option("base")))
    mission = apply(mission, options)
    warn_hold_rounding(mission, "mission")
    mission.check_feasible()  # an infeasible mission is reported alone
    _warn_dose_without_flow(mission, args)
    plan_and_write(mission, args)
    return 0


def cmd_presets(args: argparse.Namespace) -> int:
    """List the drone presets with their figures and sources."""
    for key, p in sorted(PRESETS.items()):
        d = p.drone
        print(f"{key}: {p.description}")
        print(f"    speed {d.speed:g} m/s, endurance {d.endurance:g} s, tank {d.tank:g} L, "
              f"swap time {d.swap_time:g} s")
        for src in p.sources:
            print(f"    source: {src}")
    return 0


def cmd_serve(args: argparse.Namespace) -> int:
    try:
        import uvicorn

        from .web import Limits, create_app, default_db_path
    except ImportError as e:
        raise SprayplanError(
            f"the web app needs the 'web' extra: pip install '.[web]' in a clone of sprayplan "
            f"({e})"
        ) from None
    if not 0 < args.port < 65536:
        raise InputError(f"port must be 1..65535, got {args.port}", field=Option("port"))
    if args.workers is not None and args.workers < 1:
        raise InputError(f"workers must be >= 1, got {args.workers}", field=Option("workers"))
    if args.max_targets is not None and args.max_targets < 1:
        raise InputError(f"max targets must be >= 1, got {args.max_targets}", field=Option("max_targets"))
    from .web.security import is_loopback, serve_token

    db = Path(args.db) if args.db else default_db_path()
    limits = Limits() if args.max_targets is None else Limits(max_targets=args.max_targets)
    loopback = is_loopback(args.host)
    token, generated = serve_token(args.token_file, needed=not loopback)
    app = create_app(db, workers=args.workers, limits=limits,
                     allowed_hosts=[] if loopback else None, token=token)
    shown = f"[{args.host}]" if ":" in args.host else args.host
    url = f"http://{shown}:{args.port}"
    print(f"sprayplan: serving {url}/ (database {db}); Ctrl-C stops", file=sys.stderr)
    if not loopback:
        print(f"sprayplan: WARNING: {args.host} is reachable from other machines, over plain "
              "HTTP: anyone on the network can see the traffic; every request needs the "
              "access token", file=sys.stderr)
    if token is not None:
        if generated:
            print(f"sprayplan: access token (shown once): {token}", file=sys.stderr)
        print(f"sprayplan: open {url}{app.state.tokens.login_url()} in your browser "
              "(works once)", file=sys.stderr)
    server = uvicorn.Server(uvicorn.Config(
        app, host=args.host, port=args.port, log_level="warning" if args.quiet else "info",
        timeout_graceful_shutdown=5,
    ))
    app.state.stopping = lambda: server.should_exit  # open event streams end on Ctrl-C
    app.state.live_feed = Path(args.live) if args.live else None  # the map's live view
    server.run()
    return 0


def cmd_experiment(args: argparse.Namespace) -> int:
    from .experiments.paper import VARIANTS, pick_variants, quick_variants, run_paper
    from .experiments.paper_report import console_table, write_all

    if args.seeds < 1:
        raise InputError(f"seeds must be >= 1, got {args.seeds}", field=Option("seeds"))
    if args.n < 1:
        raise InputError(f"n must be >= 1, got {args.n}", field=Option("n"))

    def on_run(done: int, total: int, run: Any) -> None:
        if not args.quiet:
            print(f"[{done:>3}/{total}] m={run.m} tau={run.tau:g} {run.variant:<19} seed {run.seed}"
                  f": makespan {run.makespan:8.2f} s, T_total {run.total:8.2f} s, "
                  f"{run.runtime:6.2f} s", file=sys.stderr)

    try:
        variants = pick_variants(args.methods.split(",")) if args.methods else VARIANTS
    except ValueError as e:
        raise InputError(str(e), field=Option("methods")) from None
    if args.quick:
        variants = quick_variants(variants)
    res = run_paper(seeds=args.seeds, n=args.n, jobs=args.jobs, variants=variants, on_run=on_run)
    command = "sprayplan experiment paper" + (f" --seeds {args.seeds}" if args.seeds != 5 else "")
    command += (f" --n {args.n}" if args.n != 163 else "") + (" --quick" if args.quick else "")
    command += f" --methods {args.methods}" if args.methods else ""
    written = write_all(res, args.out, command)
    if not args.quiet:
        print(console_table(res))
        print(f"wrote {', '.join(str(p) for p in written)} ({res.wall_time:.0f} s)")
    return 0


Command = Callable[[argparse.Namespace], int]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="sprayplan",
        description="Plan precision-spraying missions for several quadcopters.",
        epilog="Each command has its own options: sprayplan COMMAND --help (e.g. "
        "sprayplan plan --help).",
    )
    parser.add_argument("--version", action="version", version=f"sprayplan {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("plan", help="plan a mission from a target file",
                       description="Plan a mission from TARGETS (.csv, .json, .tsp, .geojson "
                       "or .kml).")
    p.add_argument("targets", help="target file: CSV (x,y,z[,id,spray_time], or a geo survey: "
                   "lat,lon or x,y with --crs; alt or ground_alt,height), mission JSON, TSPLIB, "
                   "GeoJSON or KML")
    add_mission_options(p)
    add_geo_options(p)
    add_solver_options(p)
    p.set_defaults(func=cmd_plan)

    p = sub.add_parser("demo", help="plan the built-in demo mission (163 trees on a hillside)",
                       description="Plan the built-in demo field: a seeded stand-in for the "
                       "source paper's field, 163 trees on 800 m² of hilly ground, flown by 3 "
                       "drones at 1 m/s from a base at its lower edge. Or write sample input "
                       "files (--write-inputs).")
    add_mission_options(p)
    g = p.add_argument_group("demo field")
    g.add_argument("--write-inputs", metavar="DIR",
                   help="write sample inputs (trees.csv, trees_semicolon.csv, trees_geo.csv, "
                   "mission.json, fleet.json, fleet.yaml, events.json) into DIR, plan nothing")
    g.add_argument("--n", type=int, default=163, help="number of trees (default 163)")
    g.add_argument("--area", type=_float, default=800.0, help="field area, m² (default 800)")
    g.add_argument("--relief", type=_float, default=6.0, help="relief, m (default 6)")
    g.add_argument("--field-seed", type=int, default=0, help="seed of the field (default 0)")
    add_solver_options(p, time_limit=5.0)
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser("serve", help="run the planning web app (HTTP API and map page)",
                       description="Serve the HTTP API and the map page (needs the 'web' extra)."
                       " WARNING: off loopback the server is reachable by other machines over "
                       "plain HTTP; it then requires an access token (generated and printed "
                       "once, or read from --token-file), sent as 'Authorization: Bearer TOKEN'"
                       " or as the cookie that the printed one-time login link sets.")
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1; "
                   "any other than a loopback address exposes the server and needs a token)")
    p.add_argument("--token-file", help="file holding the access token (at least 16 "
                   "characters); default off loopback: a new random token, printed once")
    p.add_argument("--port", type=int, default=8000, help="port (default 8000)")
    p.add_argument("--db", help="SQLite database file (default ~/.local/share/sprayplan/sprayplan.db)")
    p.add_argument("--workers", type=int, help="solver processes at once (default: cores - 1)")
    p.add_argument("--max-targets", type=int, help="targets per mission (default 3000)")
    p.add_argument("--quiet", "-q", action="store_true", help="log only warnings")
    p.add_argument("--live", metavar="LIVE.jsonl", help="show this flight live on the map "
                   "page: the live.jsonl that sprayplan fly writes in its --out folder")
    p.set_defaults(func=cmd_serve)

    p = sub.add_parser("presets", help="list the drone presets (figures and their sources)")
    p.set_defaults(func=cmd_presets)

    p = sub.add_parser("experiment", help="re-run the source paper's comparison (Tables I, II)",
                       description="Solve the paper's configurations with both of its methods.")
    p.add_argument("name", choices=["paper"], help="the experiment: paper = Tables I and II")
    p.add_argument("--seeds", type=int, default=5, help="seeds per configuration (default 5)")
    p.add_argument("--n", type=int, default=163, help="trees on the demo field (default 163)")
    p.add_argument("--jobs", type=int, default=1, help="parallel processes (default 1)")
    p.add_argument("--methods", help="comma-separated variants (default conventional,"
                   "hierarchical,hierarchical-exact; also hierarchical-cobyla, hierarchical-nm, "
                   "hierarchical-spread, hierarchical-spread-nm)")
    p.add_argument("--quick", action="store_true",
                   help="a tenth of the GA budgets: a smoke run, not a result")
    p.add_argument("--out", default="sprayplan-out/paper",
                   help="output folder (default sprayplan-out/paper)")
    p.add_argument("--quiet", "-q", action="store_true", help="print nothing but errors")
    p.set_defaults(func=cmd_experiment)

    p = sub.add_parser("simulate", help="fly a plan through failures, re-planning at each event",
                       description="Simulate PLAN.json (a sprayplan plan file) over time with "
                       "drone failures, faster battery drain and late joins; re-plan at every "
                       "event; or run a random fault campaign.")
    p.add_argument("plan", help="plan file (plan.json written by sprayplan plan/demo)")
    p.add_argument("--fail", action="append", default=[], metavar="DRONE@SECONDS",
                   help="drone DRONE fails at SECONDS (repeatable)")
    p.add_argument("--battery-factor", action="append", default=[],
                   metavar="DRONE=F[@SECONDS]",
                   help="from SECONDS (default 0) DRONE's battery drains F times as fast "
                   "(repeatable)")
    p.add_argument("--join", action="append", default=[], metavar="DRONE@SECONDS",
                   help="DRONE is absent at the start and joins at SECONDS (repeatable)")
    p.add_argument("--scenario", help="scenario JSON file (sprayplan.scenario/1: a list of "
                   "events {t, type: fail|battery|join, drone, factor})")
    p.add_argument("--campaign", type=int, metavar="N",
                   help="run N random fault scenarios instead (writes campaign.json)")
    p.add_argument("--seed", type=seed_arg, default=0,
                   help="seed of the campaign and re-plans")
    p.add_argument("--budget", type=_float,
                   help="re-plan latency budget in seconds (default 0.4; 0.05 in a campaign)")
    p.add_argument("--rounds", type=int,
                   help="ruin-and-recreate rounds per re-plan at most (default 200; 30 in a "
                   "campaign)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run the campaign on this Dask scheduler, in scenario chunks")
    p.add_argument("--workers", type=int, metavar="N",
                   help="run the campaign on a LocalCluster of N worker processes")
    p.add_argument("--out", default="sprayplan-out/sim",
                   help="output folder (default sprayplan-out/sim)")
    p.add_argument("--quiet", "-q", action="store_true", help="print nothing but errors")
    p.set_defaults(func=cmd_simulate)

    from .batch.cli import add_parsers as add_batch_parsers
    from .motion.cli import add_commands as add_motion_commands

    add_batch_parsers(sub)
    add_motion_commands(sub)
    from .live.cli import add_parser as add_fly_parser

    add_fly_parser(sub, _float)
    return parser


def cmd_simulate(args: argparse.Namespace) -> int:
    from .io import read_plan
    from .sim import campaign, check_history, simulate
    from .sim.events import check_events, parse_battery, parse_fail, parse_join, read_scenario
    from .sim.output import campaign_lines, coverage_line, event_lines

    if args.campaign is not None and args.campaign < 1:
        raise InputError(f"the campaign needs N >= 1 scenarios, got {args.campaign}",
                         field=Option("campaign"))
    if args.budget is not None and not args.budget > 0:
        raise InputError(f"budget must be > 0 seconds, got {args.budget:g}", field=Option("budget"))
    if args.rounds is not None and args.rounds < 0:
        raise InputError(f"rounds must be >= 0, got {args.rounds}", field=Option("rounds"))
    plan = read_plan(args.plan)
    m = plan.mission.m
    events = [parse_fail(s, m) for s in args.fail]
    events += [parse_battery(s, m) for s in args.battery_factor]
    events += [parse_join(s.replace("=", "@"), m) for s in args.join]
    if args.scenario:
        events += read_scenario(args.scenario, m)
    check_events(events)
    out = check_out_dir(args.out, formats.output_names(
        "campaign" if args.campaign is not None else "flight"))
    if args.campaign is not None:
        if events:
            raise InputError("a campaign draws its own events: drop --fail, --battery-factor, "
                             "--join and --scenario", field=Option("campaign"))
        budget = 0.05 if args.budget is None else args.budget
        rounds = 30 if args.rounds is None else args.rounds

        def tick(done: int, total: int) -> None:
            if not args.quiet and (done % max(1, total // 10) == 0 or done == total):
                print(f"  {done}/{total} scenarios", file=sys.stderr)

        if args.scheduler or args.workers:
            from .batch import dask_client
            from .batch.campaign import campaign_on_cluster

            with dask_client(args.scheduler, args.workers) as client:
                res = campaign_on_cluster(plan, args.campaign, args.seed, client, budget=budget,
                                          rounds=rounds, progress=tick)
        else:
            interrupt = Interrupt()
            warm_up(heights=plan.mission.heights is not None, simulator=True,
                    announce=lambda: _say(args, FIRST_RUN_MESSAGE))
            _say(args, f"running {args.campaign} fault scenarios; Ctrl-C stops and keeps "
                 "those run")
            with interrupt.catching(on_first=lambda: _say(
                    args, "stopping the campaign after this scenario (Ctrl-C again to abort)")):
                res = campaign(plan, args.campaign, args.seed, budget=budget, rounds=rounds,
                               progress=tick, stop=interrupt)
        formats.write_files(formats.Output(plan, campaign=res), ["campaign"], out)
        if not args.quiet:
            print("\n".join(campaign_lines(res)))
            print(f"wrote {out / 'campaign.json'}")
        if res.interrupted:
            print(f"sprayplan: interrupted; wrote the {res.scenarios} scenarios run so far to "
                  f"{out / 'campaign.json'}", file=sys.stderr)
            return 130
        return 0 if not (res.lost or res.doubled or res.violations) else 1
    budget = 0.4 if args.budget is None else args.budget
    rounds = 200 if args.rounds is None else args.rounds
    if events:  # re-plans happen: compile their kernels first, so latencies are real
        warm_up(heights=plan.mission.heights is not None, simulator=True,
                announce=lambda: _say(args, FIRST_RUN_MESSAGE))
    history = simulate(plan, events, budget=budget, rounds=rounds, seed=args.seed)
    report = check_history(history)
    with output_set(out) as tmp:
        written = formats.write_files(formats.Output(history.plan, history=history, report=report),
                                      [f.key for f in formats.of("flight")], tmp)
    files = [out / p.name for p in written]
    if not args.quiet:
        print("\n".join(event_lines(history) or ["no events: the plan flies as planned"]))
        print(coverage_line(history, report))
        for v in report.violations[:10]:
            print(f"  check: {v}")
        print("wrote " + ", ".join(str(f) for f in files))
    return 0 if report.ok else 1


class _StderrHandler(logging.Handler):
    """Writes to whatever sys.stderr is at the time (so captured streams work)."""

    def emit(self, record: logging.LogRecord) -> None:
        print(self.format(record), file=sys.stderr)


def _setup_logging() -> None:
    for h in [h for h in log.handlers if isinstance(h, _StderrHandler)]:
        log.removeHandler(h)
    handler = _StderrHandler()
    handler.setFormatter(logging.Formatter("sprayplan: %(levelname)s: %(message)s"))
    log.addHandler(handler)
    log.setLevel(logging.INFO)
    log.propagate = False


def main(argv: Sequence[str] | None = None) -> int:
    _setup_logging()
    parser = build_parser()
    args = parser.parse_args(argv)
    flags = _flags(parser)

    def flag(name: str) -> str:
        return flags.get(name, name)

    if getattr(args, "quiet", False):
        log.setLevel(logging.ERROR)
    try:
        code: int = args.func(args)
        return code
    except _Interrupted:
        return 130
    except PlanValidationError as e:
        print(f"sprayplan: internal error: {e}", file=sys.stderr)
        return 4
    except SprayplanError as e:  # bad input 2, an infeasible mission 3
        print(f"sprayplan: error: {e.describe(flag)}", file=sys.stderr)
        return 3 if isinstance(e, InfeasibleError) else 2
    except KeyboardInterrupt:
        print("sprayplan: interrupted; nothing written", file=sys.stderr)
        return 130
    except OSError as e:
        where = f"{e.filename}: " if e.filename else ""
        print(f"sprayplan: error: {where}{e.strerror or e}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
