"""Telemetry -> one common local ENU frame about the plan origin.

Every vehicle's LOCAL_POSITION_NED has its own EKF origin, so the live loop never uses it for
geometry: own positions and the other vehicles' come from GLOBAL_POSITION_INT (geodetic), traffic
from ADSB_VEHICLE (geodetic), and all of them go through :func:`gcs_planner.geo.geodetic_to_enu`
about ``plan.origin``.  Velocities arrive NED and are turned to ENU.  Positions may be dead-reckoned
to "now" by their age (at most ``max_extrapolate_s``).

Traffic (ADS-B) is old when it arrives: a receiver forwards about one report a second per aircraft,
each already ``tslc`` seconds old, and loses some.  A traffic track's age is therefore
``now - t_receive + tslc``; it is dead-reckoned at its reported velocity to "now" and its radius grows
with its age, ``r = radius_m + growth_mps * age`` (the region where an intruder that changed its
velocity by up to ``growth_mps`` since the measurement can be); it is forgotten after ``drop_s``.
:func:`reachable` says whether such a region can meet a vehicle within a horizon (the live loop's
rule for a silent track).

Shapes: K tracks -> ``pos_m`` (K, 3) ENU [m], ``vel_mps`` (K, 3) ENU [m/s], ``radius_m`` (K,),
``age_s`` (K,).  Pure functions of their inputs (the caller passes ``now_s``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from typing import Iterable, Sequence

import numpy as np

from gcs_planner.geo import geodetic_to_enu, ned_to_enu
from gcs_planner.link.base import TrafficTrack, VehicleTelemetry
from gcs_planner.plan import GeoOrigin


class TrackKind(Enum):
    FLEET = "fleet"  # another vehicle of the plan (its GLOBAL_POSITION_INT)
    TRAFFIC = "traffic"  # an ADSB_VEHICLE track


@dataclass(frozen=True, slots=True, kw_only=True)
class TrackSet:
    """K obstacle tracks in the plan's ENU frame."""

    pos_m: np.ndarray  # (K, 3) ENU [m]
    vel_mps: np.ndarray  # (K, 3) ENU [m/s]
    radius_m: np.ndarray  # (K,) [m]
    age_s: np.ndarray  # (K,) seconds since measured [s]
    ids: tuple[int, ...]  # sysid (fleet) or ICAO address (traffic), one per track
    kinds: tuple[TrackKind, ...]  # one per track

    def __post_init__(self) -> None:
        k = len(self.ids)
        if self.pos_m.shape != (k, 3) or self.vel_mps.shape != (k, 3) or self.radius_m.shape != (k,) \
                or self.age_s.shape != (k,) or len(self.kinds) != k:
            raise ValueError("TrackSet arrays must be (K, 3), (K, 3), (K,), (K,) with K ids and kinds")

    @property
    def n(self) -> int:
        return len(self.ids)

    @staticmethod
    def empty() -> "TrackSet":
        return TrackSet(pos_m=np.zeros((0, 3)), vel_mps=np.zeros((0, 3)), radius_m=np.zeros(0),
                        age_s=np.zeros(0), ids=(), kinds=())

    def concat(self, other: "TrackSet") -> "TrackSet":
        return TrackSet(pos_m=np.vstack([self.pos_m, other.pos_m]), vel_mps=np.vstack([self.vel_mps, other.vel_mps]),
                        radius_m=np.concatenate([self.radius_m, other.radius_m]),
                        age_s=np.concatenate([self.age_s, other.age_s]), ids=self.ids + other.ids,
                        kinds=self.kinds + other.kinds)

    def without(self, kind: TrackKind, track_id: int) -> "TrackSet":
        """The set minus one track (e.g. a vehicle's own GLOBAL_POSITION_INT)."""
        keep = np.array([not (k is kind and i == track_id) for k, i in zip(self.kinds, self.ids)], dtype=bool)
        return self.select(keep)

    def select(self, keep: np.ndarray) -> "TrackSet":
        idx = np.flatnonzero(keep)
        return TrackSet(pos_m=self.pos_m[idx], vel_mps=self.vel_mps[idx], radius_m=self.radius_m[idx],
                        age_s=self.age_s[idx], ids=tuple(self.ids[i] for i in idx),
                        kinds=tuple(self.kinds[i] for i in idx))


def vehicle_enu(tel: VehicleTelemetry, origin: GeoOrigin) -> tuple[np.ndarray, np.ndarray]:
    """One vehicle's (position (3,) ENU [m], velocity (3,) ENU [m/s]) from its global position."""
    pos = geodetic_to_enu(np.array([tel.lat_deg, tel.lon_deg, tel.alt_amsl_m]), origin)
    return pos, ned_to_enu(np.array(tel.vel_ned_mps, dtype=float))


def fleet_tracks(telemetry: Iterable[VehicleTelemetry], origin: GeoOrigin, now_s: float, *,
                 radius_m: float, max_extrapolate_s: float = 1.0) -> TrackSet:
    """The fleet's own vehicles (those with a position) as tracks, dead-reckoned to ``now_s``."""
    tels = [t for t in telemetry if t.has_position]
    if not tels:
        return TrackSet.empty()
    geo = np.array([[t.lat_deg, t.lon_deg, t.alt_amsl_m] for t in tels])
    vel = ned_to_enu(np.array([t.vel_ned_mps for t in tels], dtype=float))
    age = np.array([t.position_age_s(now_s) for t in tels])
    pos = geodetic_to_enu(geo, origin).reshape(-1, 3) + vel * np.clip(age, 0.0, max_extrapolate_s)[:, None]
    return TrackSet(pos_m=pos, vel_mps=vel.reshape(-1, 3), radius_m=np.full(len(tels), float(radius_m)), age_s=age,
                    ids=tuple(t.sysid for t in tels), kinds=(TrackKind.FLEET,) * len(tels))


def traffic_tracks(traffic: Sequence[TrafficTrack], origin: GeoOrigin, now_s: float, *, radius_m: float,
                   max_extrapolate_s: float = math.inf, growth_mps: float = 0.0,
                   drop_s: float = math.inf) -> TrackSet:
    """ADSB_VEHICLE tracks (one per ICAO, newest measurement wins, older than ``drop_s`` left out) as
    ENU tracks dead-reckoned to ``now_s`` (by at most ``max_extrapolate_s``), radius
    ``radius_m + growth_mps * age`` [m] with age = ``now_s - t_receive + tslc`` [s]."""
    newest: dict[int, TrafficTrack] = {}
    for tr in traffic:
        if tr.age_s(now_s) > drop_s:
            continue
        if tr.icao not in newest or tr.t_s - tr.tslc_s > newest[tr.icao].t_s - newest[tr.icao].tslc_s:
            newest[tr.icao] = tr
    trs = list(newest.values())
    if not trs:
        return TrackSet.empty()
    geo = np.array([[t.lat_deg, t.lon_deg, t.alt_amsl_m] for t in trs])
    vel = ned_to_enu(np.array([t.vel_ned_mps for t in trs], dtype=float)).reshape(-1, 3)
    age = np.array([t.age_s(now_s) for t in trs])
    pos = geodetic_to_enu(geo, origin).reshape(-1, 3) + vel * np.clip(age, 0.0, max_extrapolate_s)[:, None]
    radius = float(radius_m) + float(growth_mps) * np.maximum(age, 0.0)
    return TrackSet(pos_m=pos, vel_mps=vel, radius_m=radius, age_s=age,
                    ids=tuple(t.icao for t in trs), kinds=(TrackKind.TRAFFIC,) * len(trs))


def reachable(tracks: TrackSet, own_pos_m: np.ndarray, own_vel_mps: np.ndarray, *, horizon_s: float,
              growth_mps: float, n_samples: int = 31) -> np.ndarray:
    """(K,) bool: can track k's uncertainty region meet the vehicle within ``horizon_s`` [s]?

    Both are predicted at constant velocity over tau in [0, horizon_s] (the track from its
    dead-reckoned ``pos_m`` at ``vel_mps``, the vehicle from ``own_pos_m`` (3,) at ``own_vel_mps``
    (3,)); the track's region is a sphere of ``radius_m + growth_mps * tau`` [m] (it keeps growing as
    the track ages).  True where the centre distance drops below that radius at some sample.  A track
    flying away faster than ``growth_mps``, or too far to close the gap in time, is False.
    """
    if tracks.n == 0:
        return np.zeros(0, dtype=bool)
    tau = np.linspace(0.0, float(horizon_s), max(2, int(n_samples)))  # (S,)
    rel_p = tracks.pos_m - np.asarray(own_pos_m, dtype=float)[None, :]  # (K, 3)
    rel_v = tracks.vel_mps - np.asarray(own_vel_mps, dtype=float)[None, :]  # (K, 3)
    d = np.linalg.norm(rel_p[:, None, :] + rel_v[:, None, :] * tau[None, :, None], axis=2)  # (K, S)
    r = tracks.radius_m[:, None] + float(growth_mps) * tau[None, :]
    return np.any(d < r, axis=1)
