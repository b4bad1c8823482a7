"""The live feed ``sprayplan fly`` writes as it flies: one JSON object a line (``live.jsonl``),
appended and flushed as things happen, so that ``sprayplan serve --live FILE`` can stream it
to the map page over server-sent events while the flight goes on.

Lines (``type``):

- ``start``: the format (``sprayplan.live/1``), the mission's name, base and trees (ENU
  metres, as the map draws them), tree ids and the number of drones; always the first line;
- ``position``: a drone's position (ENU), phase and battery percent, at most every
  ``every`` wall seconds per drone;
- ``spray``: a tree sprayed (target index, drone, start and end);
- ``event``: an entry of the flight log (``kind``: launch, upload, fail, battery, home,
  landed, replan, ...; ``message``: what was decided and why);
- ``replan``: a re-plan's new sorties per drone (``first``: the rest of the sortie it is on)
  and the trees no drone can reach (``unserved``);
- ``end``: the flight is over (coverage and the history checker's verdict); the last line.

Times ``t`` are seconds of the flight (the flight log's clock). Writing never stops the
flight: an I/O error is logged once and the feed goes quiet.
"""

from __future__ import annotations

import json
import logging
import math
import os
import time
from pathlib import Path
from typing import IO, Any

import numpy as np

from ..mission import Mission

log = logging.getLogger("sprayplan")
FORMAT = "sprayplan.live/1"


def _clean(v: Any) -> Any:
    """JSON-safe: numpy scalars and arrays as Python numbers, inf and nan as None."""
    if isinstance(v, dict):
        return {str(k): _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    if isinstance(v, np.ndarray):
        return _clean(v.tolist())
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


class LiveFeed:
    """Appends the live feed to ``path`` (created afresh, parent folders too)."""

    def __init__(self, path: str | os.PathLike[str], mission: Mission, every: float = 0.25) -> None:
        self.path = Path(path)
        self.every = every
        self._last: dict[int, float] = {}
        self._fh: IO[str] | None = None
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._fh = open(self.path, "w", encoding="utf-8")
        except OSError as e:
            log.warning("live feed %s not written: %s", self.path, e)
        self.write({"type": "start", "format": FORMAT, "mission": mission.name,
                    "base": [float(v) for v in mission.base],
                    "targets": np.asarray(mission.targets, dtype=float)[:, :3].tolist(),
                    "ids": list(mission.ids), "drones": mission.m})

    def write(self, entry: dict[str, Any]) -> None:
        if self._fh is None:
            return
        try:
            self._fh.write(json.dumps(_clean(entry), separators=(",", ":")) + "\n")
            self._fh.flush()
        except (OSError, ValueError) as e:
            log.warning("live feed %s stopped: %s", self.path, e)
            self._fh = None

    def due(self, drone: int) -> bool:
        """True when the drone's next position report is due (one per ``every`` wall s)."""
        return time.monotonic() - self._last.get(drone, -math.inf) >= self.every

    def position(self, t: float, drone: int, p: np.ndarray, phase: str,
                 battery: int | None) -> None:
        """A drone's position report (callers ask ``due`` first)."""
        self._last[drone] = time.monotonic()
        self.write({"type": "position", "t": t, "drone": drone,
                    "p": [round(float(v), 3) for v in p], "phase": phase, "battery": battery})

    def close(self, entry: dict[str, Any] | None = None) -> None:
        if entry is not None:
            self.write({"type": "end", **entry})
        if self._fh is not None:
            try:
                self._fh.close()
            except OSError:
                pass
            self._fh = None
