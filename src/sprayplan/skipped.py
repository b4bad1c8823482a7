"""Trees of a survey left out of a mission before planning, and why.

A tree left out is not sprayed but still stands on the field: the exports keep its crown
as an obstacle (export/items.py raises a level part over it, export/clearance.py checks
every leg against it). :func:`sprayplan.export.unsafe.skip_unsafe` leaves out the trees
whose spray column runs too close to a taller crown.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from .errors import InputError

if TYPE_CHECKING:
    from .mission import Mission


@dataclass(frozen=True)
class SkippedTree:
    """One tree left out of the mission.

    Attributes
    ----------
    id : the tree's id in the survey.
    reason : why, in words ("its spray column passes 0.40 m from the crown of tree 7 ...").
    crown : its crown top, (east, north, up) metres in the mission's frame.
    ground : the ground altitude under its stem (same frame), when the survey gives one.
    crown_radius : its crown radius from the survey, m (None: the exports' default).
    """

    id: str
    reason: str
    crown: tuple[float, float, float]
    ground: float | None = None
    crown_radius: float | None = None

    def __post_init__(self) -> None:
        xyz = tuple(float(v) for v in self.crown)
        if len(xyz) != 3 or not all(math.isfinite(v) for v in xyz):
            raise InputError("a skipped tree's crown must be 3 finite numbers", field="skipped")
        object.__setattr__(self, "crown", xyz)
        for name in ("ground", "crown_radius"):
            v = getattr(self, name)
            if v is None:
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                    or (name == "crown_radius" and v < 0):
                raise InputError(f"a skipped tree's {name.replace('_', ' ')} must be a finite "
                                 f"number{' >= 0' if name == 'crown_radius' else ''}, got {v!r}",
                                 field=f"skipped.{name}")
            object.__setattr__(self, name, float(v))
        if self.ground is not None and self.ground > self.crown[2]:
            raise InputError(f"skipped tree {self.id}: ground above its crown top",
                             field="skipped.ground")

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"id": self.id, "reason": self.reason, "crown": list(self.crown)}
        if self.ground is not None:
            out["ground"] = self.ground
        if self.crown_radius is not None:
            out["crown_radius"] = self.crown_radius
        return out


def skipped_from_list(raw: Any, file: str | None = None,
                      where: str = "") -> tuple[SkippedTree, ...]:
    """The ``skipped`` list of a mission JSON (see :meth:`SkippedTree.to_dict`)."""
    if raw is None:
        return ()
    if not isinstance(raw, list):
        raise InputError("skipped must be a list", file=file, field=f"{where}skipped")
    out = []
    for k, e in enumerate(raw):
        f = f"{where}skipped[{k}]"
        if not isinstance(e, dict) or not isinstance(e.get("id"), (str, int)) \
                or isinstance(e.get("id"), bool) or not isinstance(e.get("reason", ""), str):
            raise InputError("a skipped tree needs an id and a reason", file=file, field=f)
        crown = e.get("crown")
        if not isinstance(crown, list) or len(crown) != 3 or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) for v in crown):
            raise InputError("crown must be [x, y, z]", file=file, field=f"{f}.crown")
        try:
            out.append(SkippedTree(str(e["id"]), e.get("reason", ""),
                                   (crown[0], crown[1], crown[2]), e.get("ground"),
                                   e.get("crown_radius")))
        except InputError as err:
            raise InputError(err.message, file=file, field=f) from None
    return tuple(out)


def skipped_line(mission: Mission, limit: int = 12) -> str | None:
    """'108 of 110 trees planned; 2 skipped as unsafe: 12, 33 ...', or None when none are."""
    if not mission.skipped:
        return None
    k = len(mission.skipped)
    ids = [t.id for t in mission.skipped]
    shown = ", ".join(ids[:limit]) + (f" and {k - limit} more" if k > limit else "")
    return (f"{mission.n} of {mission.n + k} trees planned; {k} skipped as unsafe: {shown} "
            "(plan.json: mission.skipped)")
