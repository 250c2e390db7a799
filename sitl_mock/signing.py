"""MAVLink 2 signing in the mock: each vehicle checks what it receives and signs what it sends.

Modelled on the MAVLink spec (mavlink.io "Message Signing"), not on a measured autopilot:
``/work/shared/reference/mavlink-live.md`` holds no measurement of signing on a real PX4 or
ArduCopter (which links sign, which messages an autopilot lets through unsigned, whether it keeps
the key and timestamp across reboots, on which links it accepts SETUP_SIGNING), so the mock
does the plain spec and nothing more:

* a vehicle with a key (``MockFleet(signing_key=...)`` or a SETUP_SIGNING) acts only on messages
  that pass :class:`gcs_planner.link.signing.Verifier`: a good signature and a timestamp newer than
  the stream's (link_id, sysid, compid), or a new stream at most 60 s behind its clock; unsigned
  ones only with ``allow_unsigned``.  Everything else (commands, mission writes, setpoints, ...)
  is dropped and counted per vehicle (``MockFleet.signing_counts(sysid)``).  The check runs after
  the link faults, so a duplicated frame is dropped as a replay, as a real receiver would.
* each of its links packs signed frames with its own link_id (the ground ADS-B receiver signs with
  the fleet's key too);
* SETUP_SIGNING (that passed the check; without a key every message passes) sets the key and
  starts signing and checking at once, with its ``initial_timestamp`` as the least timestamp;
  an all-zero key with a zero timestamp turns signing off (the message definition's rule).  No
  reply: SETUP_SIGNING has no acknowledgement; a client sees the next HEARTBEAT signed.
"""

from __future__ import annotations

from typing import Any

from gcs_planner.link.signing import KEY_LEN, Verifier


def setup_signing(vehicle: Any, msg: Any) -> None:
    """Act on a SETUP_SIGNING received by ``vehicle`` (already addressed to it and checked)."""
    key = bytes(int(b) & 0xFF for b in msg.secret_key)[:KEY_LEN]
    ts = int(msg.initial_timestamp)
    if key == bytes(KEY_LEN) and ts == 0:
        vehicle.signing = None
        vehicle.statustext(None, 6, "signing disabled")
        return
    if len(key) != KEY_LEN or key == bytes(KEY_LEN):
        return  # a zero key with a timestamp: not a key (the definition allows only "all zero, ts 0")
    allow = vehicle.fleet.allow_unsigned
    ver = Verifier(key, allow_unsigned=allow)
    ver.timestamp = max(ver.timestamp, ts)
    vehicle.signing = ver
    vehicle.statustext(None, 6, "signing key set")
