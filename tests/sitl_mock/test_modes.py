"""OFFBOARD (PX4) and GUIDED (ArduCopter) rules, AUTO mission execution, geofence breach."""

import math

import pytest

from mission_io.items import MissionItem
from sitl_mock import ApMode, Px4Mode
from sitl_mock.testing import PymavlinkClient, wait_mission_store_ready

ACCEPTED, TEMP_REJECTED, FAILED = 0, 1, 4


def airborne(fleet, c, ap: bool, alt_m: float = 3.0):
    """Arm and take off to ``alt_m`` (PX4: TAKEOFF then HOLD; ArduPilot: GUIDED takeoff)."""
    v = fleet.vehicle(c.target[0])
    if ap:
        assert c.command(176, 1, ApMode.GUIDED) == ACCEPTED
    assert c.command(400, 1) == ACCEPTED
    alt7 = alt_m if ap else v.home[2] + alt_m
    assert c.command(22, 0, 0, 0, math.nan, math.nan, math.nan, alt7) == ACCEPTED
    fleet.wait_until(lambda: v._takeoff_alt is None and v.airborne, 8, what="takeoff")
    return v


def test_px4_offboard_needs_stream_and_drops_to_hold(mock_fleet_factory):
    with PymavlinkClient("udpin://127.0.0.1:20300") as c:
        fleet = mock_fleet_factory(n_vehicles=1, flavour="px4", base_port=20300, speedup=5.0)
        c.heartbeat()
        v = airborne(fleet, c, ap=False)
        assert v.mode is Px4Mode.HOLD
        # no setpoint stream yet: refused, mode unchanged, reason in STATUSTEXT
        assert c.command(176, 1 | 128, 6) == TEMP_REJECTED
        assert v.mode is Px4Mode.HOLD
        c.drain()
        assert any("Offboard" in t for _, _, t in c.statustexts)
        # with a stream: accepted, shown in the heartbeat at once
        c.stream_velocity(0.3, 1.0, 0.0)
        assert c.command(176, 1 | 128, 6) == ACCEPTED
        c.wait("HEARTBEAT", lambda m: m.custom_mode == Px4Mode.OFFBOARD.custom_mode, 1.0)
        c.stream_velocity(0.5, 1.0, 0.0)
        assert v.mode is Px4Mode.OFFBOARD
        last_sp = v.last_setpoint.t_s
        # silence: still OFFBOARD shortly after, HOLD once COM_OF_LOSS_T (1 s) has passed
        fleet.wait_until(lambda: v.mode is Px4Mode.HOLD, 3.0, what="offboard loss -> HOLD")
        t_hold = [t for t, m in v.mode_history if m is Px4Mode.HOLD][-1]
        assert 0.95 <= t_hold - last_sp <= 2.0
        hb = c.wait("HEARTBEAT", lambda m: m.custom_mode == Px4Mode.HOLD.custom_mode, 2.0)
        assert hb.base_mode & 128


def test_ardupilot_guided_rules(mock_fleet_factory):
    with PymavlinkClient("udpin://127.0.0.1:20310") as c:
        fleet = mock_fleet_factory(n_vehicles=1, flavour="ardupilot", base_port=20310,
                                   arm_delay_s=0.0, speedup=5.0)
        c.heartbeat()
        v = airborne(fleet, c, ap=True)
        # outside GUIDED (BRAKE: LOITER descends without RC) the setpoints are ignored
        assert c.command(176, 1, ApMode.BRAKE) == ACCEPTED
        p0 = v.position_ned_m
        c.stream_velocity(0.6, 0.0, 2.0)
        assert float(abs(v.position_ned_m - p0).max()) < 0.3
        assert v.last_setpoint is None  # not taken
        assert v.setpoint_rate_hz(1.0) > 5  # ... though received and recorded
        # in GUIDED they move the vehicle
        assert c.command(176, 1, ApMode.GUIDED) == ACCEPTED
        c.stream_velocity(1.0, 0.0, 2.0)
        assert v.velocity_ned_mps[1] > 1.5
        # silence: keeps going for GUID_TIMEOUT (3 s), then stops, staying in GUIDED
        fleet.wait_until(lambda: True, 0.1)
        import time
        time.sleep(1.5)
        assert v.velocity_ned_mps[1] > 1.5
        fleet.wait_until(lambda: abs(v.velocity_ned_mps[1]) < 0.1, 4.0, what="GUIDED stop")
        assert time.monotonic() - v.last_setpoint.t_s >= 3.0
        assert v.mode is ApMode.GUIDED


@pytest.mark.parametrize("flavour, port", [("px4", 20320), ("ardupilot", 20330)])
def test_auto_mission_flown_with_speeds(mock_fleet_factory, flavour, port):
    ap = flavour == "ardupilot"
    with PymavlinkClient(f"udpin://127.0.0.1:{port}") as c:
        fleet = mock_fleet_factory(n_vehicles=1, flavour=flavour, base_port=port,
                                   arm_delay_s=0.0, speedup=15.0)
        c.heartbeat()
        c.send_heartbeat()
        v = fleet.vehicle(1)
        lat, lon, _ = v.home
        dlat = 20.0 / 111_320.0  # 20 m north per waypoint
        items = [MissionItem(seq=0, frame=0, command=16)] if ap else []
        body = [MissionItem(seq=0, frame=3, command=22, z=5.0),
                MissionItem(seq=0, frame=2, command=178, param1=1, param2=3.0, param3=-1),
                MissionItem(seq=0, frame=3, command=16, x=round((lat + dlat) * 1e7),
                            y=round(lon * 1e7), z=5.0),
                MissionItem(seq=0, frame=3, command=16, x=round((lat + 2 * dlat) * 1e7),
                            y=round(lon * 1e7), z=6.0),
                MissionItem(seq=0, frame=3, command=21, x=round((lat + 2 * dlat) * 1e7),
                            y=round(lon * 1e7), z=0.0)]
        items = [it.with_seq(i) for i, it in enumerate(items + body)]
        wait_mission_store_ready(fleet)  # a mock ArduCopter refuses uploads in its first second
        assert c.upload(items) == ACCEPTED
        if ap:
            for mid in (42, 33):
                assert c.command(511, mid, 100_000) == ACCEPTED
            assert c.command(400, 1) == ACCEPTED  # armed in STABILIZE; AUTO is not armable
            assert c.command(300, 0, 0) == ACCEPTED  # MISSION_START: AUTO and go
        else:
            assert c.command(400, 1) == ACCEPTED
            assert c.command(176, 1 | 128, 4, 4) == ACCEPTED  # AUTO.MISSION
        assert v.mode is (ApMode.AUTO if ap else Px4Mode.MISSION)
        speeds = []

        def done():
            speeds.append(float(math.hypot(*v.velocity_ned_mps[:2])))
            return not v.armed and v.reached and v.reached[-1] == len(items) - 1

        fleet.wait_until(done, 15.0, poll_s=0.01, what="mission flown and landed")
        nav = [it.seq for it in items if it.command in (16, 21, 22) and not (ap and it.seq == 0)]
        assert v.reached == nav
        assert 2.5 <= max(speeds) <= 3.3  # DO_CHANGE_SPEED 3 m/s, not the default cruise speed
        n, e, _ = v.position_ned_m
        assert abs(n - 40.0) < 1.5 and abs(e) < 1.0
        got = c.collect()
        assert [m.seq for m in got if m.get_type() == "MISSION_ITEM_REACHED"] == nav
        cur = c.wait("MISSION_CURRENT", timeout_s=2.0)
        assert cur.seq == len(items) - 1 and cur.mission_state == 5  # COMPLETE


@pytest.mark.parametrize("flavour, port", [("px4", 20340), ("ardupilot", 20350)])
def test_fence_breach_reported(mock_fleet_factory, flavour, port):
    ap = flavour == "ardupilot"
    with PymavlinkClient(f"udpin://127.0.0.1:{port}") as c:
        fleet = mock_fleet_factory(n_vehicles=1, flavour=flavour, base_port=port,
                                   arm_delay_s=0.0, speedup=5.0)
        c.heartbeat()
        c.send_heartbeat()
        v = fleet.vehicle(1)
        if ap:
            for mid in (1, 162):
                assert c.command(511, mid, 100_000) == ACCEPTED
        else:
            v.set_param("GF_ACTION", 2)  # hold on breach
        lat, lon, _ = v.home
        centre = MissionItem(seq=0, frame=0, command=5004, param1=5.0, mission_type=1,
                             x=round((lat + 15.0 / 111_320.0) * 1e7), y=round(lon * 1e7))
        assert c.upload([centre], mission_type=1) == ACCEPTED
        assert [it.command for it in v.mission(1)] == [5004]
        airborne(fleet, c, ap)
        c.stream_velocity(0.2, 2.0, 0.0)
        if not ap:
            assert c.command(176, 1 | 128, 6) == ACCEPTED
        for _ in range(40):
            c.stream_velocity(0.05, 2.0, 0.0)
            if v.fence_breached:
                break
        assert v.fence_breached and v.position_ned_m[0] > 9.5
        st = c.wait("SYS_STATUS", lambda m: not m.onboard_control_sensors_health & 0x100000, 2.0)
        assert st.onboard_control_sensors_present & 0x100000
        c.drain()
        text = "Fence Breached" if ap else "Geofence violation"
        assert any(text in t and sev <= 2 for _, sev, t in c.statustexts)
        if ap:
            fs = c.wait("FENCE_STATUS", lambda m: m.breach_status == 1, 2.0)
            assert fs.breach_count == 1
        else:
            fleet.wait_until(lambda: v.mode is Px4Mode.HOLD, 2.0, what="GF_ACTION hold")
