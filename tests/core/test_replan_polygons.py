"""The in-flight replan with a new polygon zone: around it (exact test), out of it when it covers a
vehicle (escape), its goal check, the zone set carried into the new plan."""

from __future__ import annotations

import numpy as np
import pytest

from gcs_planner.model.polygons import polygon_set, points_inside, segment_crosses
from gcs_planner.plan import PolygonZoneM
from gcs_planner.replan import ReplanError, ReplanState, plan_world, replan, vehicles_in_zones


@pytest.fixture(scope="module")
def copter():
    from gcs_planner.planner import plan_mission
    from gcs_planner.scenario import load_scenario

    plan = plan_mission(load_scenario("copter-3uav-v"), seed=1)
    assert plan.success
    return plan, plan_world(plan)


def _state(plan, frac=0.3):
    t = frac * plan.arrival_time_s
    vel = (plan.position_at(t + 0.05) - plan.position_at(t - 0.05)) / 0.1
    return ReplanState(pos_m=plan.position_at(t), vel_mps=vel, t_plan_s=t)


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
