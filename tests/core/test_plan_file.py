import json

import numpy as np
import pytest

from gcs_planner.errors import PlanFileError
from gcs_planner.plan import GeoOrigin, NoFlyZoneM, Plan
from gcs_planner.plan_file import read_plan, write_plan


def _plan() -> Plan:
    wp = np.zeros((2, 4, 3))
    wp[:, :, 0] = [0, 100, 200, 300]
    wp[1, :, 1] = 30.0
    wp[:, :, 2] = [50, 60, 60, 50]
    return Plan(
        scenario_name="t",
        origin=GeoOrigin(lat_deg=47.397742, lon_deg=8.545594, alt_m=488.0),
        waypoints_m=wp,
        times_s=np.array([0.0, 10.0, 20.0, 30.0]),
        nfz=(NoFlyZoneM(x_m=150, y_m=80, radius_m=20, height_m=200),),
        safety_distance_m=5.0,
        fitness=float("nan"),
        costs={"length": 1.0},
        convergence_best=np.array([3.0, 2.0]),
    )


def test_round_trip_keeps_paths_times_and_geodetic(tmp_path):
    p = _plan()
    path = write_plan(p, tmp_path / "r.json")
    q = read_plan(path)
    np.testing.assert_allclose(q.waypoints_m, p.waypoints_m)
    np.testing.assert_allclose(q.times_s, p.times_s)
    assert q.nfz == p.nfz and q.origin == p.origin and np.isnan(q.fitness)
    tree = json.loads(path.read_text())
    geo = np.array(tree["vehicles"][0]["waypoints_geo"])
    assert abs(geo[0, 0] - 47.397742) < 1e-9 and abs(geo[0, 2] - 538.0) < 1e-3
    # 300 m east moves the longitude, not the latitude
    assert geo[-1, 1] > geo[0, 1] and abs(geo[-1, 0] - geo[0, 0]) < 1e-5
    assert list(tmp_path.iterdir()) == [path]  # no temp file left behind


def test_position_at_interpolates_legs():
    p = _plan()
    np.testing.assert_allclose(p.position_at(15.0)[0], [150.0, 0.0, 60.0])
    assert p.position_at(np.array([0.0, 30.0, 99.0])).shape == (2, 3, 3)
    np.testing.assert_allclose(p.leg_speeds_mps()[0, 0], np.hypot(100, 10) / 10)


@pytest.mark.parametrize(
    "mutate, key",
    [
        (lambda t: t.pop("plan"), "plan"),
        (lambda t: t["plan"].__setitem__("times_s", "x"), "times_s"),
        (lambda t: t["plan"]["origin"].__setitem__("lat_deg", "north"), "plan.origin.lat_deg"),
        (lambda t: t.__setitem__("version", 9), "version"),
    ],
)
def test_malformed_file_names_the_key(tmp_path, mutate, key):
    path = write_plan(_plan(), tmp_path / "r.json")
    tree = json.loads(path.read_text())
    mutate(tree)
    path.write_text(json.dumps(tree))
    with pytest.raises(PlanFileError) as ei:
        read_plan(path)
    assert str(path) in str(ei.value) and (key in str(ei.value) or "times" in str(ei.value))


def test_not_json_is_a_clear_error(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{nope")
    with pytest.raises(PlanFileError, match="invalid JSON at line 1"):
        read_plan(bad)


def test_written_file_has_the_usual_mode(tmp_path):
    import os
    import stat

    old = os.umask(0o022)
    try:
        path = write_plan(_plan(), tmp_path / "m.json")
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == 0o644


def _polygon_plan() -> Plan:
    from dataclasses import replace

    from gcs_planner.plan import PolygonZoneM

    u = PolygonZoneM(outer_m=((80, -40), (80, 40), (140, 40), (140, -40), (120, -40), (120, 20), (100, 20),
                              (100, -40)), ceiling_m=120.0, name="u")
    holed = PolygonZoneM(outer_m=((0, 100), (50, 100), (50, 150), (0, 150)),
                         holes_m=(((10, 110), (40, 110), (40, 140)),), floor_m=20.0, ceiling_m=90.0)
    return replace(_plan(), polygons=(u, holed), area_m=((-50, -200), (400, -200), (400, 200), (-50, 200)))


def test_polygons_and_area_round_trip(tmp_path):
    p = _polygon_plan()
    path = write_plan(p, tmp_path / "r.json")
    q = read_plan(path)
    assert q.polygons == p.polygons and q.area_m == p.area_m
    tree = json.loads(path.read_text())["plan"]
    assert tree["polygons"][0] == {"outer_m": [list(v) for v in p.polygons[0].outer_m], "holes_m": [],
                                   "floor_m": None, "ceiling_m": 120.0, "name": "u"}
    assert tree["polygons"][1]["floor_m"] == 20.0 and len(tree["polygons"][1]["holes_m"]) == 1


def test_plan_orients_rings():
    from gcs_planner.plan import ring_area_m2

    p = _polygon_plan()
    assert ring_area_m2(p.polygons[0].outer_m) > 0 and ring_area_m2(p.polygons[1].holes_m[0]) < 0
    assert ring_area_m2(p.area_m) > 0 and p.polygons[0].floor_or_ground_m == float("-inf")


def test_old_file_without_polygons_reads_as_none(tmp_path):
    path = write_plan(_plan(), tmp_path / "r.json")
    tree = json.loads(path.read_text())
    del tree["plan"]["polygons"], tree["plan"]["area_m"]
    path.write_text(json.dumps(tree))
    q = read_plan(path)
    assert q.polygons == () and q.area_m == ()


@pytest.mark.parametrize("mutate, key, words", [
    (lambda z: z.__setitem__("outer_m", [[0, 0], [10, 10], [10, 0], [0, 10]]), "plan.polygons[0]", "not simple"),
    (lambda z: z.__setitem__("outer_m", [[0, 0], [1, 1]]), "plan.polygons[0]", "at least 3"),
    (lambda z: z.__setitem__("ceiling_m", "high"), "plan.polygons[0].ceiling_m", "expected float"),
    (lambda z: z.__setitem__("floor_m", 500.0), "plan.polygons[0]", "above floor_m"),
    (lambda z: z.__setitem__("holes_m", [[[0, 0], [1, 0], [0, 1]]]), "plan.polygons[0]", "not inside"),
    (lambda z: z.__setitem__("radius_m", 1.0), "plan.polygons[0]", "unknown key"),
])
def test_malformed_polygon_names_the_key(tmp_path, mutate, key, words):
    path = write_plan(_polygon_plan(), tmp_path / "r.json")
    tree = json.loads(path.read_text())
    mutate(tree["plan"]["polygons"][0])
    path.write_text(json.dumps(tree))
    with pytest.raises(PlanFileError) as ei:
        read_plan(path)
    msg = str(ei.value)
    assert msg.startswith(f"{path}: {key}: ") and words in msg, msg


def test_malformed_area_names_the_key(tmp_path):
    path = write_plan(_polygon_plan(), tmp_path / "r.json")
    tree = json.loads(path.read_text())
    tree["plan"]["area_m"] = [[0, 0], [10, 10], [10, 0], [0, 10]]
    path.write_text(json.dumps(tree))
    with pytest.raises(PlanFileError, match=r"plan\.area_m: the area is not simple"):
        read_plan(path)
