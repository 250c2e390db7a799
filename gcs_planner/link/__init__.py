"""MAVLink links: connection strings, the Link interface and its pymavlink / mavsdk backends.

Only this package (and mission_io.transfer, sitl_mock) speaks MAVLink; the planning core never
imports it.
"""
