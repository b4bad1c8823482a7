"""Fleet sizing: plan one field with many fleets (preset x drones x batteries per drone).

Each (preset, drones) fleet is planned once by the normal solver, as a batch job (so the
sweep runs on the cluster and resumes). Batteries do not change the plan, only how long
the drones wait on the ground: the plan's sorties are replayed with ``b`` batteries per drone,
each battery charged for ``charge_time`` seconds after it lands before it can fly again
(:func:`charged_timeline`). With enough batteries that wait never binds and the makespan
is the plan's.
"""

from __future__ import annotations

import argparse
import json
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import InputError, Option
from .manifest import PATH_OPTIONS, Job

# assumption, not a manufacturer figure: a fast charger brings a spraying-drone battery back
# in about ten minutes; give --charge-time for your charger
DEFAULT_CHARGE_TIME = 600.0
_FLEET_OPTIONS = {"drones", "preset", "fleet"}


def parse_duration(text: str, field: str = Option("deadline")) -> float:
    """Seconds from ``5400``, ``90s``, ``45min``, ``1.5h``, ``1h30m``, ``1:30`` (h:mm) or
    ``1:30:00``."""
    s = str(text).strip().lower().replace(" ", "")
    try:
        if re.fullmatch(r"\d+(\.\d+)?", s):
            v = float(s)
        elif re.fullmatch(r"\d+:\d{2}(:\d{2})?", s):
            parts = [int(p) for p in s.split(":")]
            v = parts[0] * 3600 + parts[1] * 60 + (parts[2] if len(parts) == 3 else 0)
        else:
            m = re.fullmatch(r"(?:(\d+(?:\.\d+)?)h)?(?:(\d+(?:\.\d+)?)(?:m|min))?"
                             r"(?:(\d+(?:\.\d+)?)s)?", s)
            if not m or not any(m.groups()):
                raise ValueError
            h, mi, se = (float(g) if g else 0.0 for g in m.groups())
            v = 3600 * h + 60 * mi + se
    except ValueError:
        raise InputError(f"cannot read {text!r} as a duration (e.g. 5400, 90min, 1h30m, "
                         "1:30)", field=field) from None
    if not math.isfinite(v) or v <= 0:
        raise InputError(f"a duration must be > 0, got {text!r}", field=field)
    return v


def parse_counts(text: str, field: str) -> list[int]:
    """``3`` -> [1, 2, 3]; ``2,4`` -> [2, 4]."""
    try:
        parts = [int(p) for p in str(text).split(",") if p.strip()]
    except ValueError:
        raise InputError(f"expected a count or comma-separated counts, got {text!r}",
                         field=field) from None
    if not parts or any(p < 1 for p in parts):
        raise InputError(f"counts must be >= 1, got {text!r}", field=field)
    return list(range(1, parts[0] + 1)) if len(parts) == 1 else sorted(set(parts))


def charged_timeline(sortie_times: Sequence[float], swap_time: float, batteries: int,
                     charge_time: float) -> float:
    """One drone's working time when it flies ``sortie_times`` in order with ``batteries``
    batteries used in turn, each needing ``charge_time`` after landing, and at least
    ``swap_time`` on the ground between two sorties."""
    if batteries < 1:
        raise ValueError("batteries must be >= 1")
    ready = [0.0] * batteries
    t = 0.0
    for j, d in enumerate(sortie_times):
        b = j % batteries
        start = max(ready[b], t + swap_time) if j else ready[b]
        t = start + d
        ready[b] = t + charge_time
    return t


@dataclass(frozen=True)
class FleetRow:
    preset: str
    drones: int
    batteries: int  # per drone
    makespan: float | None  # seconds, charging waits included
    plan_makespan: float | None  # the plan's, swaps only
    litres_per_hour: float | None
    cost: float | None
    meets: bool
    pareto: bool = False
    error: str | None = None

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def fleet_jobs(field: str, presets: Sequence[str], counts: Sequence[int],
               options: Sequence[tuple[str, Any]]) -> list[Job]:
    """One plan job per (preset, drone count), named ``<preset>-x<count>``."""
    from ..fleet import preset as get_preset

    for p in presets:
        get_preset(p)  # unknown names fail here, before any job runs
    return [Job(f"{p.lower()}-x{k}", field, tuple(sorted([*options, ("drones", str(k)),
                                                        ("preset", p.lower())])))
            for p in presets for k in counts]


def _pareto(rows: list[FleetRow]) -> list[FleetRow]:
    """Mark rows no other row beats on (size, makespan): size = cost when every row has one,
    else (drones, batteries per drone)."""
    ok = [r for r in rows if r.makespan is not None]
    use_cost = bool(ok) and all(r.cost is not None for r in ok)

    def size(r: FleetRow) -> tuple[float, ...]:
        return (r.cost,) if use_cost else (r.drones, r.drones * r.batteries)  # type: ignore

    out = []
    for r in rows:
        dominated = r.makespan is None or any(
            o is not r and all(a <= b for a, b in zip(size(o), size(r)))
            and o.makespan <= r.makespan  # type: ignore[operator]
            and (size(o) != size(r) or o.makespan < r.makespan)  # type: ignore[operator]
            for o in ok)
        out.append(FleetRow(**{**r.to_dict(), "pareto": not dominated}))
    return out


def smallest(rows: Sequence[FleetRow]) -> FleetRow | None:
    """The smallest fleet meeting the deadline: fewest drones, then fewest batteries, then
    lowest cost, then shortest makespan."""
    ok = [r for r in rows if r.meets]
    return min(ok, key=lambda r: (r.drones, r.batteries, r.cost if r.cost is not None else 0.0,
                                  r.makespan)) if ok else None


def read_prices(path: str) -> dict[str, dict[str, float]]:
    """Prices per preset: ``{"t40": {"drone": 25000, "battery": 1500}, ...}`` (JSON/YAML)."""
    from ..io import read_text
    from ..structured import load_data

    doc = load_data(read_text(path), path, "YAML price files")
    if not isinstance(doc, dict):
        raise InputError("expected {preset: {drone: price, battery: price}}", file=path)
    out: dict[str, dict[str, float]] = {}
    for k, v in doc.items():
        if not isinstance(v, dict) or not set(v) <= {"drone", "battery"}:
            raise InputError("each preset maps to {drone: price, battery: price}", file=path,
                             field=str(k))
        for f, x in v.items():
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not x >= 0:
                raise InputError(f"price must be a number >= 0, got {x!r}", file=path,
                                 field=f"{k}.{f}")
        out[str(k).lower()] = {f: float(x) for f, x in v.items()}
    return out


def fleet_rows(out: Path, jobs: Sequence[Job], batteries: Sequence[int], charge_time: float,
               deadline: float | None, prices: dict[str, dict[str, float]] | None = None,
               errors: dict[str, str] | None = None) -> list[FleetRow]:
    """The table: every planned fleet replayed with each battery count."""
    rows: list[FleetRow] = []
    for job in jobs:
        opts = dict(job.options)
        preset, k = str(opts["preset"]), int(opts["drones"])
        path = out / job.id / "plan.json"
        if not path.exists():
            for b in batteries:
                rows.append(FleetRow(preset, k, b, None, None, None, None, False,
                                     error=(errors or {}).get(job.id, "no plan")))
            continue
        doc = json.loads(path.read_text(encoding="utf-8"))
        litres = float(sum(doc["mission"].get("dose", []) or [0.0]))
        plan_ms = float(doc["metrics"]["makespan"])
        for b in batteries:
            ms = max([charged_timeline(d.get("sortie_times", []), float(d.get("swap_time", 0.0)),
                                       b, charge_time) for d in doc["drones"]] or [0.0])
            price = (prices or {}).get(preset)
            cost = None if price is None else k * (price.get("drone", 0.0)
                                                   + b * price.get("battery", 0.0))
            lph = litres / (ms / 3600.0) if ms > 0 and litres > 0 else None
            rows.append(FleetRow(preset, k, b, ms, plan_ms, lph, cost,
                                 deadline is None or ms <= deadline))
    return _pareto(rows)


def table_lines(rows: Sequence[FleetRow], deadline: float | None) -> list[str]:
    best = smallest(rows) if deadline is not None else None
    has_cost = any(r.cost is not None for r in rows)
    head = (f"{'preset':<10} {'drones':>6} {'batt':>5} {'makespan':>10} {'L/h':>8}"
            + (f" {'cost':>10}" if has_cost else "") + "  ")
    lines = [head + "notes"]
    for r in rows:
        if r.makespan is None:
            lines.append(f"{r.preset:<10} {r.drones:>6} {r.batteries:>5}  failed: {r.error}")
            continue
        mins, secs = divmod(r.makespan, 60)
        notes = []
        if r.pareto:
            notes.append("pareto")
        if deadline is not None:
            notes.append("meets deadline" if r.meets else "late")
        if r is best:
            notes.append("<- smallest fleet that meets the deadline")
        lph = "-" if r.litres_per_hour is None else f"{r.litres_per_hour:.1f}"
        cost = (f" {r.cost:>10.0f}" if r.cost is not None else f" {'-':>10}") if has_cost else ""
        lines.append(f"{r.preset:<10} {r.drones:>6} {r.batteries:>5} {int(mins):>4}:{secs:05.2f} "
                     f"{lph:>8}{cost}  {', '.join(notes)}")
    if deadline is not None and best is None:
        lines.append("no fleet in the sweep meets the deadline")
    return lines


def write_plot(rows: Sequence[FleetRow], path: Path, deadline: float | None) -> Path:
    """Makespan against the number of drones: one line per preset (and battery count)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..io import atomic

    fig, ax = plt.subplots(figsize=(7, 4.5))
    keys = sorted({(r.preset, r.batteries) for r in rows})
    for preset, b in keys:
        pts = sorted((r.drones, r.makespan / 60) for r in rows
                     if r.preset == preset and r.batteries == b and r.makespan is not None)
        if pts:
            ax.plot(*zip(*pts), marker="o", label=f"{preset}, {b} batter{'y' if b == 1 else 'ies'}"
                    " per drone")
    if deadline is not None:
        ax.axhline(deadline / 60, color="k", ls="--", lw=1, label="deadline")
    ax.set_xlabel("drones")
    ax.set_ylabel("makespan (min)")
    ax.set_title("Fleet size against mission time")
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    with atomic.atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=120)
    plt.close(fig)
    return path


def add_parser(sub: Any) -> None:
    from ..cli import add_geo_options, add_mission_options, add_solver_options
    from .cli import add_cluster_options

    p = sub.add_parser(
        "fleet-size", help="which fleet finishes a field in time: sweep presets, drones and "
        "batteries", description="Plan FIELD with every fleet of the sweep (each preset x 1.."
        "--max-drones drones x each battery count), replay each plan's sorties with battery "
        "charging, and print the table: makespan, litres per hour, cost, the Pareto fleets "
        "and the smallest fleet that meets --deadline. Other options are as for 'plan'.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("field", help="the field: any file 'sprayplan plan' reads")
    g = p.add_argument_group("sweep")
    g.add_argument("--presets", default="t40,t20p", help="comma-separated drone presets")
    g.add_argument("--max-drones", type=int, default=4, help="sweep 1..K drones")
    g.add_argument("--batteries", default="1,2,3",
                   help="batteries per drone: B (1..B) or a comma-separated list")
    g.add_argument("--charge-time", type=float, default=DEFAULT_CHARGE_TIME,
                   help="seconds to charge one battery (an assumption by default: give "
                   "your charger's)")
    g.add_argument("--deadline", help="the time the field must be done in: 5400, 90min, "
                   "1h30m or 1:30")
    g.add_argument("--prices", help="JSON/YAML {preset: {drone: price, battery: price}} for "
                   "the cost column")
    g.add_argument("--out", default="sprayplan-out/fleet-size", help="output folder")
    g.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    g.add_argument("--quiet", "-q", action="store_true", help="print nothing but errors")
    add_cluster_options(p)
    # the plan options, less those that set the fleet or the output
    plan = argparse.ArgumentParser(add_help=False)
    add_mission_options(plan)
    add_geo_options(plan)
    add_solver_options(plan)
    taken = {s for a in p._actions for s in a.option_strings}
    for action in plan._actions:
        if action.dest in _FLEET_OPTIONS or any(s in taken for s in action.option_strings):
            continue
        p._add_action(action)
    p.set_defaults(func=cmd_fleet_size, _plan_dests=[a.dest for a in plan._actions
                                                      if a.dest not in _FLEET_OPTIONS
                                                      and a.option_strings])


def _passthrough(args: argparse.Namespace) -> list[tuple[str, Any]]:
    from .manifest import RESERVED, plan_options

    known = plan_options()
    opts = []
    for dest in args._plan_dests:
        if dest in RESERVED or dest not in known:
            continue
        v = getattr(args, dest, None)
        default = known[dest].default
        if v is None or v is False or v == default:
            continue
        if dest in PATH_OPTIONS:
            v = str(Path(v).resolve())
        opts.append((dest, "true" if v is True else v))
    return opts


def cmd_fleet_size(args: argparse.Namespace) -> int:
    import sys

    from ..fleet import preset as get_preset
    from ..io import atomic
    from .cli import JobBar, _started
    from .runner import run

    presets = [p.strip().lower() for p in args.presets.split(",") if p.strip()]
    if not presets:
        raise InputError("give at least one preset", field=Option("presets"))
    for p in presets:
        try:
            get_preset(p)
        except InputError as e:
            raise InputError(str(e).split(": ", 1)[-1], field=Option("presets")) from None
    if args.max_drones < 1:
        raise InputError(f"max drones must be >= 1, got {args.max_drones}", field=Option("max_drones"))
    if not args.charge_time >= 0 or not math.isfinite(args.charge_time):
        raise InputError("charge time must be a number >= 0", field=Option("charge_time"))
    batteries = parse_counts(args.batteries, Option("batteries"))
    deadline = parse_duration(args.deadline) if args.deadline else None
    prices = read_prices(args.prices) if args.prices else None
    field = str(Path(args.field).resolve())
    jobs = fleet_jobs(field, presets, range(1, args.max_drones + 1), _passthrough(args))
    out = Path(args.out)
    bar = JobBar(enabled=not (args.no_progress or args.quiet), desc="fleets")
    try:
        res = run(jobs, out, scheduler=args.scheduler, workers=args.workers, serial=args.serial,
                  progress=bar, on_start=_started(args.quiet))
    finally:
        bar.close()
    rows = fleet_rows(out, jobs, batteries, args.charge_time, deadline, prices,
                      {r.id: r.error or "" for r in res.failed})
    atomic.write_text(out / "fleet-size.json", json.dumps({
        "format": "sprayplan.fleet-size/1", "field": field, "deadline": deadline,
        "charge_time": args.charge_time, "rows": [r.to_dict() for r in rows],
        "smallest": None if smallest(rows) is None or deadline is None
        else smallest(rows).to_dict()}, indent=1) + "\n")  # type: ignore[union-attr]
    plot = write_plot(rows, out / "fleet-size.png", deadline)
    if not args.quiet:
        print("\n".join(table_lines(rows, deadline)))
        print(f"wrote {out / 'fleet-size.json'}, {plot}")
    if res.interrupted:
        print("sprayplan: interrupted; run again to resume", file=sys.stderr)
        return 130
    return 0
