"""The loop's supervision rules on synthetic telemetry (no sockets): failsafe reasons, re-entry after an
own-link gap, pilot takeover left alone, arrival."""

from __future__ import annotations

import asyncio
import time
from dataclasses import replace

import numpy as np

from gcs_planner.geo import enu_to_geodetic
from gcs_planner.link.base import Flavour, FlightMode, LandedState, VehicleTelemetry
from gcs_planner.live.loop import LiveConfig, LiveLoop
from gcs_planner.live.state import FailsafeReason, VehicleState
from .helpers import lanes_plan


class FakeLink:
    url = "fake://"

    def __init__(self):
        self.tel: dict[int, VehicleTelemetry] = {}
        self.modes: list[tuple[int, FlightMode]] = []

    def telemetry(self, sysid):
        return self.tel.get(sysid)

    def traffic(self):
        return ()

    def vehicles(self):
        return tuple(self.tel)

    async def set_mode(self, sysid, mode, timeout_s):
        self.modes.append((sysid, mode))
        self.tel[sysid] = replace(self.tel[sysid], mode=mode)


def _tel(plan, sysid, enu, now, *, mode=FlightMode.OFFBOARD, pos_age=0.0, hb_age=0.2):
    g = enu_to_geodetic(np.asarray(enu, float), plan.origin)
    return VehicleTelemetry(sysid=sysid, flavour=Flavour.PX4, mode=mode, armed=True, landed=LandedState.IN_AIR,
                            lat_deg=float(g[0]), lon_deg=float(g[1]), alt_amsl_m=float(g[2]), rel_alt_m=4.0,
                            vel_ned_mps=(0.0, 5.0, 0.0), pos_local_ned_m=None, home_lat_deg=float(g[0]),
                            home_lon_deg=float(g[1]), home_alt_amsl_m=488.0, position_ok=True, home_ok=True,
                            t_heartbeat_s=now - hb_age, t_position_s=now - pos_age)


def _following_loop(traffic_links=()):
    plan = lanes_plan(2, length_m=50.0, spacing_m=15.0, alt_m=4.0)
    link = FakeLink()
    loop = LiveLoop(plan, {1: link, 2: link}, LiveConfig(), controller=object(),  # type: ignore[arg-type]
                    traffic_links=traffic_links)
    for v in loop.runs:
        for s in (VehicleState.CONNECTED, VehicleState.HEALTHY, VehicleState.ARMED, VehicleState.AIRBORNE,
                  VehicleState.OFFBOARD, VehicleState.FOLLOWING):
            v.sm.to(s, 0.0)
        v.streaming = True
    loop.started = True
    loop.t_start_mono = 0.0  # the synchronized start (arrival counts positions heard after it)
    return plan, link, loop


def _tick(loop, now):
    fleet, traffic = loop._fleet_tracks(now), loop._traffic(now)
    for v in loop.runs:
        loop._supervise(v, now, fleet, traffic)


def test_stale_own_stale_obstacle_link_lost_and_resume():
    async def main():
        plan, link, loop = _following_loop()
        v1, v2 = loop.runs
        now = time.monotonic()
        link.tel[1] = _tel(plan, 1, [10, -7.5, 4], now, pos_age=1.3)
        link.tel[2] = _tel(plan, 2, [10, 7.5, 4], now)
        _tick(loop, now)
        assert (v1.sm.state, v1.sm.reason) == (VehicleState.FAILSAFE, FailsafeReason.STALE_OWN)
        assert (v2.sm.state, v2.sm.reason) == (VehicleState.FAILSAFE, FailsafeReason.STALE_OBSTACLE)  # 15 m away
        link.tel[1] = _tel(plan, 1, [10, -7.5, 4], now, pos_age=3.6, hb_age=3.6)
        _tick(loop, now)
        assert v1.sm.reason is FailsafeReason.LINK_LOST
        # back, but PX4 dropped to Hold during the gap: switched back to offboard, then following
        link.tel[1] = _tel(plan, 1, [10, -7.5, 4], now + 0.1, mode=FlightMode.HOLD)
        link.tel[2] = _tel(plan, 2, [10, 7.5, 4], now + 0.1)
        _tick(loop, now + 0.1)
        assert v2.sm.state is VehicleState.FOLLOWING
        assert v1.sm.state is VehicleState.FAILSAFE and v1.reentry is not None
        await v1.reentry
        assert link.modes == [(1, FlightMode.OFFBOARD)]
        _tick(loop, now + 0.2)
        assert v1.sm.state is VehicleState.FOLLOWING
        assert [r for _, r in v1.failsafes] == ["own telemetry stale", "link lost"]

    asyncio.run(main())


def test_a_far_stale_track_does_not_stop_anyone():
    plan, link, loop = _following_loop()
    now = time.monotonic()
    link.tel[1] = _tel(plan, 1, [10, -7.5, 4], now)
    link.tel[2] = _tel(plan, 2, [400, 300, 4], now, pos_age=1.5)  # stale, but 500 m away
    _tick(loop, now)
    assert loop.runs[0].sm.state is VehicleState.FOLLOWING
    assert loop.runs[1].sm.reason is FailsafeReason.STALE_OWN


def test_pilot_takeover_is_left_alone_and_arrival_holds():
    async def main():
        plan, link, loop = _following_loop()
        v1, v2 = loop.runs
        now = time.monotonic()
        link.tel[1] = _tel(plan, 1, [20, -7.5, 4], now, mode=FlightMode.MANUAL)  # own link fine: a pilot
        link.tel[2] = _tel(plan, 2, plan.waypoints_m[1, -1] + [0.5, 0, 0], now)  # 0.5 m from its goal
        _tick(loop, now)
        assert v1.sm.state is VehicleState.ABORTED and not v1.streaming and "left offboard" in v1.sm.error
        assert v2.sm.state is VehicleState.ARRIVED and v2.ending is not None
        await v2.ending
        assert v2.sm.state is VehicleState.DONE and not v2.streaming
        assert link.modes == [(2, FlightMode.HOLD)]  # nobody switched vehicle 1 back

    asyncio.run(main())
