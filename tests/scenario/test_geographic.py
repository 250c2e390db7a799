"""The geographic form of a scenario: lat/lon inputs read to the same scenario as their ENU form.

Independent check of the frame: every geographic point goes through pymap3d (gcs_planner.geo)
about the origin, and the tree built by hand in ENU must give an equal Scenario.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

from gcs_planner.errors import ConfigError
from gcs_planner.geo import enu_to_geodetic, geodetic_to_enu
from gcs_planner.plan import GeoOrigin, points_in_ring
from gcs_planner.scenario import Scenario
from gcs_planner.scenario.geographic import is_geographic
from gcs_planner.scenario.reader import geographic_tree

from tests.scenario.conftest import BASE

ORIGIN = GeoOrigin(lat_deg=47.397742, lon_deg=8.545594, alt_m=488.0)
U_M = [[60.0, -30.0], [120.0, -30.0], [120.0, 30.0], [105.0, 30.0], [105.0, -15.0], [75.0, -15.0], [75.0, 30.0],
       [60.0, 30.0]]


def _geo(xy, origin=ORIGIN):
    g = enu_to_geodetic(np.array([[x, y, 0.0] for x, y in xy]), origin)
    return [[float(a), float(b)] for a, b, _ in g]


def _enu_tree():
    t = copy.deepcopy(BASE)
    t["terrain"] = {"kind": "analytic", "base_m": 0.0, "hills": []}  # flat: AGL is frame z
    t["nfz"] = [{"x_m": 150.0, "y_m": 60.0, "radius_m": 15.0, "height_m": 40.0}]
    t["nfz_polygon"] = [{"name": "U", "points_m": U_M, "floor_m": 5.0, "ceiling_m": 50.0}]
    t["area"] = {"points_m": [[-40.0, -90.0], [240.0, -90.0], [240.0, 90.0], [-40.0, 90.0]]}
    return t


def _geo_tree():
    t = _enu_tree()
    (s,), (g,) = _geo([t["start_m"][:2]]), _geo([t["goal_m"][:2]])
    del t["start_m"], t["goal_m"]
    t["start"] = {"lat_deg": s[0], "lon_deg": s[1], "alt_amsl_m": ORIGIN.alt_m + 20.0}
    t["goal"] = {"lat_deg": g[0], "lon_deg": g[1], "alt_agl_m": 20.0}  # flat ground at z 0: AGL = z
    (c,) = _geo([[150.0, 60.0]])
    t["nfz"] = [{"lat_deg": c[0], "lon_deg": c[1], "radius_m": 15.0, "height_amsl_m": ORIGIN.alt_m + 40.0}]
    t["nfz_polygon"] = [{"name": "U", "points_deg": _geo(U_M), "floor_agl_m": 5.0, "ceiling_amsl_m": ORIGIN.alt_m + 50}]
    t["area"] = {"points_deg": _geo(t["area"]["points_m"])}
    return t


def test_geographic_and_enu_forms_give_the_same_scenario():
    enu = Scenario.from_dict(_enu_tree(), "enu.toml")
    geo_tree = _geo_tree()
    assert is_geographic(geo_tree) and not is_geographic(_enu_tree())
    geo = Scenario.from_dict(geo_tree, "geo.toml")
    assert geo.origin == enu.origin and geo.bounds == enu.bounds
    np.testing.assert_allclose(geo.start_m, enu.start_m, atol=2e-3)
    np.testing.assert_allclose(geo.goal_m, enu.goal_m, atol=2e-3)
    np.testing.assert_allclose(geo.nfz_array(), enu.nfz_array(), atol=2e-3)
    (pg,), (pe,) = geo.polygons, enu.polygons
    np.testing.assert_allclose(pg.outer_m, pe.outer_m, atol=2e-3)
    assert (pg.floor_m, pg.ceiling_m, pg.name) == (pe.floor_m, pe.ceiling_m, pe.name)
    np.testing.assert_allclose(geo.area_m, enu.area_m, atol=2e-3)
    # to_dict is the ENU form (plus the origin): it reads back to the same scenario
    back = Scenario.from_dict(geo.to_dict(), "back")
    assert back == geo and not is_geographic(geo.to_dict())


def test_origin_and_bounds_are_picked_when_absent():
    t = _geo_tree()
    del t["bounds"]
    t["origin"] = {"alt_m": ORIGIN.alt_m}  # only the ground altitude: lat/lon picked
    sc = Scenario.from_dict(t, "auto.toml")
    pts = t["area"]["points_deg"]
    lats, lons = [p[0] for p in pts], [p[1] for p in pts]
    assert sc.origin.lat_deg == pytest.approx(round((min(lats) + max(lats)) / 2, 7), abs=1e-9)
    assert sc.origin.lon_deg == pytest.approx(round((min(lons) + max(lons)) / 2, 7), abs=1e-9)
    assert sc.origin.alt_m == ORIGIN.alt_m
    area = np.asarray(sc.area_m)
    b = sc.bounds
    # the area's bounding box, rounded out to whole metres
    assert b.x_min_m <= area[:, 0].min() < b.x_min_m + 1 and b.x_max_m - 1 < area[:, 0].max() <= b.x_max_m
    assert b.y_min_m <= area[:, 1].min() < b.y_min_m + 1 and b.y_max_m - 1 < area[:, 1].max() <= b.y_max_m
    # heights: AMSL inputs are frame z = AMSL - origin altitude
    assert sc.start_m[2] == pytest.approx(20.0)
    del t["origin"]  # no DEM, no altitude: the ground is at 0 m AMSL
    t["start"]["alt_amsl_m"] = 20.0
    t["nfz"][0]["height_amsl_m"] = 40.0
    t["nfz_polygon"][0]["ceiling_amsl_m"] = 50.0
    assert Scenario.from_dict(t, "auto.toml").origin.alt_m == 0.0
    # without an area: the inputs' box grown by max(100 m, 10 % of its side, the formation's extent)
    del t["area"]
    sc = Scenario.from_dict(t, "auto.toml")
    assert sc.bounds.x_min_m < min(sc.start_m[0], sc.goal_m[0]) - 99


def test_agl_heights_follow_the_terrain_under_the_zone():
    t = _geo_tree()
    t["terrain"] = {"kind": "analytic", "base_m": 0.0, "hills": [[90.0, 0.0, 8.0, 20.0, 20.0]]}
    t["nfz_polygon"][0].pop("ceiling_amsl_m")
    t["nfz_polygon"][0]["ceiling_agl_m"] = 30.0
    sc = Scenario.from_dict(t, "hills.toml")
    z = sc.polygons[0]
    # independent: the terrain on a dense grid inside the U (the hill stands in its notch, outside)
    gx, gy = np.meshgrid(np.linspace(60, 120, 241), np.linspace(-30, 30, 241))
    pts = np.stack([gx.ravel(), gy.ravel()], axis=1)
    h = sc.terrain.height_m(pts[:, 0], pts[:, 1])[points_in_ring(pts, z.outer_m)]
    assert z.floor_m == pytest.approx(5.0 + h.min(), abs=0.1)  # the lowest ground under the zone + 5
    assert z.ceiling_m == pytest.approx(30.0 + h.max(), abs=0.1)  # the highest + 30
    assert h.max() < 7.0  # the hill's top (8 m) is not under the zone
    t2 = copy.deepcopy(t)
    t2["start"] = {k: v for k, v in t["start"].items() if k != "alt_amsl_m"} | {"alt_agl_m": 25.0}
    sc2 = Scenario.from_dict(t2, "hills.toml")
    ground = float(sc2.terrain.height_m(sc2.start_m[0], sc2.start_m[1]))
    assert sc2.start_m[2] == pytest.approx(ground + 25.0, abs=1e-3)


@pytest.mark.parametrize("edit, key, must_say", [
    (lambda t: t.update(start_m=[0.0, 0.0, 20.0]), "start", "not both"),
    (lambda t: t["start"].pop("alt_amsl_m"), "start.alt_amsl_m", "missing key"),
    (lambda t: t["start"].update(alt_agl_m=3.0), "start.alt_agl_m", "give one of"),
    (lambda t: t["nfz"][0].update(x_m=3.0), "nfz[0].lat_deg", "not both"),
    (lambda t: t["nfz_polygon"][0].update(points_deg=[[47.0, 8.0], [47.1, 8.1]]), "nfz_polygon[0].points_deg",
     "at least 3"),
    (lambda t: t["nfz_polygon"][0].update(points_deg=[[47.0, 179.9], [47.0, -179.9], [47.1, -179.9]]),
     "nfz_polygon[0].points_deg", "antimeridian"),
    (lambda t: t["area"].update(points_deg=[[47.0, 8.0], [47.1, 8.1], [47.0, 8.1], [47.1, 8.0]]), "area.points_deg",
     "not simple"),
    (lambda t: t["origin"].pop("lon_deg"), "origin.lon_deg", "both"),
    (lambda t: t["goal"].update(lat_deg=48.5), "goal", "km from the origin"),
    (lambda t: t["nfz_polygon"][0].update(color="red"), "nfz_polygon[0].color", "unknown key"),
])
def test_geographic_errors_name_the_file_and_the_key(edit, key, must_say):
    t = _geo_tree()
    edit(t)
    with pytest.raises(ConfigError) as ei:
        Scenario.from_dict(t, "site.toml")
    msg = str(ei.value)
    assert msg.startswith(f"site.toml: {key}"), msg
    assert must_say in msg and "\n" not in msg, msg


def test_enu_tree_is_left_alone():
    t = _enu_tree()
    out, terrain = geographic_tree(t, "x")
    assert out is t and terrain is None


def test_enu_round_trip_of_the_geographic_points():
    """The conversion is pymap3d's: geographic -> ENU -> geographic returns the input."""
    g = _geo(U_M)
    back = geodetic_to_enu(np.array([[a, b, ORIGIN.alt_m] for a, b in g]), ORIGIN)[:, :2]
    np.testing.assert_allclose(back, U_M, atol=1e-6)
