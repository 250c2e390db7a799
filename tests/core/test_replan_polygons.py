"""The in-flight replan with a new polygon zone: around it (exact test), out of it when it covers a
vehicle (escape), its goal check, the zone set carried into the new plan."""

from __future__ import annotations

import numpy as np
import pytest

from gcs_planner.model.polygons import polygon_set, points_inside, segment_crosses
from gcs_planner.plan import PolygonZoneM
from gcs_planner.replan import ReplanError, replan, vehicles_in_zones


from test_replan import _state, copter  # noqa: F401 - the same planned flight (a fixture) and states


def _l_zone(c, size=14.0, name="new"):
    """An L (concave) of arm width size/2 with its corner near c."""
    x, y = float(c[0]), float(c[1])
    h = size / 2
    pts = ((x - h, y - h), (x + size, y - h), (x + size, y), (x, y), (x, y + size), (x - h, y + size))
    return PolygonZoneM(outer_m=pts, ceiling_m=60.0, name=name)


def test_replan_goes_around_a_new_concave_zone(copter):
    plan, world = copter
    st = _state(plan)
    t = np.linspace(plan.times_s[0], plan.times_s[-1], 600)
    p_old = plan.position_at(t)
    c = p_old[1, np.nonzero(t > 0.6 * plan.arrival_time_s)[0][0], :2]
    zone = _l_zone(c)
    old_a, old_b = plan.waypoints_m[:, :-1].reshape(-1, 3), plan.waypoints_m[:, 1:].reshape(-1, 3)
    assert segment_crosses(zone, old_a, old_b).any()  # the old plan flies through it
    rp = replan(plan, st, (*plan.nfz, zone), world=world)
    new = rp.plan
    assert new.polygons == (zone,) and new.nfz == plan.nfz
    a, b = new.waypoints_m[:, :-1].reshape(-1, 3), new.waypoints_m[:, 1:].reshape(-1, 3)
    assert not segment_crosses(zone, a, b).any()
    assert new.success and new.metrics["polygon_crossings"] == 0 and new.metrics["conflicts"] == 0
    assert not points_inside(new.position_at(t).reshape(-1, 3), polygon_set([zone])).any()
    assert new.scenario["nfz_polygon"][0]["name"] == "new"


def test_a_polygon_on_a_vehicle_is_an_escape(copter):
    plan, world = copter
    st = _state(plan)
    p0 = st.pos_m[0]
    sq = PolygonZoneM(outer_m=((p0[0] - 3, p0[1] - 8), (p0[0] + 13, p0[1] - 8), (p0[0] + 13, p0[1] + 8),
                               (p0[0] - 3, p0[1] + 8)), ceiling_m=60.0)
    assert vehicles_in_zones(st.pos_m, (*plan.nfz, sq))[0] == len(plan.nfz)  # polygons count after the cylinders
    rp = replan(plan, st, (*plan.nfz, sq), world=world)
    assert rp.escapes == (plan.vehicle_sysids[0],)
    out = rp.plan.waypoints_m[0, 1]  # the escape node: out through the near (west) wall, or next to it
    assert not points_inside(out[None], polygon_set([sq])).any()  # when a neighbour is in the way
    assert out[0] < p0[0] - 3 and np.linalg.norm(out[:2] - p0[:2]) < 8.0  # shorter than the other walls
    assert rp.plan.success


def test_a_goal_inside_a_new_polygon_is_a_one_line_error(copter):
    plan, world = copter
    g = plan.waypoints_m[2, -1]
    tri = PolygonZoneM(outer_m=((g[0] - 5, g[1] - 5), (g[0] + 5, g[1] - 5), (g[0], g[1] + 5)), ceiling_m=60.0,
                       name="pad")
    with pytest.raises(ReplanError, match="sysid 3: its goal is inside polygon zone pad"):
        replan(plan, _state(plan), (tri,), world=world)


def test_zones_files_read_polygons():
    from gcs_planner.errors import ConfigError
    from gcs_planner.scenario.zones import parse_zone_events, parse_zones

    z = parse_zones('[[nfz]]\nx_m = 1\ny_m = 2\nradius_m = 3\n[[nfz_polygon]]\nname = "crane"\n'
                    "points_m = [[0, 0], [10, 0], [10, 10]]\nfloor_m = 5\n", "z.toml", height_default_m=60.0)
    assert z[1] == PolygonZoneM(outer_m=((0, 0), (10, 0), (10, 10)), floor_m=5.0, ceiling_m=60.0, name="crane")
    with pytest.raises(ConfigError, match=r"z.toml: nfz_polygon\[0\]\.points_m: .*not simple"):
        parse_zones("[[nfz_polygon]]\npoints_m = [[0, 0], [10, 10], [10, 0], [0, 10]]\nceiling_m = 9\n", "z.toml")
    ev = parse_zone_events("[[event]]\nt_s = 4\n[[event.nfz_polygon]]\npoints_m = [[0, 0], [10, 0], [10, 10]]\n"
                           "ceiling_m = 9\n", "e.toml")
    assert isinstance(ev[0].zones[0], PolygonZoneM)


def test_simulation_keeps_out_of_a_polygon_and_replans_on_a_polygon_event():
    from dataclasses import replace

    from gcs_planner.dwa.simulate import simulate
    from gcs_planner.scenario.zones import ZoneEvent
    from tests.live.helpers import lanes_plan

    plan = lanes_plan(3, length_m=60.0, speed_mps=6.0)
    t = np.linspace(0, plan.arrival_time_s, 300)
    c = plan.position_at(t)[1, 150, :2]
    zone = _l_zone(c, size=10.0, name="l")
    ps = polygon_set([zone])
    assert points_inside(plan.position_at(t).reshape(-1, 3), ps).any()  # the plan flies through it
    # a concave zone known from the start (in the plan, not planned around), pointing at the middle
    # lane: the DWA alone keeps out of it and gets there (a flat face across a lane is a local
    # minimum of any DWA, where it stops in front of it: the replan below is what routes around that)
    arrow = PolygonZoneM(outer_m=((c[0] - 4, 0.0), (c[0] + 6, -5.0), (c[0] + 3, 0.0), (c[0] + 6, 5.0)),
                         ceiling_m=60.0)
    assert points_inside(plan.position_at(t).reshape(-1, 3), polygon_set([arrow])).any()
    res = simulate(replace(plan, polygons=(arrow,)))
    assert res.metrics["nfz_entries"] == 0 and res.metrics["n_arrived"] == 3
    assert not points_inside(res.pos_m.reshape(-1, 3), polygon_set([arrow])).any()
    stuck = simulate(replace(plan, polygons=(zone,)))  # the L's flat face: kept out of, not passed
    assert stuck.metrics["nfz_entries"] == 0 and not points_inside(stuck.pos_m.reshape(-1, 3), ps).any()
    # the zone appearing at t = 2 s: the DWA keeps out, the remaining formation is replanned around it
    res = simulate(plan, zone_events=[ZoneEvent(t_s=2.0, zones=(zone,))], replan_delay_s=0.3)
    m = res.metrics
    assert len(m["replans"]) == 1 and m["replans"][0]["feasible"] and m["replans"][0]["n_zones"] == 1
    assert m["nfz_entries"] == 0 and m["n_arrived"] == 3 and m["separation_violations"] == 0
