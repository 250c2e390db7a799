"""SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT type masks and frames, as the vehicle applies them."""

import math
import time

import numpy as np

from sitl_mock import Px4Mode
from sitl_mock.testing import PymavlinkClient

POS_ONLY = 0b110111111000  # 3576: x, y, z used; velocity, acceleration, yaw, yaw rate ignored
VEL_YAW = 2503  # velocity + absolute yaw (what MAVSDK set_velocity_ned sends)


def test_px4_setpoint_masks_and_frames(mock_fleet_factory):
    with PymavlinkClient("udpin://127.0.0.1:20600") as c:
        fleet = mock_fleet_factory(n_vehicles=1, flavour="px4", base_port=20600, speedup=8.0)
        v = fleet.vehicle(1)
        c.heartbeat()
        assert c.command(400, 1) == 0
        assert c.command(22, 0, 0, 0, math.nan, math.nan, math.nan, v.home[2] + 4.0) == 0
        fleet.wait_until(lambda: v.mode is Px4Mode.HOLD and v.airborne, 6, what="takeoff")

        def send_local(frame, mask, pos=(0, 0, 0), vel=(0, 0, 0), yaw=0.0):
            c.mav.set_position_target_local_ned_send(0, 1, 1, frame, mask, *pos, *vel, 0, 0, 0,
                                                     yaw, 0)

        def hold(seconds, fn, until=None):
            """Stream ``fn`` at 20 Hz for ``seconds`` (wall) or until ``until()`` holds."""
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                fn()
                c.drain()
                if until is not None and until():
                    return
                time.sleep(0.05)
            assert until is None, "setpoint not reached in time"

        # 1. LOCAL_NED position only: flies to (10, -5, -6) and stays
        send_local(1, POS_ONLY, pos=(10.0, -5.0, -6.0))
        assert c.command(176, 1 | 128, 6) == 0
        hold(3.0, lambda: send_local(1, POS_ONLY, pos=(10.0, -5.0, -6.0)),
             lambda: np.allclose(v.position_ned_m, [10, -5, -6], atol=0.3))
        sp = v.last_setpoint
        assert sp.position_ned_m == (10.0, -5.0, -6.0) and sp.velocity_ned_mps == (None,) * 3
        # 2. BODY_NED velocity with yaw: forward (body x) at yaw 90 deg = east
        yaw = math.pi / 2
        hold(2.0, lambda: send_local(1, VEL_YAW, vel=(0.0, 0.0, 0.0), yaw=yaw),  # turn first
             lambda: abs((v.yaw_rad - yaw + math.pi) % (2 * math.pi) - math.pi) < 0.02)
        p0 = v.position_ned_m
        hold(0.3, lambda: send_local(8, VEL_YAW, vel=(2.0, 0.0, 0.0), yaw=yaw))
        d = v.position_ned_m - p0
        assert d[1] > 1.0 and abs(d[0]) < 0.3 * d[1]  # moved east, not north
        assert v.last_setpoint.velocity_ned_mps[1] > 1.9  # body x rotated into NED east
        # 3. LOCAL_OFFSET_NED: a position relative to where the vehicle is now
        here = v.position_ned_m
        send_local(7, POS_ONLY, pos=(0.0, 0.0, -2.0))
        fleet.wait_until(lambda: v.last_setpoint.frame == 7, 1.0, what="offset setpoint")
        tgt = np.array(v.last_setpoint.position_ned_m)
        # (the vehicle still drifts east while the message is in flight)
        assert abs(tgt[0] - here[0]) < 0.3 and abs(tgt[2] - (here[2] - 2.0)) < 0.3
        assert tgt[1] >= here[1] - 0.1
        hold(3.0, lambda: send_local(1, POS_ONLY, pos=tuple(tgt)),
             lambda: abs(v.position_ned_m[2] - tgt[2]) < 0.3)
        # 4. GLOBAL_INT, relative altitude: 20 m north of home at 8 m
        lat = v.home[0] + 20.0 / 111_320.0
        lon = v.home[1]

        def send_global():
            c.mav.set_position_target_global_int_send(0, 1, 1, 6, POS_ONLY, round(lat * 1e7),
                                                      round(lon * 1e7), 8.0, 0, 0, 0, 0, 0, 0,
                                                      0, 0)

        hold(4.0, send_global, lambda: np.allclose(v.position_ned_m, [20.0, 0.0, -8.0], atol=0.4))
        g = v.geodetic
        assert abs(g[2] - (v.home[2] + 8.0)) < 0.4
        # 5. unsupported frame (GLOBAL_INT message with a local frame) is ignored
        before = v.last_setpoint
        c.mav.set_position_target_global_int_send(0, 1, 1, 1, POS_ONLY, 0, 0, 0, 0, 0, 0, 0, 0, 0,
                                                  0, 0)
        fleet.wait_until(lambda: len(v.received_of("SET_POSITION_TARGET_GLOBAL_INT")) > 0, 1)
        c.drain()
        assert v.last_setpoint.t_s >= before.t_s and v.last_setpoint.frame == 6


def test_command_int_reposition_and_mode(mock_fleet_factory):
    with PymavlinkClient("udpin://127.0.0.1:20610") as c:
        fleet = mock_fleet_factory(n_vehicles=1, flavour="px4", base_port=20610, speedup=8.0)
        v = fleet.vehicle(1)
        c.heartbeat()
        assert c.command(400, 1) == 0
        c.mav.command_int_send(1, 1, 0, 22, 0, 0, 0, 0, 0, math.nan, 0, 0, v.home[2] + 3.0)
        assert c.wait("COMMAND_ACK", lambda m: m.command == 22).result == 0
        fleet.wait_until(lambda: v.mode is Px4Mode.HOLD and v.airborne, 6, what="takeoff")
        lat = v.home[0] + 15.0 / 111_320.0
        # DO_REPOSITION in COMMAND_INT, relative altitude frame: goes there in HOLD
        c.mav.command_int_send(1, 1, 6, 192, 0, 0, -1, 1, 0, math.nan, round(lat * 1e7),
                               round(v.home[1] * 1e7), 5.0)
        assert c.wait("COMMAND_ACK", lambda m: m.command == 192).result == 0
        fleet.wait_until(lambda: np.allclose(v.position_ned_m, [15.0, 0.0, -5.0], atol=0.5), 5,
                         what="reposition")
        assert v.mode is Px4Mode.HOLD
        # DO_SET_MODE in COMMAND_INT
        c.mav.command_int_send(1, 1, 0, 176, 0, 0, 1 | 128, 4, 5, 0, 0, 0, 0)  # AUTO.RTL
        assert c.wait("COMMAND_ACK", lambda m: m.command == 176).result == 0
        c.wait("HEARTBEAT", lambda m: m.custom_mode == Px4Mode.RTL.custom_mode, 2.0)
