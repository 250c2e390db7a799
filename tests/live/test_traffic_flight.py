"""Traffic as real receivers deliver it, flown through the mock with real clients (both backends, both
flavours between them): a ground ADS-B receiver on its own port (no vehicle on that link), reports at
1 Hz, each 1 s old (tslc 1), 20 % of them lost (seeded), and tracks that end mid-flight.

Ports 25600-25699 (this file's range).  Every wait is bounded (LiveConfig timeouts).
"""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")

import numpy as np
import pytest

from gcs_planner.clock import REAL_CLOCK
from gcs_planner.link import open_link
from gcs_planner.live.loop import LiveConfig
from gcs_planner.live.state import FailsafeReason, VehicleState
from sitl_mock.fleet import MockFleet
from .helpers import FAST, Sampler, crossing_traffic, ensure_avoidance_param, homes_for, lanes_plan, run_loop

STALE = FailsafeReason.STALE_OBSTACLE.value
RECEIVER = dict(adsb_rate_hz=1.0, adsb_tslc_s=1.0, adsb_loss=0.2, seed=7)


def _fly(plan, flavour, backend, port, traffic_at_start, cfg=LiveConfig(), silent_link=False, clock=FAST):
    """Fly ``plan`` on the mock's shared link; traffic only from the ground receiver on port + 9.
    ``traffic_at_start(t_sim)`` -> the Traffic put in at the synchronized start (mock clock).
    ``silent_link``: one more traffic-only link, on port + 8, that nothing sends to."""
    with MockFleet(n_vehicles=plan.n_vehicles, flavour=flavour, base_port=port, gcs_port=port + 5,
                   adsb_port=port + 9, homes=homes_for(plan), arm_delay_s=0.5, clock=clock, **RECEIVER) as fleet:
        ensure_avoidance_param(fleet, flavour, 0.0)
        link = open_link(fleet.gcs_url(), backend, clock=clock)  # the three vehicles; the mock sends no traffic here
        receiver = open_link(fleet.adsb_url(), backend, clock=clock)  # the ground receiver: no vehicle on this link
        extra = [open_link(f"udpin://127.0.0.1:{port + 8}", backend, clock=clock)] if silent_link else []
        seen = {"vehicle_link": 0, "receiver": 0}

        async def hook(loop):
            while not loop.started:
                await clock.sleep(0.02)
            fleet.traffic = traffic_at_start(fleet.sim_time)
            while True:
                seen["vehicle_link"] = max(seen["vehicle_link"], len(link.traffic()))
                seen["receiver"] = max(seen["receiver"], len(receiver.traffic()))
                await clock.sleep(0.1)

        with Sampler(fleet, plan) as smp:
            report, _ = run_loop(plan, {s: link for s in plan.vehicle_sysids}, cfg, hook=hook,
                                 traffic_links=[receiver, *extra], clock=clock)
        stats = (fleet.adsb.n_sent, fleet.adsb.n_lost)
    return report, smp, seen, stats


@pytest.mark.parametrize("flavour, backend, port", [("px4", "pymavlink", 25600), ("ardupilot", "mavsdk", 25620)])
def test_crossing_intruder_from_a_ground_receiver_at_1hz_tslc1_with_loss(flavour, backend, port):
    plan = lanes_plan(3, length_m=44.0, speed_mps=7.0, spacing_m=15.0, alt_m=4.0, safety_m=5.0)
    speed, t_mid = 5.0, 22.0 / 7.0  # north along x = 22, across the middle lane when vehicle 2 is there
    y0 = -speed * t_mid
    report, smp, seen, (n_sent, n_lost) = _fly(
        plan, flavour, backend, port,
        lambda t0: crossing_traffic(22.0, y0_m=y0, speed_mps=speed, alt_m=4.0, start_s=t0),
        cfg=LiveConfig(traffic_link_silent_s=3.0), silent_link=True)
    assert seen == {"vehicle_link": 0, "receiver": 1}  # the traffic came only from the receiver's link
    # the link nothing sent to is said, loudly, once; the receiver only while it had nothing to report
    # (the intruder appears at the synchronized start), naming its HEARTBEAT
    silent = [w for w in report.warnings if f"udpin://127.0.0.1:{port + 8}:" in w]
    assert len(silent) == 1 and "no ADSB_VEHICLE" in silent[0] and "heard nothing at all" in silent[0], report.warnings
    others = [w for w in report.warnings if w not in silent and w.startswith("traffic link")]
    assert all("sysid(s) 200, but no ADSB_VEHICLE" in w for w in others), report.warnings
    assert n_lost > 0 and n_sent > n_lost  # reports really were lost
    assert report.all_arrived and not report.interrupted
    assert all(v.state is VehicleState.DONE for v in report.vehicles)
    # the intruder kept reporting: 1-Hz reports 1 s old with gaps are normal operation, no failsafe at all
    assert all(v.failsafes == () for v in report.vehicles), [v.failsafes for v in report.vehicles]
    vv, vt = smp.min_separations()  # ground truth at the mock
    assert vv > plan.safety_distance_m and vt > plan.safety_distance_m, (vv, vt)
    assert all(plan.safety_distance_m < v.min_sep_traffic_m < np.inf for v in report.vehicles)
    assert min(v.min_sep_traffic_m for v in report.vehicles) < 15.0  # an encounter happened


def test_intruder_whose_reports_end_while_it_flies_away_stops_nobody():
    # 90 m lanes (~13 s): the track goes silent (age > 5 s) around t = 9.5 s while everyone still flies
    plan = lanes_plan(3, length_m=90.0, speed_mps=7.0, spacing_m=15.0, alt_m=4.0, safety_m=5.0)
    speed, t_mid = 5.0, 22.0 / 7.0
    y0 = -speed * t_mid
    # reports end 4.5 s after the start: the intruder has crossed lanes 1 and 2 and flies north, away
    report, smp, seen, _ = _fly(
        plan, "px4", "mavsdk", 25640,
        lambda t0: crossing_traffic(22.0, y0_m=y0, speed_mps=speed, alt_m=4.0, start_s=t0, t_end_s=t0 + 4.5))
    assert seen["receiver"] == 1
    assert report.all_arrived
    assert all(STALE not in {r for _, r in v.failsafes} for v in report.vehicles), \
        [v.failsafes for v in report.vehicles]
    vv, vt = smp.min_separations()
    assert vv > plan.safety_distance_m and vt > plan.safety_distance_m, (vv, vt)


def test_intruder_whose_reports_end_while_it_closes_in_holds_the_nearby_vehicle():
    # lanes 20 m apart; a slow intruder (2 m/s) heading north for vehicle 1's lane at x = 60, where
    # vehicle 1 is at t ~ 8.6 s; its reports end at t = 3 s, 11 m short of the lane
    plan = lanes_plan(3, length_m=90.0, speed_mps=7.0, spacing_m=20.0, alt_m=4.0, safety_m=5.0)
    y_lane1 = float(plan.waypoints_m[0, 0, 1])
    speed, t_cross = 2.0, 60.0 / 7.0
    y0 = y_lane1 - speed * t_cross
    report, _, seen, _ = _fly(
        plan, "ardupilot", "pymavlink", 25660,
        lambda t0: crossing_traffic(60.0, y0_m=y0, speed_mps=speed, alt_m=4.0, start_s=t0, t_end_s=t0 + 3.0),
        clock=REAL_CLOCK)  # real time: the silent track's reach of vehicle 2 is a near thing (FAST: once seen)
    assert seen["receiver"] == 1
    v1, v2, v3 = report.vehicles
    assert STALE in {r for _, r in v1.failsafes}, v1.failsafes  # its silent track could reach vehicle 1
    assert all(STALE not in {r for _, r in v.failsafes} for v in (v2, v3)), [v2.failsafes, v3.failsafes]
    assert report.all_arrived  # the track is dropped after traffic_drop_s and vehicle 1 goes on
