"""Plan -> one :class:`VehicleMission` per vehicle (timing, flavour, frames, fence, geodesy).

Per vehicle ``i`` with nodes ``P = plan.waypoints_m[i]`` (N, 3) and shared times ``T`` (N,):

``items`` (home-less body; ArduPilot gets its home item at seq 0 in front)::

    NAV_TAKEOFF (22)        at the start, to node 0's altitude
    NAV_WAYPOINT (16)       node 0
    DO_CHANGE_SPEED (178)   speed of leg 0 (param1 1 = ground speed, param2 m/s, param3 -1)
    NAV_WAYPOINT (16)       node 1
    [DO_CHANGE_SPEED]       only where flying leg k at the speed in force would reach node k+1
                            off its time by more than ``speed_tolerance`` x the leg duration
    ...
    NAV_WAYPOINT (16)       node N-1 (the goal)
    end action              NAV_LAND (21) at the goal | NAV_RETURN_TO_LAUNCH (20) | NAV_LOITER_UNLIM (17)

Leg ground speed = horizontal leg length / leg duration (DO_CHANGE_SPEED param1 = 1 is ground
speed, the horizontal speed PX4 and ArduPilot hold on a 3-D line; the climb follows the line's
slope), so a vehicle that flies each leg at its speed reaches node k at ``T[k]``: that shared
clock is what keeps the formation coordinated.  A vertical leg cannot be timed by a speed: it is
warned about.  A zero-length leg
(the plan waits at a node) becomes a hold time (param1) on that node's waypoint instead.

Geodesy: lat/lon of every ENU point through :func:`gcs_planner.geo.enu_to_geodetic` (pymap3d)
about the plan's origin; altitude AMSL = ``origin.alt_m + z`` as :class:`Plan` defines it (the
tangent plane's own altitude would drift up by d^2 / 2R, 7.8 m at 10 km, and break the terrain
clearance the plan was made with).  Home is the ground
under the start: ENU ``(x0, y0, ground_z)`` with ``ground_z`` = ``home_ground_m`` if given, else
the plan's scenario terrain under the start, else 0 (launch at the origin's altitude); NAV_LAND
goes to the ground under the goal, found the same way (see :func:`ground_heights`).
Relative altitudes (frame 3) are geodetic altitude minus home AMSL; AMSL (frame 0) on request.
Altitudes and speeds are rounded to 1 mm and 1 mm/s, home lat/lon to 1e-7 deg (the wire's unit).

Fence: every cylinder becomes an exclusion circle (5004), the operating area an inclusion polygon
(5001) and every polygon zone the exclusion polygon of its outer ring (5002), one item per vertex,
param1 = the vertex count (:mod:`mission_io.fence_zones`).  An onboard fence has no height, so a leg
that crosses a zone's column (over its top, under its floor, inside a hole, or through it) or
leaves the area would breach it: ``over_zone`` decides (:class:`OverZonePolicy`).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field, replace
from enum import Enum
from typing import Sequence

import numpy as np

from gcs_planner.errors import ConfigError
from gcs_planner.geo import enu_to_geodetic, geodetic_to_enu
from gcs_planner.plan import GeoOrigin, Plan
from gcs_planner.dwa.vehicle_model import MultirotorLimits
from mission_io.fleet import LegTiming
from mission_io.items import Autopilot, Cmd, Frame, MissionItem, MissionType, deg_to_e7
from mission_io.mission import (
    MAV_TYPE_FIXED_WING, MAV_TYPE_QUADROTOR, AltitudeFrame, EndAction, HomePosition, VehicleMission, build_items,
    parse_flavour, renumber,
)
from mission_io.fence_zones import AREA, FenceCrossing, polygon_crossings, polygon_fence_items, polygon_text
from mission_io.plan_json import fence_item
from mission_io.storage import fence_storage_problem

log = logging.getLogger(__name__)

HOLD_LENGTH_M = 0.01  # legs shorter than this are holds [m]


class OverZonePolicy(Enum):
    """What to do with a no-fly zone a vehicle's path crosses (its fence would be breached)."""

    ERROR = "error"  # refuse to export; the message names the vehicle and zone (default)
    EXCLUDE = "exclude"  # leave that zone out of that vehicle's fence (warned, recorded in fleet.json)
    INCLUDE = "include"  # keep it: the vehicle will breach its fence (warned, recorded)


def _enum(cls, value, field: str):
    if isinstance(value, cls):
        return value
    try:
        return cls(str(value).strip().lower())
    except ValueError:
        names = ", ".join(m.value for m in cls)
        raise ConfigError(f"unknown {field} {value!r} (one of {names})", field=field) from None


@dataclass(frozen=True, slots=True, kw_only=True)
class ConvertOptions:
    """How a plan becomes missions (all export options but the file formats)."""

    flavour: Autopilot = Autopilot.PX4  # PX4: no home item; ArduPilot: home at seq 0
    end_action: EndAction = EndAction.LAND
    frame: AltitudeFrame = AltitudeFrame.RELATIVE
    over_zone: OverZonePolicy = OverZonePolicy.ERROR
    speed_tolerance: float = 0.01  # relative speed change that emits a DO_CHANGE_SPEED [-]
    acceptance_radius_m: float | None = None  # waypoint param2 [m]; None -> 10 % of the shortest leg in [0.5, 5]
    rally_at_goal: bool = False  # one rally point at each vehicle's goal
    home_ground_m: float | tuple[float, ...] | None = None  # ground z under each start [m]; None: plan terrain
    vehicle_type: int | None = None  # MAV_TYPE; None: from the plan's speeds (see vehicle_type_for)
    limits: MultirotorLimits | None = field(default_factory=MultirotorLimits)  # multirotor: warn above; None: no check

    def __post_init__(self) -> None:
        object.__setattr__(self, "flavour", parse_flavour(self.flavour))
        object.__setattr__(self, "end_action", _enum(EndAction, self.end_action, "end_action"))
        object.__setattr__(self, "frame", _enum(AltitudeFrame, self.frame, "frame"))
        object.__setattr__(self, "over_zone", _enum(OverZonePolicy, self.over_zone, "over_zone"))
        if not (0.0 <= self.speed_tolerance < 0.5):
            raise ConfigError(f"speed_tolerance must be in [0, 0.5), got {self.speed_tolerance}",
                              field="speed_tolerance")
        if self.acceptance_radius_m is not None and not self.acceptance_radius_m > 0:
            raise ConfigError("acceptance_radius_m must be > 0", field="acceptance_radius_m")
        if self.home_ground_m is not None and not isinstance(self.home_ground_m, (int, float)):
            object.__setattr__(self, "home_ground_m", tuple(float(v) for v in self.home_ground_m))


@dataclass(frozen=True, slots=True, kw_only=True)
class ZoneCrossing:
    """A leg whose horizontal track enters a no-fly zone's disc."""

    vehicle: int  # vehicle index
    sysid: int
    zone: int  # plan.nfz index
    leg: int  # leg index k (node k -> k + 1)
    over: bool  # True: above the zone's top where inside the disc; False: through the zone
    min_alt_above_top_m: float  # lowest (z - height) inside the disc [m] (< 0: through)


@dataclass(frozen=True, slots=True, kw_only=True)
class VehicleExport:
    """One vehicle's mission plus the timing and fence decisions that go into fleet.json."""

    index: int
    mission: VehicleMission
    legs: tuple[LegTiming, ...]
    crossings: tuple[ZoneCrossing, ...]
    excluded_zones: tuple[int, ...]
    breached_zones: tuple[int, ...]
    warnings: tuple[str, ...]
    ground_source: str = "zero"  # where home's ground height came from: given | terrain | zero
    fence_crossings: tuple[FenceCrossing, ...] = ()  # legs entering a polygon fence's column (or leaving the area)
    excluded_polygons: tuple[int, ...] = ()  # plan.polygons indices (AREA = -1: the area) left out of the fence
    breached_polygons: tuple[int, ...] = ()  # kept although the path enters their column


def zone_crossings(plan: Plan) -> tuple[ZoneCrossing, ...]:
    """Every (vehicle, zone, leg) whose horizontal track enters the zone's disc (vectorized)."""
    if not plan.nfz:
        return ()
    p0 = plan.waypoints_m[:, :-1, :]  # (M, L, 3)
    d = np.diff(plan.waypoints_m, axis=1)  # (M, L, 3)
    c = np.array([[z.x_m, z.y_m] for z in plan.nfz])  # (Z, 2)
    r = np.array([z.radius_m for z in plan.nfz])  # (Z,)
    h = np.array([z.height_m for z in plan.nfz])  # (Z,)
    rel = p0[:, :, None, :2] - c[None, None, :, :]  # (M, L, Z, 2)
    dxy = d[:, :, None, :2]
    a = np.sum(dxy * dxy, axis=-1)  # (M, L, 1)
    b = 2.0 * np.sum(dxy * rel, axis=-1)  # (M, L, Z)
    cc = np.sum(rel * rel, axis=-1) - r ** 2  # (M, L, Z)
    with np.errstate(divide="ignore", invalid="ignore"):
        disc = b * b - 4.0 * a * cc
        sq = np.sqrt(np.maximum(disc, 0.0))
        t0 = np.where(a > 0, (-b - sq) / (2 * a), 0.0)
        t1 = np.where(a > 0, (-b + sq) / (2 * a), 1.0)
    t0, t1 = np.clip(t0, 0.0, 1.0), np.clip(t1, 0.0, 1.0)
    hit = np.where(a[..., 0:1] > 0, (disc > 0) & (t1 > t0), cc < 0)
    z0 = p0[:, :, None, 2]
    dz = d[:, :, None, 2]
    lowest = np.minimum(z0 + t0 * dz, z0 + t1 * dz) - h[None, None, :]  # z linear: extremes at the ends
    out = []
    sysids = plan.vehicle_sysids
    for m, leg, zone in zip(*np.nonzero(hit)):
        out.append(ZoneCrossing(vehicle=int(m), sysid=int(sysids[m]), zone=int(zone), leg=int(leg),
                                over=bool(lowest[m, leg, zone] >= 0.0),
                                min_alt_above_top_m=float(lowest[m, leg, zone])))
    return tuple(out)


def plan_geodetic(enu_m: np.ndarray, plan: Plan) -> np.ndarray:
    """(..., 3) plan ENU [m] -> (..., 3) lat_deg, lon_deg, alt AMSL [m] as the Plan defines them:
    lat/lon of the point's foot ``(x, y, 0)`` through pymap3d, altitude ``origin.alt_m + z`` (the
    scenario's heights, terrain and zone tops are heights above the origin's level, not above a
    tangent plane, and "up" is the local vertical everywhere)."""
    p = np.asarray(enu_m, dtype=float)
    flat = p.copy()
    flat[..., 2] = 0.0  # lat/lon of the point's foot: points above one another share lat/lon
    geo = enu_to_geodetic(flat, plan.origin)
    geo[..., 2] = plan.origin.alt_m + p[..., 2]
    return geo


def _yaw(flavour: Autopilot) -> float:
    """Waypoint yaw: NaN (keep the heading mode) on PX4 as QGC writes it; 0 (ignored) on ArduPilot."""
    return 0.0 if flavour is Autopilot.ARDUPILOTMEGA else float("nan")


def _pos_item(cmd: int, frame: int, geo: np.ndarray, z: float, *, p1=0.0, p2=0.0, p3=0.0, p4=0.0) -> MissionItem:
    return MissionItem(seq=0, frame=frame, command=int(cmd), param1=float(p1), param2=float(p2), param3=float(p3),
                       param4=float(p4), x=deg_to_e7(float(geo[0])), y=deg_to_e7(float(geo[1])), z=round(float(z), 3))


def _speed_item(speed_mps: float) -> MissionItem:
    return MissionItem(seq=0, frame=int(Frame.MISSION), command=int(Cmd.DO_CHANGE_SPEED),
                       param1=1.0, param2=float(speed_mps), param3=-1.0, param4=0.0)


def plan_terrain(plan: Plan):
    """The terrain of the plan's embedded scenario (an object with ``height_m(x, y)``), or None."""
    if not plan.scenario or "terrain" not in plan.scenario:
        return None
    from gcs_planner.errors import GcsPlannerError
    from gcs_planner.scenario import Scenario

    try:
        return Scenario.from_dict(plan.scenario, f"<plan:{plan.scenario_name}>").terrain
    except GcsPlannerError as exc:
        log.warning("cannot rebuild the plan's terrain (%s): home on the ground at z = 0", exc)
        return None


def ground_heights(plan: Plan, options: ConvertOptions) -> tuple[np.ndarray, np.ndarray, str]:
    """(M,) ground z under each start, (M,) under each goal [m, frame z] and where they come from:
    ``"given"`` (``home_ground_m``; the goal gets the start's value), ``"terrain"`` (the plan's
    scenario terrain) or ``"zero"`` (no terrain: launch at the origin's altitude)."""
    n = plan.n_vehicles
    g = options.home_ground_m
    if g is not None:
        if isinstance(g, tuple):
            if len(g) != n:
                raise ConfigError(f"home_ground_m needs one value per vehicle ({n}), got {len(g)}",
                                  field="home_ground_m")
            start = np.asarray(g, dtype=float)
        else:
            start = np.full(n, float(g))
        return start, start.copy(), "given"
    terrain = plan_terrain(plan)
    if terrain is None:
        return np.zeros(n), np.zeros(n), "zero"
    s, e = plan.waypoints_m[:, 0, :2], plan.waypoints_m[:, -1, :2]
    start = np.asarray(terrain.height_m(s[:, 0], s[:, 1]), dtype=float).reshape(n)
    goal = np.asarray(terrain.height_m(e[:, 0], e[:, 1]), dtype=float).reshape(n)
    return start, goal, "terrain"


def vehicle_type_for(plan: Plan, options: ConvertOptions) -> int:
    """The MAV_TYPE written into the missions: ``options.vehicle_type`` if given, else fixed wing
    when the plan's minimum airspeed is beyond what a multirotor flies (the paper's scenarios at
    Mach 0.3-0.7), else quadrotor."""
    if options.vehicle_type is not None:
        return int(options.vehicle_type)
    if plan.speed_min_mps > MultirotorLimits().speed_max_mps:
        return MAV_TYPE_FIXED_WING
    return MAV_TYPE_QUADROTOR


def _limit_warnings(sysid: int, ground_speed: np.ndarray, climb: np.ndarray,
                    limits: MultirotorLimits | None) -> list[str]:
    """One line when some legs need more ground speed or climb rate than ``limits`` allow: such a
    vehicle falls behind the shared clock (and the formation's coordination with it)."""
    if limits is None:
        return []
    fast = ground_speed > limits.speed_max_mps * 1.001
    steep = np.abs(climb) > limits.vz_max_mps * 1.001
    bad = fast | steep
    if not bad.any():
        return []
    return [f"uav{sysid}: {int(bad.sum())} of {len(bad)} legs exceed the vehicle limits (ground speed up to "
            f"{ground_speed.max():.1f} m/s, limit {limits.speed_max_mps:g}; climb/descent up to "
            f"{np.abs(climb).max():.1f} m/s, limit {limits.vz_max_mps:g}): it will fall behind the plan's clock"]


def acceptance_radius(plan: Plan, options: ConvertOptions) -> float:
    """Waypoint acceptance radius [m]: the option, or 10 % of the shortest flown leg in [0.5, 5]."""
    if options.acceptance_radius_m is not None:
        return float(options.acceptance_radius_m)
    seg = np.linalg.norm(np.diff(plan.waypoints_m, axis=1), axis=2)
    flown = seg[seg >= HOLD_LENGTH_M]
    shortest = float(flown.min()) if flown.size else 5.0
    return float(np.clip(0.1 * shortest, 0.5, 5.0))


def convert_vehicle(
    plan: Plan,
    i: int,
    options: ConvertOptions,
    *,
    ground_z_m: float = 0.0,
    goal_ground_z_m: float | None = None,
    accept_radius_m: float | None = None,
    excluded: Sequence[int] = (),
    excluded_polygons: Sequence[int] = (),
) -> tuple[VehicleMission, tuple[LegTiming, ...], tuple[str, ...]]:
    """Vehicle ``i`` of ``plan`` -> its mission, leg timings and warnings (fence without the
    ``excluded`` cylinders and ``excluded_polygons``)."""
    flav = options.flavour
    sysid = plan.vehicle_sysids[i]
    P = plan.waypoints_m[i]  # (N, 3)
    T = plan.times_s  # (N,)
    geo = plan_geodetic(P, plan)  # (N, 3) lat, lon, alt AMSL
    hgeo = plan_geodetic(np.array([P[0, 0], P[0, 1], ground_z_m]), plan)
    home = HomePosition(lat_deg=deg_to_e7(float(hgeo[0])) / 1e7, lon_deg=deg_to_e7(float(hgeo[1])) / 1e7,
                        alt_amsl_m=round(float(hgeo[2]), 3))
    frame = options.frame.mav_frame
    ref = home.alt_amsl_m if options.frame is AltitudeFrame.RELATIVE else 0.0
    alt = geo[:, 2] - ref  # (N,) altitude in ``frame``
    yaw = _yaw(flav)
    radius = acceptance_radius(plan, options) if accept_radius_m is None else accept_radius_m

    d = np.diff(P, axis=0)  # (N-1, 3)
    seg = np.linalg.norm(d, axis=1)  # (N-1,) 3-D leg length [m]
    seg_h = np.linalg.norm(d[:, :2], axis=1)  # (N-1,) horizontal leg length [m]
    dur = np.diff(T)  # (N-1,) [s]
    hold = seg < HOLD_LENGTH_M
    vertical = ~hold & (seg_h < HOLD_LENGTH_M)
    # DO_CHANGE_SPEED param1 = 1 is ground speed: the horizontal speed both autopilots hold on a
    # 3-D line (the climb rate follows from the line's slope, within the vehicle's limits)
    ground_speed = np.where(hold | vertical, 0.0, seg_h / dur)

    # body items; the index in ``body`` + offset = the seq once built (offset 1 with the ArduPilot home)
    offset = 1 if flav is Autopilot.ARDUPILOTMEGA else 0
    body: list[MissionItem] = [_pos_item(Cmd.NAV_TAKEOFF, frame, geo[0], alt[0], p4=yaw)]
    wp_index = [len(body)]
    body.append(_pos_item(Cmd.NAV_WAYPOINT, frame, geo[0], alt[0], p2=radius, p4=yaw))
    legs: list[LegTiming] = []
    warnings: list[str] = []
    in_force: float | None = None  # ground speed commanded so far [m/s]
    t_flown = float(T[0])  # arrival time at node k flying the commanded speeds [s]
    for k in range(len(seg)):
        if hold[k]:
            # wait at node k: hold time on its waypoint (holds add up if several legs are holds)
            w = body[wp_index[-1]]
            body[wp_index[-1]] = replace(w, param1=round(w.param1 + float(dur[k]), 3))
            t_flown += float(dur[k])
        elif vertical[k]:
            warnings.append(f"uav{sysid} leg {k} is vertical ({d[k, 2]:+.1f} m in {dur[k]:.1f} s): its timing "
                            f"follows the vehicle's climb / descent rate, not a commanded speed")
            t_flown = float(T[k + 1])
        else:
            # keep the speed in force while the arrival at node k+1 stays within tol x leg duration
            drift = math.inf if in_force is None else abs(t_flown + seg_h[k] / in_force - T[k + 1])
            if drift > options.speed_tolerance * dur[k]:
                in_force = round(float(ground_speed[k]), 3)
                body.append(_speed_item(in_force))
            t_flown += float(seg_h[k]) / in_force
        wp_index.append(len(body))
        body.append(_pos_item(Cmd.NAV_WAYPOINT, frame, geo[k + 1], alt[k + 1], p2=radius, p4=yaw))
        legs.append(LegTiming(
            index=k, from_node=k, to_node=k + 1, start_s=float(T[k]), end_s=float(T[k + 1]), length_m=float(seg[k]),
            horizontal_length_m=float(seg_h[k]), climb_rate_mps=float(d[k, 2] / dur[k]),
            planned_speed_mps=float(seg[k] / dur[k]), ground_speed_mps=float(ground_speed[k]),
            commanded_speed_mps=0.0 if (hold[k] or in_force is None) else float(in_force),
            hold_s=float(dur[k]) if hold[k] else 0.0, waypoint_seq=wp_index[-1] + offset,
        ))
    vtype = vehicle_type_for(plan, options)
    if vtype != MAV_TYPE_FIXED_WING:  # the multirotor limits say nothing about an aeroplane
        warnings.extend(_limit_warnings(sysid, ground_speed, d[:, 2] / dur, options.limits))
    gz = ground_z_m if goal_ground_z_m is None else goal_ground_z_m
    ground_goal = plan_geodetic(np.array([P[-1, 0], P[-1, 1], gz]), plan)
    if options.end_action is EndAction.LAND:
        body.append(_pos_item(Cmd.NAV_LAND, frame, geo[-1], ground_goal[2] - ref, p4=yaw))
    elif options.end_action is EndAction.LOITER:
        body.append(_pos_item(Cmd.NAV_LOITER_UNLIM, frame, geo[-1], alt[-1], p4=yaw))
    else:
        body.append(MissionItem(seq=0, frame=int(Frame.MISSION), command=int(Cmd.NAV_RETURN_TO_LAUNCH)))

    # polygons (the area, then the zones) before circles: the order a .plan reads back in (MAVSDK's too)
    fence = polygon_fence_items(plan, excluded=tuple(excluded_polygons))
    for z_idx, zone in enumerate(plan.nfz):
        if z_idx in excluded:
            continue
        c = plan_geodetic(np.array([zone.x_m, zone.y_m, 0.0]), plan)
        fence.append(fence_item(Cmd.NAV_FENCE_CIRCLE_EXCLUSION, float(c[0]), float(c[1]), param1=zone.radius_m))
    rally = []
    if options.rally_at_goal:
        rel_goal = round(float(geo[-1, 2] - home.alt_amsl_m), 3)
        rally.append(MissionItem(seq=0, frame=int(Frame.GLOBAL_RELATIVE_ALT), command=int(Cmd.NAV_RALLY_POINT),
                                 autocontinue=0, x=deg_to_e7(float(geo[-1, 0])), y=deg_to_e7(float(geo[-1, 1])),
                                 z=rel_goal, mission_type=int(MissionType.RALLY)))
    total = float(seg.sum())
    mean_speed = total / float(T[-1] - T[0]) if total > 0 else 1.0
    mission = VehicleMission(
        sysid=sysid, flavour=flav, home=home, items=build_items(body, flav, home),
        fence_items=renumber(fence, MissionType.FENCE), rally_items=renumber(rally, MissionType.RALLY),
        cruise_speed_mps=mean_speed, hover_speed_mps=mean_speed, vehicle_type=vtype,
        name=f"uav{sysid}",
    )
    return mission, tuple(legs), tuple(warnings)


def _zone_text(plan: Plan, z: int) -> str:
    zone = plan.nfz[z]
    return (f"no-fly zone {z} (centre {zone.x_m:.0f}, {zone.y_m:.0f} m, radius {zone.radius_m:g} m, "
            f"top {zone.height_m:g} m)")


def convert_plan(plan: Plan, options: ConvertOptions | None = None) -> tuple[VehicleExport, ...]:
    """Every vehicle of ``plan`` -> :class:`VehicleExport`; applies the over-zone policy.

    Raises :class:`ConfigError` (policy ``error``) on the first vehicle whose path crosses a zone,
    naming the vehicle, the zone and the two ways out."""
    options = options or ConvertOptions()
    ground, goal_ground, ground_source = ground_heights(plan, options)
    radius = acceptance_radius(plan, options)
    crossings = zone_crossings(plan)
    fence_x = polygon_crossings(plan)
    if (crossings or fence_x) and options.over_zone is OverZonePolicy.ERROR:
        more_n = len(crossings) + len(fence_x) - 1
        more = f" ({more_n} more crossing(s))" if more_n else ""
        if crossings:
            x = crossings[0]
            how = "passes over the top of" if x.over else "passes through"
            what, leg, sysid = _zone_text(plan, x.zone), x.leg, x.sysid
        else:
            f = fence_x[0]
            what, leg, sysid = polygon_text(plan, f.polygon), f.leg, f.sysid
            how = _FENCE_HOW[f.how]
        raise ConfigError(
            f"uav{sysid} (sysid {sysid}) leg {leg} {how} {what}{more}; an onboard fence has no height (it is the "
            f"zone's whole column), so that fence would be breached: choose --over-zone exclude (leave the zone out "
            f"of that vehicle's fence) or --over-zone include (keep it and accept the breach)",
            field="over_zone",
        )
    act = ("left out of its fence" if options.over_zone is OverZonePolicy.EXCLUDE
           else "kept in its fence: the vehicle will breach it")
    out = []
    for i in range(plan.n_vehicles):
        mine = tuple(x for x in crossings if x.vehicle == i)
        zones = tuple(sorted({x.zone for x in mine}))
        warnings = []
        for z in zones:
            kinds = {"over" if x.over else "through" for x in mine if x.zone == z}
            how = "passes over" if kinds == {"over"} else "passes through"
            warnings.append(f"uav{plan.vehicle_sysids[i]} {how} {_zone_text(plan, z)}: {act}")
        mine_f = tuple(x for x in fence_x if x.vehicle == i)
        polys = tuple(sorted({x.polygon for x in mine_f}))
        for k in polys:
            hows = sorted({x.how for x in mine_f if x.polygon == k}, key=list(_FENCE_HOW).index)
            warnings.append(f"uav{plan.vehicle_sysids[i]} {' and '.join(_FENCE_HOW[h] for h in hows)} "
                            f"{polygon_text(plan, k)}: {act}")
        excluded = zones if options.over_zone is OverZonePolicy.EXCLUDE else ()
        breached = zones if options.over_zone is OverZonePolicy.INCLUDE else ()
        excluded_p = polys if options.over_zone is OverZonePolicy.EXCLUDE else ()
        breached_p = polys if options.over_zone is OverZonePolicy.INCLUDE else ()
        mission, legs, leg_warnings = convert_vehicle(
            plan, i, options, ground_z_m=float(ground[i]), goal_ground_z_m=float(goal_ground[i]),
            accept_radius_m=radius, excluded=excluded, excluded_polygons=excluded_p,
        )
        full = fence_storage_problem(mission.fence_items, options.flavour)
        if full:
            raise ConfigError(f"uav{plan.vehicle_sysids[i]}: {full}", field="fence")
        warnings.extend(leg_warnings)
        for w in warnings:
            log.warning("%s", w)
        out.append(VehicleExport(index=i, mission=mission, legs=legs, crossings=mine, excluded_zones=excluded,
                                 breached_zones=breached, warnings=tuple(warnings), ground_source=ground_source,
                                 fence_crossings=mine_f, excluded_polygons=excluded_p, breached_polygons=breached_p))
    return tuple(out)


# how a leg meets a polygon fence (mission_io.fence_zones.FenceCrossing.how) in messages
_FENCE_HOW = {"over": "passes over", "under": "passes under", "hole": "flies inside a hole of",
              "through": "passes through", "outside": "leaves"}


def flown_times_s(mission: VehicleMission) -> np.ndarray:
    """(n_wp,) arrival time at each NAV_WAYPOINT after the first, flying straight legs at the
    ground speed in force and waiting the hold times (param1) [s]; the inverse check of the
    timing.  Vertical legs take no time here (their timing is the vehicle's climb rate)."""
    origin = GeoOrigin(lat_deg=mission.home.lat_deg, lon_deg=mission.home.lon_deg, alt_m=mission.home.alt_amsl_m)
    t, speed, prev, out = 0.0, math.nan, None, []
    for it in mission.body_items:
        if it.command == Cmd.DO_CHANGE_SPEED:
            speed = it.param2
        elif it.command == Cmd.NAV_WAYPOINT:
            amsl = it.z + (mission.home.alt_amsl_m if it.frame == Frame.GLOBAL_RELATIVE_ALT else 0.0)
            p = geodetic_to_enu(np.array([it.lat_deg, it.lon_deg, origin.alt_m]), origin)
            p[2] = amsl - origin.alt_m
            if prev is not None:
                d = float(np.linalg.norm((p - prev)[:2]))  # ground speed: horizontal distance
                t += d / speed if d >= HOLD_LENGTH_M else 0.0
                out.append(t)
            t += it.param1  # hold at this waypoint [s]
            prev = p
    return np.asarray(out)
