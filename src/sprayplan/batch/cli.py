"""The ``sprayplan batch`` and ``sprayplan fleet-size`` commands (thin: see runner.py,
fleetsize.py)."""

from __future__ import annotations

import argparse
import csv
import io
import sys
from pathlib import Path
from typing import Any

from ..io import atomic
from .table import COLUMNS, Row


def add_cluster_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("cluster")
    g.add_argument("--scheduler", metavar="ADDRESS",
                   help="a running Dask scheduler, e.g. tcp://10.0.0.5:8786 (default: start a "
                   "LocalCluster on this machine)")
    g.add_argument("--workers", type=int, metavar="N",
                   help="LocalCluster worker processes, one thread each (default: one per core)")
    g.add_argument("--serial", action="store_true",
                   help="run the jobs one by one in this process, without Dask")


def add_parsers(sub: Any) -> None:
    p = sub.add_parser(
        "batch", help="plan many missions from a manifest, on a Dask cluster",
        description="Run one 'sprayplan plan' job per manifest row (CSV or YAML; columns are "
        "the plan options with underscores, plus 'mission' for the input file and an "
        "optional 'id'; a YAML list value sweeps). Each job writes DIR/<job-id>/; every "
        "finished job is recorded in DIR/results.sqlite at once, and a re-run skips them.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("manifest", help="manifest file: .csv/.tsv or .yaml/.yml")
    p.add_argument("--out", required=True, help="output folder (the results table and one "
                   "folder per job)")
    add_cluster_options(p)
    p.add_argument("--retry-failed", action="store_true",
                   help="run again the jobs recorded as failed")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    p.add_argument("--quiet", "-q", action="store_true", help="print nothing but errors")
    p.set_defaults(func=cmd_batch)

    from .fleetsize import add_parser

    add_parser(sub)


class JobBar:
    """A tqdm bar counting finished jobs (with ETA), failures in the postfix."""

    def __init__(self, enabled: bool, desc: str = "jobs") -> None:
        self.enabled, self.desc = enabled, desc
        self.bar: Any = None
        self.failed = 0

    def __call__(self, row: Row, done: int, total: int) -> None:
        if not self.enabled:
            return
        if self.bar is None:
            from tqdm import tqdm

            self.bar = tqdm(total=total, file=sys.stderr, unit="job", desc=self.desc,
                            disable=None, leave=False)
        self.failed += row.status == "failed"
        self.bar.update(1)
        if self.failed:
            self.bar.set_postfix_str(f"{self.failed} failed")

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def write_results_csv(rows: list[Row], path: Path) -> None:
    """The table as CSV (inputs flattened to JSON text), written atomically."""
    import json

    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(COLUMNS)
    for r in rows:
        d = r.to_dict()
        d["inputs"] = json.dumps(d["inputs"], sort_keys=True)
        w.writerow(["" if d[c] is None else d[c] for c in COLUMNS])
    atomic.write_text(path, buf.getvalue())


def _started(quiet: bool) -> Any:
    def on_start(link: str | None) -> None:
        if link and not quiet:
            print(f"sprayplan: Dask dashboard: {link}", file=sys.stderr)
    return on_start


def cmd_batch(args: argparse.Namespace) -> int:
    from ..errors import InputError, Option
    from .manifest import read_manifest
    from .runner import run

    if args.workers is not None and args.workers < 1:
        raise InputError(f"workers must be >= 1, got {args.workers}", field=Option("workers"))
    jobs = read_manifest(args.manifest)
    out = Path(args.out)
    bar = JobBar(enabled=not (args.no_progress or args.quiet))
    try:
        res = run(jobs, out, scheduler=args.scheduler, workers=args.workers, serial=args.serial,
                  retry_failed=args.retry_failed, progress=bar, on_start=_started(args.quiet))
    finally:
        bar.close()
    write_results_csv(res.rows, out / "results.csv")
    if not args.quiet:
        print(f"{len(jobs)} jobs: {res.ran} ran now, {res.skipped} already finished; "
              f"{res.done} done, {len(res.failed)} failed ({res.wall_time:.1f} s)")
        for r in res.failed[:10]:
            print(f"  failed {r.id}: {r.error}")
        if len(res.failed) > 10:
            print(f"  ... and {len(res.failed) - 10} more (see results.csv)")
        print(f"wrote {out / 'results.sqlite'}, {out / 'results.csv'}")
    if res.interrupted:
        print("sprayplan: interrupted; finished jobs are recorded: run again to resume",
              file=sys.stderr)
        return 130
    return 0 if not res.failed else 1
