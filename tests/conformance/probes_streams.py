"""Probes: the streams each autopilot sends on each link and at what rate (issue 20, finding 2 and
the mock's load), and what a vehicle already flying does with arming, take-off and landing
(finding 4).

``streams``: a ground station that only sends its HEARTBEAT, on every link of the vehicle
(ArduCopter SERIAL0 and SERIAL1, PX4 its API link and the shared GCS link): every message type from
the vehicle over :data:`WINDOW_S` and its rate ("unasked"); on the primary link then the same after
the requests the tool's links send ("acks", "asked": ``gcs_planner.link.streams``, the streams the
flows read at their rates, PX4's unread fast ones off), and after they are put back to the
defaults ("restored").  Rates are compared at 1 Hz and
above (below, a 10-s window counts a handful; and the real PX4 sends a few messages below 1 Hz the
mock's MAVLink dialect does not have, CURRENT_MODE, EVENT): the same message types, each within
:data:`RATE_TOL` (relative) or 0.5 Hz.

``flying.again``: take off to 10 m (PX4 in HOLD, ArduCopter in GUIDED) and hold; then a second
take-off (to 15 m) and a second arm while flying: their ACKs, the mode and landed state after;
then OFFBOARD (PX4 with a setpoint stream; ArduCopter is in GUIDED), NAV_LAND, and once it has
landed and disarmed: the mode it shows, and what arming there answers.
"""

from __future__ import annotations

import math
import time
from collections import Counter

from tests.conformance.framework import probe
from tests.conformance.probes_vehicle import mode_name, set_mode

WINDOW_S = 5.0  # counting window [s] (the facts of 2026-12-20 were counted over 10 s)
SETTLE_S = 1.5  # after connecting / asking, before counting [s]
MIN_COMPARED_HZ = 1.0  # rates compared from this up [Hz]
RATE_TOL = 0.2  # relative rate tolerance of the comparison


def _links(flavour: str) -> list[str]:
    return ["primary", "gcs"] if flavour == "px4" else ["primary", "SERIAL1"]


def _rates(c, seconds: float) -> dict[str, float]:
    """Message type -> rate [Hz] of what the vehicle sent on this link over ``seconds`` (0.3 Hz and
    up; types the dialect does not know are left out)."""
    t0 = time.monotonic()
    c.drain(seconds)
    n = Counter(ty for ts, ty, _sg in c.seen if ts >= t0)
    return {ty: round(k / seconds, 1) for ty, k in sorted(n.items())
            if k / seconds >= 0.3 and not ty.startswith("UNKNOWN") and ty != "BAD_DATA"}


@probe("streams", links=("primary", "gcs", "SERIAL1"), timeout_s=120.0)
def streams_probe(t):
    """Every link unasked; then the primary link after the tool's requests, and after restoring."""
    from gcs_planner.link import streams

    out: dict = {"unasked": {}}
    with t.client("primary") as c:
        c.drain(SETTLE_S)
        out["unasked"]["primary"] = _rates(c, WINDOW_S)
        out["acks"] = {st.name: c.command(511, st.msg_id, st.interval_us, timeout_s=1.0) for st in streams.requests()}
        c.drain(SETTLE_S)
        out["asked"] = _rates(c, WINDOW_S)
        for msg_id in streams.restores():
            c.command(511, msg_id, 0, timeout_s=1.0)
        c.drain(SETTLE_S)
        out["restored"] = _rates(c, WINDOW_S)
    other = _links(t.flavour)[1]
    with t.client(other) as c:
        c.drain(SETTLE_S)
        out["unasked"][other] = _rates(c, WINDOW_S)
    return out


def _compare_rates(mock: dict, real: dict, where: str, names: tuple[str, str] = ("the mock", "the real autopilot")) -> None:
    m = {k: v for k, v in mock.items() if v >= MIN_COMPARED_HZ}
    r = {k: v for k, v in real.items() if v >= MIN_COMPARED_HZ}
    # a rate right at the threshold may fall either side of it: such types need not be in both
    edge = {k for k, v in {**mock, **real}.items() if abs(v - MIN_COMPARED_HZ) <= 0.3}
    missing, extra = sorted(set(r) - set(m) - edge), sorted(set(m) - set(r) - edge)
    assert not missing and not extra, (f"{where}: {names[1]} sends {missing} ({names[0]} does not), "
                                       f"{names[0]} sends {extra} ({names[1]} does not)")
    for k in sorted(set(m) & set(r)):
        assert abs(m[k] - r[k]) <= max(0.5, RATE_TOL * r[k]), f"{where} {k}: {names[0]} {m[k]} Hz, {names[1]} {r[k]} Hz"


@streams_probe.comparing
def _(mock, real, flavour):
    for link in _links(flavour):
        _compare_rates(mock["unasked"][link], real["unasked"][link], f"streams unasked on {link}")
    assert mock["acks"] == real["acks"], f"SET_MESSAGE_INTERVAL ACKs: mock {mock['acks']}, real autopilot {real['acks']}"
    _compare_rates(mock["asked"], real["asked"], "streams after the tool's requests")
    _compare_rates(mock["restored"], real["restored"], "streams after restoring the defaults")


@streams_probe.must_hold
def _(obs, flavour):
    from gcs_planner.link import streams

    un = obs["unasked"]["primary"]
    assert "HEARTBEAT" in un
    if flavour == "ardupilot":  # sends nothing it was not asked for
        assert {k for k, v in un.items() if v >= MIN_COMPARED_HZ} <= {"HEARTBEAT"}, un
    r = obs["asked"]
    assert r.get("GLOBAL_POSITION_INT", 0.0) >= 0.8 * 20.0, r  # what the loop needs
    quiet = {st.name for st in streams.QUIET}
    assert not quiet & {k for k, v in r.items() if v >= MIN_COMPARED_HZ}, r  # nothing unread above 1 Hz
    # left as found: the same streams at the same rates (a 1-Hz stream measured 0.8 once and 1.0
    # after: the threshold's edge, as between mock and real)
    _compare_rates(obs["restored"], un, "streams after restoring the defaults", ("restored", "unasked"))


# ------------------------------------------------------------------------------ flying
def _state(c, flavour: str) -> dict:
    hb = c.wait("HEARTBEAT", None, 3.0)
    ess = c.wait("EXTENDED_SYS_STATE", None, 3.0)
    pos = c.wait("GLOBAL_POSITION_INT", None, 3.0)
    return {"mode": mode_name(flavour, hb) if hb else None, "armed": bool(hb.base_mode & 128) if hb else None,
            "landed": int(ess.landed_state) if ess else None,
            "rel_alt_m": round(pos.relative_alt / 1000.0) if pos else None}


def _wait_alt(c, alt_m: float, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        pos = c.wait("GLOBAL_POSITION_INT", None, 1.0)
        if pos is not None and pos.relative_alt / 1000.0 >= alt_m:
            return True
    return False


def _stream(c, seconds: float):
    """Zero-velocity setpoints at 20 Hz for ``seconds``; the vehicle's last HEARTBEAT meanwhile."""
    hb, end = None, time.monotonic() + seconds
    while time.monotonic() < end:
        c.mav.set_position_target_local_ned_send(0, c.target, 1, 1, 2503, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0)
        for m in c.drain(0.05):
            if m.get_type() == "HEARTBEAT" and m.get_srcSystem() == c.target and m.get_srcComponent() == 1:
                hb = m
    return hb


def _takeoff(c, flavour: str, home_alt: float, rel_m: float) -> int | None:
    if flavour == "px4":  # param7 AMSL
        return c.command(22, 0, 0, 0, math.nan, math.nan, math.nan, home_alt + rel_m)
    return c.command(22, 0, 0, 0, 0, 0, 0, rel_m)


@probe("flying.again", timeout_s=240.0, mock_fleet={"speedup": 4.0})
def flying_again(t):
    """Second take-off and arm while flying; OFFBOARD, NAV_LAND: the mode after landing, arming there."""
    f = t.flavour
    out: dict = {}
    with t.client("primary") as c:
        for mid, hz in ((245, 2.0), (33, 5.0)):  # EXTENDED_SYS_STATE, GLOBAL_POSITION_INT
            c.set_interval(mid, hz)
        set_mode(c, f, "offboard" if f == "ardupilot" else "hold")
        arm = None
        deadline = time.monotonic() + 60.0
        while arm != 0 and time.monotonic() < deadline:  # ArduCopter may still be settling
            arm = c.command(400, 1)
            if arm != 0:
                c.drain(1.0)
        out["arm"] = arm
        out["takeoff"] = _takeoff(c, f, t.home[2], 10.0)
        out["reached_10m"] = _wait_alt(c, 9.0, 40.0)
        c.drain(3.0)  # PX4: TAKEOFF ends in HOLD
        out["holding"] = _state(c, f)
        out["takeoff_again"] = _takeoff(c, f, t.home[2], 15.0)
        c.drain(2.0)
        out["after_takeoff_again"] = _state(c, f)
        out["arm_again"] = c.command(400, 1)
        if f == "px4":  # OFFBOARD needs a setpoint stream first
            _stream(c, 1.0)
            out["offboard"] = c.command(176, 1 | 128, 6, 0)
        else:
            out["offboard"] = set_mode(c, f, "offboard")
        hb = _stream(c, 1.5) if f == "px4" else c.wait("HEARTBEAT", None, 3.0)
        out["in_offboard"] = {"mode": mode_name(f, hb) if hb else None, "armed": bool(hb.base_mode & 128) if hb else None}
        out["land"] = c.command(21, 0, 0, 0, math.nan, math.nan, math.nan, math.nan)  # right after the stream
        deadline = time.monotonic() + 90.0
        while time.monotonic() < deadline:
            hb = c.wait("HEARTBEAT", None, 2.0)
            if hb is not None and not hb.base_mode & 128:
                break
        c.drain(3.0)
        out["after_landing"] = _state(c, f)
        t0 = time.monotonic()
        out["arm_after_landing"] = c.command(400, 1)
        c.drain(0.5)
        out["arm_after_landing_texts"] = sorted({" ".join(x.split()) for x in c.texts_since(t0)
                                                 if "rm" in x})  # Arming / Arm: ...
        if out["arm_after_landing"] == 0:
            c.command(400, 0)
        for mid in (245, 33):
            c.set_interval(mid, 0)
    return out


FLYING_COMPARED = ("arm", "takeoff", "reached_10m", "takeoff_again", "arm_again", "offboard", "land",
                   "arm_after_landing")


@flying_again.comparing
def _(mock, real, flavour):
    for k in FLYING_COMPARED:
        assert mock[k] == real[k], f"flying.again {k}: mock {mock[k]!r}, real autopilot {real[k]!r}"
    assert mock["in_offboard"] == real["in_offboard"], f"in offboard: mock {mock['in_offboard']}, real {real['in_offboard']}"
    for k in ("holding", "after_landing"):
        for field in ("mode", "armed", "landed"):
            assert mock[k][field] == real[k][field], \
                f"flying.again {k}.{field}: mock {mock[k][field]!r}, real autopilot {real[k][field]!r}"
    for field in ("armed", "landed"):  # the mode: the mock (faster motion) may have ended the climb
        assert mock["after_takeoff_again"][field] == real["after_takeoff_again"][field], \
            f"after the second take-off, {field}: mock {mock['after_takeoff_again']}, real {real['after_takeoff_again']}"
    assert mock["arm_after_landing_texts"] == real["arm_after_landing_texts"], \
        f"arming after landing: mock {mock['arm_after_landing_texts']}, real {real['arm_after_landing_texts']}"


@flying_again.must_hold
def _(obs, flavour):
    assert obs["arm"] == 0 and obs["takeoff"] == 0 and obs["reached_10m"], obs
    assert obs["holding"]["armed"] and obs["holding"]["landed"] == 2, obs  # MAV_LANDED_STATE_IN_AIR
    assert obs["after_landing"]["armed"] is False, obs


# ------------------------------------------------------------------------------ holding without RC
@probe("hold.modes", flavours=("ardupilot",), timeout_s=180.0, mock_fleet={"speedup": 2.0})
def hold_modes(t):
    """ArduCopter at 10 m in GUIDED, then BRAKE for 4 s, then LOITER for 4 s (no RC override: SITL's
    throttle stick at its minimum): how much each lost of the altitude [m], rounded to 1 m."""
    out: dict = {}
    with t.client("primary") as c:
        for mid, hz in ((245, 2.0), (33, 5.0)):
            c.set_interval(mid, hz)
        set_mode(c, "ardupilot", "offboard")
        arm, deadline = None, time.monotonic() + 60.0
        while arm != 0 and time.monotonic() < deadline:
            arm = c.command(400, 1)
            if arm != 0:
                c.drain(1.0)
        out["takeoff"] = _takeoff(c, "ardupilot", t.home[2], 10.0)
        out["reached_10m"] = _wait_alt(c, 9.5, 40.0)
        for name, custom in (("brake", 17), ("loiter", 5)):
            out[f"{name}_ack"] = c.command(176, 1, custom)
            a0 = c.wait("GLOBAL_POSITION_INT", None, 2.0)
            c.drain(4.0)
            a1 = c.wait("GLOBAL_POSITION_INT", None, 2.0)
            out[f"{name}_lost_m"] = round((a0.relative_alt - a1.relative_alt) / 1000.0) if a0 and a1 else None
        out["land"] = c.command(21, 0, 0, 0, math.nan, math.nan, math.nan, math.nan)
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline:
            hb = c.wait("HEARTBEAT", None, 2.0)
            if hb is not None and not hb.base_mode & 128:
                break
        for mid in (245, 33):
            c.set_interval(mid, 0)
    return out


@hold_modes.comparing
def _(mock, real, flavour):
    for k in ("takeoff", "reached_10m", "brake_ack", "loiter_ack", "land"):
        assert mock[k] == real[k], f"hold.modes {k}: mock {mock[k]!r}, real autopilot {real[k]!r}"
    # BRAKE holds (within a metre: the climb to 10 m may still be ending)
    assert abs(mock["brake_lost_m"]) <= 1 and abs(real["brake_lost_m"]) <= 1, (mock, real)
    # LOITER descends: by 2.5 m/s, 10 m in 4 s on the real one (the mock's motion runs faster)
    assert (mock["loiter_lost_m"] or 0) >= 5 and (real["loiter_lost_m"] or 0) >= 5, (mock, real)


@hold_modes.must_hold
def _(obs, flavour):
    assert obs["reached_10m"] and obs["brake_ack"] == 0 and obs["loiter_ack"] == 0, obs
