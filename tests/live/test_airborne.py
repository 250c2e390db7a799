"""Vehicles already flying when ``fly`` starts (issue 20, finding 4), against the mock over 127.0.0.1.

A vehicle that is flying (armed, in the air) near its start node continues from the air: it is not
armed or sent a take-off again, it is switched to offboard where it is and flies the plan.  One
flying far from its start is refused before any vehicle arms, naming its state.  A PX4 that landed
from OFFBOARD shows OFFBOARD again once disarmed and refuses to arm there (measured on PX4 v1.16
SITL): the next flight switches it to HOLD first.  Ports 22800-22899 (this file's range).
"""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")

import pytest

from gcs_planner.errors import FlightError
from gcs_planner.link import open_link
from gcs_planner.live.loop import LiveConfig
from gcs_planner.live.state import VehicleState
from sitl_mock.fleet import MockFleet
from sitl_mock.modes import Px4Mode
from .helpers import homes_for, lanes_plan, run_loop

ARM, TAKEOFF = 400, 22


def _commands(fleet, sysid: int) -> list[int]:
    return [int(m.command) for m in fleet.vehicle(sysid).received_of("COMMAND_LONG")]


@pytest.mark.parametrize("flavour, backend, port", [("px4", "pymavlink", 22800), ("ardupilot", "mavsdk", 22820)])
def test_flying_vehicles_near_their_start_continue_from_the_air(flavour, backend, port):
    plan = lanes_plan(2, length_m=30.0, speed_mps=6.0, spacing_m=15.0, alt_m=6.0, safety_m=5.0)
    with MockFleet(n_vehicles=2, flavour=flavour, base_port=port, homes=homes_for(plan), arm_delay_s=0.0,
                   airborne_m=8.0) as fleet:
        links = {s: open_link(fleet.url(s), backend) for s in plan.vehicle_sysids}
        report, loop = run_loop(plan, links, LiveConfig())
        assert report.all_arrived, report
        assert all(v.state is VehicleState.DONE for v in report.vehicles)
        for s in plan.vehicle_sysids:
            cmds = _commands(fleet, s)
            assert TAKEOFF not in cmds and ARM not in cmds, cmds  # neither armed nor taken off again
            assert fleet.vehicle(s).armed  # holding at the goal
        assert all(v.airborne_at_start.startswith("armed, in air, 8.0 m above home") for v in loop.runs), \
            [v.airborne_at_start for v in loop.runs]


def test_a_vehicle_flying_far_from_its_start_refuses_the_flight_before_anything_arms():
    plan = lanes_plan(2, length_m=30.0, speed_mps=6.0, spacing_m=15.0, alt_m=6.0, safety_m=5.0)
    homes = homes_for(plan)
    lat, lon, alt = homes[0]
    homes[0] = (lat + 40.0 / 111_195.0, lon, alt)  # vehicle 1 hovers 40 m north of its start node
    with MockFleet(n_vehicles=2, flavour="px4", base_port=22840, homes=homes, arm_delay_s=0.0) as fleet:
        with fleet._lock:
            fleet.vehicle(1).place_airborne(12.0)
        links = {s: open_link(fleet.url(s), "pymavlink") for s in plan.vehicle_sysids}
        with pytest.raises(FlightError) as err:
            run_loop(plan, links, LiveConfig())
        msg = str(err.value)
        assert msg.startswith("vehicle sysid 1 is already flying (armed, in air, 12.0 m above home, mode hold)")
        assert "from its start node" in msg and "40." in msg
        assert ARM not in _commands(fleet, 2) and not fleet.vehicle(2).armed  # the other never armed
        assert fleet.vehicle(1).airborne and fleet.vehicle(1).mode is Px4Mode.HOLD  # left as it was


def test_a_px4_that_landed_from_offboard_is_put_in_hold_before_it_arms():
    plan = lanes_plan(1, length_m=20.0, speed_mps=6.0, alt_m=5.0)
    with MockFleet(n_vehicles=1, flavour="px4", base_port=22860, homes=homes_for(plan), arm_delay_s=0.0) as fleet:
        v = fleet.vehicle(1)
        with fleet._lock:  # what a landing that began in OFFBOARD leaves: on the ground, disarmed, OFFBOARD
            v.place_airborne(3.0, Px4Mode.OFFBOARD)
            v._set_mode(Px4Mode.LAND, "test")
        fleet.wait_until(lambda: not v.armed, 20.0, what="landed and disarmed")
        assert v.mode is Px4Mode.OFFBOARD
        report, _ = run_loop(plan, {1: open_link(fleet.url(1), "pymavlink")}, LiveConfig())
        assert report.all_arrived
        modes = v.modes_seen()
        i_hold = max(i for i, m in enumerate(modes[:modes.index(Px4Mode.TAKEOFF)]) if m is Px4Mode.HOLD)
        assert modes[i_hold - 1] is Px4Mode.OFFBOARD  # from OFFBOARD on the ground to HOLD, then the take-off
        assert not report.vehicles[0].arm_refusals
