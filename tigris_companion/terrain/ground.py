"""The ground under a mission: a DEM sampled onto the mission's local east/north frame (`Terrain`).

`terrain_for` samples the raster every `step_m` over the search area plus a margin, in the
mission's ENU frame (WGS84 latitude and longitude to the DEM's CRS with pyproj). It refuses a DEM
that does not cover that whole region (naming the uncovered part) and fills voids by one rule:
a void sample takes the mean of its valid neighbours (the 8 around it), repeated
`VOID_FILL_PASSES` times, so a void up to about twice that many samples across is bridged;
a wider one refuses the DEM. The count filled is reported.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import pyproj

from tigris_companion import geometry
from tigris_companion.geo import Origin
from tigris_companion.terrain.dem import Raster, TerrainError, bilinear

VOID_FILL_PASSES = 3
MAX_SAMPLES = 4_000_000  # of the sampled grid (32 MiB of float64)


@dataclass(frozen=True)
class Terrain:
    """Ground heights [m AMSL, the DEM's geoid] on a regular east/north grid about the mission origin;
    sample (i, j) at (south_west_e + j step, south_west_n + i step). NaN outside the sampled region."""

    south_west_en_m: tuple[float, float]
    step_m: float
    heights_amsl_m: np.ndarray  # (rows, cols), row 0 to the south
    voids_filled: int
    source: str

    def height_amsl_m(self, east_m, north_m) -> np.ndarray:
        """Bilinear ground height [m AMSL] at local points; NaN outside the sampled region."""
        e, n = np.asarray(east_m, dtype=float), np.asarray(north_m, dtype=float)
        return bilinear(self.heights_amsl_m, (n - self.south_west_en_m[1]) / self.step_m,
                        (e - self.south_west_en_m[0]) / self.step_m)

    @cached_property
    def top_amsl_m(self) -> float:
        """The highest sample [m AMSL]."""
        return float(np.nanmax(self.heights_amsl_m))

    @cached_property
    def lowest_amsl_m(self) -> float:
        """The lowest sample [m AMSL]."""
        return float(np.nanmin(self.heights_amsl_m))

    def heights_or_top_amsl_m(self, east_m, north_m) -> np.ndarray:
        """Bilinear ground heights [m AMSL] at local points; outside the sampled region the highest sample (the
        aircraft is then at its lowest over what it may be above)."""
        h = self.height_amsl_m(east_m, north_m)
        return np.where(np.isfinite(h), h, self.top_amsl_m)

    def height_or_top_amsl_m(self, east_m: float, north_m: float) -> float:
        """`heights_or_top_amsl_m` at one point."""
        h = float(self.height_amsl_m(east_m, north_m))
        return h if np.isfinite(h) else self.top_amsl_m


def _fill_voids(heights: np.ndarray, needed: np.ndarray) -> tuple[np.ndarray, int]:
    """`heights` with the void samples of `needed` filled (module docstring); (filled, count filled)."""
    h = heights.copy()
    voids = needed & np.isnan(h)
    count = int(voids.sum())
    for _ in range(VOID_FILL_PASSES):
        holes = needed & np.isnan(h)
        if not holes.any():
            break
        padded = np.pad(h, 1, constant_values=np.nan)
        stack = np.stack([padded[1 + di : padded.shape[0] - 1 + di, 1 + dj : padded.shape[1] - 1 + dj]
                          for di in (-1, 0, 1) for dj in (-1, 0, 1) if (di, dj) != (0, 0)])
        valid = np.isfinite(stack)
        total = np.where(valid, stack, 0.0).sum(axis=0)
        n = valid.sum(axis=0)
        fill = holes & (n > 0)
        h[fill] = total[fill] / n[fill]
    return h, count


def _extent(origin: Origin, east_m: np.ndarray, north_m: np.ndarray) -> str:
    lat, lon, _ = origin.to_geodetic(east_m, north_m, 0.0)
    return (f"latitude {np.min(lat):.4f} to {np.max(lat):.4f}, longitude {np.min(lon):.4f} to {np.max(lon):.4f} "
            f"({len(east_m)} samples)")


def terrain_for(raster: Raster, origin: Origin, polygon_en_m: np.ndarray, margin_m: float, step_m: float) -> Terrain:
    """The ground over `polygon_en_m` plus `margin_m`, sampled every `step_m` from `raster` (module docstring)."""
    lo = polygon_en_m.min(axis=0) - margin_m - step_m
    hi = polygon_en_m.max(axis=0) + margin_m + step_m
    cols, rows = (np.ceil((hi - lo) / step_m).astype(int) + 1)
    if rows * cols > MAX_SAMPLES:
        raise TerrainError(raster.source, f"sampling the area every {step_m:g} m takes {rows} x {cols} samples, more "
                                          f"than {MAX_SAMPLES}: give terrain.step_m coarser")
    east, north = np.meshgrid(lo[0] + step_m * np.arange(cols), lo[1] + step_m * np.arange(rows))
    needed = geometry.distance_outside_m(polygon_en_m, east.ravel(), north.ravel()).reshape(east.shape) <= margin_m + step_m
    lat, lon, _ = origin.to_geodetic(east, north, 0.0)
    to_dem = pyproj.Transformer.from_crs(pyproj.CRS.from_epsg(4326), raster.crs, always_xy=True)
    x, y = to_dem.transform(lon, lat)
    heights = raster.sample(x, y)
    covered = raster.covers(x, y)
    missing = needed & ~covered
    if missing.any():
        raise TerrainError(raster.source, f"the DEM does not cover the search area plus {margin_m:g} m: it misses "
                                          + _extent(origin, east[missing], north[missing]))
    heights, filled = _fill_voids(np.where(needed, heights, np.nan), needed)
    left = needed & np.isnan(heights)
    if left.any():
        raise TerrainError(raster.source, f"a void wider than {2 * VOID_FILL_PASSES} samples ({2 * VOID_FILL_PASSES * step_m:g} m) "
                                          "lies under the search area: fill it (e.g. gdal_fillnodata) or use another "
                                          "DEM; it spans " + _extent(origin, east[left], north[left]))
    return Terrain((float(lo[0]), float(lo[1])), float(step_m), heights, filled, str(raster.source))
