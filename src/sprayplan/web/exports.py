"""The web's downloads of a stored plan: every plan format of :mod:`sprayplan.formats`, and a
zip of all of them.

A download's CSV cells are made safe for spreadsheets, and its route map is titled
"name (method)" at 100 dpi. The flight-software formats (per drone and sortie, as zips of
one file per sortie) need a geo-referenced mission.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from typing import Any

from .. import formats
from ..formats import Format
from ..plan import Plan

ExportFormat = Format


class _PlanFormats(Mapping[str, Format]):
    """The registry's plan formats, by key, as registered (formats registered later too)."""

    def __getitem__(self, key: str) -> Format:
        fmt = formats.FORMATS[key]
        if fmt.subject != "plan":
            raise KeyError(key)
        return fmt

    def __iter__(self) -> Iterator[str]:
        return iter([f.key for f in formats.of("plan")])

    def __len__(self) -> int:
        return len(formats.of("plan"))


EXPORTS: Mapping[str, Format] = _PlanFormats()


def _output(plan: Plan, solver: dict[str, Any]) -> formats.Output:
    title = f"{plan.mission.name or 'mission'} ({solver.get('method', '')})"
    return formats.Output(plan, solver, title=title, dpi=100, safe_cells=True)


def download(fmt: Format, plan: Plan, solver: dict[str, Any]) -> bytes:
    """The download of ``plan`` as ``fmt``."""
    return fmt.download(_output(plan, solver))


def zip_all(plan: Plan, solver: dict[str, Any], stem: str) -> bytes:
    """Every plan format in one zip; SKIPPED.txt says which could not be made, and why."""
    return formats.zip_all(_output(plan, solver), stem)
