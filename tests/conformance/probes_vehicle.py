"""Probes: ACK codes, mode changes and arming on the ground, home.

* ``mission.acks``: the MISSION_ACK result of uploads our client must tell apart (a good one, an
  unknown command, NaN where a number is needed, a latitude out of range, a fence circle without
  radius, more items than any vehicle holds);
* ``commands.acks``: COMMAND_ACK results of the commands the live loop and ``start`` send on the
  ground, disarmed (an unknown command, take-off, mission start, change speed, request a message);
* ``modes.ground``: every mode our links set (``gcs_planner.link``: PX4 main/sub modes, ArduCopter
  custom modes), set on the ground, disarmed: the ACK and the mode the HEARTBEAT shows after;
* ``arming.refusals``: arming in a mode that must refuse it and in one that must take it, with the
  ACK and the STATUSTEXT that says why; then disarm;
* ``home.position``: HOME_POSITION and the ground position against the home the rig was given
  (ArduPilot's item 0 is in ``storage.items``).
"""

from __future__ import annotations

import math
import time

from mission_io.items import Cmd, Frame, MissionItem, MissionType
from tests.conformance.framework import assert_same, probe
from tests.conformance.probes_storage import _at

NAN = float("nan")
# what gcs_planner.link sends for each FlightMode (pymavlink_link._PX4_SET / _APM_SET)
PX4_MODES = {"offboard": (6, 0), "hold": (4, 3), "land": (4, 6), "rtl": (4, 5), "mission": (4, 4)}
AP_MODES = {"offboard": 4, "hold": 5, "land": 9, "rtl": 6, "mission": 3, "stabilize": 0}


def _px4_custom(main: int, sub: int) -> int:
    return (main << 16) | (sub << 24)


def set_mode(c, flavour: str, name: str) -> int | None:
    """MAV_CMD_DO_SET_MODE as our links send it; the ACK result."""
    if flavour == "px4":
        main, sub = PX4_MODES[name]
        return c.command(176, 1, main, sub)
    return c.command(176, 1, AP_MODES[name])


def mode_name(flavour: str, hb) -> str:
    """The HEARTBEAT's mode as a name of ours (or the raw custom mode)."""
    if flavour == "px4":
        main, sub = (hb.custom_mode >> 16) & 0xFF, (hb.custom_mode >> 24) & 0xFF
        if (main, sub) == (4, 2):
            return "takeoff"
        for n, (m, s) in PX4_MODES.items():
            if (m, s) == (main, sub) or (m == 6 and main == 6):
                return n
        return f"px4 {main}/{sub}"
    for n, m in AP_MODES.items():
        if m == hb.custom_mode:
            return n
    return f"ap {hb.custom_mode}"


def _mode_after(c, flavour: str, settle_s: float = 1.5) -> str:
    """The mode of the last HEARTBEAT within ``settle_s``."""
    last, deadline = None, time.monotonic() + settle_s
    while time.monotonic() < deadline:
        hb = c.wait("HEARTBEAT", None, deadline - time.monotonic())
        if hb is not None:
            last = hb
    if last is None:
        last = c.wait("HEARTBEAT", None, 3.0)
    return mode_name(flavour, last) if last is not None else "no heartbeat"


def _armed(c, timeout_s: float = 3.0) -> bool | None:
    hb = c.wait("HEARTBEAT", None, timeout_s)
    return None if hb is None else bool(hb.base_mode & 128)


def _disarm(c) -> None:
    for _ in range(3):
        c.command(400, 0, 21196)  # forced: on the ground, whatever the mode
        if _armed(c) is False:
            return


# ------------------------------------------------------------------------------ mission.acks
def _mission(t, flavour: str, *extra: MissionItem) -> list[MissionItem]:
    x, y = _at(t.home, 10.0, 10.0)
    rel = int(Frame.GLOBAL_RELATIVE_ALT)
    out = []
    if flavour == "ardupilot":
        hx, hy = _at(t.home, 0.0, 0.0)
        out.append(MissionItem(seq=0, frame=0, command=16, x=hx, y=hy, z=round(t.home[2], 2)))
    out.append(MissionItem(seq=0, frame=rel, command=int(Cmd.NAV_TAKEOFF), x=x, y=y, z=10.0))
    out.extend(extra)
    return [MissionItem(**{**{k: getattr(it, k) for k in it.__slots__}, "seq": k}) for k, it in enumerate(out)]


@probe("mission.acks")
def mission_acks(t):
    """MISSION_ACK of good and bad uploads (mission, fence); the vehicle is cleared after."""
    f = t.flavour
    x, y = _at(t.home, 30.0, 0.0)
    rel = int(Frame.GLOBAL_RELATIVE_ALT)
    wp = dict(frame=rel, command=int(Cmd.NAV_WAYPOINT), x=x, y=y, z=12.0, seq=0)
    cases = {
        "good": _mission(t, f, MissionItem(**wp)),
        "unknown_command": _mission(t, f, MissionItem(**{**wp, "command": 31010})),
        "nan_param1_waypoint": _mission(t, f, MissionItem(**{**wp, "param1": NAN})),
        "latitude_out_of_range": _mission(t, f, MissionItem(**{**wp, "x": 950_000_000})),
        "nan_altitude": _mission(t, f, MissionItem(**{**wp, "z": NAN})),
    }
    out = {}
    with t.client() as c:
        for name, items in cases.items():
            out[name] = c.upload(items, 0)["ack"]
            c.clear(0)
        fx, fy = _at(t.home, 60.0, 60.0)
        zero_radius = [MissionItem(seq=0, frame=0, command=int(Cmd.NAV_FENCE_CIRCLE_EXCLUSION), autocontinue=0,
                                   param1=0.0, x=fx, y=fy, mission_type=int(MissionType.FENCE))]
        out["fence_circle_zero_radius"] = c.upload(zero_radius, 1)["ack"]
        c.clear(1)
        c.mav.mission_count_send(c.target, 1, 60000, 0)  # more than any vehicle stores
        ack = c.wait(("MISSION_ACK", "MISSION_REQUEST", "MISSION_REQUEST_INT"), None, 5.0)
        out["count_60000"] = (int(ack.type) if ack.get_type() == "MISSION_ACK" else ack.get_type()) if ack else None
        if ack is not None and ack.get_type() != "MISSION_ACK":
            c.mav.mission_ack_send(c.target, 1, 15, 0)  # MAV_MISSION_OPERATION_CANCELLED
        time.sleep(0.5)
        c.clear(0)
    return out


@mission_acks.must_hold
def _mission_acks_real(obs, flavour):
    assert obs["good"] == 0, obs  # (PX4 takes NaN, a latitude of 95 deg and a zero radius: it checks later)
    assert obs["unknown_command"] != 0 and obs["count_60000"] != 0, obs


# ------------------------------------------------------------------------------ commands.acks
@probe("commands.acks")
def command_acks(t):
    """COMMAND_ACK results on the ground, disarmed, in the flavour's boot mode."""
    out = {}
    with t.client() as c:
        out["unknown_command"] = c.command(31010, 0)
        t0 = time.monotonic()
        out["request_autopilot_version"] = c.command(512, 148)
        c.drain(1.0)
        out["autopilot_version_sent"] = c.seen_since(t0, "AUTOPILOT_VERSION") > 0
        out["change_speed"] = c.command(178, 1, 5.0, -1)
        rest = "hold" if t.flavour == "px4" else "stabilize"
        for name, cmd, params in (("takeoff_disarmed", 22, (0, 0, 0, NAN, NAN, NAN, t.home[2] + 10.0)),
                                  ("mission_start_disarmed", 300, (0, 0)),
                                  ("land_disarmed", 21, (0, 0, 0, NAN, NAN, NAN, NAN))):
            set_mode(c, t.flavour, rest)
            _mode_after(c, t.flavour, 1.0)
            out[name] = c.command(cmd, *params)
            out[name + "_mode_after"] = _mode_after(c, t.flavour)
            out[name + "_armed_after"] = _armed(c)
        out["disarm_disarmed"] = c.command(400, 0)
        out["set_message_interval"] = c.command(511, 33, 200_000)
        out["set_message_interval_default"] = c.command(511, 33, 0)
        set_mode(c, t.flavour, "hold" if t.flavour == "px4" else "stabilize")  # the land above switched mode
        _disarm(c)
    return out


@command_acks.must_hold
def _command_acks_real(obs, flavour):
    assert obs["request_autopilot_version"] == 0 and obs["autopilot_version_sent"], obs
    assert obs["unknown_command"] == 3, obs  # MAV_RESULT_UNSUPPORTED


# ------------------------------------------------------------------------------ modes.ground
@probe("modes.ground")
def modes_ground(t):
    """Each mode our links set, on the ground, disarmed: the ACK, then the HEARTBEAT's mode."""
    f = t.flavour
    out = {}
    with t.client() as c:
        order = ["hold", "mission", "rtl", "land", "offboard"] + (["stabilize"] if f == "ardupilot" else [])
        for name in order:
            ack = set_mode(c, f, name)
            out[name] = {"ack": ack, "mode_after": _mode_after(c, f)}
        set_mode(c, f, "hold" if f == "px4" else "stabilize")
        _disarm(c)
    return out


@modes_ground.must_hold
def _modes_real(obs, flavour):
    assert obs["hold"]["ack"] == 0 and obs["hold"]["mode_after"] == "hold", obs


# ------------------------------------------------------------------------------ arming.refusals
@probe("arming.refusals", timeout_s=90.0)
def arming_refusals(t):
    """Arm in a mode that refuses (ArduCopter AUTO / LAND, PX4 OFFBOARD without setpoints, LAND)
    and in one that takes it (GUIDED / HOLD); the ACK, the STATUSTEXT that said why, armed after."""
    f = t.flavour
    out = {}
    with t.client() as c:
        c.drain(0.3)
        tries = ["mission", "land", "offboard", "hold"] if f == "px4" else ["mission", "land", "hold", "offboard"]
        for name in tries:
            ack_mode = set_mode(c, f, name)
            mode = _mode_after(c, f, 1.2)
            t0 = time.monotonic()
            ack = c.command(400, 1, timeout_s=3.0)
            c.drain(1.0)
            armed = _armed(c)
            out[name] = {"mode_ack": ack_mode, "mode": mode, "arm_ack": ack, "armed": armed,
                         "texts": sorted({_norm(x) for x in c.texts_since(t0)})}
            if armed:
                _disarm(c)
                out[name]["disarmed_after"] = _armed(c) is False
        set_mode(c, f, "hold" if f == "px4" else "stabilize")
        _disarm(c)
    return out


def _norm(text: str) -> str:
    return " ".join(text.split())


@arming_refusals.must_hold
def _arming_real(obs, flavour):
    good = obs["offboard" if flavour == "ardupilot" else "hold"]
    assert good["arm_ack"] == 0 and good["armed"], obs
    assert good.get("disarmed_after", False), obs


@arming_refusals.comparing
def _arming_compare(mock, real, flavour):
    for name, r in real.items():
        m = mock[name]
        assert_same({k: m[k] for k in ("mode", "arm_ack", "armed")}, {k: r[k] for k in ("mode", "arm_ack", "armed")},
                    f"arming in {name}")
        if r["arm_ack"] != 0:  # the reason the user is told: the real autopilot's words
            assert set(m["texts"]) & set(r["texts"]), (f"arming in {name}: the mock says {m['texts']}, the real "
                                                      f"autopilot {r['texts']}")


# ------------------------------------------------------------------------------ home.position
@probe("home.position", needs_home=True)
def home_position(t):
    """HOME_POSITION and GLOBAL_POSITION_INT on the ground against the home the rig was given."""
    out = {}
    with t.client() as c:
        if t.flavour == "ardupilot":
            for mid in (242, 33, 49):
                c.set_interval(mid, 2.0)
        c.command(512, 242)
        hp = c.wait("HOME_POSITION", None, 5.0)
        gp = c.wait("GLOBAL_POSITION_INT", None, 5.0)
        if t.flavour == "ardupilot":
            for mid in (242, 33, 49):
                c.set_interval(mid, 0)
    out["home_position"] = None if hp is None else {
        "offset_m": round(_dist_m(hp.latitude, hp.longitude, t.home), 1), "dalt_m": round(hp.altitude * 1e-3 - t.home[2], 1)}
    out["position_on_ground"] = None if gp is None else {
        "offset_m": round(_dist_m(gp.lat, gp.lon, t.home), 1), "dalt_m": round(gp.alt * 1e-3 - t.home[2], 1),
        "relative_alt_m": round(gp.relative_alt * 1e-3, 1)}
    return out


def _dist_m(lat_e7: int, lon_e7: int, home) -> float:
    dn = (lat_e7 * 1e-7 - home[0]) * 111_195.0
    de = (lon_e7 * 1e-7 - home[1]) * 111_195.0 * math.cos(math.radians(home[0]))
    return math.hypot(dn, de)


@home_position.must_hold
def _home_real(obs, flavour):
    hp = obs["home_position"]
    assert hp is not None and hp["offset_m"] <= 0.5 and abs(hp["dalt_m"]) <= _alt_tol(flavour), obs


def _alt_tol(flavour: str) -> float:
    """How far the home altitude may be from the given one [m]: PX4 sets its home again at every
    arming from its estimate (measured 0.1 and -1.0 m on the rig), ArduCopter keeps the given one."""
    return 1.5 if flavour == "px4" else 0.5


@home_position.comparing
def _home_compare(mock, real, flavour):
    assert_same(mock["home_position"] is None, real["home_position"] is None, "home_position sent")
    for key in ("home_position", "position_on_ground"):
        m, r = mock[key], real[key]
        if r is None:
            continue
        for k, v in r.items():  # metres: the rigs keep their home in float32 (PX4: ~0.05 m off)
            tol = 0.5 if k == "offset_m" else _alt_tol(flavour)
            assert abs(m[k] - v) <= tol, f"{key}.{k}: mock {m[k]}, real {v}"
