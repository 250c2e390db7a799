"""MAVSDK 4 against the mock, both flavours: first_autopilot, health all ok, MissionRaw upload and
download, Action arm / takeoff / land, Offboard velocity; two vehicles on one Mavsdk instance."""

import asyncio
import math

import pytest

pytest.importorskip("mavsdk")

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.asyncio.plugins.action import ActionAsync  # noqa: E402
from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync  # noqa: E402
from mavsdk.asyncio.plugins.offboard import OffboardAsync, VelocityNedYaw  # noqa: E402
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync  # noqa: E402
from mavsdk.plugins.mission_raw import MissionItem as RawItem  # noqa: E402

from sitl_mock import ApMode, Px4Mode  # noqa: E402
from sitl_mock.testing import wait_mission_store_ready  # noqa: E402

T = 5.0  # deadline of every single await [s]


def w(coro, timeout=T):
    return asyncio.wait_for(coro, timeout)


async def until(pred, timeout_s, poll_s=0.05):
    """Await ``pred()`` (a sync or async callable) becoming truthy, with a deadline."""
    async def loop():
        while True:
            got = pred()
            if asyncio.iscoroutine(got):
                got = await got
            if got:
                return got
            await asyncio.sleep(poll_s)
    return await asyncio.wait_for(loop(), timeout_s)


def raw_mission(home, ardupilot):
    lat, lon, alt = home
    items = []
    if ardupilot:
        items.append(RawItem(0, 0, 16, 1, 1, 0.0, 0.0, 0.0, 0.0, int(lat * 1e7), int(lon * 1e7),
                             float(alt), 0))
    for i in range(3):
        seq = len(items)
        items.append(RawItem(seq, 3, 16, 1 if seq == 0 else 0, 1, 0.0, 1.0, 0.0, math.nan,
                             int(round((lat + 1e-4 * (i + 1)) * 1e7)), int(round(lon * 1e7)),
                             10.0 + i, 0))
    return items


@pytest.mark.parametrize("flavour, port", [("px4", 20200), ("ardupilot", 20210)])
def test_mavsdk_full_flow(mock_fleet_factory, flavour, port):
    ap = flavour == "ardupilot"

    async def run():
        cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
        async with Mavsdk(cfg) as m:
            await w(m.add_any_connection(f"udpin://127.0.0.1:{port}"))
            fleet = mock_fleet_factory(n_vehicles=1, flavour=flavour, base_port=port,
                                       arm_delay_s=0.0, speedup=5.0)
            v = fleet.vehicle(1)
            drone = await m.first_autopilot(timeout_s=5.0)
            assert drone is not None
            assert await w(drone.get_system_id()) == 1
            tel, act, off, mr = (TelemetryAsync(drone), ActionAsync(drone), OffboardAsync(drone),
                                 MissionRawAsync(drone))
            if ap:  # ArduCopter streams nothing until asked: ask as a MAVSDK user must
                # no position stream yet (MAVSDK may already have asked for others by itself,
                # e.g. EXTENDED_SYS_STATE, 245, at 1 Hz: that is being asked too)
                assert 33 not in v.telemetry.intervals and 24 not in v.telemetry.intervals
                for name in ("position", "home", "landed_state", "attitude_euler", "raw_gps",
                             "in_air", "velocity_ned"):
                    await w(getattr(tel, f"set_rate_{name}")(10.0))
                await w(tel.set_rate_health(2.0))  # SYS_STATUS + EKF_STATUS_REPORT
            await until(lambda: tel.health_all_ok(), 6.0)
            health = await w(tel.health())
            assert health.is_global_position_ok and health.is_home_position_ok and health.is_armable

            items = raw_mission(v.home, ap)
            wait_mission_store_ready(fleet)  # a mock ArduCopter refuses uploads in its first second
            await w(mr.upload_mission(items), 10)
            held = v.mission()
            assert len(held) == len(items)
            assert [h.command for h in held] == [16] * len(items)
            down = await w(mr.download_mission(), 10)
            assert [(d.seq, d.x, d.y) for d in down[1 if ap else 0:]] == \
                   [(i.seq, i.x, i.y) for i in items[1 if ap else 0:]]
            assert all(abs(d.z - i.z) < 1e-3 for d, i in zip(down[1:], items[1:]))

            await w(act.arm())
            assert v.armed
            await w(act.set_takeoff_altitude(3.0))
            await w(act.takeoff())
            await until(lambda: -v.position_ned_m[2] > 2.8, 8.0)
            await until(lambda: v._takeoff_alt is None, 4.0)
            pos = await w(tel.position())
            assert pos.relative_altitude_m > 2.5

            # Offboard: a setpoint first, then start, then fly north at 2 m/s
            await w(off.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.0, 0.0)))
            await w(off.start())
            assert v.mode is (ApMode.GUIDED if ap else Px4Mode.OFFBOARD)
            x0 = v.position_ned_m
            await w(off.set_velocity_ned(VelocityNedYaw(2.0, 0.0, 0.0, 0.0)))
            await until(lambda: v.position_ned_m[0] - x0[0] > 3.0, 5.0)
            vel = await w(tel.velocity_ned())
            assert vel.north_m_s > 1.0 and abs(vel.east_m_s) < 0.3
            assert v.setpoint_rate_hz(1.0) >= 10.0  # MAVSDK resends the setpoint at 20 Hz
            await w(off.stop())

            await w(act.land())
            await until(lambda: not v.armed, 12.0)
            await until(lambda: _not(tel.in_air()), 3.0)
            modes = v.modes_seen()
            assert (ApMode.LAND if ap else Px4Mode.LAND) in modes

    asyncio.run(run())


@pytest.mark.parametrize("shared", [True, False])
def test_mavsdk_sees_two_vehicles(mock_fleet_factory, shared):
    """One Mavsdk instance, two vehicles: over the shared GCS link or over two connections."""
    base = 20240 if shared else 20260

    async def run():
        cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
        async with Mavsdk(cfg) as m:
            ports = [base + 10] if shared else [base, base + 1]
            for p in ports:
                await w(m.add_any_connection(f"udpin://127.0.0.1:{p}"))
            fleet = mock_fleet_factory(n_vehicles=2, flavour="px4", base_port=base,
                                       gcs_port=base + 10 if shared else None)

            async def ids():
                out = set()
                for s in await m.get_systems():
                    if await s.is_connected() and await s.has_autopilot():
                        out.add(await s.get_system_id())
                return out

            assert await until(lambda: _ready(ids), 6.0) == {1, 2}
            # commands reach the right vehicle
            systems = {await s.get_system_id(): s for s in await m.get_systems()}
            await w(ActionAsync(systems[2]).arm())
            assert fleet.vehicle(2).armed and not fleet.vehicle(1).armed
            tel1 = TelemetryAsync(systems[1])

            async def lat1():
                lat = (await tel1.position()).latitude_deg
                return lat if math.isfinite(lat) else None

            assert abs(await until(lat1, 3.0) - fleet.vehicle(1).home[0]) < 1e-6

    asyncio.run(run())


async def _ready(ids):
    got = await ids()
    return got if got == {1, 2} else None


async def _not(coro):
    return not await coro
