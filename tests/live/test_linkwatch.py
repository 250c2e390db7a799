"""The traffic-link watch (live/linkwatch.py): a traffic-only link that delivers no ADSB_VEHICLE for
``silent_s`` is said once, naming the link and what it heard; reports coming back are said too.
Pure: stand-in links, the caller's clock."""

from __future__ import annotations

from gcs_planner.link.base import TrafficTrack
from gcs_planner.live.linkwatch import TrafficLinkWatch, link_warnings


class _Link:
    def __init__(self, url: str, heard=()):
        self.url = url
        self._tracks: list[TrafficTrack] = []
        self._heard = tuple(heard)

    def traffic(self):
        return tuple(self._tracks)

    def heard(self):
        return self._heard

    def report(self, t_s: float) -> None:
        self._tracks = [TrafficTrack(icao=0xABC001, lat_deg=47.0, lon_deg=8.0, alt_amsl_m=500.0,
                                     vel_ned_mps=(0.0, 0.0, 0.0), tslc_s=1.0, t_s=t_s)]


def test_a_link_that_never_delivers_is_said_once_with_what_it_heard():
    silent, quiet_rx, fine = _Link("udpin://a:1"), _Link("udpin://b:2", heard=(200,)), _Link("udpin://c:3")
    said = []
    w = TrafficLinkWatch([silent, quiet_rx, fine], now_s=100.0, silent_s=10.0, warn=lambda *a: said.append(a))
    for t in range(101, 130):
        fine.report(float(t))
        w.poll(float(t))
    kinds = [(k, u) for k, u, _ in said]
    assert kinds == [("warning", "udpin://a:1"), ("warning", "udpin://b:2")]  # once each, not the fine one
    assert "heard nothing at all" in said[0][2] and "no ADSB_VEHICLE in 10 s" in said[0][2]
    assert "sysid(s) 200, but no ADSB_VEHICLE" in said[1][2]


def test_a_link_that_goes_silent_and_comes_back():
    lk = _Link("udpin://a:1")
    said = []
    w = TrafficLinkWatch([lk], now_s=0.0, silent_s=5.0, warn=lambda *a: said.append(a))
    for t in range(0, 4):
        lk.report(float(t))
        w.poll(float(t))
    for t in range(4, 12):  # last report at t = 3: silent from t = 8
        w.poll(float(t))
    lk.report(12.0)
    w.poll(12.0)
    assert [k for k, _, _ in said] == ["warning", "info"]
    assert "no ADSB_VEHICLE for 5 s (it reported before)" in said[0][2]


def test_dropped_mavsdk_callbacks_are_a_warning_once():
    assert link_warnings([("udpin://a:1", {"dropped_callbacks": 0}), ("udpin://b:2", {"received": 10, "lost": 3})]) == []
    w = link_warnings([("udpin://a:1", {"dropped_callbacks": 12}), ("udpin://b:2", {"dropped_callbacks": 12})])
    assert len(w) == 1 and "MAVSDK dropped 12 subscription callbacks" in w[0]
