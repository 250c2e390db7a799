"""Polygon prisms, their holes and the operating area in every picture: plan top / 3-D views, the
flight picture, the simulation picture and the interactive view page."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from gcs_planner.figures.view import build_view_figure, instant_text, zone_distances_m
from gcs_planner.figures.view_input import load_view_input
from gcs_planner.plan import GeoOrigin, NoFlyZoneM, Plan, PolygonZoneM
from gcs_planner.plan_file import write_plan

RING = PolygonZoneM(outer_m=((40, -30), (100, -30), (100, 30), (40, 30)),
                    holes_m=(((60, -10), (80, -10), (80, 10), (60, 10)),), floor_m=5.0, ceiling_m=40.0, name="ring")
U = PolygonZoneM(outer_m=((120, -20), (160, -20), (160, 20), (150, 20), (150, -10), (130, -10), (130, 20),
                          (120, 20)), ceiling_m=60.0)


@pytest.fixture
def polygon_plan() -> Plan:
    wp = np.zeros((2, 4, 3))
    wp[:, :, 0] = [0, 70, 140, 200]
    wp[1, :, 1] = 40.0
    wp[:, :, 2] = [20, 50, 70, 20]
    return Plan(scenario_name="poly", origin=GeoOrigin(lat_deg=47.397742, lon_deg=8.545594, alt_m=488.0),
                waypoints_m=wp, times_s=np.array([0.0, 10.0, 20.0, 30.0]),
                nfz=(NoFlyZoneM(x_m=20.0, y_m=80.0, radius_m=10.0, height_m=60.0),), polygons=(RING, U),
                area_m=((-20, -60), (230, -60), (230, 100), (-20, 100)), safety_distance_m=5.0)


def _png(path) -> bool:
    return path.exists() and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 10_000


def test_plan_figures_draw_prisms_and_area(polygon_plan, tmp_path):
    from gcs_planner.figures.plan import plot_paths_3d, plot_top_view

    assert _png(plot_top_view(polygon_plan, tmp_path / "top.png"))
    assert _png(plot_paths_3d(polygon_plan, tmp_path / "paths3d.png"))
    # the prisms change the pictures (not drawn = the same bytes as without them)
    bare = replace(polygon_plan, polygons=(), area_m=())
    assert (plot_top_view(bare, tmp_path / "bare.png").read_bytes() != (tmp_path / "top.png").read_bytes())


def test_flight_and_simulation_pictures_draw_prisms(polygon_plan, tmp_path):
    from gcs_planner.dwa.simulate import simulate
    from gcs_planner.figures.flight import draw_flight
    from gcs_planner.figures.sim import draw_simulation

    tracks = {s: {"x_m": polygon_plan.waypoints_m[i, :, 0], "y_m": polygon_plan.waypoints_m[i, :, 1],
                  "z_m": polygon_plan.waypoints_m[i, :, 2], "plan_t_s": polygon_plan.times_s}
              for i, s in enumerate(polygon_plan.vehicle_sysids)}
    assert _png(draw_flight(polygon_plan, tracks, {}, tmp_path / "flight.png"))
    res = simulate(polygon_plan, t_max_s=3.0)
    assert _png(draw_simulation(res, tmp_path / "sim.png", nfz=polygon_plan.nfz + polygon_plan.polygons))


def test_view_page_has_prism_walls_top_fills_and_the_area(polygon_plan, tmp_path):
    path = write_plan(polygon_plan, tmp_path / "result.json")
    fig = build_view_figure(load_view_input(path), n_frames=5)
    roles = [t.meta["role"] for t in fig.data]
    assert roles.count("zone") == 1 and roles.count("polygon_zone") == 3  # ring: outer + hole walls; the U
    assert roles.count("polygon_zone_top") == 2 and "area" in roles and "area_top" in roles
    top = next(t for t in fig.data if t.meta["role"] == "polygon_zone_top" and t.meta["index"] == 0)
    assert list(top.x).count(None) == 2  # one path: the outer ring, then its hole
    walls = [t for t in fig.data if t.meta["role"] == "polygon_zone" and t.meta["index"] == 0]
    assert all(np.allclose(np.asarray(w.z)[0], 5.0) and np.allclose(np.asarray(w.z)[1], 40.0) for w in walls)


def test_instant_text_measures_to_prisms(polygon_plan):
    p = np.array([[70.0, 0.0, 20.0], [70.0, -40.0, 20.0], [70.0, 0.0, 50.0], [10.0, 80.0, 20.0]])
    zd = zone_distances_m(p, polygon_plan)
    assert zd.shape == (4, 3)
    np.testing.assert_allclose(zd[:, 1], [10.0, 10.0, np.hypot(10.0, 10.0), np.hypot(30.0, 50.0)])
    assert zd[1, 2] == pytest.approx(np.hypot(50.0, 20.0))
    text = instant_text(polygon_plan, 0.0, p[:2], ["A", "B"])
    assert "zone ring    10 m" in text
