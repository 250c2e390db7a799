"""pymavlink against the mock, both flavours: connect, mission upload / download, arm, takeoff,
an offboard / GUIDED velocity moves the vehicle the right way, land."""

import math

import pytest

from mission_io.items import MissionItem
from mission_io.storage import held_mismatch
from sitl_mock import ApMode, Px4Mode
from sitl_mock.testing import PymavlinkClient, wait_mission_store_ready

ACCEPTED, TEMP_REJECTED, FAILED = 0, 1, 4


def mission_for(fleet, sysid, ardupilot: bool, n=3):
    lat, lon, alt = fleet.vehicle(sysid).home
    items = []
    if ardupilot:  # seq 0 = home (any position: the vehicle overwrites it)
        items.append(MissionItem(seq=0, frame=0, command=16, x=1, y=2, z=3.0))
    items.append(MissionItem(seq=len(items), frame=3, command=22, z=5.0, x=int(lat * 1e7),
                             y=int(lon * 1e7)))
    for i in range(n):
        items.append(MissionItem(seq=len(items), frame=3, command=16, param2=1.0,
                                 x=int(round((lat + 1e-4 * (i + 1)) * 1e7)),
                                 y=int(round(lon * 1e7)), z=5.0 + i))
    return items


@pytest.mark.parametrize("flavour, port", [("px4", 20100), ("ardupilot", 20110)])
def test_pymavlink_full_flow(mock_fleet_factory, flavour, port):
    ap = flavour == "ardupilot"
    with PymavlinkClient(f"udpin://127.0.0.1:{port}") as c:  # listening before the vehicle boots
        fleet = mock_fleet_factory(n_vehicles=1, flavour=flavour, base_port=port,
                                   arm_delay_s=1.5 if ap else 0.0, speedup=6.0)
        v = fleet.vehicle(1)
        hb = c.heartbeat()
        assert hb.autopilot == (3 if ap else 12) and hb.type == 2
        c.send_heartbeat()
        if ap:  # ArduCopter refuses to arm until the position estimate settled (arm_delay_s)
            assert c.command(400, 1) == FAILED
            c.drain()
            assert any("Need Position Estimate" in t and sev <= 2 for _, sev, t in c.statustexts)
            assert not v.armed
        if ap:  # ArduCopter: nothing but HEARTBEAT until the GCS asks
            with pytest.raises(TimeoutError):
                c.wait("GLOBAL_POSITION_INT", timeout_s=0.5)
            for mid in (33, 32, 1, 245):
                assert c.command(511, mid, 100_000) == ACCEPTED
        gp = c.wait("GLOBAL_POSITION_INT")
        assert abs(gp.lat / 1e7 - v.home[0]) < 1e-6

        # mission upload: ArduPilot asks with MISSION_REQUEST, PX4 with MISSION_REQUEST_INT
        items = mission_for(fleet, 1, ap)
        wait_mission_store_ready(fleet)  # a mock ArduCopter refuses uploads in its first second
        assert c.upload(items) == ACCEPTED
        kinds = {m.get_type() for m in v.received_of("MISSION_ITEM_INT")}
        assert kinds == {"MISSION_ITEM_INT"}
        held = v.mission()
        assert len(held) == len(items)
        if ap:  # item 0 is overwritten with the real home
            assert held[0].x == int(round(v.home[0] * 1e7)) and held[0].z == pytest.approx(v.home[2])
        # what that autopilot keeps of what it was sent (ArduCopter: no waypoint radius, ...)
        fl = 3 if ap else 12
        for a, b in zip(held[1 if ap else 0:], items[1 if ap else 0:]):
            assert held_mismatch(b, a, fl) is None
        down = c.download()
        assert len(down) == len(items)
        assert all(held_mismatch(b, a, fl) is None for a, b in zip(down[1 if ap else 0:], items[1 if ap else 0:]))

        # arming (ArduPilot: once the position estimate settled)
        if ap:
            fleet.wait_until(lambda: v.uptime_s() > 1.55, 4)
            assert c.command(176, 1, ApMode.GUIDED) == ACCEPTED
        assert c.command(400, 1) == ACCEPTED
        c.wait("HEARTBEAT", lambda m: m.base_mode & 128)
        # takeoff: PX4 param7 AMSL; ArduPilot param7 above home, in GUIDED
        alt7 = 5.0 if ap else v.home[2] + 5.0
        assert c.command(22, 0, 0, 0, math.nan, math.nan, math.nan, alt7) == ACCEPTED
        c.wait("GLOBAL_POSITION_INT", lambda m: m.relative_alt > 4700, timeout_s=8)
        if ap:
            assert c.command(22, 0, 0, 0, 0, 0, 0, 10.0) == FAILED  # not while flying
        fleet.wait_until(lambda: v.mode in (Px4Mode.HOLD, ApMode.GUIDED)
                         and v._takeoff_alt is None, 5)

        # velocity setpoints: east at 2 m/s
        x0 = v.position_ned_m
        c.stream_velocity(0.3, 0.0, 2.0)
        if not ap:
            assert c.command(176, 1 | 128, 6) == ACCEPTED
            c.wait("HEARTBEAT", lambda m: m.custom_mode == Px4Mode.OFFBOARD.custom_mode)
        c.stream_velocity(1.5, 0.0, 2.0)
        lp = c.wait("LOCAL_POSITION_NED")
        assert lp.vy > 1.0 and abs(lp.vx) < 0.3
        moved = v.position_ned_m - x0
        assert moved[1] > 2.0 and abs(moved[0]) < 0.5
        assert 10.0 <= v.setpoint_rate_hz(1.0) <= 30.0
        assert v.last_setpoint.velocity_ned_mps == (0.0, 2.0, 0.0)

        # land: the vehicle comes down and disarms itself
        assert c.command(21) == ACCEPTED
        c.wait("EXTENDED_SYS_STATE", lambda m: m.landed_state == 1, timeout_s=12)
        fleet.wait_until(lambda: not v.armed, 6)
        c.wait("HEARTBEAT", lambda m: not m.base_mode & 128)
