"""Unit tests of the live layer's pure parts: tracks -> ENU, the setpoint guard, the state machine,
ADSB_VEHICLE / GLOBAL_POSITION_INT decoding by the pymavlink backend, the status rows."""

from __future__ import annotations

import math
import os
import time

os.environ.setdefault("MAVLINK20", "1")

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs_planner.errors import FlightError
from gcs_planner.geo import enu_to_geodetic
from gcs_planner.link.base import Flavour, FlightMode, LandedState, TrafficTrack, VehicleTelemetry, adsb_velocity_ned
from gcs_planner.live.guard import SetpointLimits, guard_setpoint
from gcs_planner.live.state import FailsafeReason, VehicleState, VehicleStateMachine
from gcs_planner.live.tracks import TrackKind, fleet_tracks, traffic_tracks
from gcs_planner.plan import GeoOrigin

ORIGIN = GeoOrigin(lat_deg=47.397742, lon_deg=8.545594, alt_m=488.0)


def _tel(sysid, lat, lon, alt, vel=(0.0, 0.0, 0.0), t_pos=100.0):
    return VehicleTelemetry(sysid=sysid, flavour=Flavour.PX4, mode=FlightMode.OFFBOARD, armed=True,
                            landed=LandedState.IN_AIR, lat_deg=lat, lon_deg=lon, alt_amsl_m=alt, rel_alt_m=20.0,
                            vel_ned_mps=vel, pos_local_ned_m=None, home_lat_deg=lat, home_lon_deg=lon,
                            home_alt_amsl_m=488.0, position_ok=True, home_ok=True, t_heartbeat_s=t_pos,
                            t_position_s=t_pos)


# ----------------------------------------------------------------------------- tracks
def test_adsb_velocity_decoding_known_numbers():
    # east at 10 m/s climbing 2 m/s: v_n = v cos(90), v_e = v sin(90), v_d = -2
    vn, ve, vd = adsb_velocity_ned(1000, 9000, 200)
    assert (vn, ve, vd) == pytest.approx((0.0, 10.0, -2.0), abs=1e-9)
    vn, ve, vd = adsb_velocity_ned(500, 22500, -100)  # south-west, 5 m/s, descending 1 m/s
    assert (vn, ve, vd) == pytest.approx((-5 / math.sqrt(2), -5 / math.sqrt(2), 1.0), abs=1e-9)


def test_fleet_track_known_offsets_and_velocity_to_enu():
    # 0.001 deg north at 47.4 deg is ~111.2 m; 0.001 deg east is ~75.4 m; +30 m altitude
    tel = _tel(2, ORIGIN.lat_deg + 0.001, ORIGIN.lon_deg + 0.001, ORIGIN.alt_m + 30.0, vel=(3.0, -4.0, 1.0))
    ts = fleet_tracks([tel], ORIGIN, now_s=100.0, radius_m=2.0)
    assert ts.ids == (2,) and ts.kinds == (TrackKind.FLEET,)
    e, n, u = ts.pos_m[0]
    assert e == pytest.approx(75.4, abs=0.2) and n == pytest.approx(111.2, abs=0.2) and u == pytest.approx(30.0, abs=0.01)
    assert ts.vel_mps[0] == pytest.approx([-4.0, 3.0, -1.0])  # NED (3, -4, 1) -> ENU (-4, 3, -1)
    assert ts.radius_m[0] == 2.0 and ts.age_s[0] == 0.0


def test_tracks_are_dead_reckoned_by_their_age_and_tslc():
    geo = enu_to_geodetic(np.array([10.0, 20.0, 30.0]), ORIGIN)
    tr = TrafficTrack(icao=0xABC001, lat_deg=geo[0], lon_deg=geo[1], alt_amsl_m=geo[2],
                      vel_ned_mps=adsb_velocity_ned(800, 0, 0), tslc_s=0.2, t_s=50.0)
    ts = traffic_tracks([tr], ORIGIN, now_s=50.3, radius_m=5.0)
    assert ts.age_s[0] == pytest.approx(0.5)
    assert ts.pos_m[0] == pytest.approx([10.0, 20.0 + 8.0 * 0.5, 30.0], abs=1e-3)
    # extrapolation is capped
    ts = traffic_tracks([tr], ORIGIN, now_s=60.0, radius_m=5.0, max_extrapolate_s=1.0)
    assert ts.pos_m[0] == pytest.approx([10.0, 28.0, 30.0], abs=1e-3)


def test_newest_traffic_report_per_icao_wins_and_own_track_is_removed():
    g1 = enu_to_geodetic(np.array([0.0, 0.0, 10.0]), ORIGIN)
    g2 = enu_to_geodetic(np.array([5.0, 0.0, 10.0]), ORIGIN)
    old = TrafficTrack(icao=7, lat_deg=g1[0], lon_deg=g1[1], alt_amsl_m=g1[2], vel_ned_mps=(0, 0, 0), tslc_s=0, t_s=1.0)
    new = TrafficTrack(icao=7, lat_deg=g2[0], lon_deg=g2[1], alt_amsl_m=g2[2], vel_ned_mps=(0, 0, 0), tslc_s=0, t_s=2.0)
    ts = traffic_tracks([new, old], ORIGIN, now_s=2.0, radius_m=1.0)
    assert ts.n == 1 and ts.pos_m[0, 0] == pytest.approx(5.0, abs=1e-3)
    fleet = fleet_tracks([_tel(1, g1[0], g1[1], g1[2]), _tel(2, g2[0], g2[1], g2[2])], ORIGIN, 100.0, radius_m=1.0)
    both = fleet.concat(ts).without(TrackKind.FLEET, 1)
    assert both.ids == (2, 7) and both.kinds == (TrackKind.FLEET, TrackKind.TRAFFIC)


def test_pymavlink_backend_decodes_adsb_and_global_position_int():
    from pymavlink.dialects.v20 import common as mavlink2

    from gcs_planner.link.pymavlink_link import PymavlinkLink
    from gcs_planner.link.url import parse_url

    link = PymavlinkLink(parse_url("udpin://127.0.0.1:22999"))
    enc = mavlink2.MAVLink(None, srcSystem=3, srcComponent=1)

    def feed(msg):
        msg.pack(enc)  # sets the header (source system)
        link._handle(msg)

    feed(enc.heartbeat_encode(2, 12, 129, 6 << 16, 4))
    feed(enc.global_position_int_encode(0, 473977420, 85455940, 518000, 30000, 300, -400, 100, 0))
    feed(enc.adsb_vehicle_encode(0xABC001, 473980000, 85460000, 0, 520500, 18000, 1000, -150, b"INTRUDR1", 0, 1,
                                 0xFF, 0))
    tel = link.telemetry(3)
    assert tel.flavour is Flavour.PX4 and tel.mode is FlightMode.OFFBOARD and tel.armed
    assert tel.lat_deg == pytest.approx(47.397742) and tel.alt_amsl_m == pytest.approx(518.0)
    assert tel.vel_ned_mps == pytest.approx((3.0, -4.0, 1.0)) and tel.rel_alt_m == pytest.approx(30.0)
    (tr,) = link.traffic()
    assert tr.icao == 0xABC001 and tr.callsign == "INTRUDR1" and tr.alt_amsl_m == pytest.approx(520.5)
    assert tr.vel_ned_mps == pytest.approx((-10.0, 0.0, 1.5), abs=1e-9)  # heading 180 deg, sinking 1.5 m/s


# ----------------------------------------------------------------------------- guard
LIM = SetpointLimits(speed_max_mps=8.0, vz_max_mps=2.0)
finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False)
anyf = st.one_of(finite, st.just(math.nan), st.just(math.inf), st.just(-math.inf))


@settings(max_examples=300, deadline=None)
@given(e=anyf, n=anyf, u=anyf, yaw=anyf)
def test_guard_never_emits_nan_or_out_of_limit(e, n, u, yaw):
    sp = guard_setpoint((e, n, u), LIM, yaw)
    vn, ve, vd = sp.vel_ned_mps
    assert all(math.isfinite(x) for x in (vn, ve, vd, sp.yaw_rad))
    assert math.hypot(vn, ve) <= LIM.speed_max_mps + 1e-9 and abs(vd) <= LIM.vz_max_mps + 1e-12
    assert -math.pi <= sp.yaw_rad <= math.pi
    if not all(math.isfinite(x) for x in (e, n, u)):
        assert sp.rejected and sp.vel_ned_mps == (0.0, 0.0, 0.0)


@settings(max_examples=200, deadline=None)
@given(e=finite, n=finite, u=finite)
def test_guard_keeps_direction_and_in_limit_commands(e, n, u):
    sp = guard_setpoint((e, n, u), LIM)
    vn, ve, vd = sp.vel_ned_mps
    h = math.hypot(e, n)
    if h <= LIM.speed_max_mps and abs(u) <= LIM.vz_max_mps:
        assert (vn, ve, vd) == (n, e, -u) and not sp.clipped
    elif h > 1e-6:  # horizontal direction kept
        assert vn * e - ve * n == pytest.approx(0.0, abs=1e-6 * max(1.0, h))
        assert vn * n + ve * e >= 0


def test_guard_yaw_is_course_and_kept_when_hovering():
    assert guard_setpoint((5.0, 0.0, 0.0), LIM).yaw_rad == pytest.approx(math.pi / 2)  # east
    assert guard_setpoint((0.0, -5.0, 0.0), LIM).yaw_rad == pytest.approx(math.pi)  # south
    assert guard_setpoint((0.1, 0.0, 0.0), LIM, prev_yaw_rad=1.0).yaw_rad == pytest.approx(1.0)
    with pytest.raises(ValueError):
        SetpointLimits(speed_max_mps=math.nan)


# ----------------------------------------------------------------------------- state machine
def test_state_machine_nominal_path_failsafe_and_resume():
    sm = VehicleStateMachine(sysid=4)
    for i, s in enumerate([VehicleState.CONNECTED, VehicleState.HEALTHY, VehicleState.ARMED, VehicleState.AIRBORNE,
                           VehicleState.OFFBOARD, VehicleState.FOLLOWING]):
        sm.to(s, float(i))
    sm.to(VehicleState.FAILSAFE, 10.0, reason=FailsafeReason.STALE_OWN)
    sm.to(VehicleState.FAILSAFE, 11.0, reason=FailsafeReason.LINK_LOST)  # reason may change
    sm.to(VehicleState.FOLLOWING, 12.0)
    sm.to(VehicleState.ARRIVED, 20.0)
    sm.to(VehicleState.DONE, 21.0)
    assert [s for _, s, _ in sm.history][-5:] == [VehicleState.FAILSAFE, VehicleState.FAILSAFE,
                                                 VehicleState.FOLLOWING, VehicleState.ARRIVED, VehicleState.DONE]
    assert sm.visited(VehicleState.ARRIVED) and not sm.can(VehicleState.FOLLOWING)


@pytest.mark.parametrize("path, bad", [
    ([], VehicleState.ARMED),  # INIT -> ARMED skips connect / health
    ([VehicleState.CONNECTED, VehicleState.HEALTHY], VehicleState.FOLLOWING),  # not airborne
    ([VehicleState.CONNECTED, VehicleState.HEALTHY, VehicleState.ARMED], VehicleState.ARRIVED),
])
def test_state_machine_rejects_illegal_transitions(path, bad):
    sm = VehicleStateMachine(sysid=1)
    for s in path:
        sm.to(s, 0.0)
    with pytest.raises(FlightError, match="illegal state change"):
        sm.to(bad, 1.0)


def test_failsafe_needs_a_reason_and_done_is_terminal():
    sm = VehicleStateMachine(sysid=1)
    for s in (VehicleState.CONNECTED, VehicleState.HEALTHY, VehicleState.ARMED, VehicleState.AIRBORNE,
              VehicleState.OFFBOARD):
        sm.to(s, 0.0)
    with pytest.raises(FlightError, match="reason"):
        sm.to(VehicleState.FAILSAFE, 1.0)
    with pytest.raises(FlightError, match="reason"):
        sm.to(VehicleState.FOLLOWING, 1.0, reason=FailsafeReason.STALE_OWN)
    sm.to(VehicleState.ABORTED, 2.0, error="boom")
    assert sm.error == "boom" and not sm.can(VehicleState.DONE)


# ----------------------------------------------------------------------------- config, link assignment, status
def test_live_config_rejects_slow_or_nonsense_settings():
    from gcs_planner.errors import ConfigError
    from gcs_planner.live.loop import LiveConfig

    with pytest.raises(ConfigError, match="rate_hz"):
        LiveConfig(rate_hz=5.0)
    with pytest.raises(ConfigError, match="stale_s"):
        LiveConfig(stale_s=math.nan)
    assert LiveConfig().rate_hz >= 10.0


class _FakeLink:
    def __init__(self, url, sysids):
        self.url, self._s = url, tuple(sysids)

    def vehicles(self):
        return self._s


def test_assign_links_one_for_all_or_one_per_vehicle():
    import asyncio

    from gcs_planner.errors import LinkTimeout
    from gcs_planner.live.loop import assign_links

    a, b = _FakeLink("udpin://a:1", [1]), _FakeLink("udpin://b:2", [2, 3])
    got = asyncio.run(assign_links([a, b], (1, 2, 3), 0.5))
    assert got == {1: a, 2: b, 3: b}
    only = _FakeLink("udpin://c:3", [])
    assert asyncio.run(assign_links([only], (1, 2), 0.1)) == {1: only, 2: only}  # awaited per vehicle later
    with pytest.raises(LinkTimeout, match=r"\[3\]"):
        asyncio.run(assign_links([a, _FakeLink("udpin://d:4", [2])], (1, 2, 3), 0.2))


def test_status_rows_plain_line_and_rich_table():
    import io

    from rich.console import Console

    from gcs_planner.live.loop import LiveLoop
    from gcs_planner.live.status import StatusDisplay, plain_line, render_table, status_rows
    from .helpers import lanes_plan

    plan = lanes_plan(2)
    loop = LiveLoop(plan, {1: _FakeLink("u", [1]), 2: _FakeLink("u", [2])}, controller=object())  # type: ignore[arg-type]
    r0 = loop.runs[0]
    for s in (VehicleState.CONNECTED, VehicleState.HEALTHY, VehicleState.ARMED, VehicleState.AIRBORNE,
              VehicleState.OFFBOARD, VehicleState.FOLLOWING):
        r0.sm.to(s, 0.0)
    r0.sm.to(VehicleState.FAILSAFE, 1.0, reason=FailsafeReason.STALE_OBSTACLE)
    r0.pos_m, r0.vel_mps, r0.dist_goal_m = np.array([1.0, 2.0, 3.0]), np.array([3.0, 4.0, 0.0]), 42.0
    r0.nearest_m, r0.nearest_id, r0.mode = 7.5, "ABC001", FlightMode.OFFBOARD
    now = time.monotonic()
    r0.sent_s.extend([now - 0.05 * k for k in range(30)])  # 30 in the last 1.5 s -> 15 Hz over 2 s
    rows = status_rows(loop, now)
    assert rows[0].state == "failsafe (obstacle telemetry stale)" and rows[0].speed_mps == pytest.approx(5.0)
    assert rows[0].rate_hz == pytest.approx(15.0) and rows[0].nearest == "ABC001 @ 7.5 m"
    assert rows[1].pos_m is None and rows[1].nearest == "-"
    line = plain_line(3.0, rows[0])
    assert "sysid=1" in line and "goal=  42.0m" in line and "sp=15.0Hz" in line
    buf = io.StringIO()
    Console(file=buf, width=160).print(render_table(3.0, rows))
    assert "ABC001 @ 7.5 m" in buf.getvalue() and "offboard" in buf.getvalue()
    out = io.StringIO()
    with StatusDisplay(stream=out, rich_live=False) as disp:
        disp(loop)
    assert out.getvalue().count("\n") == 2
    quiet = io.StringIO()
    with StatusDisplay(stream=quiet, quiet=True) as disp:
        disp(loop)
    assert quiet.getvalue() == ""
