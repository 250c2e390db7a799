"""Probe: MAVLink 2 signing on each link of a vehicle (issue 20, finding 5).

``signing.links``: SETUP_SIGNING sent on the primary link while the vehicle is armed (what it says,
whether it signs afterwards), then disarmed; then, on every link the vehicle has (ArduCopter
SERIAL0/1/2 = TCP 5760/5762/5763, PX4 its API link and the shared GCS link UDP 14550), a
MISSION_REQUEST_LIST unsigned, signed with the key and signed with another key: is it answered,
and does the vehicle sign what it sends there; last, an all-zero key (signed with the key) to turn
signing off.  Measured: PX4 v1.16 SITL has no signing (no MAV_SIGN_CFG parameter): it ignores
SETUP_SIGNING and answers everything.
"""

from __future__ import annotations

import time

from gcs_planner.link.signing import signing_timestamp
from tests.conformance.framework import assert_same, probe
from tests.conformance.probes_vehicle import _armed, _disarm, set_mode

KEY = bytes(range(1, 33))  # the probe's key (a test key, not secret)
WRONG_KEY = bytes(range(101, 133))


def _setup_signing(c, key: bytes, ts: int | None = None) -> None:
    for _ in range(3):  # no acknowledgement: send it a few times
        c.mav.setup_signing_send(c.target, 1, list(key), signing_timestamp() if ts is None else ts)
        time.sleep(0.2)


def _signs(c, seconds: float = 3.0) -> bool | None:
    """Whether the vehicle signs what it sends on this link: a signed frame from it within
    ``seconds`` (None: it sent nothing).  Measured: ArduCopter signs within 0.6 s of SETUP_SIGNING."""
    t0 = time.monotonic()
    c.drain(seconds)
    signed, unsigned = c.signed_since(t0)
    if signed + unsigned == 0:
        return None
    return signed > 0


def _others(flavour: str) -> list[str]:
    return ["SERIAL1", "SERIAL2"] if flavour == "ardupilot" else ["gcs"]


@probe("signing.links", links=("primary", "SERIAL1", "SERIAL2", "gcs"), timeout_s=240.0)
def signing_links(t):
    """SETUP_SIGNING armed and disarmed; then unsigned / signed / wrongly signed on every link."""
    f = t.flavour
    out: dict = {}
    with t.client("primary") as c:
        set_mode(c, f, "offboard" if f == "ardupilot" else "hold")
        c.command(400, 1, timeout_s=3.0)
        armed = _armed(c)
        t0 = time.monotonic()
        c.drain(0.5)
        _setup_signing(c, KEY)
        signs = _signs(c)
        out["setup_while_armed"] = {"armed": armed, "vehicle_signs_after": signs,
                                    "texts": sorted({" ".join(x.split()) for x in c.texts_since(t0)})}
        _disarm(c)
        set_mode(c, f, "stabilize" if f == "ardupilot" else "hold")
        if not signs:
            _setup_signing(c, KEY)
            out["setup_disarmed"] = {"vehicle_signs_after": _signs(c)}
    links: dict = {}
    for link in ["primary"] + _others(f):
        if link not in t.links:
            continue
        row = {}
        for how, key in (("unsigned", None), ("signed", KEY), ("wrong_key", WRONG_KEY)):
            with t.client(link, signing_key=key, heartbeat=False) as c:
                try:
                    c.heartbeat(10.0, sysid=t.sysid)
                except TimeoutError:
                    row[how] = {"heard": False}
                    continue
                answered = c.count(0, timeout_s=3.0) is not None
                c.drain(1.0)
                signs = None if c.signed_seen + c.unsigned_seen == 0 else (c.signed_seen > 0 and c.unsigned_seen == 0)
                row[how] = {"heard": True, "mission_count_answered": answered, "vehicle_signs": signs}
        links[link if link == "primary" else ("other" if f == "px4" else link)] = row
    out["links"] = links
    with t.client("primary", signing_key=KEY) as c:
        _setup_signing(c, bytes(32), 0)  # all zeros, timestamp 0: signing off
        c.drain(1.0)
        out["zero_key_turns_off"] = _signs(c, 2.0) is False
    return out


@signing_links.must_hold
def _signing_real(obs, flavour):
    p = obs["links"]["primary"]
    assert p["signed"]["mission_count_answered"], obs  # a signed request is always answered
    if obs.get("setup_disarmed", {}).get("vehicle_signs_after") or obs["setup_while_armed"]["vehicle_signs_after"]:
        for link, row in obs["links"].items():
            if link != "primary" and row["unsigned"].get("heard"):
                assert not row["unsigned"]["mission_count_answered"], f"{link} answers unsigned requests: {obs}"


@signing_links.comparing
def _signing_compare(mock, real, flavour):
    assert_same({k: v for k, v in mock["setup_while_armed"].items() if k != "texts"},
                {k: v for k, v in real["setup_while_armed"].items() if k != "texts"}, "setup_while_armed")
    if real["setup_while_armed"]["texts"]:
        assert set(mock["setup_while_armed"]["texts"]) & set(real["setup_while_armed"]["texts"]), (mock, real)
    assert_same(mock.get("setup_disarmed"), real.get("setup_disarmed"), "setup_disarmed")
    assert_same(mock["links"], real["links"], "links")
    assert_same(mock["zero_key_turns_off"], real["zero_key_turns_off"], "zero_key_turns_off")
