"""Batch manifests: one ``sprayplan plan`` job per row, from a CSV or YAML file.

Columns (CSV) or keys (YAML) are the ``sprayplan plan`` option names with underscores and
no dashes (``drones``, ``spray_time``, ``time_limit``, ...), plus ``mission`` for the input
file and an optional ``id``. Relative paths are relative to the manifest's folder. A YAML
manifest is a list of rows, or ``{defaults: {...}, jobs: [...]}``; a YAML value that is a
list is a sweep: the row expands into the product of its lists.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import io
import itertools
import json
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

from ..errors import InputError

# options the batch sets itself, so a manifest may not
RESERVED = frozenset({"out", "quiet", "no_progress", "json", "dry_run", "help"})
# options whose value is a file path (resolved against the manifest's folder)
PATH_OPTIONS = frozenset({"mission", "fleet", "vehicle_params", "dem", "scenario", "params"})
_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,99}$")


@lru_cache(maxsize=1)
def plan_options() -> dict[str, argparse.Action]:
    """The ``sprayplan plan`` options by dest name (from the CLI's own parser)."""
    from ..cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    plan = sub.choices["plan"]
    return {a.dest: a for a in plan._actions if a.option_strings and a.dest not in RESERVED}


@dataclass(frozen=True)
class Job:
    """One planning job: ``sprayplan plan MISSION --option value ...`` into ``out/<id>/``.

    ``options`` maps plan option names (underscored) to values, as strings or lists of
    strings for repeatable options; paths are absolute.
    """

    id: str
    mission: str
    options: tuple[tuple[str, Any], ...] = ()
    row: int | None = None  # the manifest row (1-based, header = row 1), for messages

    @property
    def inputs(self) -> dict[str, Any]:
        return {"mission": self.mission, **dict(self.options)}

    def argv(self, out: str | Path) -> list[str]:
        """The ``sprayplan`` command line of this job, writing into ``out``."""
        actions = plan_options()
        argv = ["plan", self.mission]
        for name, value in self.options:
            action = actions[name]
            flag = max(action.option_strings, key=len)
            if action.nargs == 0:  # store_true / store_false
                if _truth(value, name):
                    argv.append(flag)
                continue
            for v in value if isinstance(value, list) else [value]:
                argv += [flag, str(v)]
        return [*argv, "--out", str(out), "--quiet", "--no-progress"]


def _truth(value: Any, name: str) -> bool:
    s = str(value).strip().lower()
    if s in ("1", "true", "yes", "on"):
        return True
    if s in ("", "0", "false", "no", "off"):
        return False
    raise InputError(f"{name} is a flag: give true or false, got {value!r}", field=name)


def _scalar(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float) and v.is_integer():
        return repr(v)
    return str(v)


def _job_id(inputs: Mapping[str, Any]) -> str:
    key = json.dumps(inputs, sort_keys=True, separators=(",", ":"))
    stem = re.sub(r"[^A-Za-z0-9._-]+", "-", Path(str(inputs["mission"])).stem)[:40] or "job"
    return f"{stem}-{hashlib.sha256(key.encode()).hexdigest()[:10]}"


def build_jobs(rows: Sequence[tuple[int | None, Mapping[str, Any]]], base_dir: Path,
               file: str | None = None) -> list[Job]:
    """Jobs from (row number, {column: value}) pairs; sweeps already expanded."""
    actions = plan_options()
    jobs: list[Job] = []
    seen: dict[str, int | None] = {}
    for row, raw in rows:
        values = {str(k).strip(): v for k, v in raw.items()
                  if v is not None and str(v).strip() != ""}
        jid = values.pop("id", None)
        if "mission" not in values:
            raise InputError("missing the mission file", file=file, row=row, field="mission")
        opts: list[tuple[str, Any]] = []
        for name, value in values.items():
            if name in RESERVED:
                raise InputError(f"{name} is set by the batch itself; drop the column",
                                 file=file, row=row, field=name)
            if name != "mission" and name not in actions:
                raise InputError(f"unknown column {name!r}: not a 'sprayplan plan' option "
                                 "(use the option names with underscores, e.g. spray_time)",
                                 file=file, row=row, field=name)
            v: Any = [_scalar(x) for x in value] if isinstance(value, list) else _scalar(value)
            if name in PATH_OPTIONS:
                v = [str((base_dir / x).resolve()) for x in v] if isinstance(v, list) \
                    else str((base_dir / v).resolve())
            if name != "mission":
                action = actions[name]
                if isinstance(v, list) and not isinstance(action, argparse._AppendAction):
                    raise InputError(f"{name} takes one value", file=file, row=row, field=name)
                if action.nargs == 0:
                    _truth(v, name)
                opts.append((name, v))
        mission = values["mission"]
        mission = str((base_dir / _scalar(mission)).resolve())
        opts.sort()
        inputs = {"mission": mission, **dict(opts)}
        if jid is None:
            jid = _job_id(inputs)
        else:
            jid = _scalar(jid)
            if not _ID.match(jid):
                raise InputError(f"job id {jid!r} must be letters, digits, '.', '_' or '-' "
                                 "(at most 100)", file=file, row=row, field="id")
        if jid in seen:
            other = seen[jid]
            raise InputError(f"job {jid!r} appears twice (also row {other})" if other else
                             f"job {jid!r} appears twice", file=file, row=row, field="id")
        seen[jid] = row
        jobs.append(Job(jid, mission, tuple(opts), row))
    return jobs


def _expand(row: Mapping[str, Any]) -> list[dict[str, Any]]:
    """A YAML row with list values -> the product of those lists (repeatable options keep
    a list of lists as one sweep over lists)."""
    keys = list(row)
    choices = [row[k] if isinstance(row[k], list) else [row[k]] for k in keys]
    for k, c in zip(keys, choices):
        if not c:
            raise InputError(f"{k}: an empty list sweeps over nothing", field=k)
    return [dict(zip(keys, combo)) for combo in itertools.product(*choices)]


def parse_manifest_csv(text: str, file: str | None = None,
                       base_dir: Path | None = None) -> list[Job]:
    """Jobs from a CSV manifest (one job per row; ``;`` or tab delimiters are sniffed)."""
    sample = text[:4096]
    try:
        dialect: Any = csv.Sniffer().sniff(sample, delimiters=",;\t")
    except csv.Error:
        dialect = csv.excel
    reader = csv.DictReader(io.StringIO(text), dialect=dialect)
    if not reader.fieldnames:
        raise InputError("the manifest is empty", file=file, row=1)
    rows: list[tuple[int | None, Mapping[str, Any]]] = []
    for i, rec in enumerate(reader):
        if None in rec:
            raise InputError("more cells than header columns", file=file, row=i + 2)
        if all(v is None or not str(v).strip() for v in rec.values()):
            continue
        rows.append((i + 2, rec))
    if not rows:
        raise InputError("the manifest has no jobs", file=file, row=2)
    return build_jobs(rows, base_dir or Path.cwd(), file)


def parse_manifest_yaml(text: str, file: str | None = None,
                        base_dir: Path | None = None) -> list[Job]:
    """Jobs from a YAML manifest: a list of rows or {defaults: {...}, jobs: [...]}."""
    from ..structured import load_yaml

    doc = load_yaml(text, file, "YAML manifests")
    defaults: dict[str, Any] = {}
    if isinstance(doc, dict):
        defaults = doc.get("defaults") or {}
        if not isinstance(defaults, dict):
            raise InputError("defaults must be a mapping", file=file, field="defaults")
        unknown = set(doc) - {"defaults", "jobs"}
        if unknown:
            raise InputError(f"unknown key {sorted(unknown)[0]!r} (expected defaults, jobs)",
                             file=file, field=sorted(unknown)[0])
        doc = doc.get("jobs")
    if not isinstance(doc, list) or not doc:
        raise InputError("expected a list of jobs", file=file, field="jobs")
    rows: list[tuple[int | None, Mapping[str, Any]]] = []
    for i, entry in enumerate(doc):
        if not isinstance(entry, dict):
            raise InputError(f"job {i + 1} must be a mapping of option: value", file=file,
                             field=f"jobs[{i + 1}]")
        merged = {**defaults, **entry}
        expanded = _expand(merged)
        if "id" in merged and len(expanded) > 1:
            raise InputError("a sweep row cannot have one id for several jobs", file=file,
                             field=f"jobs[{i + 1}].id")
        rows += [(i + 1, r) for r in expanded]
    return build_jobs(rows, base_dir or Path.cwd(), file)


def read_manifest(path: str | Path) -> list[Job]:
    """Jobs from a manifest file (.csv/.tsv, or .yaml/.yml)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8-sig")
    except OSError as e:
        raise InputError(f"cannot read the manifest: {e.strerror or e}", file=str(p)) from None
    except UnicodeDecodeError:
        raise InputError("the manifest is not UTF-8 text", file=str(p)) from None
    base = p.resolve().parent
    if p.suffix.lower() in (".yaml", ".yml"):
        return parse_manifest_yaml(text, str(p), base)
    if p.suffix.lower() in (".csv", ".tsv", ".txt"):
        return parse_manifest_csv(text, str(p), base)
    raise InputError("a manifest is .csv, .tsv, .yaml or .yml", file=str(p))
