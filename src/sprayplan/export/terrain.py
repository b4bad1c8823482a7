"""The ground under the exported paths: a digital elevation model, or the survey's own ground.

- :class:`Dem` reads a GeoTIFF with rasterio (band 1, metres above sea level, in any CRS
  pyproj knows) and interpolates it bilinearly. Points off the raster or on nodata cells
  are an error, never a guess.
- :class:`SurveyGround` is the ground when no DEM is given: linear over a Delaunay
  triangulation of the surveyed ground altitudes (under each stem, and the base), the
  nearest surveyed altitude outside their hull. It is exact at the stems.

Both give ``amsl(lat, lon)`` in metres, the one thing the exporters and the clearance check ask.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pyproj import CRS, Transformer
from scipy.interpolate import LinearNDInterpolator, NearestNDInterpolator
from scipy.spatial import Delaunay, QhullError

from ..errors import InputError, Option, mention
from ..geo import WGS84


class OffTheMap(InputError):
    """A point the DEM does not cover (off the raster, or on a nodata cell)."""


@dataclass(frozen=True, eq=False)
class Dem:
    """A raster of ground altitudes (m AMSL): ``z[row, col]`` at cell centres."""

    z: np.ndarray  # (rows, cols), NaN where nodata
    transform: tuple[float, float, float, float, float, float]  # affine a, b, c, d, e, f
    crs: CRS
    file: str = ""
    _to_dem: Transformer = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_to_dem", Transformer.from_crs(
            CRS.from_user_input(WGS84), self.crs, always_xy=True))

    @property
    def pixel(self) -> float:
        """The smaller cell size, in the raster's units (metres for projected CRSs)."""
        a, b, _, d, e, _ = self.transform
        return float(min(np.hypot(a, d), np.hypot(b, e)))

    def amsl(self, lat: np.ndarray, lon: np.ndarray) -> np.ndarray:
        """Bilinear ground altitude at WGS84 points; OffTheMap when one is not covered."""
        lat = np.atleast_1d(np.asarray(lat, dtype=np.float64))
        lon = np.atleast_1d(np.asarray(lon, dtype=np.float64))
        x, y = self._to_dem.transform(lon, lat)
        a, b, c, d, e, f = self.transform
        det = a * e - b * d
        # pixel coordinates of the point, cell centres at integer + 0.5
        col = (e * (np.asarray(x) - c) - b * (np.asarray(y) - f)) / det - 0.5
        row = (-d * (np.asarray(x) - c) + a * (np.asarray(y) - f)) / det - 0.5
        rows, cols = self.z.shape
        r0 = np.clip(np.floor(row), 0, max(rows - 2, 0)).astype(np.int64)
        c0 = np.clip(np.floor(col), 0, max(cols - 2, 0)).astype(np.int64)
        r1 = np.minimum(r0 + 1, rows - 1)
        c1 = np.minimum(c0 + 1, cols - 1)
        fr = np.clip(row - r0, 0.0, 1.0)
        fc = np.clip(col - c0, 0.0, 1.0)
        z = self.z
        out = ((1 - fr) * ((1 - fc) * z[r0, c0] + fc * z[r0, c1])
               + fr * ((1 - fc) * z[r1, c0] + fc * z[r1, c1]))
        # half a cell beyond the outer centres is still on the raster (held flat there)
        off = (row < -0.5) | (row > rows - 0.5) | (col < -0.5) | (col > cols - 0.5) | ~np.isfinite(out)
        if np.any(off):
            k = int(np.flatnonzero(off)[0])
            what = "nodata cells" if -0.5 <= row[k] <= rows - 0.5 and -0.5 <= col[k] <= cols - 0.5 \
                else "outside the raster"
            raise OffTheMap(f"the DEM does not cover lat {lat[k]:.7f}, lon {lon[k]:.7f} ({what})",
                            file=self.file or None)
        return np.asarray(out, dtype=np.float64)


def read_dem(path: str | os.PathLike[str]) -> Dem:
    """A GeoTIFF (or any raster GDAL reads) as a :class:`Dem`; InputError when it cannot be used."""
    file = str(path)
    try:
        import rasterio
    except ImportError:  # pragma: no cover - the geo extra is part of dev
        raise InputError(f"{mention('dem')} needs rasterio: pip install 'sprayplan[geo]'",
                         file=file) from None
    if not Path(file).is_file():
        raise InputError("no such file", file=file, field=Option("dem"))
    try:
        with rasterio.open(file) as src:
            if src.crs is None:
                raise InputError("the DEM has no CRS (a GeoTIFF with its georeferencing is needed)",
                                 file=file, field=Option("dem"))
            band = src.read(1, masked=True).astype(np.float64)
            z = np.ma.filled(band, np.nan)
            t = src.transform
            crs = CRS.from_user_input(src.crs.to_wkt())
    except InputError:
        raise
    except Exception as e:  # rasterio raises its own RasterioIOError and friends
        raise InputError(f"cannot read the DEM: {e}", file=file, field=Option("dem")) from None
    if z.size == 0 or not np.any(np.isfinite(z)):
        raise InputError("the DEM holds no altitudes", file=file, field=Option("dem"))
    return Dem(z=z, transform=(t.a, t.b, t.c, t.d, t.e, t.f), crs=crs, file=file)


class SurveyGround:
    """The surveyed ground altitudes (m AMSL at WGS84 points), interpolated linearly between them."""

    def __init__(self, lat: np.ndarray, lon: np.ndarray, alt: np.ndarray) -> None:
        # a local equirectangular plane in metres is plenty for interpolating a field of trees
        self._lat0 = float(np.mean(lat))
        self._lon0 = float(np.mean(lon))
        self._k = float(np.cos(np.radians(self._lat0)))
        pts = self._plane(np.asarray(lat), np.asarray(lon))
        self._near = NearestNDInterpolator(pts, alt)
        self._lin: LinearNDInterpolator | None = None
        if len(pts) >= 3:
            for options in ("Qbb Qc Qz Q12", "QJ"):  # scipy's default, then joggled
                try:
                    self._lin = LinearNDInterpolator(Delaunay(pts, qhull_options=options), alt)
                    break
                except QhullError:  # all stems on one line: nearest only
                    continue

    def _plane(self, lat: np.ndarray, lon: np.ndarray) -> np.ndarray:
        m = 111_320.0  # metres per degree, near enough for a triangulation
        return np.column_stack([(np.asarray(lon, dtype=np.float64) - self._lon0) * self._k * m,
                                (np.asarray(lat, dtype=np.float64) - self._lat0) * m])

    def amsl(self, lat: np.ndarray, lon: np.ndarray) -> np.ndarray:
        pts = self._plane(np.atleast_1d(lat), np.atleast_1d(lon))
        near = np.asarray(self._near(pts), dtype=np.float64)
        if self._lin is None:
            return near
        lin = np.asarray(self._lin(pts), dtype=np.float64)
        return np.where(np.isfinite(lin), lin, near)
