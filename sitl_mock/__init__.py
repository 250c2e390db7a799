"""sitl_mock: a fleet of mock MAVLink autopilots (PX4 / ArduCopter flavours) on 127.0.0.1.

    from sitl_mock import MockFleet, Flavour, Faults
    with MockFleet(n_vehicles=2, flavour="px4", base_port=20540) as fleet:
        url = fleet.url(1)            # "udpin://127.0.0.1:20540": what the client listens on
        v = fleet.vehicle(1)          # state, held missions, recorded messages, faults
"""

from sitl_mock.faults import Faults, ItemRejection, MissionFailure
from sitl_mock.fleet import MockFleet, default_homes
from sitl_mock.modes import ApMode, Flavour, Px4Mode
from sitl_mock.vehicle import MockVehicle, Setpoint

__all__ = ["ApMode", "Faults", "Flavour", "ItemRejection", "MissionFailure", "MockFleet",
           "MockVehicle", "Px4Mode", "Setpoint", "default_homes"]
