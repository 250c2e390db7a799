"""The staged planner around polygonal-prism zones: a U it must go around, a ring it flies over into
its hole, a wall it passes under (floor) or over (ceiling), the operating area; 0 crossings by the
exact polygon test (not by circles), the plan feasible."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from gcs_planner.model.polygons import segment_crosses, segment_exits_area, area_set
from gcs_planner.planner import MODE_AROUND, MODE_OVER, MODE_UNDER, plan_mission, polygon_modes
from gcs_planner.scenario import Scenario

BASE = {
    "name": "polygons", "description": "polygon zones test", "n_waypoints": 7, "cell_size_m": 1.0,
    "start_m": [0.0, 0.0, 20.0], "goal_m": [400.0, 0.0, 20.0],
    "origin": {"lat_deg": 47.397742, "lon_deg": 8.545594, "alt_m": 488.0},
    "bounds": {"x_min_m": -50.0, "x_max_m": 450.0, "y_min_m": -150.0, "y_max_m": 150.0},
    "formation": {"kind": "v", "n_uav": 3, "spacing_m": 12.0},
    "limits": {"speed_min_mps": 2.0, "speed_max_mps": 12.0, "yaw_max_deg": 60.0, "pitch_max_deg": 30.0,
               "alt_max_m": 60.0, "clearance_m": 10.0, "safety_distance_m": 5.0},
    "weights": {"coord_penalty": 10000.0},
    "terrain": {"kind": "analytic", "base_m": 0.0, "hills": [[300.0, 100.0, 4.0, 40.0, 40.0]]},
}
# a U whose cup opens west, towards the formation: the straight track runs into it
U = [[150, -80], [250, -80], [250, 80], [150, 80], [150, 50], [230, 50], [230, -50], [150, -50]]
WALL = [[180, -200], [220, -200], [220, 200], [180, 200]]  # across the whole box


def _scenario(**extra) -> Scenario:
    tree = copy.deepcopy(BASE)
    tree.update(extra)
    return Scenario.from_dict(tree, "<test>")


def _exact_crossings(plan) -> int:
    A, B = plan.waypoints_m[:, :-1].reshape(-1, 3), plan.waypoints_m[:, 1:].reshape(-1, 3)
    return int(sum(segment_crosses(z, A, B).sum() for z in plan.polygons))


def _passes_footprint(plan, zone) -> bool:
    """Some segment crosses the zone's footprint horizontally (flattened to z = 0 vs a tall prism)."""
    from dataclasses import replace

    tall = replace(zone, floor_m=None, ceiling_m=1e6)
    A, B = plan.waypoints_m[:, :-1].reshape(-1, 3), plan.waypoints_m[:, 1:].reshape(-1, 3)
    return bool(segment_crosses(tall, A * [1, 1, 0], B * [1, 1, 0]).any())


@pytest.mark.parametrize("seed", [0, 1])
def test_formation_goes_around_a_u(seed):
    sc = _scenario(nfz_polygon=[{"name": "u", "points_m": U, "ceiling_m": 60.0}])
    assert polygon_modes_of(sc) == [MODE_AROUND]
    plan = plan_mission(sc, n_agents=30, n_iter=10, seed=seed)
    m = plan.metrics
    assert m["nfz_crossings"] == 0 and m["polygon_crossings"] == 0 and _exact_crossings(plan) == 0
    assert m["conflicts"] == 0 and plan.success and m["constraints_ok"]
    # a circle around the U (its circumscribed one) would have been crossed: the plan uses the notch's outside
    c = np.array([200.0, 0.0])
    r = np.hypot(50.0, 80.0)
    pts = plan.waypoints_m[:, 1:-1, :2]
    assert np.any(np.linalg.norm(pts - c, axis=-1) < r)


def test_formation_flies_over_a_ring_into_its_hole():
    ring = {"name": "ring", "points_m": [[200, -100], [400, -100], [400, 100], [200, 100]],
            "holes_m": [[[250, -50], [350, -50], [350, 50], [250, 50]]], "ceiling_m": 30.0}
    sc = _scenario(nfz_polygon=[ring], goal_m=[300.0, 0.0, 20.0],
                   bounds={"x_min_m": -50.0, "x_max_m": 450.0, "y_min_m": -150.0, "y_max_m": 150.0})
    assert sc.polygons[0].contains(sc.goals_m()).sum() == 0  # the hole is free: the goal is allowed there
    assert polygon_modes_of(sc) == [MODE_OVER]
    plan = plan_mission(sc, n_agents=30, n_iter=10, seed=0)
    assert plan.metrics["polygon_crossings"] == 0 and _exact_crossings(plan) == 0 and plan.success
    assert _passes_footprint(plan, plan.polygons[0])  # it did cross the ring's footprint: over it
    assert plan.waypoints_m[:, 1:-1, 2].max() > 30.0


def test_formation_passes_under_a_zone_with_a_floor():
    sc = _scenario(nfz_polygon=[{"name": "high", "points_m": WALL, "floor_m": 40.0, "ceiling_m": 200.0}])
    assert polygon_modes_of(sc) == [MODE_UNDER]
    plan = plan_mission(sc, n_agents=30, n_iter=10, seed=0)
    assert plan.metrics["polygon_crossings"] == 0 and _exact_crossings(plan) == 0 and plan.success
    assert _passes_footprint(plan, plan.polygons[0])  # there is no way around: it went under


def test_formation_passes_over_a_zone_with_a_low_ceiling():
    sc = _scenario(nfz_polygon=[{"name": "low", "points_m": WALL, "ceiling_m": 30.0}])
    assert polygon_modes_of(sc) == [MODE_OVER]
    plan = plan_mission(sc, n_agents=30, n_iter=10, seed=0)
    assert plan.metrics["polygon_crossings"] == 0 and _exact_crossings(plan) == 0 and plan.success
    assert _passes_footprint(plan, plan.polygons[0])


def test_plan_stays_in_a_concave_operating_area():
    # the area has a notch from the south reaching over the straight track: the paths must go north of it
    area = [[-40, -140], [120, -140], [120, 20], [280, 20], [280, -140], [440, -140], [440, 140], [-40, 140]]
    sc = _scenario(area={"points_m": area})
    plan = plan_mission(sc, n_agents=30, n_iter=10, seed=0)
    wp = plan.waypoints_m
    assert plan.metrics["area_exits"] == 0 and plan.success
    assert not segment_exits_area(wp[:, :-1], wp[:, 1:], area_set(plan.area_m)).any()
    assert plan.area_m == sc.area_m


def polygon_modes_of(sc: Scenario) -> list[int]:
    from gcs_planner.model import build_problem

    return polygon_modes(build_problem(sc), 2.0 * sc.cell_size_m).tolist()


def test_plan_command_on_a_polygon_scenario_file(tmp_path):
    """`gcs-planner plan site.toml`: the ENU polygon tables in, a feasible plan around them out,
    the zones and the area in result.json, the summary counting polygon crossings."""
    import json

    from typer.testing import CliRunner

    from gcs_planner.cli.app import app
    from gcs_planner.scenario import to_toml

    tree = copy.deepcopy(BASE)
    tree["nfz_polygon"] = [{"name": "u", "points_m": U, "ceiling_m": 60.0}]
    tree["area"] = {"points_m": [[-40, -140], [440, -140], [440, 140], [-40, 140]]}
    path = tmp_path / "site.toml"
    path.write_text(to_toml(tree))
    r = CliRunner().invoke(app, ["plan", str(path), "--pop", "30", "--iters", "8", "--seed", "0", "--no-plots",
                                 "--out", str(tmp_path / "out")])
    assert r.exit_code == 0, r.output
    assert "no-fly-zone crossings 0 (0 of polygons), operating-area exits 0" in r.output
    doc = json.loads((tmp_path / "out" / "result.json").read_text())["plan"]
    assert doc["polygons"][0]["name"] == "u" and len(doc["area_m"]) == 4 and doc["success"]


def test_a_polygon_crossing_is_listed_with_its_depth_and_named_by_the_repair():
    """The exact metrics list a prism crossing (UAV, segment, zone, how deep), so the repair stage
    aims at it and an infeasible plan names ``nfz_polygon[k]`` and the metres."""
    import numpy as np

    from gcs_planner.model.metrics import evaluate_metrics
    from gcs_planner.model.polygons import polygon_set
    from gcs_planner.model.repair import describe, violations_of_metrics
    from gcs_planner.plan import PolygonZoneM

    square = PolygonZoneM(outer_m=((0.0, -50.0), (100.0, -50.0), (100.0, 50.0), (0.0, 50.0)), ceiling_m=100.0)
    wp = np.array([[[-50.0, 20.0, 10.0], [150.0, 20.0, 10.0]],      # through it, 30 m from its nearest wall
                   [[-50.0, 200.0, 10.0], [150.0, 200.0, 10.0]]])   # well clear
    met = evaluate_metrics(wp, np.array([0.0, 20.0]), nfz=np.zeros((0, 4)), polygons=polygon_set([square]))
    assert met["nfz_crossings"] == 1 and not met["feasible"]
    (c,) = met["nfz_crossing_list"]
    assert (c["uav"], c["segment"], c["zone"], c["polygon"]) == (0, 0, 0, True)
    assert abs(c["depth_m"] - 30.0) < 0.5  # sampled every 200/32 m: the centre point is 30 m from the wall
    v = violations_of_metrics(met, 5.0)
    assert len(v) == 1 and v[0].polygon
    assert describe(v, 1) == "sysid 1 enters nfz_polygon[0] by 30.0 m (segment 1 of 1)"
