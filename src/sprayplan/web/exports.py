"""The web's downloads of a stored plan: every plan format of :mod:`sprayplan.formats`, and a
zip of all of them.

A download's CSV cells are made safe for spreadsheets, and its route map is titled
"name (method)" at 100 dpi. The flight-software formats (per drone and sortie, as zips of
one file per sortie) need a geo-referenced mission.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any

from .. import formats
from ..formats import Format
from ..plan import Plan


def _output(plan: Plan, solver: dict[str, Any]) -> formats.Output:
    title = f"{plan.mission.name or 'mission'} ({solver.get('method', '')})"
    return formats.Output(plan, solver, title=title, dpi=100, safe_cells=True)


@dataclass(frozen=True)
class ExportFormat:
    """A registered plan format as the web offers it: the ``format`` (its key, label,
    download suffix, media type), and ``render(plan, solver)``, the download's bytes."""

    format: Format

    def render(self, plan: Plan, solver: dict[str, Any]) -> bytes:
        """The download of ``plan`` in this format."""
        return self.format.download(_output(plan, solver))


class _PlanFormats(Mapping[str, ExportFormat]):
    """The registry's plan formats, by key, as registered (formats registered later too)."""

    def __getitem__(self, key: str) -> ExportFormat:
        fmt = formats.FORMATS[key]
        if fmt.subject != "plan":
            raise KeyError(key)
        return ExportFormat(fmt)

    def __iter__(self) -> Iterator[str]:
        return iter([f.key for f in formats.of("plan")])

    def __len__(self) -> int:
        return len(formats.of("plan"))


EXPORTS: Mapping[str, ExportFormat] = _PlanFormats()


def zip_all(plan: Plan, solver: dict[str, Any], stem: str) -> bytes:
    """Every plan format in one zip; SKIPPED.txt says which could not be made, and why."""
    return formats.zip_all(_output(plan, solver), stem)
