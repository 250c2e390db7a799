"""``gcs-planner scenario``: zone files + lat/lon -> a geographic scenario TOML (CliRunner, in process)."""

from __future__ import annotations

import json
import tomllib

import numpy as np
import pytest
import tifffile
from typer.testing import CliRunner

from gcs_planner.cli.app import app
from gcs_planner.scenario import load_scenario

START, GOAL = "47.3975,8.5455", "47.4005,8.5485"
U = [[8.5460, 47.3985], [8.5475, 47.3985], [8.5475, 47.3995], [8.5470, 47.3995], [8.5470, 47.3989],
     [8.5465, 47.3989], [8.5465, 47.3995], [8.5460, 47.3995]]


def _zones(tmp_path, *features, name="zones.geojson"):
    p = tmp_path / name
    p.write_text(json.dumps({"type": "FeatureCollection", "features": list(features)}))
    return p


def _poly(ring, **props):
    return {"type": "Feature", "properties": props, "geometry": {"type": "Polygon", "coordinates": [ring]}}


def _run(*args):
    return CliRunner().invoke(app, ["scenario", *map(str, args)])


def _one_error_line(res, code, *must_say):
    assert res.exit_code == code, res.output
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    err = [ln for ln in lines if ln.startswith("error:")]
    assert len(err) == 1 and "Traceback" not in res.output, res.output
    for s in must_say:
        assert s in err[0], err[0]
    return err[0]


def test_writes_a_geographic_scenario_that_loads(tmp_path):
    z = _zones(tmp_path, _poly(U, name="hangar", ceiling_agl_m=80),
               {"type": "Feature", "properties": {"name": "mast", "radius_m": 20},
                "geometry": {"type": "Point", "coordinates": [8.5490, 47.3990]}})
    out = tmp_path / "site.toml"
    res = _run("--zones", z, "--start", START, "--goal", GOAL, "--formation", "v:5", "-o", out)
    assert res.exit_code == 0, res.output
    assert "zone 'hangar': polygon 8 vertices, from the ground to 80 m AGL" in res.output
    assert "zone 'mast': cylinder r 20 m" in res.output and f"wrote {out}" in res.output
    tree = tomllib.loads(out.read_text())
    assert tree["start"]["lat_deg"] == 47.3975 and "points_deg" in tree["nfz_polygon"][0]
    assert set(tree["origin"]) == {"lat_deg", "lon_deg", "alt_m"}  # pinned
    sc = load_scenario(out)
    assert sc.n_uav == 5 and sc.formation.kind.value == "v" and len(sc.polygons) == 1 and len(sc.nfz) == 1
    assert sc.polygons[0].ceiling_m == pytest.approx(80.0) and sc.polygons[0].name == "hangar"
    assert sc.origin.alt_m == 0.0 and sc.start_m[2] == pytest.approx(20.0)
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no temp file left


def test_a_plan_fence_gives_zones_and_the_area(tmp_path):
    sq = [[47.3960, 8.5430], [47.3960, 8.5510], [47.4020, 8.5510], [47.4020, 8.5430]]
    tree = {"fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
            "geoFence": {"version": 2, "circles": [], "polygons": [
                {"inclusion": True, "polygon": sq, "version": 1},
                {"inclusion": False, "polygon": [[lat, lon] for lon, lat in U], "version": 1}]},
            "mission": {"version": 2, "firmwareType": 12, "vehicleType": 2, "cruiseSpeed": 15, "hoverSpeed": 5,
                        "plannedHomePosition": [47.39, 8.54, 488], "items": []},
            "rallyPoints": {"version": 2, "points": []}}
    p = tmp_path / "drawn.plan"
    p.write_text(json.dumps(tree))
    out = tmp_path / "s.toml"
    res = _run("--zones", p, "--start", START, "--goal", GOAL, "--formation", "diamond:4", "--ground-amsl", 488,
               "-o", out)
    assert res.exit_code == 0, res.output
    assert "1 zone, 1 area" in res.output
    sc = load_scenario(out)
    assert len(sc.polygons) == 1 and len(sc.area_m) == 4 and sc.origin.alt_m == 488.0
    b = sc.bounds  # the area's bounding box
    area = np.asarray(sc.area_m)
    assert b.x_min_m <= area[:, 0].min() and area[:, 0].max() <= b.x_max_m


def test_a_zone_over_a_start_slot_is_refused_naming_it(tmp_path):
    lon, lat = 8.5455, 47.3975
    box = [[lon - 0.0003, lat - 0.0002], [lon + 0.0003, lat - 0.0002], [lon + 0.0003, lat + 0.0002],
           [lon - 0.0003, lat + 0.0002]]
    z = _zones(tmp_path, _poly(U, name="hangar"), _poly(box, name="apron"))
    out = tmp_path / "site.toml"
    res = _run("--zones", z, "--start", START, "--goal", GOAL, "-o", out)
    _one_error_line(res, 3, "zone 'apron' (zones.geojson feature 1 'apron') covers start slot", "--start")
    assert not out.exists()
    # a floor above the formation lets it start underneath
    z = _zones(tmp_path, _poly(box, name="apron", floor_agl_m=40, ceiling_agl_m=60))
    assert _run("--zones", z, "--start", START, "--goal", GOAL, "-o", out).exit_code == 0


@pytest.mark.parametrize("args, code, must_say", [
    (["--start", "47.3975", "--goal", GOAL], 3, "want LAT,LON"),
    (["--start", START, "--goal", GOAL, "--formation", "wedge:3"], 3, "unknown formation 'wedge'"),
    (["--start", START, "--goal", GOAL, "--formation", "v:0"], 3, "1..254"),
    (["--start", START, "--goal", GOAL, "--alt", "20", "--alt-amsl", "500"], 3, "not both"),
    (["--start", START, "--goal", START], 3, "coincides"),
])
def test_bad_options_exit_3_with_one_line(tmp_path, args, code, must_say):
    z = _zones(tmp_path, _poly(U))
    _one_error_line(_run("--zones", z, *args, "-o", tmp_path / "s.toml"), code, must_say)


def test_bad_zone_files_exit_4_naming_the_file_and_the_feature(tmp_path):
    bow = [[8.5460, 47.3985], [8.5475, 47.3995], [8.5475, 47.3985], [8.5460, 47.3995]]
    z = _zones(tmp_path, _poly(U), _poly(bow, name="bow"))
    _one_error_line(_run("--zones", z, "--start", START, "--goal", GOAL, "-o", tmp_path / "s.toml"), 4,
                    "zones.geojson: feature 1 'bow':", "not simple")
    _one_error_line(_run("--zones", tmp_path / "nope.kml", "--start", START, "--goal", GOAL, "-o",
                         tmp_path / "s.toml"), 4, "nope.kml: no such file")
    two = _zones(tmp_path, _poly(U), _poly(U), name="two.geojson")
    _one_error_line(_run("--area", two, "--start", START, "--goal", GOAL, "-o", tmp_path / "s.toml"), 3,
                    "holds 2 shapes")


def _dem(path, lat0=47.41, lon0=8.53, n=81, d=0.0005):
    rows, cols = np.arange(n)[:, None], np.arange(n)[None, :]
    lat = lat0 - (rows + 0.5) * d
    lon = lon0 + (cols + 0.5) * d
    data = (500.0 + 2000.0 * (lon - 8.53)).astype(np.float32) + 0.0 * lat.astype(np.float32)
    geokeys = [1, 1, 0, 3, 1024, 0, 1, 2, 1025, 0, 1, 1, 2048, 0, 1, 4326]
    tifffile.imwrite(path, data, extratags=[(33550, "d", 3, (d, d, 0.0), True),
                                            (33922, "d", 6, (0.0, 0.0, 0.0, lon0, lat0, 0.0), True),
                                            (34735, "H", len(geokeys), geokeys, True)])
    return path


def test_a_dem_sets_the_ground_the_origin_and_the_ceiling(tmp_path):
    dem = _dem(tmp_path / "dem.tif")
    z = _zones(tmp_path, _poly(U, name="hangar", ceiling_agl_m=50))
    out = tmp_path / "site.toml"
    res = _run("--zones", z, "--start", START, "--goal", GOAL, "--dem", dem, "--alt", 25, "-o", out)
    assert res.exit_code == 0, res.output
    tree = tomllib.loads(out.read_text())
    assert tree["terrain"] == {"kind": "geotiff", "file": "dem.tif"}  # relative to the TOML
    sc = load_scenario(out)
    o = sc.origin
    assert o.alt_m == pytest.approx(500.0 + 2000.0 * (o.lon_deg - 8.53), abs=0.05)  # the DEM's ground there
    g = float(sc.terrain.height_m(sc.start_m[0], sc.start_m[1]))
    assert sc.start_m[2] == pytest.approx(g + 25.0, abs=1e-3)
    assert sc.limits.alt_max_m > 60.0  # the base's ceiling raised by the highest ground in the bounds
