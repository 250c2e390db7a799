"""Every file export_fleet writes loads in pymavlink (mavwp) and in MAVSDK 4's importers, with the
items we meant (commands, frames, lat/lon within 1e-7 deg, altitudes, speed params)."""

import os

os.environ.setdefault("MAVLINK20", "1")

import time
from dataclasses import replace

import pytest
from hypothesis import given, settings
from pymavlink import mavwp
from pymavlink.dialects.v20 import common as mavlink2

from mission_io.export import export_fleet
from mission_io.fleet import load_fleet_missions
from mission_io.items import MissionItem, MissionType
from mission_io.mission import VehicleMission, params_to_xy, renumber
from mission_io.plan_json import mission_to_plan_text
from mission_io.wpl import mission_to_wpl
from mio_plans import make_plan
from mio_strategies import missions

VARIANTS = {
    "px4": dict(flavour="px4", frame="relative", end_action="land", rally_at_goal=True),
    "ardupilot": dict(flavour="ardupilot", frame="amsl", end_action="rtl", rally_at_goal=True),
}
WIRE_FRAME = {5: 0, 6: 3, 11: 10}  # MAVSDK reports the _INT frame variants for some items


@pytest.fixture(scope="module")
def exports(tmp_path_factory):
    out = {}
    for name, kw in VARIANTS.items():
        d = tmp_path_factory.mktemp(name)
        export_fleet(make_plan(), d, **kw)
        manifest, missions = load_fleet_missions(d)
        out[name] = (d, manifest, missions)
    return out


def _match(got, want: MissionItem) -> bool:
    got = got if isinstance(got, MissionItem) else _plain(got)
    got = replace(got, seq=want.seq, frame=WIRE_FRAME.get(got.frame, got.frame), mission_type=want.mission_type)
    return got.same_as(want, xy_tol_e7=1, z_tol_m=1e-3, param_tol=1e-6)


def _assert_items(got, want):
    assert len(got) == len(want)
    for g, w in zip(got, want):
        assert _match(g, w), f"\n got {g}\nwant {w}"


def _from_pymavlink(w, mission_type=MissionType.MISSION) -> MissionItem:
    return MissionItem(seq=w.seq, frame=w.frame, command=w.command, current=w.current, autocontinue=w.autocontinue,
                       param1=w.param1, param2=w.param2, param3=w.param3, param4=w.param4,
                       x=params_to_xy(w.frame, w.x, w.y)[0], y=params_to_xy(w.frame, w.x, w.y)[1], z=w.z,
                       mission_type=int(mission_type))


def _wpl_rows(m: VehicleMission) -> list[MissionItem]:
    """What a mission .waypoints file means: home row 0, then the mission body."""
    return [m.home.as_item()] + list(m.body_items)


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_pymavlink_loads_every_waypoints_file(exports, variant):
    d, manifest, missions = exports[variant]
    for v, m in zip(manifest.vehicles, missions):
        loader = mavwp.MAVWPLoader()
        n = loader.load(str(d / v.files["waypoints"]))
        assert n == len(m.body_items) + 1
        _assert_items([_from_pymavlink(loader.wp(i)) for i in range(n)], _wpl_rows(m))
        fence = mavwp.MissionItemProtocol_Fence()
        assert fence.load(str(d / v.files["fence"])) == len(m.fence_items) == 1
        _assert_items([_from_pymavlink(fence.item(i), MissionType.FENCE) for i in range(fence.count())], m.fence_items)
        rally = mavwp.MissionItemProtocol_Rally()
        assert rally.load(str(d / v.files["rally"])) == len(m.rally_items) == 1
        _assert_items([_from_pymavlink(rally.item(i), MissionType.RALLY) for i in range(rally.count())], m.rally_items)


# ------------------------------------------------------------------------------------ MAVSDK 4


@pytest.fixture(scope="module")
def mavsdk_systems():
    """One MAVSDK instance on a raw:// connection that sees a PX4 (sysid 1) and an ArduPilot
    (sysid 2) autopilot from pymavlink-packed heartbeats; no sockets."""
    import mavsdk
    from mavsdk import ComponentType, Configuration, Mavsdk
    from mavsdk.plugins.mission_raw import MissionRaw

    mavsdk.log_subscribe(lambda *a: True)  # keep MAVSDK's console logging out of the test output
    m = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    m.subscribe_raw_bytes_to_be_sent(lambda b: None)
    assert int(m.add_any_connection("raw://")) == 0
    beats = []
    for sysid, ap in ((1, mavlink2.MAV_AUTOPILOT_PX4), (2, mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA)):
        mav = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=1)
        beats.append(mav.heartbeat_encode(mavlink2.MAV_TYPE_QUADROTOR, ap, 0, 0, mavlink2.MAV_STATE_STANDBY).pack(mav))
    deadline = time.monotonic() + 5.0
    systems = {}
    while len(systems) < 2:
        assert time.monotonic() < deadline, "MAVSDK did not discover both autopilots within 5 s"
        for hb in beats:
            m.pass_received_raw_bytes(hb)
        systems = {s.get_system_id(): s for s in m.get_systems() if s.has_autopilot()}
        time.sleep(0.02)
    plugins = {"px4": MissionRaw(systems[1]), "ardupilot": MissionRaw(systems[2])}
    yield plugins
    for p in plugins.values():  # plugins before the instance (see test_transfer_mavsdk)
        p.destroy()
    m.destroy()


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_mavsdk_imports_every_plan_file(exports, mavsdk_systems, variant):
    d, manifest, missions = exports[variant]
    mr = mavsdk_systems[variant]
    for v, m in zip(manifest.vehicles, missions):
        data = mr.import_qgroundcontrol_mission_from_string((d / v.files["plan"]).read_text())
        # PX4: the items one to one; ArduPilot: MAVSDK puts the planned home at seq 0, as we do
        _assert_items(data.mission_items, m.items)
        _assert_items(data.geofence_items, m.fence_items)
        _assert_items(data.rally_items, m.rally_items)
        assert data.geofence_items[0].command == 5004 and data.geofence_items[0].param1 == 20.0


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_mavsdk_imports_every_waypoints_file(exports, mavsdk_systems, variant):
    d, manifest, missions = exports[variant]
    mr = mavsdk_systems[variant]
    for v, m in zip(manifest.vehicles, missions):
        got = list(mr.import_mission_planner_mission_from_string((d / v.files["waypoints"]).read_text()).mission_items)
        if variant == "ardupilot":
            # MAVSDK inserts its own home item in front of the file's home row (mission-formats.md)
            got = got[1:]
        _assert_items(got, _wpl_rows(m))
        speeds = [it.param2 for it in got if it.command == 178]
        assert speeds and all(s > 0 for s in speeds)
        for kind, want in (("fence", m.fence_items), ("rally", m.rally_items)):
            # fence / rally files come back as plain items (MAVSDK's WPL importer has no mission types)
            # and without an inserted home on either autopilot
            items = list(mr.import_mission_planner_mission_from_string((d / v.files[kind]).read_text()).mission_items)
            _assert_items(items, want)


def _plain(it) -> MissionItem:
    return MissionItem(seq=it.seq, frame=it.frame, command=it.command, current=it.current,
                       autocontinue=it.autocontinue, param1=it.param1, param2=it.param2, param3=it.param3,
                       param4=it.param4, x=it.x, y=it.y, z=it.z, mission_type=it.mission_type)


@settings(max_examples=25, deadline=None)
@given(m=missions())
def test_mavsdk_reads_random_missions_as_written(mavsdk_systems, m):
    """Random missions of any flavour, written by us, read by MAVSDK (PX4: one to one): .plan
    mission / fence / rally and the .waypoints rows (home row 0 + mission)."""
    mr = mavsdk_systems["px4"]
    data = mr.import_qgroundcontrol_mission_from_string(mission_to_plan_text(m))
    _assert_items(data.mission_items, renumber(m.body_items, MissionType.MISSION))
    _assert_items(data.geofence_items, m.fence_items)
    _assert_items(data.rally_items, m.rally_items)
    rows = mr.import_mission_planner_mission_from_string(mission_to_wpl(m)).mission_items
    _assert_items(rows, renumber(_wpl_rows(m), MissionType.MISSION))


@settings(max_examples=25, deadline=None)
@given(m=missions())
def test_pymavlink_reads_random_missions_as_written(m):
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "m.waypoints")
        with open(path, "w") as fh:
            fh.write(mission_to_wpl(m))
        loader = mavwp.MAVWPLoader()
        n = loader.load(path)
        got = [_from_pymavlink(loader.wp(i)) for i in range(n)]
    _assert_items(got, renumber(_wpl_rows(m), MissionType.MISSION))
