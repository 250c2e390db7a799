"""The live DWA loop against sitl_mock over 127.0.0.1: real MAVLink packets, both flavours, both backends.

Each flight is short (a 42-44 m copter-scale plan at 7 m/s, ~6 s after take-off) and carries several
assertions.  Ports 22000-22999 (this area's range); every wait is bounded (LiveConfig timeouts).
"""

from __future__ import annotations

import asyncio
import math
import os

os.environ.setdefault("MAVLINK20", "1")

import numpy as np
import pytest

from gcs_planner.link import open_link
from gcs_planner.link.base import FlightMode
from gcs_planner.live.loop import ArrivalAction, LiveConfig, OnboardAvoidance
from gcs_planner.live.state import FailsafeReason, VehicleState
from sitl_mock.fleet import MockFleet
from sitl_mock.modes import ApMode, Px4Mode
from .helpers import Sampler, crossing_traffic, ensure_avoidance_param, homes_for, lanes_plan, run_loop

HOLD = {"px4": {Px4Mode.HOLD}, "ardupilot": {ApMode.LOITER, ApMode.BRAKE}}  # MAVSDK holds an ArduCopter in BRAKE
OFFBOARD = {"px4": Px4Mode.OFFBOARD, "ardupilot": ApMode.GUIDED}
LAND = {"px4": Px4Mode.LAND, "ardupilot": ApMode.LAND}


async def _start_traffic_at_sync(loop, fleet, x_m: float, y0_m: float, speed_mps: float):
    """At the synchronized start put an obstacle on a collision course (mock clock = fleet.sim_time)."""
    while not loop.started:
        await asyncio.sleep(0.02)
    fleet.traffic = crossing_traffic(x_m, y0_m=y0_m, speed_mps=speed_mps, start_s=fleet.sim_time)


@pytest.mark.parametrize("flavour, backend, port", [("px4", "pymavlink", 22010), ("ardupilot", "mavsdk", 22020)])
def test_three_vehicles_reach_goals_around_a_crossing_obstacle(flavour, backend, port):
    plan = lanes_plan(3, length_m=44.0, speed_mps=7.0, spacing_m=15.0, alt_m=4.0, safety_m=5.0)
    # the obstacle flies north along x = 22 and crosses the middle lane exactly when vehicle 2 is there
    t_mid = 22.0 / 7.0
    speed = 5.0
    y0 = -speed * t_mid
    with MockFleet(n_vehicles=3, flavour=flavour, base_port=port, gcs_port=port + 5, homes=homes_for(plan),
                   arm_delay_s=0.5) as fleet:
        for v in fleet.vehicles:  # every vehicle refuses to arm until each has been refused once: retried
            v.faults.refuse_arm = True
        ensure_avoidance_param(fleet, flavour, 1.0)
        link = open_link(fleet.gcs_url(), backend)  # one link carrying the three sysids
        cfg = LiveConfig(onboard_avoidance=OnboardAvoidance.KEEP)
        avoid_seen = set()
        rates = []  # setpoint rate at the mock (1 s window) while every vehicle follows

        async def hook(loop):
            t = asyncio.create_task(_start_traffic_at_sync(loop, fleet, 22.0, y0, speed))
            while True:
                if all(v.arm_refusals for v in loop.runs):
                    for mv in fleet.vehicles:
                        mv.faults.refuse_arm = False
                avoid_seen.update(v.sysid for v in loop.runs if v.control_mode in ("avoid", "brake"))
                if loop.t_plan_s > 1.2 and all(v.sm.state is VehicleState.FOLLOWING for v in loop.runs):
                    rates.append([fleet.vehicle(s).setpoint_rate_hz(1.0) for s in plan.vehicle_sysids])
                await asyncio.sleep(0.1)
            await t  # pragma: no cover

        with Sampler(fleet, plan) as smp:
            report, loop = run_loop(plan, {s: link for s in plan.vehicle_sysids}, cfg, hook=hook)
        modes = [fleet.vehicle(s).mode for s in plan.vehicle_sysids]

    assert report.all_arrived and not report.interrupted
    assert all(v.state is VehicleState.DONE and v.dist_goal_m <= cfg.arrive_tol_m for v in report.vehicles)
    assert all(m in HOLD[flavour] for m in modes), modes  # --on-arrival hold
    # the obstacle really was on a collision course with vehicle 2's plan, and the DWA reacted
    t = np.linspace(0, plan.arrival_time_s, 200)
    ob = np.stack([np.full_like(t, 22.0), y0 + speed * t], axis=1)
    assert np.min(np.linalg.norm(plan.position_at(t)[1][:, :2] - ob, axis=1)) < 1.0
    assert 2 in avoid_seen
    # ground truth at the mock: separations above the safety distance
    vv, vt = smp.min_separations()
    assert vv > plan.safety_distance_m and vt > plan.safety_distance_m, (vv, vt)
    assert all(v.min_sep_traffic_m > plan.safety_distance_m for v in report.vehicles)
    assert min(v.min_sep_traffic_m for v in report.vehicles) < 15.0  # an encounter happened
    # setpoint rate measured at the mock while following
    assert len(rates) > 20
    assert float(np.min(np.array(rates))) >= 10.0, rates
    # the avoidance parameter was read at connect and warned about
    assert all(any("reacts to ADSB_VEHICLE" in w for w in v.warnings) for v in report.vehicles)
    assert all(v.setpoints_rejected == 0 for v in report.vehicles)
    refusal = "Arming denied" if flavour == "px4" else "PreArm: refused"  # the autopilot's STATUSTEXT
    assert all(v.arm_refusals and refusal in v.arm_refusals[0] for v in report.vehicles), \
        [v.arm_refusals for v in report.vehicles]


def test_arming_refused_until_the_deadline_is_a_flight_error_naming_vehicle_and_reason():
    from gcs_planner.errors import FlightError

    plan = lanes_plan(1)  # ArduCopter whose EKF never settles: "Arm: Need Position Estimate" until the deadline
    with MockFleet(n_vehicles=1, flavour="ardupilot", base_port=22050, homes=homes_for(plan), arm_delay_s=600) as fleet:
        ensure_avoidance_param(fleet, "ardupilot", 0.0)
        with pytest.raises(FlightError, match=r"vehicle sysid 1: arming refused for 2 s.*Need Position Estimate") as ei:
            run_loop(plan, {1: open_link(fleet.url(1), "pymavlink")}, LiveConfig(arm_timeout_s=2.0, arm_retry_s=0.5))
        assert ei.value.exit_code == 7
        assert not fleet.vehicle(1).armed and fleet.vehicle(1).mode is ApMode.GUIDED


@pytest.mark.parametrize("flavour, backend, port, outage_s, shared", [
    ("px4", "mavsdk", 22030, 3.8, False),
    ("ardupilot", "pymavlink", 22040, 2.0, False),
    ("px4", "mavsdk", 22080, 3.8, True),  # one MAVSDK link carrying both: one of its systems goes silent
])
def test_telemetry_outage_holds_the_fleet_then_resumes(flavour, backend, port, outage_s, shared):
    plan = lanes_plan(2, length_m=42.0, speed_mps=7.0, spacing_m=12.0, alt_m=4.0)
    with MockFleet(n_vehicles=2, flavour=flavour, base_port=port, homes=homes_for(plan), arm_delay_s=0.5,
                   gcs_port=port + 5 if shared else None) as fleet:
        ensure_avoidance_param(fleet, flavour, 1.0)
        if shared:
            link = open_link(fleet.gcs_url(), backend)
            links = {s: link for s in plan.vehicle_sysids}
        else:
            links = {s: open_link(fleet.url(s), backend) for s in plan.vehicle_sysids}  # one link per vehicle
        cfg = LiveConfig(onboard_avoidance=OnboardAvoidance.DISABLE)
        marks = {}

        async def hook(loop):
            while loop.t_plan_s < 2.0 or not loop.started:
                await asyncio.sleep(0.02)
            marks["t0"] = asyncio.get_running_loop().time()
            import time as _t
            marks["mono0"] = _t.monotonic()
            fleet.vehicle(1).faults.outage(outage_s)
            while True:
                await asyncio.sleep(0.05)
                states = {v.sysid: (v.sm.state, v.sm.reason) for v in loop.runs}
                marks.setdefault("states", []).append((_t.monotonic() - marks["mono0"], states))

        with Sampler(fleet, plan) as smp:
            report, loop = run_loop(plan, links, cfg, hook=hook)
        v1, v2 = fleet.vehicle(1), fleet.vehicle(2)
        params = [v.params.get("NAV_TRAFF_AVOID" if flavour == "px4" else "AVD_ENABLE") for v in (v1, v2)]
        v1_modes = v1.modes_seen()

    assert report.all_arrived
    r1, r2 = report.vehicles
    reasons1 = {r for _, r in r1.failsafes}
    assert FailsafeReason.STALE_OWN.value in reasons1
    assert FailsafeReason.STALE_OBSTACLE.value in {r for _, r in r2.failsafes}  # vehicle 1's track went stale
    if outage_s > 3.0:
        assert FailsafeReason.LINK_LOST.value in reasons1
    # mock side: while vehicle 1's telemetry was stale, vehicle 2 (link alive) got zero setpoints and stopped
    t_out = marks["mono0"]
    stale_win = [i for i, t in enumerate(smp.s.t) if t_out + 1.4 <= t <= t_out + outage_s - 0.1]
    assert stale_win and max(smp.s.sp_h[i][1] for i in stale_win) == 0.0
    stopped = [i for i, t in enumerate(smp.s.t) if t_out + 3.3 <= t <= t_out + outage_s]
    if stopped:
        assert max(smp.s.speed[i][1] for i in stopped) < 1.0
    if flavour == "px4":  # PX4 lost the offboard stream, went to Hold (its own failsafe), was put back
        after = v1_modes[v1_modes.index(Px4Mode.OFFBOARD):]
        assert Px4Mode.HOLD in after and Px4Mode.OFFBOARD in after[after.index(Px4Mode.HOLD):]
        assert all(smp.s.modes[i][0] is Px4Mode.HOLD for i in stopped)
    assert params == [0.0, 0.0]  # --onboard-avoidance disable
    assert all(any("set to 0" in w for w in v.warnings) for v in report.vehicles)
    vv, _ = smp.min_separations()
    assert vv > plan.safety_distance_m
