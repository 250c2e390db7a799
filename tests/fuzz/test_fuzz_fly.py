"""Fuzzed packets during ``fly``: hostile MAVLink frames (random bytes, bad CRC, wrong lengths,
unknown ids, valid messages with NaN / huge values, sysid 0, spoofed heartbeats of the vehicle with
absurd modes) sent into the tool's own ``udpin`` port while it flies two mock vehicles.  Nothing
crashes; the flight either completes or ends with the project's clean error; every setpoint the
vehicles received from the tool is finite and inside the plan's limits; the mock keeps running.
Real UDP over 127.0.0.1; ports 26600-26619.

With the mavsdk backend, MAVSDK's own view of the vehicle can be spoofed by the forged heartbeats
(a take-off refused as "disarmed" was seen once: a clean FlightError, allowed here); closing the
link must still return (it hung on MAVSDK calls left blocked in the executor before close() waited
for them)."""

from __future__ import annotations

import math
import os

os.environ.setdefault("MAVLINK20", "1")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from gcs_planner.errors import GcsPlannerError  # noqa: E402
from gcs_planner.link import open_link  # noqa: E402
from gcs_planner.live.loop import LiveConfig, OnboardAvoidance  # noqa: E402
from sitl_mock.fleet import MockFleet  # noqa: E402
from tests.fuzz.packets import Injector  # noqa: E402
from tests.live.helpers import ensure_avoidance_param, homes_for, lanes_plan, run_loop  # noqa: E402


@pytest.mark.parametrize("backend, port", [("pymavlink", 26600), ("mavsdk", 26610)])
def test_fly_with_hostile_frames_at_the_tools_port(backend, port):
    plan = lanes_plan(2, length_m=36.0, speed_mps=6.0, spacing_m=14.0, alt_m=4.0, safety_m=5.0)
    cfg = LiveConfig(onboard_avoidance=OnboardAvoidance.KEEP, flight_timeout_s=40.0)
    with MockFleet(n_vehicles=2, flavour="px4", base_port=port, homes=homes_for(plan), arm_delay_s=0.5,
                   seed=5) as fleet:
        ensure_avoidance_param(fleet, "px4", 0.0)
        links = {s: open_link(fleet.url(s), backend) for s in plan.vehicle_sysids}
        injectors = [Injector(port + i, seed=10 + i, to_vehicle=False, period_s=0.02) for i in range(2)]
        outcome = None
        for inj in injectors:
            inj.start()
        try:
            try:
                report, _loop = run_loop(plan, links, cfg)
                outcome = report
            except GcsPlannerError as exc:  # a clean, one-line failure is allowed; anything else is not
                outcome = exc
        finally:
            for inj in injectors:
                inj.stop()
        setpoints = [m for v in fleet.vehicles for m in v.received_of("SET_POSITION_TARGET_LOCAL_NED")]
        assert fleet.loop_error is None and fleet._thread.is_alive()
        assert all(np.all(np.isfinite(v.position_ned_m)) for v in fleet.vehicles)
    assert sum(inj.sent for inj in injectors) > 300  # the tool really was under fire (50 frames/s a link)
    if backend == "pymavlink":  # the pymavlink link ignores the forged heartbeats: the flight completes
        assert not isinstance(outcome, GcsPlannerError), outcome
        assert outcome.all_arrived and not outcome.interrupted
        assert setpoints, "the tool sent no setpoint"
    elif isinstance(outcome, GcsPlannerError):  # MAVSDK's view may be spoofed: a clean one-line failure
        assert str(outcome) and "\n" not in str(outcome)
    else:
        assert not outcome.interrupted
    v_max = plan.speed_max_mps + 1e-6
    for m in setpoints:
        v = (m.vx, m.vy, m.vz)
        assert all(math.isfinite(x) for x in v), v
        assert math.hypot(m.vx, m.vy) <= v_max and abs(m.vz) <= cfg.vz_max_mps + 1e-6, v
