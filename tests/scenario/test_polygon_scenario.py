"""Polygon zones and the operating area in a scenario: the ENU TOML form, validation, round trip."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

from gcs_planner.errors import ConfigError
from gcs_planner.plan import PolygonZoneM, ring_area_m2
from gcs_planner.scenario import PolygonZone, Scenario, load_scenario, to_toml

# a U open to the west (concave), clockwise as written and closed (first point repeated)
U_CW_CLOSED = [[80, -40], [80, 40], [140, 40], [140, -40], [120, -40], [120, 20], [100, 20],
               [100, -40], [80, -40]]
SQUARE = [[60, -60], [160, -60], [160, 60], [60, 60]]
HOLE = [[90, -20], [130, -20], [130, 20], [90, 20]]
AREA = [[-40, -90], [240, -90], [240, 90], [-40, 90]]


def _fails(write_toml, tree, field: str, *words: str) -> ConfigError:
    path = write_toml(tree)
    with pytest.raises(ConfigError) as info:
        load_scenario(path)
    err = info.value
    assert err.source == str(path) and err.field == field, (err.field, str(err))
    for w in words:
        assert w in str(err), str(err)
    assert err.exit_code == 3
    return err


@pytest.fixture
def ptree(tree):
    """The base tree without its cylinder, with a U-shaped prism and a square with a hole."""
    tree["nfz"] = []
    tree["nfz_polygon"] = [
        {"name": "u", "points_m": U_CW_CLOSED, "ceiling_m": 50.0},
        {"points_m": [[170, 30], [200, 30], [200, 60], [170, 60]], "holes_m": [[[180, 40], [190, 40], [190, 50]]],
         "floor_m": 5.0, "ceiling_m": 40.0},
    ]
    tree["area"] = {"points_m": AREA}
    return tree


def test_polygons_and_area_load_cleaned_and_oriented(ptree, write_toml):
    s = load_scenario(write_toml(ptree))
    assert len(s.polygons) == 2 and s.nfz == ()
    u, sq = s.polygons
    assert u.name == "u" and u.floor_m is None and u.ceiling_m == 50.0
    assert len(u.outer_m) == 8 and u.outer_m[0] != u.outer_m[-1]  # closing vertex dropped
    assert ring_area_m2(u.outer_m) > 0  # written clockwise, stored counter-clockwise
    assert ring_area_m2(sq.holes_m[0]) < 0 and sq.floor_m == 5.0  # holes clockwise
    assert ring_area_m2(s.area_m) > 0 and len(s.area_m) == 4
    z = u.to_plan()
    assert isinstance(z, PolygonZoneM) and z.outer_m == u.outer_m and z.name == "u"
    assert s.plan_polygons() == (z, sq.to_plan())


def test_ceiling_defaults_to_alt_max(ptree, write_toml):
    del ptree["nfz_polygon"][0]["ceiling_m"]
    assert load_scenario(write_toml(ptree)).polygons[0].ceiling_m == ptree["limits"]["alt_max_m"]


def test_round_trip_through_to_dict_and_toml(ptree, write_toml):
    s = load_scenario(write_toml(ptree))
    tree = s.to_dict()
    assert tomllib.loads(to_toml(tree)) == tree
    again = load_scenario(write_toml(to_toml(tree), "again.toml"))
    assert again == s
    assert "holes_m" not in tree["nfz_polygon"][0] and "floor_m" not in tree["nfz_polygon"][0]


def test_old_scenarios_have_none_and_unchanged_tree(tree, write_toml):
    s = load_scenario(write_toml(tree))
    assert s.polygons == () and s.area_m == ()
    d = s.to_dict()
    assert "nfz_polygon" not in d and "area" not in d


def test_contains_is_the_prism(ptree, write_toml):
    s = load_scenario(write_toml(ptree))
    u, sq = s.polygons
    pts = np.array([[90, 0, 20], [110, 0, 20], [110, 30, 20], [90, 0, 60], [90, 0, -500]], dtype=float)
    assert u.contains(pts).tolist() == [True, False, True, False, True]  # the notch is free, no floor
    pts = np.array([[175, 35, 20], [185, 42, 20], [175, 35, 2], [175, 35, 45]], dtype=float)
    assert sq.contains(pts).tolist() == [True, False, False, False]  # hole free, under floor, over ceiling


@pytest.mark.parametrize("mutate, field, words", [
    (lambda z: z.__setitem__("points_m", [[80, -40], [140, 40], [140, -40], [80, 40]]),
     "nfz_polygon[0].points_m", ("not simple",)),
    (lambda z: z.__setitem__("points_m", [[80, -40], [80, 40]]), "nfz_polygon[0].points_m", ("at least 3",)),
    (lambda z: z.__setitem__("points_m", [[0, 0], [1, 1], [2, 2]]), "nfz_polygon[0].points_m", ("no area",)),
    (lambda z: z.__setitem__("points_m", [[80, -40], [80, "x"], [140, 40]]), "nfz_polygon[0].points_m[1]",
     ("two numbers",)),
    (lambda z: z.__setitem__("points_m", 3), "nfz_polygon[0].points_m", ("array of [x, y]",)),
    (lambda z: z.__setitem__("holes_m", [[[0, 0], [5, 0], [5, 5]]]), "nfz_polygon[0].holes_m", ("not inside",)),
    (lambda z: z.update(floor_m=50.0, ceiling_m=40.0), "nfz_polygon[0].ceiling_m", ("above floor_m",)),
    (lambda z: z.__setitem__("radius_m", 3.0), "nfz_polygon[0].radius_m", ("unknown key",)),
])
def test_bad_polygon_names_the_key(ptree, write_toml, mutate, field, words):
    mutate(ptree["nfz_polygon"][0])
    _fails(write_toml, ptree, field, *words)


def test_holes_must_be_apart_and_inside(tree, write_toml):
    tree["nfz"] = []
    tree["start_m"] = [0.0, 0.0, 20.0]
    z = {"points_m": SQUARE, "ceiling_m": 50.0}
    tree["nfz_polygon"] = [z]
    z["holes_m"] = [HOLE, [[120, -10], [150, -10], [150, 10], [120, 10]]]  # overlap the first
    _fails(write_toml, tree, "nfz_polygon[0].holes_m", "touch or cross")
    z["holes_m"] = [HOLE, [[100, -10], [110, -10], [110, 10], [100, 10]]]  # inside the first
    _fails(write_toml, tree, "nfz_polygon[0].holes_m", "inside hole 0")
    z["holes_m"] = [[[60, -20], [100, -20], [100, 20]]]  # a vertex on the outer ring
    _fails(write_toml, tree, "nfz_polygon[0].holes_m", "touch or cross")


def test_spike_is_not_simple(tree, write_toml):
    tree["nfz_polygon"] = [{"points_m": [[60, 50], [100, 50], [80, 50], [80, 80]], "ceiling_m": 50.0}]
    _fails(write_toml, tree, "nfz_polygon[0].points_m", "doubles back")


def test_slot_inside_a_polygon_is_refused_but_under_its_floor_is_not(tree, write_toml):
    tree["nfz"] = []
    tree["nfz_polygon"] = [{"name": "pad", "points_m": [[-20, -20], [20, -20], [20, 20], [-20, 20]],
                            "ceiling_m": 50.0}]
    _fails(write_toml, tree, "start_m", "inside no-fly zone nfz_polygon[0] (pad)")
    tree["nfz_polygon"][0]["floor_m"] = 30.0  # the slots at z = 20 fly under it
    assert len(load_scenario(write_toml(tree)).polygons) == 1
    tree["nfz_polygon"][0]["holes_m"] = [[[-15, -15], [15, -15], [15, 15], [-15, 15]]]
    del tree["nfz_polygon"][0]["floor_m"]  # in the hole: free
    assert len(load_scenario(write_toml(tree)).polygons) == 1


def test_area_checks(tree, write_toml):
    tree["area"] = {"points_m": [[-40, -90], [150, -90], [150, 90], [-40, 90]]}
    _fails(write_toml, tree, "goal_m", "outside the operating area")
    tree["area"] = {"points_m": [[-40, -90], [240, 90], [240, -90], [-40, 90]]}
    _fails(write_toml, tree, "area.points_m", "not simple")
    tree["area"] = {"points_m": AREA, "ceiling_m": 3}
    _fails(write_toml, tree, "area.ceiling_m", "unknown key")


def test_many_vertices_validate_quickly():
    """A 4000-vertex star (concave, simple) validates; one crossed edge is found."""
    k = np.arange(4000)
    r = np.where(k % 2 == 0, 100.0, 60.0)
    ring = np.stack([r * np.cos(2 * np.pi * k / 4000), r * np.sin(2 * np.pi * k / 4000)], axis=1)
    z = PolygonZone(outer_m=ring.tolist(), ceiling_m=10.0)
    assert len(z.outer_m) == 4000
    ring[10] = [-300.0, 5.0]  # two long edges across the star
    with pytest.raises(ConfigError, match="not simple"):
        PolygonZone(outer_m=ring.tolist(), ceiling_m=10.0)


def test_scenario_type_checks_polygons(ptree, write_toml):
    s = load_scenario(write_toml(ptree))
    import dataclasses

    with pytest.raises(ConfigError, match="must be a PolygonZone"):
        dataclasses.replace(s, polygons=({"points_m": SQUARE},))
    assert isinstance(s, Scenario)
