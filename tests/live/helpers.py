"""Shared helpers of the live tests: a copter-scale synthetic plan, mock homes, a crossing obstacle,
and a runner that flies a LiveLoop against a sitl_mock fleet while sampling the mock.

``FAST`` is the clock of the flights whose subject is not wall-clock behaviour: the mock, the links
and the loop share it (:mod:`gcs_planner.clock`), so every rule (staleness, rates, timeouts, the
plan clock) holds in its seconds while the flight takes 1 / ``FAST.rate`` of the wall time."""

from __future__ import annotations

import asyncio
import math
import threading
from dataclasses import dataclass, field

import numpy as np

from gcs_planner.clock import REAL_CLOCK, ScaledClock
from gcs_planner.geo import enu_to_geodetic
from gcs_planner.plan import GeoOrigin, Plan

ORIGIN = GeoOrigin(lat_deg=47.397742, lon_deg=8.545594, alt_m=488.0)
FAST = ScaledClock(3.0)  # clock seconds per wall second of the flights that are not about wall-clock behaviour


def lanes_plan(n: int = 3, *, length_m: float = 70.0, spacing_m: float = 15.0, alt_m: float = 5.0,
               speed_mps: float = 6.0, safety_m: float = 5.0) -> Plan:
    """``n`` parallel lanes flown east at ``speed_mps`` (start, middle, goal), ``spacing_m`` apart."""
    ys = (np.arange(n) - (n - 1) / 2.0) * spacing_m
    wp = np.zeros((n, 3, 3))
    wp[:, :, 0] = np.array([0.0, length_m / 2, length_m])[None, :]
    wp[:, :, 1] = ys[:, None]
    wp[:, :, 2] = alt_m
    t_end = length_m / speed_mps
    return Plan(scenario_name="test-lanes", origin=ORIGIN, waypoints_m=wp, times_s=np.array([0.0, t_end / 2, t_end]),
                safety_distance_m=safety_m, speed_min_mps=0.0, speed_max_mps=speed_mps * 1.5)


def homes_for(plan: Plan) -> list[tuple[float, float, float]]:
    """Mock homes under each vehicle's start node (on the ground at the origin's altitude)."""
    enu = plan.waypoints_m[:, 0, :].copy()
    enu[:, 2] = 0.0
    g = enu_to_geodetic(enu, plan.origin).reshape(-1, 3)
    return [(float(a), float(b), float(c)) for a, b, c in g]


def crossing_traffic(x_m: float, *, y0_m: float = -45.0, speed_mps: float = 4.0, alt_m: float = 5.0,
                     start_s: float = 0.0, radius_m: float = 2.0, t_end_s: float = math.inf):
    """One obstacle flying north along x = ``x_m`` through every lane (traffic clock = mock clock),
    reported until ``t_end_s`` (then it leaves the receiver's coverage and keeps flying)."""
    from gcs_planner.dwa.traffic import Traffic, straight_obstacle

    ob = straight_obstacle(icao=0xABC001, radius_m=radius_m, start_m=np.array([x_m, y0_m, alt_m]),
                           velocity_mps=np.array([0.0, speed_mps, 0.0]), start_s=start_s, callsign="INTRUDR1",
                           t_end_s=t_end_s)
    return Traffic(obstacles=(ob,), origin=ORIGIN)


@dataclass
class Samples:
    """What the mock saw, sampled at ``period_s`` while flying (mock side, ground truth)."""

    t: list[float] = field(default_factory=list)
    enu: list[np.ndarray] = field(default_factory=list)  # (M, 3) per sample
    speed: list[np.ndarray] = field(default_factory=list)  # (M,) per sample
    rate: list[np.ndarray] = field(default_factory=list)  # (M,) setpoint rate at the mock, per sample
    modes: list[tuple] = field(default_factory=list)
    sp_h: list[np.ndarray] = field(default_factory=list)  # (M,) horizontal speed of the last setpoint at the mock
    traffic: list = field(default_factory=list)  # (K, 3) per sample, or None before any traffic


class Sampler:
    """Samples the mock fleet from a thread (``period_s`` of the fleet's clock): positions in the plan's
    ENU, speeds, setpoint rates; ``t`` on the fleet's clock."""

    def __init__(self, fleet, plan: Plan, period_s: float = 0.1):
        self.fleet, self.plan, self.period_s = fleet, plan, period_s
        self.s = Samples()
        self._stop = threading.Event()
        self._th = threading.Thread(target=self._run, daemon=True)

    def __enter__(self):
        self._th.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._th.join(2.0)

    def _run(self):
        from gcs_planner.geo import geodetic_to_enu

        vs = [self.fleet.vehicle(s) for s in self.plan.vehicle_sysids]
        clock = self.fleet.clock
        while not self._stop.is_set():
            geo = np.array([v.geodetic_now() for v in vs])
            self.s.t.append(clock.now_s())
            self.s.enu.append(geodetic_to_enu(geo, self.plan.origin).reshape(-1, 3))
            self.s.speed.append(np.array([float(np.linalg.norm(v.velocity_ned_mps[:2])) for v in vs]))
            self.s.rate.append(np.array([v.setpoint_rate_hz(1.0) for v in vs]))
            self.s.modes.append(tuple(v.mode for v in vs))
            sps = [v.last_setpoint for v in vs]
            self.s.sp_h.append(np.array([math.nan if sp is None or sp.velocity_ned_mps[0] is None else
                                         math.hypot(sp.velocity_ned_mps[0], sp.velocity_ned_mps[1] or 0.0)
                                         for sp in sps]))
            tr = self.fleet.traffic
            self.s.traffic.append(None if tr is None else
                                  np.asarray(tr.positions_m(self.fleet.traffic_time_s)).reshape(-1, 3))
            self._stop.wait(clock.wall_s(self.period_s))

    def min_separations(self, from_t: float = -math.inf) -> tuple[float, float]:
        """(min distance vehicle-vehicle, min distance vehicle-traffic) over the samples after ``from_t``."""
        keep = [i for i, t in enumerate(self.s.t) if t >= from_t]
        e = np.array([self.s.enu[i] for i in keep])  # (T, M, 3)
        d = np.linalg.norm(e[:, :, None, :] - e[:, None, :, :], axis=-1)
        m = e.shape[1]
        d[:, np.arange(m), np.arange(m)] = np.inf
        vv = float(d.min()) if m > 1 else math.inf
        vt = math.inf
        for j, i in enumerate(keep):
            tr = self.s.traffic[i]
            if tr is not None and tr.size:
                vt = min(vt, float(np.linalg.norm(e[j][:, None, :] - tr[None, :, :], axis=-1).min()))
        return vv, vt


def run_loop(plan, links, cfg, controller=None, stop_after_s: float | None = None, hook=None, traffic_links=(),
             clock=REAL_CLOCK):
    """Run a LiveLoop to completion in a fresh event loop; returns (report, loop).  ``traffic_links``:
    more links (no vehicle on them) the loop reads traffic from, opened and closed here too; ``clock``:
    the flight's (the links' and the mock's)."""
    from gcs_planner.live.loop import LiveLoop

    every = list({id(lk): lk for lk in (*links.values(), *traffic_links)}.values())

    async def main():
        for lk in every:
            await lk.open(timeout_s=5.0)
        try:
            loop = LiveLoop(plan, links, cfg, controller=controller, traffic_links=tuple(traffic_links), clock=clock)
            tasks = []
            if hook is not None:
                tasks.append(asyncio.create_task(hook(loop)))
            try:
                return await loop.run(), loop
            finally:
                for t in tasks:
                    t.cancel()
        finally:
            for lk in every:
                await lk.close()

    return asyncio.run(main())


def ensure_avoidance_param(fleet, flavour: str, value: float) -> None:
    """Set every mock vehicle's onboard-avoidance parameter (AVD_ENABLE / NAV_TRAFF_AVOID)."""
    name = "NAV_TRAFF_AVOID" if flavour == "px4" else "AVD_ENABLE"
    for v in fleet.vehicles:
        v.set_param(name, value)


class StandInLink:
    """A link stand-in for the record's sampler: one fixed position (``geo`` lat, lon, alt AMSL) for
    any sysid, its position time ``t`` moved by the caller, no traffic, no STATUSTEXT."""

    url = "udpin://stand-in"

    def __init__(self, geo: tuple[float, float, float], t: float = 1.0):
        self.geo, self.t = geo, t

    def telemetry(self, sysid: int):
        from gcs_planner.link.base import Flavour, FlightMode, LandedState, VehicleTelemetry

        return VehicleTelemetry(sysid=sysid, flavour=Flavour.PX4, mode=FlightMode.OFFBOARD, armed=True,
                                landed=LandedState.IN_AIR, lat_deg=self.geo[0], lon_deg=self.geo[1],
                                alt_amsl_m=self.geo[2], rel_alt_m=5.0, vel_ned_mps=(0.0, 1.0, 0.0),
                                pos_local_ned_m=None, home_lat_deg=0.0, home_lon_deg=0.0, home_alt_amsl_m=0.0,
                                position_ok=True, home_ok=True, t_heartbeat_s=self.t, t_position_s=self.t)

    def traffic(self):
        return ()

    def status_texts(self, sysid: int):
        return ()
