"""Geodesy: CRSs, WGS84 lat/lon, and the local East-North-Up frame the planner works in.

The planner works in metres in a local East-North-Up (ENU) frame whose origin is the base:
``E`` east, ``N`` north, ``U`` up along the WGS84 ellipsoid normal at the base. The
conversion is PROJ's ``cart`` + ``topocentric`` pipeline (exact and invertible; a round
trip lat/lon -> ENU -> lat/lon agrees to ~1e-13 degrees).

Altitudes are metres above sea level (AMSL) and are carried through as if they were
ellipsoidal heights: over a field of a few kilometres the geoid-ellipsoid separation
changes by centimetres, and converting back at export gives the AMSL altitudes the user
gave, exactly.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from pyproj import CRS, Transformer
from pyproj.enums import TransformDirection
from pyproj.exceptions import CRSError

from .errors import InputError, Option, mention

WGS84 = "EPSG:4326"
# a field farther than this from its base is certainly a mistake (swapped columns, wrong CRS)
MAX_RANGE_M = 50_000.0


@dataclass(frozen=True)
class GeoRef:
    """Where a mission's local frame sits on Earth.

    lat, lon: the origin (the base), WGS84 degrees; alt: its altitude, metres AMSL.
    crs: the CRS the survey came in ("EPSG:4326" for lat/lon), kept for the record.
    """

    lat: float
    lon: float
    alt: float = 0.0
    crs: str = WGS84

    def __post_init__(self) -> None:
        for name in ("lat", "lon", "alt"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise InputError(f"geo reference {name} must be a finite number, got {v!r}",
                                 field=f"geo.{name}")
            object.__setattr__(self, name, float(v))
        if not -90.0 <= self.lat <= 90.0:
            raise InputError(f"latitude {self.lat:g} is out of range [-90, 90]", field="geo.lat")
        if not -180.0 <= self.lon <= 180.0:
            raise InputError(f"longitude {self.lon:g} is out of range [-180, 180]", field="geo.lon")

    def to_enu(
        self, lat: np.ndarray | float, lon: np.ndarray | float, alt: np.ndarray | float
    ) -> np.ndarray:
        """WGS84 degrees and altitudes to ENU metres, shape (..., 3)."""
        e, n, u = _enu_transformer(self.lat, self.lon, self.alt).transform(
            np.asarray(lon, dtype=np.float64), np.asarray(lat, dtype=np.float64),
            np.asarray(alt, dtype=np.float64))
        return np.stack([np.asarray(e), np.asarray(n), np.asarray(u)], axis=-1)

    def to_geodetic(self, enu: np.ndarray) -> np.ndarray:
        """ENU metres, shape (..., 3), back to (lat, lon, alt), shape (..., 3): the exact inverse."""
        p = np.asarray(enu, dtype=np.float64)
        lon, lat, alt = _enu_transformer(self.lat, self.lon, self.alt).transform(
            p[..., 0], p[..., 1], p[..., 2], direction=TransformDirection.INVERSE)
        return np.stack([np.asarray(lat), np.asarray(lon), np.asarray(alt)], axis=-1)

    def to_dict(self) -> dict[str, object]:
        return {"lat": self.lat, "lon": self.lon, "alt": self.alt, "crs": self.crs}


@functools.lru_cache(maxsize=32)
def _enu_transformer(lat: float, lon: float, alt: float) -> Transformer:
    return Transformer.from_pipeline(
        "+proj=pipeline +step +proj=unitconvert +xy_in=deg +xy_out=rad "
        "+step +proj=cart +ellps=WGS84 "
        f"+step +proj=topocentric +ellps=WGS84 +lat_0={lat!r} +lon_0={lon!r} +h_0={alt!r}"
    )


# CRSs -------------------------------------------------------------------------------
def parse_crs(text: str, field: str = Option("crs")) -> CRS:
    """A CRS from 'EPSG:2154', '2154', a PROJ string or WKT; InputError when PROJ does not know it."""
    raw = str(text).strip()
    if raw.isdigit():
        raw = f"EPSG:{raw}"
    try:
        crs = CRS.from_user_input(raw)
    except CRSError:
        raise InputError(f"unknown CRS {text!r} (expected for example EPSG:2154 or EPSG:4326)",
                         field=field) from None
    if not (crs.is_projected or crs.is_geographic):
        raise InputError(f"CRS {text!r} ({crs.name}) is neither projected nor geographic",
                         field=field)
    return crs


def crs_label(crs: CRS) -> str:
    """'EPSG:2154' when the CRS has an EPSG code, else its name."""
    code = crs.to_epsg()
    return f"EPSG:{code}" if code is not None else crs.name


@functools.lru_cache(maxsize=32)
def _to_wgs84(crs_wkt: str) -> Transformer:
    return Transformer.from_crs(CRS.from_wkt(crs_wkt), WGS84, always_xy=True)


def projected_to_latlon(
    x: np.ndarray, y: np.ndarray, crs: CRS, *, file: str | None = None,
    rows: Sequence[int] | None = None, fields: tuple[str, str] = ("x", "y"),
) -> tuple[np.ndarray, np.ndarray]:
    """(lat, lon) WGS84 of points given as x (easting) / y (northing) in ``crs``.

    Points outside the CRS's area of use are an InputError that names the row and says
    when the coordinates look swapped, or look like degrees rather than metres.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if crs.is_geographic:  # x = lon, y = lat
        check_latlon(y, x, file=file, rows=rows, fields=(fields[1], fields[0]))
        if crs.equals(CRS.from_user_input(WGS84)):
            return y.copy(), x.copy()
    lon, lat = _to_wgs84(crs.to_wkt()).transform(x, y)
    lon, lat = np.asarray(lon, dtype=np.float64), np.asarray(lat, dtype=np.float64)
    inside = _in_area(crs, lat, lon)
    if not np.all(inside):
        k = int(np.flatnonzero(~inside)[0])
        row = rows[k] if rows is not None else None
        label = crs_label(crs)
        msg = f"x={x[k]:.3f}, y={y[k]:.3f} lies outside the area of {label} ({crs.name})"
        slon, slat = _to_wgs84(crs.to_wkt()).transform(y[k], x[k])
        if bool(_in_area(crs, np.asarray([slat]), np.asarray([slon]))[0]):
            msg += f": x and y look swapped (y={x[k]:.3f}, x={y[k]:.3f} would be inside)"
        elif abs(x[k]) <= 180 and abs(y[k]) <= 180:
            msg += (": these look like degrees (lat/lon), not metres; give lat/lon columns "
                    f"(and no {mention('crs')}) for WGS84 positions")
        else:
            msg += ": is this the right CRS?"
        field = fields[0] if fields[0] == fields[1] else f"{fields[0]},{fields[1]}"
        raise InputError(msg, file=file, row=row, field=field)
    return lat, lon


def _in_area(crs: CRS, lat: np.ndarray, lon: np.ndarray, margin: float = 1.0) -> np.ndarray:
    ok = np.isfinite(lat) & np.isfinite(lon) & (np.abs(lat) <= 90) & (np.abs(lon) <= 180)
    area = crs.area_of_use
    if area is None:
        return ok
    w, s, e, n = area.bounds
    ok &= (lat >= s - margin) & (lat <= n + margin)
    if w <= e:
        ok &= (lon >= w - margin) & (lon <= e + margin)
    else:  # the area crosses the antimeridian
        ok &= (lon >= w - margin) | (lon <= e + margin)
    return ok


# checks -----------------------------------------------------------------------------
def check_latlon(
    lat: np.ndarray, lon: np.ndarray, *, file: str | None = None,
    rows: Sequence[int] | None = None, fields: tuple[str, str] = ("lat", "lon"),
    swap_hint: str | None = None,
) -> None:
    """InputError for the first latitude/longitude out of range; says when they look swapped
    (and ``swap_hint``, what to do then: by default, swap or map the columns)."""
    lat = np.atleast_1d(np.asarray(lat, dtype=np.float64))
    lon = np.atleast_1d(np.asarray(lon, dtype=np.float64))
    bad = np.flatnonzero((np.abs(lat) > 90) | (np.abs(lon) > 180))
    if not bad.size:
        return
    k = int(bad[0])
    row = rows[k] if rows is not None else None
    if abs(lat[k]) > 90:
        msg = f"latitude {lat[k]:g} is out of range [-90, 90]"
        if abs(lon[k]) <= 90 and abs(lat[k]) <= 180:
            msg += (f": lat and lon look swapped ({fields[1]}={lon[k]:g} would be a valid "
                    f"latitude); {swap_hint or 'swap the columns or map them with ' + mention('columns')}")
        field = fields[0]
    else:
        msg = f"longitude {lon[k]:g} is out of range [-180, 180]"
        field = fields[1]
    raise InputError(msg, file=file, row=row, field=field)


def haversine_m(lat1: np.ndarray | float, lon1: np.ndarray | float,
                lat2: np.ndarray | float, lon2: np.ndarray | float) -> np.ndarray:
    """Great-circle distance in metres (mean Earth radius); for sanity checks only."""
    p1, p2 = np.radians(lat1), np.radians(lat2)
    dp, dl = p2 - p1, np.radians(np.asarray(lon2) - np.asarray(lon1))
    a = np.sin(dp / 2) ** 2 + np.cos(p1) * np.cos(p2) * np.sin(dl / 2) ** 2
    return np.asarray(2 * 6_371_008.8 * np.arcsin(np.sqrt(np.clip(a, 0, 1))))


def check_range(
    lat: np.ndarray, lon: np.ndarray, base_lat: float, base_lon: float, *,
    file: str | None = None, rows: Sequence[int] | None = None, max_range: float = MAX_RANGE_M,
    targets_latlon: bool = True,
) -> None:
    """InputError when a target is implausibly far from the base, with the likely cause.

    A survey whose lat and lon were swapped (both in range, e.g. 46.2, 6.5 read as 6.5,
    46.2) lands thousands of kilometres from a correctly given base: when swapping the
    targets', or the base's, coordinates brings them within range, the message says so
    (``targets_latlon=False``: the targets came projected, so only the base can be swapped).
    """
    d = haversine_m(lat, lon, base_lat, base_lon)
    far = np.flatnonzero(d > max_range)
    if not far.size:
        return
    k = int(far[np.argmax(d[far])])
    row = rows[k] if rows is not None else None
    msg = (f"target at lat {lat[k]:.7f}, lon {lon[k]:.7f} is {d[k] / 1000:.0f} km from the base "
           f"(lat {base_lat:.7f}, lon {base_lon:.7f}); more than {max_range / 1000:.0f} km")
    swapped_targets = haversine_m(lon, lat, base_lat, base_lon)
    swapped_base = haversine_m(lat, lon, base_lon, base_lat) if abs(base_lon) <= 90 else None
    targets_fit = (targets_latlon and bool(np.all(np.abs(lon) <= 90))
                   and float(np.max(swapped_targets)) <= max_range)
    base_fit = swapped_base is not None and float(np.max(swapped_base)) <= max_range
    if targets_fit and base_fit:
        msg += (": lat and lon look swapped, either in the targets or in " + mention("base")
                + " (which takes LAT,LON[,ALT]); swapped, they are within range")
    elif targets_fit:
        msg += ": the targets' lat and lon look swapped (swapped, they are within range of the base)"
    elif base_fit:
        msg += f": the base looks swapped ({mention('base')} takes LAT,LON[,ALT])"
    else:
        msg += ": check the base and the coordinates"
    raise InputError(msg, file=file, row=row, field="lat,lon")
