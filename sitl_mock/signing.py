"""MAVLink 2 signing in the mock: each vehicle checks what it receives and signs what it sends.

Modelled on what the shipped rigs do (conformance probe ``signing.links``, tests/conformance/
real_facts.json) and, where they do not sign, on the MAVLink spec (mavlink.io "Message Signing"):

* **ArduCopter** takes SETUP_SIGNING only while disarmed: armed, it answers STATUSTEXT "ERROR:
  Won't setup signing when armed" and keeps its key.  Once it has a key it signs what it sends on
  every link (within 0.6 s), and checks what it receives on every link **but its first serial
  port** (SERIAL0, SITL's TCP 5760 + 10 i): there it acts on unsigned and wrongly signed messages
  too (ArduPilot's ``accept_unsigned_callback`` always accepts channel 0, "assumed to be a secure
  channel").  The mock's first serial port is each vehicle's own link; its shared GCS link stands
  for SERIAL1/2, which drop what fails the check.  An all-zero key (timestamp 0) turns signing off.
* **PX4 v1.16** has no signing (no MAV_SIGN_CFG parameter): it ignores SETUP_SIGNING and never
  signs.  ``MockFleet(signing_key=...)`` with the PX4 flavour is not a real PX4: it is the plain
  spec on every link (a key at start, signed output, every unsigned / wrongly signed / replayed
  message dropped), for the client's own signing tests.
* the check (:class:`gcs_planner.link.signing.Verifier`): a good signature and a timestamp newer
  than the stream's (link_id, sysid, compid), or a new stream at most 60 s behind its clock;
  unsigned ones only with ``allow_unsigned``.  Everything else (commands, mission writes,
  setpoints, ...) is dropped and counted per vehicle (``MockFleet.signing_counts(sysid)``).  The
  check runs after the link faults, so a duplicated frame is dropped as a replay, as a real
  receiver would.  ArduCopter's SERIAL0 is not checked (nothing counted there).
* each of its links packs signed frames with its own link_id (the ground ADS-B receiver signs with
  the fleet's key too);
* SETUP_SIGNING (that passed the check) sets the key and starts signing and checking at once,
  with its ``initial_timestamp`` as the least timestamp.  No reply: SETUP_SIGNING has no
  acknowledgement; a client sees the next HEARTBEAT signed.
"""

from __future__ import annotations

from typing import Any

from gcs_planner.link.signing import KEY_LEN, Verifier


SETUP_WHILE_ARMED = "ERROR: Won't setup signing when armed"  # ArduCopter's words, severity ERROR


def setup_signing(vehicle: Any, msg: Any, link: Any = None) -> None:
    """Act on a SETUP_SIGNING received by ``vehicle`` (already addressed to it and checked) on ``link``."""
    from sitl_mock.modes import Flavour

    if vehicle.flavour is Flavour.PX4:
        return  # PX4 v1.16: no signing
    if vehicle.armed:
        vehicle.statustext(link, 3, SETUP_WHILE_ARMED)
        return
    key = bytes(int(b) & 0xFF for b in msg.secret_key)[:KEY_LEN]
    ts = int(msg.initial_timestamp)
    if key == bytes(KEY_LEN) and ts == 0:
        vehicle.signing = None
        return
    if len(key) != KEY_LEN or key == bytes(KEY_LEN):
        return  # a zero key with a timestamp: not a key (the definition allows only "all zero, ts 0")
    allow = vehicle.fleet.allow_unsigned
    ver = Verifier(key, allow_unsigned=allow)
    ver.timestamp = max(ver.timestamp, ts)
    vehicle.signing = ver


def checks(vehicle: Any, link: Any) -> bool:
    """Whether ``vehicle`` checks signatures of what it receives on ``link`` (ArduCopter: not on its
    first serial port, its own link)."""
    from sitl_mock.modes import Flavour

    if vehicle.signing is None:
        return False
    if vehicle.flavour is Flavour.ARDUPILOT and vehicle.links and link is vehicle.links[0]:
        return False
    return True
