"""MAVLink enum values the mock autopilot answers with or reads, shared by its mixins.

MAV_RESULT (COMMAND_ACK.result), MAV_LANDED_STATE (EXTENDED_SYS_STATE), the magic force value of
MAV_CMD_COMPONENT_ARM_DISARM param2, and which MAV_FRAMEs are global (lat/lon) or local (NED
metres) for COMMAND_INT and the SET_POSITION_TARGET_* messages, as PX4 and ArduCopter read them.
"""

from __future__ import annotations

# MAV_RESULT
ACCEPTED, TEMP_REJECTED, DENIED, UNSUPPORTED, FAILED = 0, 1, 2, 3, 4
# MAV_LANDED_STATE
ON_GROUND, IN_AIR, TAKEOFF, LANDING = 1, 2, 3, 4
FORCE_MAGIC = 21196

GLOBAL_SP_FRAMES = {0, 3, 5, 6, 10, 11}
LOCAL_SP_FRAMES = {1, 7, 8, 9}
