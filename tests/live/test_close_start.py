"""The README's tour case: mock vehicles on their default 3-m launch row (closer than the 5-m safety
distance), one link per vehicle with the mock's position relay on, both backends: every vehicle
separates, flies its lane and reaches its goal (no brake-forever deadlock, no vehicle bound to a
phantom system made from relayed messages).

Ports 22200-22229 (this area's range); every wait bounded by LiveConfig timeouts.
"""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")

import pytest

from gcs_planner.link import open_link
from gcs_planner.live.loop import LiveConfig, OnboardAvoidance
from gcs_planner.live.state import VehicleState
from sitl_mock.fleet import HOME_SPACING_M, MockFleet
from .helpers import Sampler, ensure_avoidance_param, lanes_plan, run_loop


@pytest.mark.parametrize("flavour, backend, port", [("px4", "mavsdk", 22200), ("ardupilot", "pymavlink", 22210)])
def test_default_launch_row_closer_than_safety_reaches_every_goal(flavour, backend, port):
    plan = lanes_plan(3, length_m=40.0, speed_mps=7.0, spacing_m=12.0, alt_m=4.0, safety_m=5.0)
    assert HOME_SPACING_M < plan.safety_distance_m  # the case: launched inside each other's safety distance
    with MockFleet(n_vehicles=3, flavour=flavour, base_port=port, arm_delay_s=0.5, relay_peers=True) as fleet:
        ensure_avoidance_param(fleet, flavour, 0.0)
        links = {s: open_link(fleet.url(s), backend) for s in plan.vehicle_sysids}  # one link per vehicle
        cfg = LiveConfig(onboard_avoidance=OnboardAvoidance.KEEP, flight_timeout_s=60.0)
        with Sampler(fleet, plan) as smp:
            report, _loop = run_loop(plan, links, cfg)
    assert report.all_arrived and not report.interrupted, [(v.sysid, v.state, v.error) for v in report.vehicles]
    assert all(v.state is VehicleState.DONE and v.dist_goal_m <= cfg.arrive_tol_m for v in report.vehicles)
    vv, _ = smp.min_separations()
    assert vv > HOME_SPACING_M - 1.0, vv  # they part; nobody closes in on a neighbour
