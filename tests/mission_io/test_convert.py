import numpy as np
import pytest

from gcs_planner.errors import ConfigError
from gcs_planner.geo import geodetic_to_enu
from mission_io.convert import ConvertOptions, convert_plan, flown_times_s, zone_crossings
from mission_io.items import Autopilot, Cmd, Frame

from mio_plans import ORIGIN, make_plan


def _cmds(m):
    return [it.command for it in m.items]


def test_px4_items_takeoff_one_waypoint_per_node_speeds_and_land(plan):
    m = convert_plan(plan)[0].mission
    assert m.flavour is Autopilot.PX4 and m.sysid == 1 and m.name == "uav1"
    assert _cmds(m) == [22, 16, 178, 16, 16, 16, 178, 16, 21]
    wps = [it for it in m.items if it.command == Cmd.NAV_WAYPOINT]
    assert len(wps) == plan.waypoints_m.shape[1]
    assert all(it.frame == Frame.GLOBAL_RELATIVE_ALT for it in wps)
    # relative altitudes: z_node - z_home (home on the ground at the origin's altitude)
    np.testing.assert_allclose([it.z for it in wps], plan.waypoints_m[0, :, 2], atol=0.02)
    assert m.home.alt_amsl_m == pytest.approx(488.0, abs=1e-3)
    spd = [it for it in m.items if it.command == Cmd.DO_CHANGE_SPEED]
    assert [(s.param1, s.param3, s.frame) for s in spd] == [(1.0, -1.0, 2)] * 2
    # ground speed = horizontal length / duration (the climb follows the line's slope)
    assert [s.param2 for s in spd] == pytest.approx([100 / 10, 100 / 15], abs=1e-3)


def test_flown_times_keep_the_shared_timestamps(plan):
    for ve in convert_plan(plan):
        t = flown_times_s(ve.mission)
        dur = np.diff(plan.times_s)
        assert np.all(np.abs(t - plan.times_s[1:]) <= 0.01 * dur + 1e-3)
        # the manifest timing says the same: commanded speed x duration ~ leg length
        for leg in ve.legs:
            assert leg.end_s - leg.start_s == pytest.approx(leg.length_m / leg.planned_speed_mps)
            assert leg.end_s - leg.start_s == pytest.approx(leg.horizontal_length_m / leg.ground_speed_mps)
            assert leg.commanded_speed_mps == pytest.approx(leg.ground_speed_mps, rel=0.011)
        assert ve.legs[0].climb_rate_mps == pytest.approx(1.0)


def test_hold_leg_becomes_a_hold_time_not_a_zero_speed():
    p = make_plan(hold=True)
    ve = convert_plan(p)[0]
    assert all(it.param2 > 0 for it in ve.mission.items if it.command == Cmd.DO_CHANGE_SPEED)
    assert ve.legs[2].hold_s == 10.0 and ve.legs[2].commanded_speed_mps == 0.0
    t = flown_times_s(ve.mission)
    np.testing.assert_allclose(t, p.times_s[1:], atol=0.01 * 15 + 1e-3)


def test_ardupilot_has_home_at_seq0_and_amsl_frame():
    p = make_plan()
    m = convert_plan(p, ConvertOptions(flavour="ardupilot", frame="amsl", end_action="rtl"))[1].mission
    home = m.items[0]
    assert (home.seq, home.command, home.frame) == (0, 16, 0) and home.z == m.home.alt_amsl_m
    assert m.items[1].command == Cmd.NAV_TAKEOFF and m.items[-1].command == Cmd.NAV_RETURN_TO_LAUNCH
    assert m.items[-1].frame == Frame.MISSION
    wp = [it for it in m.items[1:] if it.command == Cmd.NAV_WAYPOINT]
    assert all(it.frame == Frame.GLOBAL for it in wp)
    # AMSL altitudes map back to the plan's ENU points through pymap3d
    enu = geodetic_to_enu(np.array([[it.lat_deg, it.lon_deg, it.z] for it in wp]), ORIGIN)
    np.testing.assert_allclose(enu, p.waypoints_m[1], atol=0.02)
    assert m.sysid == 2 and [it.seq for it in m.items] == list(range(len(m.items)))


def test_loiter_end_action_at_goal_altitude(plan):
    m = convert_plan(plan, ConvertOptions(end_action="loiter"))[0].mission
    last, goal = m.items[-1], m.items[-2]
    assert last.command == Cmd.NAV_LOITER_UNLIM and (last.x, last.y, last.z) == (goal.x, goal.y, goal.z)


def test_fence_has_one_exclusion_circle_per_zone(plan):
    m = convert_plan(plan)[0].mission
    (f,) = m.fence_items
    assert (f.command, f.frame, f.mission_type, f.param1) == (5004, 0, 1, 20.0)
    c = geodetic_to_enu(np.array([f.lat_deg, f.lon_deg, ORIGIN.alt_m]), ORIGIN)
    np.testing.assert_allclose(c[:2], [150.0, 80.0], atol=0.02)


def test_over_zone_detected_and_policy_applied():
    p = make_plan(nfz_over=True)
    xs = zone_crossings(p)
    assert {(x.vehicle, x.zone) for x in xs} == {(0, 0), (1, 0)} and all(x.over for x in xs)
    with pytest.raises(ConfigError, match=r"uav1 .*passes over the top of no-fly zone 0.*--over-zone exclude"):
        convert_plan(p)
    ex = convert_plan(p, ConvertOptions(over_zone="exclude"))
    assert all(not ve.mission.fence_items and ve.excluded_zones == (0,) and ve.warnings for ve in ex)
    inc = convert_plan(p, ConvertOptions(over_zone="include"))
    assert all(len(ve.mission.fence_items) == 1 and ve.breached_zones == (0,) for ve in inc)


def test_path_through_a_zone_is_reported_as_through():
    p = make_plan(nfz_over=True)
    p2 = type(p)(**{**{k: getattr(p, k) for k in p.__slots__}, "nfz": (
        type(p.nfz[0])(x_m=250.0, y_m=0.0, radius_m=10.0, height_m=100.0),)})
    xs = zone_crossings(p2)
    assert [(x.vehicle, x.over) for x in xs] == [(0, False)]
    with pytest.raises(ConfigError, match="passes through"):
        convert_plan(p2)


def test_bad_options_are_config_errors(plan):
    with pytest.raises(ConfigError, match="end_action"):
        ConvertOptions(end_action="crash")
    with pytest.raises(ConfigError, match="flavour"):
        ConvertOptions(flavour="betaflight")
    with pytest.raises(ConfigError, match="home_ground_m"):
        convert_plan(plan, ConvertOptions(home_ground_m=(1.0, 2.0, 3.0)))


def test_home_ground_sets_relative_altitudes(plan):
    m = convert_plan(plan, ConvertOptions(home_ground_m=(10.0, 20.0)))[1].mission
    assert m.home.alt_amsl_m == pytest.approx(508.0, abs=1e-3)
    assert m.items[0].z == pytest.approx(30.0, abs=0.02)


def test_home_on_the_plan_terrain_by_default():
    from dataclasses import replace

    from gcs_planner.scenario import load_scenario

    scen = load_scenario()
    p = make_plan()
    wp = p.waypoints_m.copy()
    wp[:, :, 0] += 3400.0  # onto a hill of the default scenario
    wp[:, :, 1] += 1400.0
    wp[:, :, 2] += 900.0
    p = replace(p, waypoints_m=wp, scenario=scen.to_dict(), nfz=())
    ve = convert_plan(p)
    ground = scen.terrain.height_m(wp[:, 0, 0], wp[:, 0, 1])
    goal_ground = scen.terrain.height_m(wp[:, -1, 0], wp[:, -1, 1])
    assert ground[0] > 100.0 and ve[0].ground_source == "terrain"
    for i, v in enumerate(ve):
        m = v.mission
        assert m.home.alt_amsl_m == pytest.approx(ORIGIN.alt_m + ground[i], abs=0.05)
        assert m.items[0].z == pytest.approx(wp[i, 0, 2] - ground[i], abs=0.05)  # relative to the ground
        assert m.items[-1].command == Cmd.NAV_LAND
        assert m.items[-1].z == pytest.approx(goal_ground[i] - ground[i], abs=0.05)
    given = convert_plan(p, ConvertOptions(home_ground_m=0.0))
    assert given[0].ground_source == "given" and given[0].mission.home.alt_amsl_m == pytest.approx(488.0, abs=0.05)


def test_vertical_leg_is_warned_not_given_a_zero_speed():
    from dataclasses import replace

    p = make_plan()
    wp = p.waypoints_m.copy()
    wp[:, 1, :2] = wp[:, 0, :2]  # leg 0 climbs straight up 10 m
    ve = convert_plan(replace(p, waypoints_m=wp))[0]
    assert any("leg 0 is vertical" in w for w in ve.warnings)
    speeds = [it.param2 for it in ve.mission.items if it.command == Cmd.DO_CHANGE_SPEED]
    assert speeds and all(s > 0 for s in speeds)
    assert ve.legs[0].commanded_speed_mps == 0.0
    assert ve.legs[1].commanded_speed_mps == pytest.approx(20.0)  # 200 m in 10 s


def test_legs_beyond_the_vehicle_limits_are_warned_once_per_vehicle():
    from dataclasses import replace

    from gcs_planner.dwa.vehicle_model import MultirotorLimits

    p = make_plan()
    assert all(not ve.warnings for ve in convert_plan(p))  # 10 m/s, 1 m/s climb: within the defaults
    slow = ConvertOptions(limits=MultirotorLimits(speed_max_mps=8.0, vz_max_mps=3.0))
    ve = convert_plan(p, slow)[0]
    (w,) = ve.warnings
    assert w.startswith("uav1: 3 of 4 legs exceed the vehicle limits") and "fall behind" in w
    assert not convert_plan(replace(p), ConvertOptions(limits=None))[0].warnings


def test_vehicle_type_follows_the_plan_speeds_and_fixed_wing_skips_multirotor_limits():
    from dataclasses import replace

    from mission_io.mission import MAV_TYPE_FIXED_WING, MAV_TYPE_QUADROTOR

    p = make_plan()  # speed range unset (0): a multirotor
    assert convert_plan(p)[0].mission.vehicle_type == MAV_TYPE_QUADROTOR
    # the paper's scale: Mach 0.3-0.7, legs of 100+ m/s
    fast = replace(p, waypoints_m=p.waypoints_m * np.array([15.0, 15.0, 1.0]),
                   speed_min_mps=102.1, speed_max_mps=238.2)
    (ve, _) = convert_plan(fast)
    assert ve.mission.vehicle_type == MAV_TYPE_FIXED_WING and not ve.warnings
    # an explicit choice wins, and a multirotor at those speeds is warned about
    (ve, _) = convert_plan(fast, ConvertOptions(vehicle_type=MAV_TYPE_QUADROTOR))
    assert ve.mission.vehicle_type == MAV_TYPE_QUADROTOR and "exceed the vehicle limits" in ve.warnings[0]
