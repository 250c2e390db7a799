"""Traffic rules on synthetic tracks (no sockets): age with tslc, radius growing with age, drop age,
reachability within the horizon, and the silent-track failsafe only when the region can reach the
vehicle; the traffic file's ``t_end_s``."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from gcs_planner.errors import ConfigError
from gcs_planner.geo import enu_to_geodetic
from gcs_planner.link.base import TrafficTrack
from gcs_planner.live.loop import LiveConfig
from gcs_planner.live.state import FailsafeReason, VehicleState
from gcs_planner.live.tracks import reachable, traffic_tracks
from .helpers import ORIGIN
from .test_supervise import FakeLink, _following_loop, _tel, _tick


def _track(enu, vel_enu, *, t_s, tslc_s=1.0, icao=0xABC001):
    g = enu_to_geodetic(np.asarray(enu, float), ORIGIN)
    ve, vn, vu = vel_enu
    return TrafficTrack(icao=icao, lat_deg=float(g[0]), lon_deg=float(g[1]), alt_amsl_m=float(g[2]),
                        vel_ned_mps=(vn, ve, -vu), tslc_s=tslc_s, t_s=t_s)


def test_age_is_receive_age_plus_tslc_radius_grows_and_old_tracks_drop():
    tr = _track([0.0, 0.0, 10.0], (0.0, 4.0, 0.0), t_s=100.0, tslc_s=2.0)
    ts = traffic_tracks([tr], ORIGIN, 101.5, radius_m=5.0, growth_mps=1.5, drop_s=10.0)
    assert ts.age_s[0] == pytest.approx(3.5)
    assert ts.radius_m[0] == pytest.approx(5.0 + 1.5 * 3.5)
    assert ts.pos_m[0] == pytest.approx([0.0, 4.0 * 3.5, 10.0], abs=1e-3)  # dead-reckoned over its whole age
    assert traffic_tracks([tr], ORIGIN, 108.1, radius_m=5.0, growth_mps=1.5, drop_s=10.0).n == 0  # age 10.1


def test_reachable_only_when_the_grown_region_meets_the_vehicle_within_the_horizon():
    now = 50.0
    tracks = traffic_tracks([
        _track([0.0, -20.0, 4.0], (0.0, 5.0, 0.0), t_s=now, icao=1),  # 20 m south, closing at 5 m/s
        _track([0.0, 20.0, 4.0], (0.0, 5.0, 0.0), t_s=now, icao=2),  # 20 m north, flying away
        _track([0.0, -80.0, 4.0], (0.0, 5.0, 0.0), t_s=now, icao=3),  # closing, but 80 m away
    ], ORIGIN, now + 5.0, radius_m=5.0, growth_mps=1.5)  # each 6 s old (tslc 1): radius 14 m
    # the first is dead-reckoned to y = +10 by now: already within its 14 m
    got = reachable(tracks, np.array([0.0, 0.0, 4.0]), np.zeros(3), horizon_s=3.0, growth_mps=1.5)
    assert got.tolist() == [True, False, False]


def test_traffic_config_rules():
    with pytest.raises(ConfigError, match="traffic_stale_s"):
        LiveConfig(traffic_stale_s=10.0, traffic_drop_s=10.0)
    with pytest.raises(ConfigError, match="traffic_growth_mps"):
        LiveConfig(traffic_growth_mps=-1.0)


def _loop_with_traffic(tracks):
    receiver = FakeLink()
    receiver.traffic = lambda: tuple(tracks)  # a link no vehicle is on
    return _following_loop(traffic_links=[receiver])


def test_normal_1hz_traffic_with_tslc_2_and_a_3s_gap_is_no_failsafe_even_when_closing():
    now = time.monotonic()
    # vehicle 1 at (10, -7.5); a track 25 m south of it closing at 5 m/s, last report 3 s ago, tslc 2: age 5
    tr = _track([10.0, -32.5, 4.0], (0.0, 5.0, 0.0), t_s=now - 3.0, tslc_s=2.0)
    plan, link, loop = _loop_with_traffic([tr])
    link.tel[1] = _tel(plan, 1, [10, -7.5, 4], now)
    link.tel[2] = _tel(plan, 2, [10, 7.5, 4], now)
    _tick(loop, now)
    assert [v.sm.state for v in loop.runs] == [VehicleState.FOLLOWING] * 2
    assert loop._traffic(now).n == 1  # read from the receiver link
    assert math.isfinite(loop.runs[0].min_sep_traffic_m)  # a reporting track counts for the separation


def test_a_silent_track_stops_only_the_vehicle_it_can_reach():
    now = time.monotonic()
    # silent for 6 s (tslc 1 + 5 s without a report): dead-reckoned 30 m north, radius 5 + 1.5 * 6 = 14 m
    closing = _track([10.0, -40.0, 4.0], (0.0, 5.0, 0.0), t_s=now - 5.0, icao=1)  # now at (10, -10)
    away = _track([60.0, 0.0, 4.0], (5.0, 0.0, 0.0), t_s=now - 5.0, icao=2)  # now at (90, 0), flying east
    plan, link, loop = _loop_with_traffic([closing, away])
    link.tel[1] = _tel(plan, 1, [10, -7.5, 4], now)
    link.tel[2] = _tel(plan, 2, [10, 7.5, 4], now)  # 17.5 m from the closing one's centre: reachable at 5 m/s
    _tick(loop, now)
    assert [(v.sm.state, v.sm.reason) for v in loop.runs] == [(VehicleState.FAILSAFE, FailsafeReason.STALE_OBSTACLE)] * 2
    plan, link, loop = _loop_with_traffic([away])
    link.tel[1] = _tel(plan, 1, [70, -7.5, 4], now)  # behind the one flying away, 21 m from its centre
    link.tel[2] = _tel(plan, 2, [10, 7.5, 4], now)
    _tick(loop, now)
    assert [v.sm.state for v in loop.runs] == [VehicleState.FOLLOWING] * 2


def test_traffic_file_t_end_s_ends_the_reports_not_the_motion():
    from gcs_planner.dwa.traffic import Traffic

    tree = {"obstacle": [{"icao": 1, "radius_m": 2.0, "start_m": [0, 0, 5], "velocity_mps": [1, 0, 0], "t_end_s": 4.0},
                         {"icao": 2, "radius_m": 2.0, "points_m": [[0, 0, 5], [10, 0, 5]], "speed_mps": 1.0}]}
    tr = Traffic.from_dict(tree)
    assert tr.reported(3.9).tolist() == [True, True] and tr.reported(4.0).tolist() == [False, True]
    assert tr.positions_m(6.0)[0] == pytest.approx([6.0, 0.0, 5.0])  # still flying
    back = Traffic.from_dict(tr.to_dict())
    assert back.reported(4.0).tolist() == [False, True]
    tree["obstacle"][0]["t_end_s"] = "soon"
    with pytest.raises(ConfigError, match=r"obstacle\[0\]\.t_end_s"):
        Traffic.from_dict(tree, "moving.toml")
