"""Reading a DEM (terrain/dem.py) and sampling it under a mission (terrain/ground.py): SRTM tiles and
GeoTIFFs in a geographic and a projected CRS give the ground they hold, and every bad DEM is refused
with its file and its problem."""

from __future__ import annotations

import numpy as np
import pyproj
import pytest

from tigris_companion import geometry
from tests.terrain.dems import GEOGRAPHIC, POINT, void, write_geotiff, write_hgt
from tigris_companion.terrain import dem as dem_module
from tigris_companion.terrain.dem import SRTM_VOID, TerrainError, read_dem
from tigris_companion.terrain.ground import terrain_for

STEP_M = 60.0


def ramp(lat, lon):
    """About 900 m under the default mission, rising 111 m per 0.001 degrees north... a plane in degrees."""
    return 1000.0 * (lat - 39.0) + 500.0 * (lon + 75.0)


def _ground(mission, path, margin_m=300.0):
    return terrain_for(read_dem(path), mission.origin.geo(), mission.area_en_m, margin_m, STEP_M)


def _check_points(mission, ground, truth, tol_m):
    """The ground at points over the area equals `truth(lat, lon)` to `tol_m`."""
    rng = np.random.default_rng(0)
    lo, hi = mission.area_en_m.min(axis=0), mission.area_en_m.max(axis=0)
    e, n = rng.uniform(lo[0], hi[0], 400), rng.uniform(lo[1], hi[1], 400)
    keep = geometry.distance_outside_m(mission.area_en_m, e, n) <= 0
    e, n = e[keep], n[keep]
    lat, lon, _ = mission.origin.geo().to_geodetic(e, n, 0.0)
    np.testing.assert_allclose(ground.height_amsl_m(e, n), truth(lat, lon), atol=tol_m)


def test_an_srtm_tile_gives_its_heights_under_the_mission(tmp_path, default_mission):
    path = write_hgt(tmp_path, 39, -75, ramp)
    raster = read_dem(path)
    assert raster.heights_m.shape == (1201, 1201) and raster.crs.to_epsg() == 4326
    assert raster.sample(-75.0, 40.0) == pytest.approx(ramp(40.0, -75.0), abs=0.5)  # the NW corner sample
    ground = _ground(default_mission, path)
    assert ground.voids_filled == 0
    _check_points(default_mission, ground, ramp, tol_m=0.6)  # int16 rounding, and linear between samples


def test_a_projected_geotiff_gives_its_heights_under_the_mission(tmp_path, default_mission):
    """UTM zone 18N (EPSG:32618) metres, 30 m pixels, heights a plane in easting and northing."""
    utm = pyproj.Transformer.from_crs(4326, 32618, always_xy=True)
    x0, y0 = (round(v, -3) for v in utm.transform(-74.66, 39.74))
    plane = lambda x, y: 150.0 + 0.02 * (x - x0) - 0.03 * (y - y0)  # noqa: E731
    rows, cols = 300, 300  # 9 km
    x = x0 + 30.0 * (np.arange(cols) + 0.5)
    y = y0 - 30.0 * (np.arange(rows) + 0.5)
    heights = plane(x[None, :], y[:, None])
    ground = _ground(default_mission, write_geotiff(tmp_path / "utm.tif", heights, (x0, y0), (30.0, 30.0), 32618))

    def truth(lat, lon):
        return plane(*utm.transform(lon, lat))

    _check_points(default_mission, ground, truth, tol_m=0.05)


def test_a_geographic_geotiff_with_pixel_centres_tied(tmp_path, default_mission):
    step = 1 / 3600
    lat = 39.75 - step * np.arange(400)
    lon = -74.66 + step * np.arange(400)
    heights = ramp(lat[:, None], lon[None, :])
    path = write_geotiff(tmp_path / "geo.tif", heights, (-74.66, 39.75), (step, step), 4326, model=GEOGRAPHIC,
                         raster=POINT)
    _check_points(default_mission, _ground(default_mission, path), ramp, tol_m=0.05)


def test_a_dem_that_misses_part_of_the_area_names_the_part(tmp_path, default_mission):
    west = tmp_path / "w"
    west.mkdir()
    path = write_hgt(west, 39, -76, ramp)  # ends at 75 W: the area lies east of it
    with pytest.raises(TerrainError, match="does not cover the search area plus 300 m") as info:
        _ground(default_mission, path)
    assert info.value.path == str(path) and "longitude -74.6" in info.value.problem


def test_small_voids_are_filled_and_counted_and_wide_ones_refused(tmp_path, default_mission):
    step = 1 / 3600
    lat = 39.75 - step * np.arange(400)
    lon = -74.66 + step * np.arange(400)
    heights = ramp(lat[:, None], lon[None, :])
    small = write_geotiff(tmp_path / "small.tif", void(heights, slice(150, 152), slice(150, 152)), (-74.66, 39.75),
                          (step, step), 4326, model=GEOGRAPHIC, raster=POINT)
    ground = _ground(default_mission, small)
    assert ground.voids_filled > 0
    _check_points(default_mission, ground, ramp, tol_m=1.0)
    wide = write_geotiff(tmp_path / "wide.tif", void(heights, slice(100, 200), slice(100, 200)), (-74.66, 39.75),
                         (step, step), 4326, model=GEOGRAPHIC, raster=POINT)
    with pytest.raises(TerrainError, match="a void wider than 6 samples"):
        _ground(default_mission, wide)


def test_gdal_nodata_is_a_void(tmp_path):
    heights = np.full((4, 4), 10.0)
    heights[1, 1] = -9999.0
    path = write_geotiff(tmp_path / "nd.tif", heights, (0.0, 4.0), (1.0, 1.0), 32618, nodata=-9999)
    raster = read_dem(path)
    assert np.isnan(raster.heights_m[1, 1]) and np.isfinite(raster.heights_m[0, 0])
    assert SRTM_VOID not in raster.heights_m


@pytest.mark.parametrize("name, content, problem", [
    ("dem.png", b"\x89PNG", "unknown DEM format '.png'"),
    ("N39W075.hgt", b"\x00" * 1000, "1000 bytes is not an SRTM tile"),
    ("tile.hgt", b"\x00" * (2 * 1201 * 1201), "name must give its south-west corner"),
    ("broken.tif", b"II*\x00garbage", "cannot read the GeoTIFF"),
])
def test_an_unreadable_dem_is_refused_with_its_file(tmp_path, name, content, problem):
    path = tmp_path / name
    path.write_bytes(content)
    with pytest.raises(TerrainError, match=problem) as info:
        read_dem(path)
    assert str(path) in str(info.value)


def test_a_missing_file_is_refused(tmp_path):
    with pytest.raises(TerrainError, match="cannot read the DEM"):
        read_dem(tmp_path / "N39W075.hgt")


def test_a_geotiff_without_a_known_crs_is_refused(tmp_path):
    with pytest.raises(TerrainError, match="unknown CRS: the GeoTIFF names no EPSG code"):
        read_dem(write_geotiff(tmp_path / "nocrs.tif", np.zeros((4, 4)), (0.0, 4.0), (1.0, 1.0), None))
    with pytest.raises(TerrainError, match="EPSG:38527 is not in the PROJ database"):
        read_dem(write_geotiff(tmp_path / "bad.tif", np.zeros((4, 4)), (0.0, 4.0), (1.0, 1.0), 38527))


def test_a_dem_over_the_memory_bound_is_refused_before_it_is_read(tmp_path, monkeypatch):
    monkeypatch.setattr(dem_module, "MAX_RASTER_BYTES", 8 * 15)
    with pytest.raises(TerrainError, match="4 x 4 samples exceed the memory bound"):
        read_dem(write_geotiff(tmp_path / "big.tif", np.zeros((4, 4)), (0.0, 4.0), (1.0, 1.0), 32618))
