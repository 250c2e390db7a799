"""Terrain height fields: analytic hills, bilinear grids, GeoTIFF DEM placement in the ENU frame."""

from __future__ import annotations

import math

import numpy as np
import pytest
import tifffile

from gcs_planner.errors import ConfigError
from gcs_planner.plan import GeoOrigin
from gcs_planner.scenario import Scenario, load_scenario
from gcs_planner.scenario.terrain import AnalyticTerrain, GridTerrain, load_geotiff, read_geotiff_dem


def test_analytic_hills_sum_and_shapes():
    t = AnalyticTerrain(base_m=5.0, hills=((0.0, 0.0, 100.0, 10.0, 20.0), (500.0, 0.0, -30.0, 50.0, 50.0)))
    assert t.height_m(0.0, 0.0) == pytest.approx(105.0 - 30.0 * math.exp(-0.5 * 100.0))
    # one sigma along x and along y
    assert t.height_m(10.0, 0.0) == pytest.approx(5.0 + 100.0 * math.exp(-0.5), abs=1e-9)
    assert t.height_m(0.0, 20.0) == pytest.approx(5.0 + 100.0 * math.exp(-0.5), abs=1e-9)
    assert t.height_m(500.0, 0.0) == pytest.approx(-25.0, abs=1e-6)
    x = np.linspace(-100, 600, 24).reshape(2, 3, 4)
    h = t.height_m(x, x * 0.1)
    assert h.shape == (2, 3, 4) and h.dtype == np.float64
    np.testing.assert_allclose(h.ravel(), [t.height_m(a, a * 0.1) for a in x.ravel()])
    assert AnalyticTerrain(base_m=7.0).height_m(np.zeros((3, 2)), np.ones((3, 2))).tolist() == [[7.0] * 2] * 3


def test_grid_bilinear_is_exact_on_a_plane_and_clamped_outside():
    x0, y0, cell = -100.0, 50.0, 10.0
    nx, ny = 7, 5
    xs = x0 + cell * np.arange(nx)
    ys = y0 + cell * np.arange(ny)
    X, Y = np.meshgrid(xs, ys)  # rows = y
    plane = lambda x, y: 3.0 + 0.2 * x - 0.7 * y  # noqa: E731
    g = GridTerrain(heights_m=plane(X, Y), x0_m=x0, y0_m=y0, cell_m=cell)
    rng = np.random.default_rng(1)
    px = rng.uniform(xs[0], xs[-1], size=(50, 3))
    py = rng.uniform(ys[0], ys[-1], size=(50, 3))
    h = g.height_m(px, py)
    assert h.shape == (50, 3)
    np.testing.assert_allclose(h, plane(px, py), atol=1e-10)
    np.testing.assert_allclose(g.height_m(xs[-1], ys[-1]), plane(xs[-1], ys[-1]), atol=1e-10)  # far corner node
    # clamped: outside the grid the nearest edge value is held
    assert g.height_m(x0 - 500.0, 70.0) == pytest.approx(plane(x0, 70.0))
    assert g.height_m(-70.0, 1e6) == pytest.approx(plane(-70.0, ys[-1]))


def test_grid_bilinear_matches_hand_computed_cell():
    g = GridTerrain(heights_m=np.array([[0.0, 10.0], [20.0, 50.0]]), x0_m=0.0, y0_m=0.0, cell_m=2.0)
    # u = 0.25, v = 0.5: (0*0.75 + 10*0.25)*0.5 + (20*0.75 + 50*0.25)*0.5 = 1.25 + 13.75
    assert g.height_m(0.5, 1.0) == pytest.approx(15.0)


def test_grid_from_npy_and_csv_files(tree, write_toml, tmp_path):
    heights = np.arange(12, dtype=float).reshape(3, 4) * 0.5
    np.save(tmp_path / "dem.npy", heights)
    np.savetxt(tmp_path / "dem.csv", heights, delimiter=",")
    for fname in ("dem.npy", "dem.csv"):
        tree["terrain"] = {"kind": "grid", "file": fname, "x0_m": -50.0, "y0_m": -100.0, "cell_m": 100.0}
        s = load_scenario(write_toml(tree, f"grid-{fname}.toml"))
        assert isinstance(s.terrain, GridTerrain)
        np.testing.assert_array_equal(s.terrain.heights_m, heights)
        # row 0 is the south edge: (x0 + 1 cell, y0 + 2 cells) -> heights[2, 1]
        assert s.terrain.height_m(50.0, 100.0) == pytest.approx(heights[2, 1])
        assert Scenario.from_dict(s.to_dict(), "<again>") == s


def test_inline_grid(tree, write_toml):
    tree["terrain"] = {"kind": "grid", "heights_m": [[0.0, 1.0], [2.0, 3.0]], "cell_m": 300.0, "x0_m": -50.0}
    s = load_scenario(write_toml(tree))
    assert s.terrain.height_m(100.0, 150.0) == pytest.approx(1.5)
    assert Scenario.from_dict(s.to_dict()) == s


def test_grid_needs_file_or_inline(tree, write_toml):
    tree["terrain"] = {"kind": "grid", "cell_m": 10.0}
    path = write_toml(tree)
    with pytest.raises(ConfigError) as info:
        load_scenario(path)
    assert info.value.field == "terrain.file" and str(path) in str(info.value)


# --------------------------------------------------------------------------- GeoTIFF

LAT0, LON0 = 47.40, 8.50  # DEM north-west corner (pixel edge, PixelIsArea) [deg]
DLAT, DLON = 0.0005, 0.0005  # pixel size [deg]
ROWS, COLS = 81, 81  # 0.04 deg x 0.04 deg
ORIGIN = GeoOrigin(lat_deg=47.38, lon_deg=8.52, alt_m=500.0)  # inside the tile


def _dem_height(lat, lon):
    """The synthetic DEM: a tilted plane in (lat, lon) [m AMSL]."""
    return 600.0 + 3000.0 * (lon - 8.52) + 5000.0 * (lat - 47.38)


def _write_geotiff(path, *, pixel_is_point=False, holes=False):
    half = 0.0 if pixel_is_point else 0.5
    rows = np.arange(ROWS)[:, None]
    cols = np.arange(COLS)[None, :]
    lat = LAT0 - (rows + half) * DLAT
    lon = LON0 + (cols + half) * DLON
    data = _dem_height(lat, lon).astype(np.float32)
    if holes:  # SRTM style: int16 metres with -32768 holes
        data = np.round(data).astype(np.int16)
        data[40, 40] = -32768
        data[10:13, 60:62] = -32768
    geokeys = [1, 1, 0, 3, 1024, 0, 1, 2, 1025, 0, 1, 2 if pixel_is_point else 1, 2048, 0, 1, 4326]
    tifffile.imwrite(
        path,
        data,
        extratags=[
            (33550, "d", 3, (DLON, DLAT, 0.0), True),
            (33922, "d", 6, (0.0, 0.0, 0.0, LON0, LAT0, 0.0), True),
            (34735, "H", len(geokeys), geokeys, True),
            (42113, "s", 0, "-32768", True),
        ],
    )
    return path


def _expected_frame_z(x, y):
    """Independent check with WGS-84 radii: local lat/lon of ENU (x, y); frame z = AMSL - origin alt
    (the Plan convention, gcs_planner.geo: no tangent-plane curvature drop)."""
    a, f = 6378137.0, 1 / 298.257223563
    e2 = f * (2 - f)
    phi = math.radians(ORIGIN.lat_deg)
    w = 1 - e2 * math.sin(phi) ** 2
    m_rad = a * (1 - e2) / w**1.5  # meridional radius
    n_rad = a / math.sqrt(w)  # prime vertical radius
    lat = ORIGIN.lat_deg + np.degrees(y / m_rad)
    lon = ORIGIN.lon_deg + np.degrees(x / (n_rad * math.cos(phi)))
    return _dem_height(lat, lon) - ORIGIN.alt_m


@pytest.mark.parametrize("pixel_is_point", [False, True])
def test_geotiff_placement_in_enu(tmp_path, pixel_is_point):
    path = _write_geotiff(tmp_path / "dem.tif", pixel_is_point=pixel_is_point)
    dem = read_geotiff_dem(path)
    assert dem.heights_amsl_m.shape == (ROWS, COLS)
    g = load_geotiff(path, ORIGIN, x_min_m=-1200.0, x_max_m=1200.0, y_min_m=-1000.0, y_max_m=1400.0,
                     resolution_m=50.0)
    assert g.x0_m == -1200.0 and g.y0_m == -1000.0 and g.cell_m == 50.0
    rng = np.random.default_rng(3)
    x = rng.uniform(-1200.0, 1200.0, 40)
    y = rng.uniform(-1000.0, 1400.0, 40)
    # the slopes are ~0.04 m/m, so 0.1 m is ~2.5 m of placement; half a pixel would be ~19-28 m
    np.testing.assert_allclose(g.height_m(x, y), _expected_frame_z(x, y), atol=0.1)
    assert g.height_m(0.0, 0.0) == pytest.approx(600.0 - 500.0, abs=0.05)  # origin: AMSL - origin alt


def test_geotiff_nodata_is_filled(tmp_path):
    path = _write_geotiff(tmp_path / "holes.tif", holes=True)
    dem = read_geotiff_dem(path)
    assert np.isnan(dem.heights_amsl_m[40, 40]) and np.isnan(dem.heights_amsl_m).sum() == 7
    g = load_geotiff(path, ORIGIN, x_min_m=-1500.0, x_max_m=1500.0, y_min_m=-1500.0, y_max_m=1500.0,
                     resolution_m=25.0)
    assert np.all(np.isfinite(g.heights_m)) and g.heights_m.min() > -300.0  # no -32768 leaked in
    # a filled pixel takes a neighbour's value: within one pixel's worth of slope (~3 m) of the plane
    x = np.linspace(-1400, 1400, 57)
    X, Y = np.meshgrid(x, x)
    assert np.max(np.abs(g.height_m(X, Y) - _expected_frame_z(X, Y))) < 3.5  # + 0.5 m int16 rounding


def test_geotiff_scenario_toml_relative_path_and_roundtrip(tree, write_toml, tmp_path):
    _write_geotiff(tmp_path / "dem.tif")
    tree["origin"] = {"lat_deg": ORIGIN.lat_deg, "lon_deg": ORIGIN.lon_deg, "alt_m": ORIGIN.alt_m}
    tree["terrain"] = {"kind": "geotiff", "file": "dem.tif", "resolution_m": 20.0}
    tree["start_m"] = [0.0, 0.0, 200.0]
    tree["goal_m"] = [200.0, 0.0, 200.0]
    tree["limits"]["alt_max_m"] = 300.0
    tree["nfz"] = []
    s = load_scenario(write_toml(tree))
    assert isinstance(s.terrain, GridTerrain)
    assert s.terrain.height_m(0.0, 0.0) == pytest.approx(100.0, abs=0.05)
    d = s.to_dict()
    assert d["terrain"] == {"kind": "geotiff", "file": str((tmp_path / "dem.tif").resolve()), "resolution_m": 20.0}
    assert Scenario.from_dict(d, "<result.json>") == s


def test_geotiff_not_covering_the_bounds(tree, write_toml, tmp_path):
    _write_geotiff(tmp_path / "dem.tif")
    tree["origin"] = {"lat_deg": 47.30, "lon_deg": 8.52, "alt_m": 500.0}  # south of the tile
    tree["terrain"] = {"kind": "geotiff", "file": "dem.tif"}
    path = write_toml(tree)
    with pytest.raises(ConfigError) as info:
        load_scenario(path)
    assert info.value.field == "terrain.file" and "beyond the DEM" in str(info.value) and str(path) in str(info.value)


def test_geotiff_without_georeference(tmp_path, tree, write_toml):
    tifffile.imwrite(tmp_path / "plain.tif", np.zeros((4, 4), np.float32))
    tree["terrain"] = {"kind": "geotiff", "file": "plain.tif"}
    with pytest.raises(ConfigError, match="ModelPixelScaleTag"):
        load_scenario(write_toml(tree))


def test_embedded_terrain_is_paper_like():
    s = load_scenario("paper-5uav-v-11nfz")
    x = np.linspace(0, 10000, 201)
    X, Y = np.meshgrid(x, x)
    h = s.terrain.height_m(X, Y)
    assert 800.0 <= h.max() <= 1500.0 and h.min() >= 0.0
    assert h.max() + s.limits.clearance_m < s.limits.alt_max_m  # flyable above every hill


def test_analytic_grid_product_equals_pointwise_heights():
    t = AnalyticTerrain(base_m=12.0, hills=((100.0, 250.0, 300.0, 80.0, 40.0),
                                            (900.0, -50.0, -60.0, 200.0, 300.0)))
    xs = np.linspace(-200.0, 1200.0, 37)
    ys = np.linspace(-400.0, 800.0, 23)
    gx, gy = np.meshgrid(xs, ys)
    grid = t.height_grid_m(xs, ys)
    assert grid.shape == (23, 37)  # rows follow y, columns x
    np.testing.assert_allclose(grid, t.height_m(gx, gy), rtol=0, atol=1e-9)
    assert np.all(AnalyticTerrain(base_m=3.0).height_grid_m(xs, ys) == 3.0)
