"""Polygon zones and the operating area exported as fence polygons (5002 / 5001), in .plan, WPL and
fleet.json, read back by us, by pymavlink (mavwp) and by MAVSDK 4's .plan importer; the
--over-zone policy on legs that enter a polygon fence's column."""

import os

os.environ.setdefault("MAVLINK20", "1")

import json

import numpy as np
import pytest
from pymavlink import mavwp

from gcs_planner.errors import ConfigError
from gcs_planner.geo import geodetic_to_enu
from mission_io.convert import ConvertOptions, convert_plan
from mission_io.export import export_fleet
from mission_io.fence_zones import AREA, polygon_crossings, read_plan_fence
from mission_io.fleet import load_fleet_missions, read_fleet
from mission_io.items import Cmd, Frame, MissionType
from mission_io.plan_json import read_plan_file
from mission_io.wpl import read_wpl
from mio_plans import AREA as AREA_RING
from mio_plans import U_RING, make_polygon_plan

INCL, EXCL = int(Cmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION), int(Cmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION)


def _polygons(items):
    """Fence items -> [(command, [(lat, lon), ...])], checking param1 = the vertex count."""
    out, k = [], 0
    items = list(items)
    while k < len(items):
        it = items[k]
        if it.command in (INCL, EXCL):
            n = int(it.param1)
            verts = items[k:k + n]
            assert len(verts) == n and all(v.command == it.command and v.param1 == n for v in verts)
            out.append((it.command, [(v.x / 1e7, v.y / 1e7) for v in verts]))
            k += n
        else:
            k += 1
    return out


def _enu(plan, latlon):
    g = np.array([[lat, lon, plan.origin.alt_m] for lat, lon in latlon])
    return geodetic_to_enu(g, plan.origin)[:, :2]


def test_fence_items_are_the_area_then_each_zone_outer_ring_vertex_by_vertex():
    plan = make_polygon_plan()
    (ve, _) = convert_plan(plan)
    fence = ve.mission.fence_items
    assert fence[-1].command == int(Cmd.NAV_FENCE_CIRCLE_EXCLUSION)  # polygons first, as QGC uploads a geoFence
    polys = _polygons(fence)
    assert [c for c, _ in polys] == [INCL, EXCL, EXCL]
    for (cmd, latlon), ring in zip(polys, (AREA_RING, U_RING, plan.polygons[1].outer_m)):
        # the vertices in the ring's own order (counter-clockwise from above), within the degE7 rounding
        np.testing.assert_allclose(_enu(plan, latlon), np.asarray(plan.area_m if cmd == INCL else ring), atol=0.02)
    for it in fence:
        assert it.frame == int(Frame.GLOBAL) and it.z == 0.0 and it.autocontinue == 0
        assert it.mission_type == int(MissionType.FENCE)
    # the stadium's hole is not a fence: its outer ring alone is (4 vertices)
    assert len(polys[2][1]) == 4


def test_plan_and_wpl_files_hold_the_polygons_and_read_back(tmp_path):
    plan = make_polygon_plan()
    manifest = export_fleet(plan, tmp_path)
    _, missions = load_fleet_missions(tmp_path)
    tree = json.loads((tmp_path / "uav1.plan").read_text())
    polys = tree["geoFence"]["polygons"]
    assert [p["inclusion"] for p in polys] == [True, False, False]
    assert [len(p["polygon"]) for p in polys] == [4, 8, 4]
    m = read_plan_file(tmp_path / "uav1.plan")
    assert _polygons(m.fence_items) == _polygons(missions[0].fence_items)
    w = read_wpl(tmp_path / "uav1.fence.waypoints")
    assert w.mission_type is MissionType.FENCE and _polygons(w.items) == _polygons(missions[0].fence_items)
    assert manifest.vehicles[0].n_fence_items == 1 + 4 + 8 + 4
    # read back as zones ("plan around the fence I drew"): the same rings, the area as the area
    zf = read_plan_fence(tmp_path / "uav1.plan")
    assert len(zf.areas) == 1 and len(zf.zones) == 3  # 2 polygons, 1 circle
    np.testing.assert_allclose(_enu(plan, zf.zones[0].outer_deg), np.asarray(U_RING), atol=0.02)


def test_pymavlink_and_mavsdk_read_our_polygon_fences(tmp_path):
    """Third-party readers: pymavlink's fence loader on the WPL, MAVSDK 4's QGC importer on the .plan."""
    import mavsdk
    from mavsdk import ComponentType, Configuration, Mavsdk
    from mavsdk.plugins.mission_raw import MissionRaw
    from pymavlink.dialects.v20 import common as mavlink2
    import time

    plan = make_polygon_plan()
    export_fleet(plan, tmp_path)
    _, missions = load_fleet_missions(tmp_path)
    want = missions[0].fence_items
    fence = mavwp.MissionItemProtocol_Fence()
    assert fence.load(str(tmp_path / "uav1.fence.waypoints")) == len(want)
    got = [fence.item(i) for i in range(fence.count())]
    assert [g.command for g in got] == [w.command for w in want]
    assert [g.param1 for g in got] == [w.param1 for w in want]
    np.testing.assert_allclose([(g.x, g.y) for g in got], [(w.x / 1e7, w.y / 1e7) for w in want], atol=1e-7)

    mavsdk.log_subscribe(lambda *a: True)
    m = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    m.subscribe_raw_bytes_to_be_sent(lambda b: None)
    assert int(m.add_any_connection("raw://")) == 0
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    hb = mav.heartbeat_encode(mavlink2.MAV_TYPE_QUADROTOR, mavlink2.MAV_AUTOPILOT_PX4, 0, 0,
                              mavlink2.MAV_STATE_STANDBY).pack(mav)
    deadline = time.monotonic() + 5.0
    systems = []
    while not systems:
        assert time.monotonic() < deadline, "MAVSDK did not discover the autopilot within 5 s"
        m.pass_received_raw_bytes(hb)
        systems = [s for s in m.get_systems() if s.has_autopilot()]
        time.sleep(0.02)
    mr = MissionRaw(systems[0])
    try:
        data = mr.import_qgroundcontrol_mission_from_string((tmp_path / "uav1.plan").read_text())
        gf = list(data.geofence_items)
        assert [g.command for g in gf] == [w.command for w in want]
        assert [g.param1 for g in gf] == [w.param1 for w in want]
        assert [(g.x, g.y) for g in gf] == [(w.x, w.y) for w in want]
    finally:
        mr.destroy()
        m.destroy()


@pytest.mark.parametrize("crossing, how", [("over", "over"), ("under", "under"), ("hole", "hole"),
                                           ("through", "through")])
def test_a_leg_entering_a_polygon_fence_column_follows_the_over_zone_policy(tmp_path, crossing, how):
    plan = make_polygon_plan(crossing=crossing)
    hows = {x.how for x in polygon_crossings(plan)}
    assert how in hows and hows <= {"over", "hole", "under", "through"}
    with pytest.raises(ConfigError) as ei:
        convert_plan(plan)
    msg = str(ei.value)
    assert "polygon zone 2" in msg and "--over-zone" in msg and "\n" not in msg
    ex = convert_plan(plan, ConvertOptions(over_zone="exclude"))
    for ve in ex:
        assert ve.excluded_polygons == (2,) and len(_polygons(ve.mission.fence_items)) == 3
        assert any("polygon zone 2" in w and "left out" in w for w in ve.warnings)
    inc = convert_plan(plan, ConvertOptions(over_zone="include"))
    assert all(ve.breached_polygons == (2,) and len(_polygons(ve.mission.fence_items)) == 4 for ve in inc)
    export_fleet(plan, tmp_path, over_zone_policy="exclude")
    assert read_fleet(tmp_path).vehicles[0].excluded_polygons == (2,)


def test_a_path_leaving_the_area_is_a_crossing_of_it():
    from dataclasses import replace

    plan = make_polygon_plan()
    small = ((-60.0, -150.0), (350.0, -150.0), (350.0, 110.0), (-60.0, 110.0))  # the goals (x 400) lie outside
    plan = replace(plan, area_m=small)
    xs = [x for x in polygon_crossings(plan) if x.polygon == AREA]
    assert xs and all(x.how == "outside" and x.leg == 3 for x in xs)
    ve = convert_plan(plan, ConvertOptions(over_zone="exclude"))[0]
    assert ve.excluded_polygons == (AREA,) and INCL not in {c for c, _ in _polygons(ve.mission.fence_items)}


def _big_plan(n_vertices: int):
    """make_polygon_plan with one more zone of ``n_vertices`` (a regular polygon south of the paths)."""
    from dataclasses import replace

    from gcs_planner.plan import PolygonZoneM

    a = np.linspace(0.0, 2 * np.pi, n_vertices, endpoint=False)
    ring = tuple((100.0 + 30.0 * np.cos(t), -100.0 + 30.0 * np.sin(t)) for t in a)
    plan = make_polygon_plan()
    return replace(plan, polygons=plan.polygons + (PolygonZoneM(outer_m=ring, ceiling_m=100.0, name="big"),))


def test_a_fence_too_large_for_the_autopilot_is_refused_before_anything_is_written_or_sent(tmp_path):
    from gcs_planner.errors import MissionTransferError
    from mission_io.fleet import load_fleet_missions
    from mission_io.mavconn import MavConn
    from mission_io.storage import fence_storage_bytes
    from mission_io.verified import VehicleUpload, upload_vehicle
    from sitl_mock.fleet import MockFleet

    plan = _big_plan(50)  # 1 circle + 4 + 8 + 4 + 50 vertices = 67 items: over PX4's 64
    with pytest.raises(ConfigError, match="67 fence items, PX4 keeps at most 64"):
        export_fleet(plan, tmp_path / "px4", flavour="px4")
    assert not (tmp_path / "px4").exists()
    # ArduCopter's store takes it (13 + 4 x 2 + 66 x 8 = 549 bytes of 554) ...
    export_fleet(plan, tmp_path / "ap", flavour="ardupilot")
    _m, (m1, _m2) = load_fleet_missions(tmp_path / "ap")
    assert fence_storage_bytes(m1.fence_items) == 549
    # ... but not 2 vertices more (565): refused at export, and at upload for files made elsewhere
    with pytest.raises(ConfigError, match="565 bytes of ArduCopter's 554-byte fence store"):
        export_fleet(_big_plan(52), tmp_path / "ap2", flavour="ardupilot")
    from dataclasses import replace

    big = _big_plan(52)
    extra = convert_plan(big, ConvertOptions(flavour="generic"))[0].mission  # generic: no store to check
    job = replace(VehicleUpload.from_mission(m1), fence=tuple(extra.fence_items))
    with MockFleet(n_vehicles=1, flavour="ardupilot", base_port=29360) as fleet:
        with MavConn(fleet.url(1)) as link:
            r = upload_vehicle(link, job)
        held_fence = fleet.vehicle(1).mission(1)
    assert not r.ok and isinstance(r.error, MissionTransferError) and r.exit_code == 6
    assert "565 bytes" in r.detail and "fence" in r.detail
    assert held_fence == []  # nothing of the fence was sent
