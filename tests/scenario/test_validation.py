"""Every validation error is a ConfigError naming the source and the dotted key."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gcs_planner.errors import ConfigError
from gcs_planner.scenario import Scenario, load_scenario


def _fails(write_toml, tree, field: str, *words: str) -> ConfigError:
    """Load ``tree`` from a TOML file and check the error names the file, ``field`` and ``words``."""
    path = write_toml(tree)
    with pytest.raises(ConfigError) as info:
        load_scenario(path)
    err = info.value
    msg = str(err)
    assert err.source == str(path) and str(path) in msg
    assert err.field == field and f"{field}:" in msg
    for w in words:
        assert w in msg, msg
    assert err.exit_code == 3
    return err


def test_base_tree_is_valid(tree, write_toml):
    s = load_scenario(write_toml(tree))
    assert s.name == "tiny" and s.n_uav == 3 and len(s.nfz) == 1


def test_unknown_top_level_key(tree, write_toml):
    tree["n_waypionts"] = 4
    _fails(write_toml, tree, "n_waypionts", "unknown key 'n_waypionts'", "top level")


def test_unknown_key_in_section(tree, write_toml):
    tree["limits"]["speed_max"] = 3.0
    _fails(write_toml, tree, "limits.speed_max", "unknown key 'speed_max'", "[limits]", "speed_max_mps")


def test_unknown_key_in_nfz_entry(tree, write_toml):
    tree["nfz"][0]["r"] = 3.0
    _fails(write_toml, tree, "nfz[0].r", "unknown key 'r'")


def test_unknown_key_in_terrain(tree, write_toml):
    tree["terrain"]["file"] = "x.npy"
    _fails(write_toml, tree, "terrain.file", "unknown key 'file'", "[terrain]")


def test_missing_required_key(tree, write_toml):
    del tree["limits"]["alt_max_m"]
    _fails(write_toml, tree, "limits.alt_max_m", "missing required key")


def test_wrong_type_number(tree, write_toml):
    tree["limits"]["speed_max_mps"] = "fast"
    _fails(write_toml, tree, "limits.speed_max_mps", "must be a number", "string")


def test_wrong_type_integer(tree, write_toml):
    tree["n_waypoints"] = 4.5
    _fails(write_toml, tree, "n_waypoints", "must be an integer")


def test_wrong_type_bool_is_not_a_number(tree, write_toml):
    tree["bounds"]["x_min_m"] = True
    _fails(write_toml, tree, "bounds.x_min_m", "must be a number", "boolean")


def test_wrong_type_table(tree, write_toml):
    tree["limits"] = 3
    _fails(write_toml, tree, "limits", "must be a table")


def test_wrong_vector_length(tree, write_toml):
    tree["start_m"] = [0.0, 0.0]
    _fails(write_toml, tree, "start_m", "3 numbers")


def test_unknown_formation_kind(tree, write_toml):
    tree["formation"]["kind"] = "wedge"
    _fails(write_toml, tree, "formation.kind", "wedge", "diamond")


def test_unknown_terrain_kind(tree, write_toml):
    tree["terrain"] = {"kind": "fractal"}
    _fails(write_toml, tree, "terrain.kind", "fractal", "geotiff")


def test_bad_hill(tree, write_toml):
    tree["terrain"]["hills"] = [[1.0, 2.0, 3.0, 0.0, 5.0]]
    _fails(write_toml, tree, "terrain.hills[0]", "sigma")


def test_start_inside_nfz(tree, write_toml):
    tree["nfz"].append({"x_m": 0.0, "y_m": 0.0, "radius_m": 15.0, "height_m": 60.0})
    _fails(write_toml, tree, "start_m", "inside no-fly zone nfz[1]")


def test_goal_inside_nfz(tree, write_toml):
    tree["nfz"].append({"x_m": 205.0, "y_m": 3.0, "radius_m": 4.0})  # height defaults to alt_max
    _fails(write_toml, tree, "goal_m", "inside no-fly zone nfz[1]")


def test_start_above_a_low_nfz_is_allowed(tree, write_toml):
    tree["nfz"].append({"x_m": 0.0, "y_m": 0.0, "radius_m": 15.0, "height_m": 15.0})
    assert len(load_scenario(write_toml(tree)).nfz) == 2


def test_start_below_terrain_plus_clearance(tree, write_toml):
    tree["terrain"]["hills"].append([0.0, 0.0, 15.0, 50.0, 50.0])  # ground ~15 m, floor ~25 m > 20 m
    _fails(write_toml, tree, "start_m", "below terrain", "clearance")


def test_goal_above_alt_max(tree, write_toml):
    tree["goal_m"] = [200.0, 0.0, 61.0]
    _fails(write_toml, tree, "goal_m", "alt_max_m")


def test_slot_outside_bounds(tree, write_toml):
    tree["bounds"]["x_min_m"] = 0.0  # the V trails behind the centroid, west of x = 0
    _fails(write_toml, tree, "start_m", "outside the bounds")


def test_non_positive_speed(tree, write_toml):
    tree["limits"]["speed_min_mps"] = 0.0
    _fails(write_toml, tree, "limits.speed_min_mps", "must be > 0")


def test_speed_min_above_max(tree, write_toml):
    tree["limits"]["speed_min_mps"] = 13.0
    _fails(write_toml, tree, "limits.speed_min_mps", "exceeds speed_max_mps")


def test_yaw_limit_range(tree, write_toml):
    tree["limits"]["yaw_max_deg"] = 90.0
    _fails(write_toml, tree, "limits.yaw_max_deg", "(0, 90)")


def test_empty_common_timestamp_range(tree, write_toml):
    """Rotating the formation at the goal gives the UAVs different l_m; a narrow speed band fails."""
    tree["formation"].update({"n_uav": 5, "spacing_m": 40.0, "goal_heading_deg": 270.0})
    tree["bounds"].update({"x_min_m": -200.0, "x_max_m": 400.0, "y_min_m": -200.0, "y_max_m": 200.0})
    tree["nfz"] = []
    tree["terrain"]["hills"] = []
    tree["limits"].update({"speed_min_mps": 10.0, "speed_max_mps": 10.5})
    err = _fails(write_toml, tree, "limits.speed_min_mps", "empty common timestamp range")
    # the same geometry with the paper's wide speed band is fine, and the range is the intersection
    tree["limits"].update({"speed_min_mps": 2.0, "speed_max_mps": 12.0})
    s = load_scenario(write_toml(tree, "ok.toml"))
    lm = s.straight_lengths_m()
    assert lm.max() / lm.min() > 10.5 / 10.0  # why the narrow band was empty
    t0, t1 = s.timestamp_range_s()
    seg = s.n_waypoints + 1
    assert t0 == pytest.approx(lm.max() / (12.0 * seg)) and t1 == pytest.approx(lm.min() / (2.0 * seg))
    assert "s" in str(err)


def test_overlapping_formation_slots(tree, write_toml):
    tree["formation"]["spacing_m"] = 4.0  # < safety 5 m
    _fails(write_toml, tree, "formation.spacing_m", "closer than limits.safety_distance_m")


def test_n_waypoints_below_one(tree, write_toml):
    tree["n_waypoints"] = 0
    _fails(write_toml, tree, "n_waypoints", ">= 1")


def test_n_uav_below_one(tree, write_toml):
    tree["formation"]["n_uav"] = 0
    _fails(write_toml, tree, "formation.n_uav", ">= 1")


def test_bounds_inverted(tree, write_toml):
    tree["bounds"]["x_max_m"] = -60.0
    _fails(write_toml, tree, "bounds.x_max_m", "must exceed")


def test_nfz_radius_non_positive(tree, write_toml):
    tree["nfz"][0]["radius_m"] = -1.0
    _fails(write_toml, tree, "nfz[0].radius_m", "must be > 0")


def test_negative_weight(tree, write_toml):
    tree["weights"] = {"length": -0.1}
    _fails(write_toml, tree, "weights.length", ">= 0")


def test_missing_terrain_file(tree, write_toml):
    tree["terrain"] = {"kind": "grid", "file": "nowhere.npy", "cell_m": 10.0}
    err = _fails(write_toml, tree, "terrain.file", "terrain file not found", "nowhere.npy")
    assert str(Path(err.source).parent / "nowhere.npy") in str(err)  # resolved against the TOML's folder


def test_missing_geotiff_file(tree, write_toml):
    tree["terrain"] = {"kind": "geotiff", "file": "dem.tif"}
    _fails(write_toml, tree, "terrain.file", "terrain file not found")


def test_invalid_toml_reports_line_and_column(write_toml):
    path = write_toml('name = "x"\nn_waypoints = 4\nstart_m = = [0.0, 0.0]\n')
    with pytest.raises(ConfigError) as info:
        load_scenario(path)
    msg = str(info.value)
    assert str(path) in msg and "invalid TOML" in msg and "line 3" in msg and "column" in msg
    path = write_toml('name = "x"\nn_waypoints = 4\nstart_m = [0.0, 0.0\n', "eod.toml")
    with pytest.raises(ConfigError, match="line 3 is the last"):
        load_scenario(path)


def test_missing_scenario_file(tmp_path):
    with pytest.raises(ConfigError, match="scenario file not found"):
        load_scenario(tmp_path / "absent.toml")


def test_unknown_scenario_name_lists_the_embedded_ones():
    with pytest.raises(ConfigError) as info:
        load_scenario("paper-99uav")
    msg = str(info.value)
    assert "unknown scenario 'paper-99uav'" in msg and "paper-5uav-v-11nfz" in msg and "copter-3uav-v" in msg


def test_from_dict_names_its_source(tree):
    tree["limits"]["clearance_m"] = -1.0
    with pytest.raises(ConfigError) as info:
        Scenario.from_dict(tree, "result.json#scenario")
    assert info.value.field == "limits.clearance_m" and str(info.value).startswith("result.json#scenario: ")


def test_direct_construction_validates_too():
    s = load_scenario("copter-3uav-v")
    import dataclasses

    with pytest.raises(ConfigError) as info:
        dataclasses.replace(s, goal_m=(260.0, 260.0, 100.0))
    assert info.value.field == "goal_m" and "alt_max_m" in str(info.value)
    with pytest.raises(ConfigError):
        dataclasses.replace(s, n_waypoints=0)
    assert np.all(np.isfinite(s.starts_m()))


def test_goal_on_top_of_start(tree, write_toml):
    tree["goal_m"] = [0.0, 0.0, 30.0]
    _fails(write_toml, tree, "goal_m", "coincides")
