"""Vehicle parameters under their ArduPilot names, and the ``.param``/``.parm`` files that hold them.

Values are stored in SI units (m, m/s, m/s², m/s³, s); the ArduPilot units (cm, cm/s, cm/s², ms)
exist only at the file boundary (:data:`FILE_SCALE`). Defaults are ArduCopter's. Names that start
with ``SPRAYPLAN_`` are sprayplan's own fitted overheads; ArduPilot ignores them.
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, fields
from pathlib import Path

from ..errors import InputError


@dataclass(frozen=True)
class VehicleParams:
    """The timing-relevant parameters of an ArduCopter vehicle, in SI units.

    Attributes use the ArduPilot parameter names. A zero where ArduPilot documents "0 = use
    another parameter" keeps that meaning (``RTL_SPEED`` 0 = ``WPNAV_SPEED``, ``LAND_SPEED_HIGH``
    0 = ``WPNAV_SPEED_DN``, ``WPNAV_ACCEL_C`` 0 = 2 × ``WPNAV_ACCEL``, ``RTL_ALT`` 0 = return at
    the current altitude).
    """

    WPNAV_SPEED: float = 10.0  # horizontal waypoint speed, m/s (file: cm/s)
    WPNAV_ACCEL: float = 2.5  # horizontal acceleration, m/s² (cm/s²)
    WPNAV_ACCEL_Z: float = 1.0  # vertical acceleration, m/s² (cm/s²)
    WPNAV_ACCEL_C: float = 0.0  # corner acceleration, m/s² (cm/s²); 0 = 2 × WPNAV_ACCEL
    WPNAV_JERK: float = 1.0  # jerk, m/s³ (m/s³)
    WPNAV_SPEED_UP: float = 2.5  # climb speed, m/s (cm/s)
    WPNAV_SPEED_DN: float = 1.5  # descent speed, m/s (cm/s)
    WPNAV_RADIUS: float = 2.0  # waypoint radius, m (cm)
    ATC_INPUT_TC: float = 0.15  # attitude input time constant, s; sets the snap limit
    LAND_SPEED: float = 0.5  # final descent speed, m/s (cm/s)
    LAND_SPEED_HIGH: float = 0.0  # descent speed above LAND_ALT_LOW, m/s (cm/s); 0 = WPNAV_SPEED_DN
    LAND_ALT_LOW: float = 10.0  # altitude where the final descent starts, m (cm)
    RTL_ALT: float = 15.0  # minimum return altitude, m (cm); 0 = current altitude
    RTL_ALT_FINAL: float = 0.0  # altitude RTL ends at, m (cm); 0 = land
    RTL_LOIT_TIME: float = 5.0  # loiter above home before the descent, s (ms)
    RTL_SPEED: float = 0.0  # return speed, m/s (cm/s); 0 = WPNAV_SPEED
    RTL_CLIMB_MIN: float = 0.0  # minimum climb at the start of RTL, m (cm)
    RTL_CONE_SLOPE: float = 3.0  # return altitude limit near home, m per m of distance; < 0.5 = none
    # sprayplan's own figures, fitted on six ArduCopter 4.7 SITL flights (docs/results/flights.md)
    SPRAYPLAN_TKOFF_DELAY: float = 6.17  # NAV_TAKEOFF start to done, less the climb, s
    SPRAYPLAN_TKOFF_SPEED: float = 0.0  # mean take-off climb rate, m/s; 0 = WPNAV_SPEED_UP
    SPRAYPLAN_STOP_DELAY: float = 0.0  # per stop-to-stop leg beyond the S-curve, s
    SPRAYPLAN_TURN_DELAY: float = 0.85  # per leg and 180° of heading change at its start, s
    SPRAYPLAN_LAND_DELAY: float = 2.43  # landing (touch-down, detection) beyond the descent speeds, s
    SPRAYPLAN_DISARM_DELAY: float = 0.5  # landed to disarmed, s

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise InputError(f"must be a finite number >= 0, got {v!r}", field=f.name)
        for name in ("WPNAV_SPEED", "WPNAV_ACCEL", "WPNAV_ACCEL_Z", "WPNAV_JERK", "WPNAV_SPEED_UP",
                     "WPNAV_SPEED_DN", "LAND_SPEED", "ATC_INPUT_TC"):
            if getattr(self, name) <= 0:
                raise InputError("must be > 0", field=name)

    # the effective values behind ArduPilot's "0 = use another parameter"
    @property
    def accel_corner(self) -> float:
        """Corner acceleration limit, m/s²."""
        return self.WPNAV_ACCEL_C if self.WPNAV_ACCEL_C > 0 else 2.0 * self.WPNAV_ACCEL

    @property
    def rtl_speed(self) -> float:
        """Horizontal speed of the return leg, m/s."""
        return self.RTL_SPEED if self.RTL_SPEED > 0 else self.WPNAV_SPEED

    @property
    def land_speed_high(self) -> float:
        """Descent speed above ``LAND_ALT_LOW``, m/s."""
        return self.LAND_SPEED_HIGH if self.LAND_SPEED_HIGH > 0 else self.WPNAV_SPEED_DN

    @property
    def takeoff_speed(self) -> float:
        """Mean climb rate of NAV_TAKEOFF, m/s."""
        return self.SPRAYPLAN_TKOFF_SPEED if self.SPRAYPLAN_TKOFF_SPEED > 0 else self.WPNAV_SPEED_UP

    @property
    def snap(self) -> float:
        """The S-curve snap limit, m/s⁴: jerk × π / (2 × max(ATC_INPUT_TC, 0.1)), halved."""
        return 0.5 * self.WPNAV_JERK * math.pi / (2.0 * max(self.ATC_INPUT_TC, 0.1))

    def replace(self, **changes: float) -> VehicleParams:
        """A copy with some parameters changed (SI units)."""
        return dataclasses.replace(self, **changes)

    def to_file_units(self) -> dict[str, float]:
        """All parameters in ArduPilot file units, by name."""
        return {f.name: getattr(self, f.name) / FILE_SCALE.get(f.name, 1.0) for f in fields(self)}


PARAM_NAMES: tuple[str, ...] = tuple(f.name for f in fields(VehicleParams))

# SI value = file value × scale
FILE_SCALE: dict[str, float] = {
    "WPNAV_SPEED": 0.01, "WPNAV_ACCEL": 0.01, "WPNAV_ACCEL_Z": 0.01, "WPNAV_ACCEL_C": 0.01,
    "WPNAV_SPEED_UP": 0.01, "WPNAV_SPEED_DN": 0.01, "WPNAV_RADIUS": 0.01,
    "LAND_SPEED": 0.01, "LAND_SPEED_HIGH": 0.01, "LAND_ALT_LOW": 0.01,
    "RTL_ALT": 0.01, "RTL_ALT_FINAL": 0.01, "RTL_LOIT_TIME": 0.001, "RTL_SPEED": 0.01,
    "RTL_CLIMB_MIN": 0.01,
}

_QGC_LINE = re.compile(r"^\s*\d+\s+\d+\s+([A-Za-z0-9_]+)\s+(\S+)\s+\d+\s*$")


def finite_number(text: str, file: str, row: int, field: str) -> float:
    """A finite float from a text cell, or an InputError naming the file, row and field."""
    try:
        v = float(text)
    except ValueError:
        raise InputError(f"not a number: {text!r}", file=file, row=row, field=field) from None
    if not math.isfinite(v):
        raise InputError(f"not a finite number: {text!r}", file=file, row=row, field=field)
    return v


def parse_param_text(text: str, file: str = "<params>") -> dict[str, float]:
    """Parse a Mission Planner or QGroundControl parameter file into ``{NAME: file value}``.

    Accepts ``NAME,VALUE`` and ``NAME VALUE`` lines (Mission Planner, SITL ``.parm``), the
    tab-separated ``sysid compid NAME VALUE type`` lines QGroundControl writes, blank lines and
    ``#`` comments. Every name is kept (unknown ones too); values stay in file units.
    """
    out: dict[str, float] = {}
    for row, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        m = _QGC_LINE.match(line)
        if m:
            name, value = m.group(1), m.group(2)
        else:
            parts = [p for p in re.split(r"[,\s]+", line) if p]
            if len(parts) != 2:
                raise InputError(f"expected 'NAME VALUE', got {raw.strip()!r}", file=file, row=row)
            name, value = parts
        if not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", name):
            raise InputError(f"not a parameter name: {name!r}", file=file, row=row)
        out[name.upper()] = finite_number(value, file, row, name)
    return out


def params_from_values(values: Mapping[str, float], base: VehicleParams | None = None,
                       file: str | None = None) -> VehicleParams:
    """Apply file-unit values (unknown names ignored) on top of ``base`` (default: ArduCopter's)."""
    base = base if base is not None else VehicleParams()
    changes = {k: v * FILE_SCALE.get(k, 1.0) for k, v in values.items() if k in PARAM_NAMES}
    try:
        return dataclasses.replace(base, **changes)
    except InputError as e:
        raise e.located(file) from None


def read_vehicle_params(paths: Iterable[str | os.PathLike[str]],
                        base: VehicleParams | None = None) -> VehicleParams:
    """Read parameter files in order; a later file overrides an earlier one (as SITL's ORDER)."""
    params = base if base is not None else VehicleParams()
    for p in paths:
        path = Path(p)
        try:
            text = path.read_text(encoding="utf-8", errors="replace")
        except OSError as e:
            raise InputError(f"cannot read parameter file: {e.strerror}", file=str(path)) from None
        params = params_from_values(parse_param_text(text, str(path)), params, str(path))
    return params


def format_params(params: VehicleParams, *, style: str = "mp", header: str | None = None) -> str:
    """The parameters as a file: ``mp`` (``NAME,VALUE``, Mission Planner) or ``qgc`` (tab-separated)."""
    lines = [f"# {h}" for h in (header or "").splitlines()] if style == "mp" else []
    if style == "qgc":
        lines += ["# Onboard parameters for Vehicle 1", "#", "# Vehicle-Id Component-Id Name Value Type"]
    for name, value in params.to_file_units().items():
        text = f"{value:.10g}"
        if style == "mp":
            lines.append(f"{name},{text}")
        elif style == "qgc":
            lines.append(f"1\t1\t{name}\t{text}\t9")
        else:
            raise ValueError(f"unknown parameter file style {style!r}")
    return "\n".join(lines) + "\n"


def write_vehicle_params(path: str | os.PathLike[str], params: VehicleParams, *, style: str = "mp",
                         header: str | None = None) -> Path:
    """Write a parameter file atomically (Mission Planner style by default)."""
    from ..io.atomic import write_text

    return write_text(path, format_params(params, style=style, header=header))
