"""Every file sprayplan writes, in one registry.

A :class:`Format` is a key, a label, a file name, the suffix and media type of its download,
and a function that renders it to bytes: from a whole plan (``plan.json``, ``plan.csv``,
``routes.png``, ``plan.geojson``, ``plan.kml``), from one sortie of it (QGroundControl
``.plan`` and MAVLink ``.waypoints`` files, ``droneK_sortieS`` + suffix), from a simulated
or flown run (``timeline.json`` and its figures), or from a fault campaign
(``campaign.json``). ``sprayplan plan`` writes the plan formats it always writes plus those
``--export`` names, ``sprayplan simulate`` the flight formats (with ``--campaign``, the
campaign's), ``sprayplan fly`` the timeline, and the web app offers every plan format as a
download and all of them as one zip: all of them iterate :data:`FORMATS`. Adding a format is
one :func:`register` call.
"""

from __future__ import annotations

import csv
import io
import json
import os
import re
import threading
import zipfile
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from .errors import InputError, Option, SprayplanError
from .io import atomic
from .plan import Plan

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from .export.items import ExportOptions, SortieMission
    from .sim.campaign import CampaignResult
    from .sim.check import HistoryReport
    from .sim.engine import History

Subject = Literal["plan", "flight", "campaign"]


@dataclass
class Output:
    """What the formats render from, and how.

    Parameters
    ----------
    plan : Plan
        The plan (for flight formats, the plan that was flown).
    solver : dict, optional
        How the plan was made (method, seed, runtime, ...), recorded in ``plan.json``.
    options : ExportOptions, optional
        The flight-software export options (defaults when None).
    title : str, optional
        The route map's title (the mission's name when None).
    dpi : int
        The resolution of the figures.
    safe_cells : bool
        Make every CSV cell one a spreadsheet will not run as a formula (downloads).
    history, report : optional
        The simulated or flown run and its check, for the flight formats.
    campaign : CampaignResult, optional
        A fault campaign's figures, for the campaign format.
    """

    plan: Plan
    solver: dict[str, Any] | None = None
    options: ExportOptions | None = None
    title: str | None = None
    dpi: int = 110
    safe_cells: bool = False
    history: History | None = None
    report: HistoryReport | None = None
    campaign: CampaignResult | None = None

    @cached_property
    def export_options(self) -> ExportOptions:
        from .export.items import ExportOptions

        return self.options or ExportOptions()

    @cached_property
    def missions(self) -> list[SortieMission]:
        """Every sortie's mission items, checked (capacity, clearance) once for all formats."""
        from .export.items import plan_missions
        from .validate import validate

        validate(self.plan)
        return plan_missions(self.plan, self.export_options)


@dataclass(frozen=True)
class Format:
    """One output format.

    Parameters
    ----------
    key : str
        Its name (``--export`` values, the web's ``/exports/{key}``).
    label : str
        What a person reads in a list of downloads.
    name : str
        The file written: a whole name (``plan.json``), or for a per-sortie format the
        suffix after ``droneK_sortieS`` (``.plan``).
    suffix : str
        The download's suffix after its stem (``trees_plan3`` + ``.csv``); per-sortie
        formats download as a zip of their files.
    media_type : str
        The download's media type.
    render : callable
        ``render(output) -> bytes``, or with ``per_sortie``
        ``render(output, sortie_mission) -> bytes``.
    per_sortie : bool
        One file per drone and sortie.
    needs_geo : bool
        A flight-software format: only for a geo-referenced mission.
    subject : {"plan", "flight", "campaign"}
        What it renders: a plan, a simulated or flown run (``output.history``), or a fault
        campaign (``output.campaign``).
    read : callable, optional
        ``read(path)``: the reader of the files it writes, where sprayplan has one.
    """

    key: str
    label: str
    name: str
    suffix: str
    media_type: str
    render: Callable[..., bytes]
    per_sortie: bool = False
    needs_geo: bool = False
    subject: Subject = "plan"
    read: Callable[[str | os.PathLike[str]], Any] | None = field(default=None, compare=False)

    def files(self, output: Output) -> list[tuple[str, bytes]]:
        """The files of this format: (name, content) pairs."""
        if not self.per_sortie:
            return [(self.name, self.render(output))]
        return [(f"{sortie_stem(sm)}{self.name}", self.render(output, sm))
                for sm in output.missions]

    def download(self, output: Output) -> bytes:
        """The one download: the file, or a zip of the per-sortie files."""
        if not self.per_sortie:
            return self.render(output)
        return _zip(self.files(output))


FORMATS: dict[str, Format] = {}


def register(fmt: Format) -> Format:
    """Add a format to :data:`FORMATS` (its key must be an identifier, and not ``zip``)."""
    if fmt.key == "zip" or not fmt.key.isidentifier():
        raise ValueError(f"bad format key {fmt.key!r}")
    FORMATS[fmt.key] = fmt
    return fmt


def of(subject: Subject, *, geo: bool | None = None) -> list[Format]:
    """The registered formats of a subject, in registration order (``geo``: only those that
    need, or only those that do not need, a geo-referenced mission)."""
    return [f for f in FORMATS.values()
            if f.subject == subject and (geo is None or f.needs_geo == geo)]


def sortie_stem(sm: SortieMission) -> str:
    """``droneK_sortieS`` (from 1): the stem of a sortie's files."""
    return f"drone{sm.drone + 1}_sortie{sm.sortie + 1}"


def export_keys() -> tuple[str, ...]:
    """The flight-software formats ``--export`` chooses from."""
    return tuple(f.key for f in of("plan", geo=True))


def parse_formats(text: str) -> list[str]:
    """'qgc,wpl' to ["qgc", "wpl"] ("all" = every flight-software format).

    Raises
    ------
    InputError
        On a name that is not one of :func:`export_keys`.
    """
    keys = export_keys()
    out: list[str] = []
    for f in (p.strip().lower() for p in text.split(",")):
        if not f:
            continue
        if f == "all":
            return list(keys)
        if f not in keys:
            raise InputError(f"unknown export format {f!r} (choose from {', '.join(keys)})",
                             field=Option("export"))
        if f not in out:
            out.append(f)
    return out


def output_names(subject: Subject) -> list[str]:
    """The files every run writes for a subject (the formats that need no geo reference)."""
    return [f.name for f in of(subject, geo=False)]


def render_files(output: Output, keys: Sequence[str]) -> list[tuple[str, bytes]]:
    """The files of the formats ``keys``, in registry order; the per-sortie formats come
    first, interleaved sortie by sortie (``drone1_sortie1.plan``,
    ``drone1_sortie1.waypoints``, ``drone1_sortie2.plan``, ...)."""
    chosen = [f for f in FORMATS.values() if f.key in keys]
    per = [f for f in chosen if f.per_sortie]
    files = [(f"{sortie_stem(sm)}{f.name}", f.render(output, sm))
             for sm in (output.missions if per else []) for f in per]
    return files + [(f.name, f.render(output)) for f in chosen if not f.per_sortie]


def write_files(output: Output, keys: Sequence[str], folder: str | os.PathLike[str]) -> list[Path]:
    """Validate the plan, render every file of the formats ``keys``, then write each
    atomically into ``folder``; the paths written, in :func:`render_files` order."""
    from .validate import validate

    if keys:
        validate(output.plan)
    files = render_files(output, keys)
    return [atomic.write_bytes(Path(folder) / name, data) for name, data in files]


def write_exports(plan: Plan, out_dir: str | os.PathLike[str], keys: Sequence[str],
                  options: ExportOptions | None = None) -> list[Path]:
    """Validate the plan, then write the flight-software formats ``keys`` into ``out_dir``.

    Parameters
    ----------
    plan : Plan
        A plan of a geo-referenced mission.
    out_dir : path
        The folder (made if missing).
    keys : sequence of str
        Some of :func:`export_keys`.
    options : ExportOptions, optional
        Firmware, frame, sprayer, clearance and capacity options.

    Returns
    -------
    list of Path
        The files written.

    Raises
    ------
    InfeasibleError
        When a sortie cannot be stored or flown safely; nothing is written then.
    """
    return write_files(Output(plan, options=options), keys, out_dir)


def zip_all(output: Output, stem: str) -> bytes:
    """Every plan format in one zip (``stem`` + each download suffix); a format that cannot
    be made for this plan is listed in SKIPPED.txt with the reason."""
    files, skipped = [], []
    for fmt in of("plan"):
        try:
            files.append((stem + fmt.suffix, fmt.download(output)))
        except SprayplanError as e:
            skipped.append(f"{stem}{fmt.suffix}: {e}")
    if skipped:
        files.append(("SKIPPED.txt", ("\n".join(skipped) + "\n").encode()))
    return _zip(files)


def _zip(files: Iterable[tuple[str, bytes | str]]) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as z:
        for name, data in files:
            z.writestr(name, data)
    return buf.getvalue()


_plot_lock = threading.Lock()  # pyplot keeps global state


def _png(make: Callable[[], Figure], dpi: int) -> bytes:
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    with _plot_lock:
        fig = make()
        try:
            fig.savefig(buf, format="png", dpi=dpi)
        finally:
            plt.close(fig)
    return buf.getvalue()


def _json(doc: Any, indent: int = 1) -> bytes:
    return (json.dumps(doc, indent=indent) + "\n").encode()


# the plan -------------------------------------------------------------------------------------
def _plan_json(o: Output) -> bytes:
    from .io import plan_to_dict

    return _json(plan_to_dict(o.plan, o.solver))


def _plan_csv(o: Output) -> bytes:
    from .io import plan_to_csv

    text = plan_to_csv(o.plan)
    return (safe_csv(text) if o.safe_cells else text).encode()


def _routes_png(o: Output) -> bytes:
    from .plot import route_figure

    return _png(lambda: route_figure(o.plan, o.title), o.dpi)


_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")


def safe_cell(cell: str) -> str:
    """A cell a spreadsheet will not run as a formula: text starting with = + - @ (or a tab
    or carriage return) gets a leading apostrophe; numbers such as -8.5 are left alone."""
    if cell[:1] in ("=", "+", "-", "@", "\t", "\r") and not _NUMBER.fullmatch(cell):
        return "'" + cell
    return cell


def safe_csv(text: str) -> str:
    """CSV text with every cell made safe, and those that were changed quoted."""
    buf = io.StringIO()
    for row in csv.reader(io.StringIO(text)):
        cells = []
        for c in row:
            s = safe_cell(c)
            if s != c or any(ch in s for ch in ',"\n\r'):
                s = '"' + s.replace('"', '""') + '"'
            cells.append(s)
        buf.write(",".join(cells) + "\n")
    return buf.getvalue()


def _read_plan(path: str | os.PathLike[str]) -> Plan:
    from .io import read_plan

    return read_plan(path)


register(Format("json", "Plan JSON", "plan.json", ".json", "application/json", _plan_json,
                read=_read_plan))
register(Format("csv", "Plan CSV (one row per spray)", "plan.csv", ".csv", "text/csv",
                _plan_csv))
register(Format("png", "Route map (PNG)", "routes.png", "_routes.png", "image/png", _routes_png))


# flight software: per sortie, and the whole plan on a map --------------------------------------
def _qgc(o: Output, sm: SortieMission) -> bytes:
    from .export.qgc import plan_dict

    return _json(plan_dict(sm, o.export_options), indent=2)


def _wpl(o: Output, sm: SortieMission) -> bytes:
    from .export.wpl import waypoint_loader, wpl_text

    return wpl_text(waypoint_loader(sm)).encode()


def _geojson(o: Output) -> bytes:
    from .export.geojson import plan_geojson

    return _json(plan_geojson(o.plan, o.missions))


def _kml(o: Output) -> bytes:
    from .export.kml import plan_kml

    return plan_kml(o.plan, o.missions).encode()


register(Format("qgc", "QGroundControl missions (.plan per sortie, zip)", ".plan", "_qgc.zip",
                "application/zip", _qgc, per_sortie=True, needs_geo=True))
register(Format("wpl", "MAVLink waypoints (QGC WPL 110 per sortie, zip)", ".waypoints",
                "_waypoints.zip", "application/zip", _wpl, per_sortie=True, needs_geo=True))
register(Format("geojson", "GeoJSON (routes and targets)", "plan.geojson", ".geojson",
                "application/geo+json", _geojson, needs_geo=True))
register(Format("kml", "KML (routes and targets)", "plan.kml", ".kml",
                "application/vnd.google-earth.kml+xml", _kml, needs_geo=True))


# a simulated or flown run ---------------------------------------------------------------------
def _history(o: Output) -> History:
    if o.history is None:
        raise ValueError("a flight format needs output.history")
    return o.history


def _timeline(o: Output) -> bytes:
    from .sim.output import timeline_dict

    return _json(timeline_dict(_history(o), o.report))


def _gantt_png(o: Output) -> bytes:
    from .sim.output import gantt_figure

    return _png(lambda: gantt_figure(_history(o)), o.dpi)


def _flown_png(o: Output) -> bytes:
    from .sim.output import map_figure

    return _png(lambda: map_figure(_history(o)), o.dpi)


register(Format("timeline", "Timeline JSON (sprayplan.timeline/1)", "timeline.json", ".json",
                "application/json", _timeline, subject="flight"))
register(Format("timeline_png", "Timeline (Gantt chart, PNG)", "timeline.png", "_timeline.png",
                "image/png", _gantt_png, subject="flight"))
register(Format("flown_png", "Flown routes (PNG)", "routes.png", "_flown.png", "image/png",
                _flown_png, subject="flight"))


# a fault campaign ----------------------------------------------------------------------------
def _campaign(o: Output) -> bytes:
    if o.campaign is None:
        raise ValueError("the campaign format needs output.campaign")
    return _json(o.campaign.to_dict())


register(Format("campaign", "Fault campaign (JSON)", "campaign.json", ".json", "application/json",
                _campaign, subject="campaign"))


__all__ = [
    "FORMATS",
    "Format",
    "Output",
    "export_keys",
    "of",
    "output_names",
    "parse_formats",
    "register",
    "render_files",
    "safe_cell",
    "safe_csv",
    "sortie_stem",
    "write_exports",
    "write_files",
    "zip_all",
]
