"""Digital elevation models as read from disk: SRTM `.hgt` tiles and GeoTIFF rasters (`Raster`).

Vertical datum: SRTM heights are metres above the EGM96 geoid, which is what MAVLink calls MSL
(GLOBAL_POSITION_INT.alt, HOME_POSITION.altitude: "Altitude (MSL)"). A GeoTIFF is taken to be in
the same datum (its vertical CRS, when it names one, is not converted); docs/terrain.md says so.

- `.hgt`: a square of big-endian int16 heights, 1201 x 1201 (3 arc-second) or 3601 x 3601
  (1 arc-second), row 0 at the tile's north edge; the name (`N39W075.hgt`) gives the south-west
  corner, and the outer rows and columns lie on the whole degrees. -32768 is a void.
- GeoTIFF: the first image, one band, placed by ModelTiepoint + ModelPixelScale (or
  ModelTransformation without rotation), in the CRS of its ProjectedCSType or GeographicType
  EPSG key; GDAL_NODATA (and -32768) are voids. Read with tifffile, the CRS with pyproj (both
  have wheels for the aircraft; rasterio has none for linux-aarch64 on Python 3.10 and 3.11).

Every problem is a `TerrainError` naming the file.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyproj

from tigris_companion.errors import ExitCode, TigrisError

SRTM_VOID = -32768
HGT_SIZES = {1201: 3.0, 3601: 1.0}  # samples per side -> arc-seconds
MAX_RASTER_BYTES = 512 * 2**20  # a DEM read whole into float64 must fit in this [bytes]
_HGT_NAME = re.compile(r"^([NS])(\d{2})([EW])(\d{3})$", re.IGNORECASE)
# GeoTIFF tags and keys (GeoTIFF 1.1, OGC 19-008r4)
_PIXEL_SCALE, _TIEPOINT, _TRANSFORMATION, _GEOKEYS, _GDAL_NODATA = 33550, 33922, 34264, 34735, 42113
_RASTER_TYPE, _GEOGRAPHIC_TYPE, _PROJECTED_TYPE = 1025, 2048, 3072
_PIXEL_IS_POINT = 2
_USER_DEFINED = 32767


class TerrainError(TigrisError):
    """A DEM that cannot be used: unreadable, of an unknown CRS, too large, not covering, too void."""

    exit_code = ExitCode.CONFIG

    def __init__(self, path: Path | str, problem: str):
        self.path, self.problem = str(path), problem
        super().__init__(f"{path}: {problem}")


@dataclass(frozen=True)
class Raster:
    """Heights [m above the geoid] on a regular grid in `crs`; pixel (row, col) centred at
    (x0 + col dx, y0 + row dy). NaN marks a void."""

    heights_m: np.ndarray  # (rows, cols) float64
    crs: pyproj.CRS
    x0: float
    y0: float
    dx: float
    dy: float
    source: Path

    def _pixel(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        """(row, col), fractional, of CRS coordinates."""
        return ((np.asarray(y, dtype=float) - self.y0) / self.dy, (np.asarray(x, dtype=float) - self.x0) / self.dx)

    def covers(self, x, y) -> np.ndarray:
        """Whether CRS coordinates lie within the raster's pixel centres."""
        return within(self.heights_m, *self._pixel(x, y))

    def sample(self, x, y) -> np.ndarray:
        """Bilinear heights at CRS coordinates; NaN outside the raster or next to a void."""
        return bilinear(self.heights_m, *self._pixel(x, y))


def within(grid: np.ndarray, row, col) -> np.ndarray:
    """Whether fractional (row, col) positions lie within `grid`'s samples."""
    rows, cols = grid.shape
    return (col >= 0) & (col <= cols - 1) & (row >= 0) & (row <= rows - 1)


def bilinear(grid: np.ndarray, row, col) -> np.ndarray:
    """Bilinear values of `grid` (rows, cols) at fractional (row, col); NaN outside it or next to a NaN sample."""
    rows, cols = grid.shape
    c0 = np.clip(np.floor(col), 0, max(cols - 2, 0)).astype(int)
    r0 = np.clip(np.floor(row), 0, max(rows - 2, 0)).astype(int)
    fc, fr = np.clip(col - c0, 0, 1), np.clip(row - r0, 0, 1)
    c1, r1 = np.minimum(c0 + 1, cols - 1), np.minimum(r0 + 1, rows - 1)
    top = grid[r0, c0] * (1 - fc) + grid[r0, c1] * fc
    bottom = grid[r1, c0] * (1 - fc) + grid[r1, c1] * fc
    return np.where(within(grid, row, col), top * (1 - fr) + bottom * fr, np.nan)


def read_dem(path: Path | str) -> Raster:
    """The raster of an `.hgt` tile or a GeoTIFF (`.tif`, `.tiff`), by the file's suffix."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".hgt":
        return read_hgt(path)
    if suffix in (".tif", ".tiff"):
        return read_geotiff(path)
    raise TerrainError(path, f"unknown DEM format {suffix or '(no suffix)'!r}: give an SRTM .hgt tile or a GeoTIFF "
                             "(.tif, .tiff)")


def _read_bytes(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except OSError as err:
        raise TerrainError(path, f"cannot read the DEM: {err.strerror or err}") from None


def read_hgt(path: Path | str) -> Raster:
    """An SRTM `.hgt` tile (module docstring)."""
    path = Path(path)
    match = _HGT_NAME.match(path.stem)
    if match is None:
        raise TerrainError(path, "an .hgt tile's name must give its south-west corner, as N39W075.hgt")
    raw = _read_bytes(path)
    side = int(round((len(raw) / 2) ** 0.5))
    if side not in HGT_SIZES or side * side * 2 != len(raw):
        raise TerrainError(path, f"{len(raw)} bytes is not an SRTM tile (1201 x 1201 or 3601 x 3601 int16 heights)")
    ns, lat, ew, lon = match.groups()
    south = int(lat) * (1 if ns.upper() == "N" else -1)
    west = int(lon) * (1 if ew.upper() == "E" else -1)
    heights = np.frombuffer(raw, dtype=">i2").reshape(side, side).astype(float)
    heights[heights == SRTM_VOID] = np.nan
    step = 1.0 / (side - 1)
    return Raster(heights, pyproj.CRS.from_epsg(4326), float(west), float(south + 1), step, -step, path)


def _geokeys(directory) -> dict[int, int]:
    """The GeoKeyDirectory's keys held inline (location 0): key id -> value."""
    d = [int(v) for v in directory]
    if len(d) < 4:
        return {}
    keys = {}
    for k in range(d[3]):
        key, location, _count, value = d[4 + 4 * k : 8 + 4 * k]
        if location == 0:
            keys[key] = value
    return keys


def read_geotiff(path: Path | str) -> Raster:
    """A one-band GeoTIFF in a CRS with an EPSG code (module docstring)."""
    import tifffile  # only a GeoTIFF needs it

    path = Path(path)
    try:
        with tifffile.TiffFile(path) as tif:
            page = tif.pages[0]
            tags = {tag.code: tag.value for tag in page.tags.values()}
            shape = page.shape
            if len(shape) != 2:
                raise TerrainError(path, f"a DEM has one band; this image's shape is {shape}")
            if shape[0] * shape[1] * 8 > MAX_RASTER_BYTES:
                raise TerrainError(path, f"{shape[0]} x {shape[1]} samples exceed the memory bound of "
                                         f"{MAX_RASTER_BYTES // 2**20} MiB: crop the DEM to the area, or resample it coarser")
            heights = page.asarray().astype(float)
    except TerrainError:
        raise
    except (OSError, ValueError, IndexError, tifffile.TiffFileError) as err:  # IndexError: a file with no image
        raise TerrainError(path, f"cannot read the GeoTIFF: {err}") from None
    keys = _geokeys(tags.get(_GEOKEYS, ()))
    crs = _crs(path, keys)
    x0, y0, dx, dy = _placement(path, tags, keys)
    nodata = tags.get(_GDAL_NODATA)
    if nodata is not None:
        try:
            heights[heights == float(str(nodata).strip("\x00 "))] = np.nan
        except ValueError:
            raise TerrainError(path, f"GDAL_NODATA {nodata!r} is not a number") from None
    heights[heights == SRTM_VOID] = np.nan
    return Raster(heights, crs, x0, y0, dx, dy, path)


def _crs(path: Path, keys: dict[int, int]) -> pyproj.CRS:
    code = keys.get(_PROJECTED_TYPE) or keys.get(_GEOGRAPHIC_TYPE)
    if code is None or code == _USER_DEFINED:
        raise TerrainError(path, "unknown CRS: the GeoTIFF names no EPSG code (ProjectedCSType or GeographicType); "
                                 "reproject it to one, e.g. gdalwarp -t_srs EPSG:4326")
    try:
        return pyproj.CRS.from_epsg(code)
    except pyproj.exceptions.CRSError:
        raise TerrainError(path, f"unknown CRS: EPSG:{code} is not in the PROJ database") from None


def _placement(path: Path, tags: dict, keys: dict[int, int]) -> tuple[float, float, float, float]:
    """(x0, y0, dx, dy): the centre of pixel (0, 0) and the steps, from the tie point and scale or the transformation."""
    if _TRANSFORMATION in tags:
        m = [float(v) for v in tags[_TRANSFORMATION]]
        if len(m) != 16 or m[1] != 0 or m[4] != 0:
            raise TerrainError(path, "a rotated or sheared ModelTransformation is not supported: reproject the DEM")
        corner_x, dx, corner_y, dy = m[3], m[0], m[7], m[5]
    elif _TIEPOINT in tags and _PIXEL_SCALE in tags:
        tie = [float(v) for v in tags[_TIEPOINT]]
        scale = [float(v) for v in tags[_PIXEL_SCALE]]
        i, j, x, y = tie[0], tie[1], tie[3], tie[4]
        dx, dy = scale[0], -scale[1]
        corner_x, corner_y = x - i * dx, y - j * dy
    else:
        raise TerrainError(path, "the GeoTIFF has no georeferencing (ModelTiepoint and ModelPixelScale, or "
                                 "ModelTransformation)")
    if dx == 0 or dy == 0:
        raise TerrainError(path, "the GeoTIFF's pixel scale is zero")
    if keys.get(_RASTER_TYPE) == _PIXEL_IS_POINT:  # the tie point is a pixel's centre
        return corner_x, corner_y, dx, dy
    return corner_x + dx / 2, corner_y + dy / 2, dx, dy
