"""Events that disturb a mission in flight, and where they come from.

- ``fail``: drone k crashes at time t: it stops where it is; a spray it had not finished
  does not count.
- ``battery``: from time t drone k's battery drains ``factor`` times as fast as planned
  (wind, an ageing battery); it must keep its reserve, so it may have to turn home.
- ``join``: drone k is not there at the start and joins at the base at time t.

Events come from the command line (``DRONE@SECONDS``, ``DRONE=FACTOR[@SECONDS]``), from a
scenario file (JSON, format ``sprayplan.scenario/1``) or from a seeded random generator.
People number drones from 1 (on the command line and in scenario files); ``Event.drone``
is the 0-based index.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError, Option

KINDS = ("fail", "battery", "join")
SCENARIO_FORMAT = "sprayplan.scenario/1"


@dataclass(frozen=True)
class Event:
    """One disturbance: ``kind`` in KINDS, at ``t`` seconds after the first takeoff."""

    t: float
    kind: str
    drone: int
    factor: float | None = None  # battery drain factor (kind "battery")

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"t": self.t, "type": self.kind, "drone": self.drone + 1}
        if self.factor is not None:
            out["factor"] = self.factor
        return out


def _read(text: str, convert: Callable[[str], Any], expected: str, field: str) -> Any:
    """``convert(text)``; a text it refuses is an error "``expected``, got ``text``"."""
    try:
        return convert(text)
    except ValueError:
        raise InputError(f"{expected}, got {text!r}", field=field) from None


def _number(text: str, what: str, field: str, *, positive: bool = False) -> float:
    """A finite number >= 0 (> 0 if ``positive``)."""
    v = float(_read(text, float, f"{what} must be a number", field))
    if not math.isfinite(v):
        raise InputError(f"{what} must be finite, got {text!r}", field=field)
    if v < 0 or (positive and v == 0):
        raise InputError(f"{what} must be {'>' if positive else '>='} 0, got {v:g}", field=field)
    return v


def _drone(text: str, m: int, field: str) -> int:
    """A drone as people number it (1..m) to its index."""
    k = int(_read(text, int, f"drone must be an integer 1..{m}", field))
    if not 1 <= k <= m:
        raise InputError(f"drone must be one of 1..{m}, got {k}", field=field)
    return k - 1


def parse_fail(spec: str, m: int, kind: str = "fail") -> Event:
    """``DRONE@SECONDS``, e.g. ``1@120``; ``kind`` is the event (and the option) it is for."""
    field = Option(kind)
    if spec.count("@") != 1:
        raise InputError(f"expected DRONE@SECONDS, e.g. 1@120, got {spec!r}", field=field)
    a, b = spec.split("@")
    t = _number(b, "time", field)
    return Event(t, kind, _drone(a, m, field))


def parse_join(spec: str, m: int) -> Event:
    """``DRONE@SECONDS``: the drone is absent at the start and joins then."""
    return parse_fail(spec, m, "join")


def parse_battery(spec: str, m: int) -> Event:
    """``DRONE=FACTOR`` (from the start) or ``DRONE=FACTOR@SECONDS``, e.g. ``1=1.5@60``."""
    if spec.count("=") != 1:
        raise InputError(f"expected DRONE=FACTOR[@SECONDS], e.g. 1=1.5@60, got {spec!r}",
                         field=Option("battery_factor"))
    a, rest = spec.split("=")
    f_text, _, t_text = rest.partition("@")
    factor = _number(f_text, "factor", Option("battery_factor"), positive=True)
    t = _number(t_text, "time", Option("battery_factor")) if t_text else 0.0
    return Event(t, "battery", _drone(a, m, Option("battery_factor")), factor)


def event_from_dict(d: Any, m: int, *, file: str | None, where: str) -> Event:
    if not isinstance(d, dict):
        raise InputError("an event must be an object", file=file, field=where)
    unknown = sorted(set(d) - {"t", "type", "drone", "factor"})
    if unknown:
        raise InputError(f"unknown field '{unknown[0]}' (known: t, type, drone, factor)",
                         file=file, field=f"{where}.{unknown[0]}")
    kind = d.get("type")
    if kind not in KINDS:
        raise InputError(f"type must be one of {', '.join(KINDS)}, got {kind!r}", file=file,
                         field=f"{where}.type")
    t = d.get("t")
    if isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t) or t < 0:
        raise InputError(f"t must be a number of seconds >= 0, got {t!r}", file=file,
                         field=f"{where}.t")
    k = d.get("drone")
    if isinstance(k, bool) or not isinstance(k, int) or not 1 <= k <= m:
        raise InputError(f"drone must be one of 1..{m}, got {k!r}", file=file,
                         field=f"{where}.drone")
    factor = d.get("factor")
    if kind == "battery":
        if isinstance(factor, bool) or not isinstance(factor, (int, float)) \
                or not math.isfinite(factor) or factor <= 0:
            raise InputError(f"factor must be a number > 0, got {factor!r}", file=file,
                             field=f"{where}.factor")
        factor = float(factor)
    elif factor is not None:
        raise InputError(f"factor is only for battery events, not {kind}", file=file,
                         field=f"{where}.factor")
    return Event(float(t), str(kind), int(k) - 1, factor)


def parse_scenario(text: str, m: int, file: str | None = None) -> list[Event]:
    """A scenario file: ``{"format": "sprayplan.scenario/1", "events": [{"t": 120,
    "type": "fail", "drone": 2}, {"t": 60, "type": "battery", "drone": 1, "factor": 1.4},
    ...]}`` (a bare list of events is accepted too)."""
    try:
        d = json.loads(text)
    except json.JSONDecodeError as e:
        raise InputError(f"not valid JSON: {e.msg} (line {e.lineno}, column {e.colno})",
                         file=file) from None
    if isinstance(d, dict):
        fmt = d.get("format", SCENARIO_FORMAT)
        if fmt != SCENARIO_FORMAT:
            raise InputError(f"expected format {SCENARIO_FORMAT!r}, got {fmt!r}", file=file,
                             field="format")
        if "events" not in d:
            raise InputError("a scenario needs an 'events' list", file=file, field="events")
        d = d["events"]
    if not isinstance(d, list):
        raise InputError("events must be a list", file=file, field="events")
    events = [event_from_dict(e, m, file=file, where=f"events[{i}]") for i, e in enumerate(d)]
    check_events(events, file=file)
    return events


def read_scenario(path: str | Path, m: int) -> list[Event]:
    file = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as e:
        raise InputError(f"cannot read: {e.strerror}", file=file) from None
    return parse_scenario(text, m, file)


def check_events(events: Sequence[Event], file: str | None = None) -> None:
    """At most one join per drone (a failure before its join means it never comes)."""
    joins: dict[int, float] = {}
    for i, e in enumerate(events):
        if e.kind == "join":
            if e.drone in joins:
                raise InputError(f"drone {e.drone + 1} joins twice", file=file,
                                 field=f"events[{i}].drone")
            joins[e.drone] = e.t


def random_events(rng: np.random.Generator, m: int, horizon: float, *,
                  battery: bool = True, join: bool = True) -> list[Event]:
    """One random scenario on a fleet of m drones over ``horizon`` seconds: 1 to m - 1
    failures (more are rarer), sometimes a faster battery drain (when ``battery``: the drones
    have batteries), sometimes a drone that joins late (when ``join``)."""
    events: list[Event] = []
    drones = rng.permutation(m)
    if m > 1:
        # P(k failures) falls geometrically: 1 failure is the common case
        k = 1
        while k < m - 1 and rng.random() < 0.3:
            k += 1
        for d in drones[:k]:
            events.append(Event(float(rng.uniform(0, horizon)), "fail", int(d)))
    elif rng.random() < 0.5:
        events.append(Event(float(rng.uniform(0, horizon)), "fail", 0))
    failed = {e.drone for e in events}
    if battery and rng.random() < 0.4:
        d = int(rng.integers(0, m))
        events.append(Event(float(rng.uniform(0, horizon)), "battery", d,
                            float(np.round(rng.uniform(1.1, 1.6), 3))))
    if join and m > 1 and rng.random() < 0.15:
        free = [int(d) for d in drones if int(d) not in failed]
        if free:
            d = free[int(rng.integers(0, len(free)))]
            events.append(Event(float(rng.uniform(0, 0.5 * horizon)), "join", d))
    events.sort(key=lambda e: e.t)
    return events
