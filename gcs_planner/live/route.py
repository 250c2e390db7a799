"""A vehicle's exported mission as a timed route (pure): where its nodes are, when the plan is at
them, how far behind the plan's clock the vehicle is, and the speed that brings it back.

Built from one vehicle's held items (:class:`~mission_io.mission.VehicleMission`) and its
``fleet.json`` entry (:class:`~mission_io.fleet.FleetVehicle`: ``legs[k].start_s / end_s`` on the
plan's clock, ``legs[k].waypoint_seq`` = the item of node k + 1).  Node 0 is the first
NAV_WAYPOINT of the mission (the start node, where ``start`` begins the mission); frame ENU [m]
about the plan's origin.

Lag (:meth:`MissionRoute.lag_s`): on leg k (from the autopilot's MISSION_CURRENT and
MISSION_ITEM_REACHED), the position projected on the leg gives the plan time the vehicle is at,
``start_s + f (end_s - start_s)``; lag = plan time now - that time [s] (positive: behind).

Keep-time law (:func:`keep_time_speed`): ground speed = the leg's planned speed x (1 + ``gain`` x
lag), clipped to the vehicle's limits: a proportional correction on the along-track lag
(``gain`` x lag x planned speed is the lag distance x ``gain`` [1/s]).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from gcs_planner.geo import geodetic_to_enu
from gcs_planner.plan import GeoOrigin

NAV_WAYPOINT = 16
_RELATIVE_FRAMES = (3, 6, 10, 11)  # relative to home (terrain frames taken as relative: no terrain here)


@dataclass(frozen=True, slots=True, kw_only=True)
class MissionRoute:
    """One vehicle's timed route: K + 1 nodes, K legs."""

    sysid: int
    start_seq: int  # seq of node 0 (the first NAV_WAYPOINT)
    node_seq: tuple[int, ...]  # (K + 1,) item seq of each node
    nodes_m: np.ndarray  # (K + 1, 3) ENU [m]
    node_t_s: tuple[float, ...]  # (K + 1,) plan time at each node [s]
    leg_speed_mps: tuple[float, ...]  # (K,) planned ground speed per leg [m/s] (0 for a hold)

    @property
    def n_legs(self) -> int:
        return len(self.leg_speed_mps)

    @property
    def arrival_s(self) -> float:
        return self.node_t_s[-1]

    def node_of_seq(self, seq: int) -> int | None:
        """Node index of item ``seq`` (None: no node, e.g. a DO_ item or ArduCopter's 65535)."""
        try:
            return self.node_seq.index(seq)
        except ValueError:
            return None

    def leg_of(self, current_seq: int, reached_nodes: Sequence[int] = ()) -> int:
        """Leg being flown (0 .. K; K = past the last node) from MISSION_CURRENT's ``current_seq`` and
        the nodes reported reached."""
        k = 0
        for j, seq in enumerate(self.node_seq[1:]):
            if current_seq > seq:
                k = j + 1
        if reached_nodes:
            k = max(k, max(reached_nodes))
        return min(k, self.n_legs)

    def plan_time_at(self, leg: int, pos_m: np.ndarray) -> float:
        """Plan time [s] of ``pos_m`` projected on ``leg`` (past the last node: the arrival time)."""
        if leg >= self.n_legs:
            return self.arrival_s
        a, b = self.nodes_m[leg], self.nodes_m[leg + 1]
        d = b - a
        n2 = float(d @ d)
        f = 1.0 if n2 < 1e-6 else float(np.clip((pos_m - a) @ d / n2, 0.0, 1.0))
        return self.node_t_s[leg] + f * (self.node_t_s[leg + 1] - self.node_t_s[leg])

    def lag_s(self, t_plan_s: float, leg: int, pos_m: np.ndarray) -> float:
        """How far behind the plan's clock [s] (negative: ahead); 0 once past the last node."""
        if leg >= self.n_legs:
            return 0.0
        return t_plan_s - self.plan_time_at(leg, pos_m)


def keep_time_speed(planned_mps: float, lag_s: float, *, gain_per_s: float, speed_min_mps: float,
                    speed_max_mps: float) -> tuple[float, bool]:
    """(ground speed [m/s], saturated): ``planned x (1 + gain lag)`` within [min, max]; saturated is
    True when the law asked for more than ``speed_max_mps``."""
    want = planned_mps * (1.0 + gain_per_s * lag_s)
    return float(min(max(want, speed_min_mps), speed_max_mps)), want > speed_max_mps


def route_of(sysid: int, items: Sequence, legs: Sequence, home_alt_amsl_m: float, origin: GeoOrigin, *,
             home_at_seq0: bool) -> MissionRoute:
    """The :class:`MissionRoute` of one vehicle: ``items`` (MissionItem, as held), ``legs``
    (LegTiming of fleet.json), the home altitude relative frames refer to; ``home_at_seq0``: item 0
    is home (ArduPilot), not a node.  ValueError naming the vehicle when they do not fit."""
    wps = [it for it in items if it.command == NAV_WAYPOINT and not (home_at_seq0 and it.seq == 0)]
    by_seq = {it.seq: it for it in items}
    if not legs:
        raise ValueError(f"vehicle sysid {sysid}: fleet.json has no legs")
    legs = sorted(legs, key=lambda leg: leg.index)
    first_wp = [it for it in wps if it.seq < legs[0].waypoint_seq]
    if not first_wp:
        raise ValueError(f"vehicle sysid {sysid}: no NAV_WAYPOINT before item {legs[0].waypoint_seq} (the first "
                         "leg's end): not a mission exported by gcs-planner")
    seqs = [first_wp[-1].seq] + [leg.waypoint_seq for leg in legs]
    missing = [s for s in seqs if s not in by_seq]
    if missing:
        raise ValueError(f"vehicle sysid {sysid}: fleet.json names item(s) {missing} the mission does not have")
    geo = []
    for s in seqs:
        it = by_seq[s]
        alt = it.z + home_alt_amsl_m if it.frame in _RELATIVE_FRAMES else it.z
        geo.append((it.lat_deg, it.lon_deg, alt))
    nodes = geodetic_to_enu(np.array(geo, dtype=float), origin).reshape(-1, 3)
    times = [legs[0].start_s] + [leg.end_s for leg in legs]
    return MissionRoute(sysid=sysid, start_seq=seqs[0], node_seq=tuple(seqs), nodes_m=nodes,
                        node_t_s=tuple(float(t) for t in times),
                        leg_speed_mps=tuple(float(leg.ground_speed_mps) for leg in legs))


@dataclass(frozen=True, slots=True, kw_only=True)
class FenceShape:
    """One fence part in ENU [m]: a circle (``centre_m``, ``radius_m``) or a polygon (``polygon_m``)."""

    inclusion: bool
    centre_m: tuple[float, float] | None = None
    radius_m: float = 0.0
    polygon_m: np.ndarray | None = None  # (P, 2)

    def contains(self, xy: np.ndarray) -> bool:
        if self.centre_m is not None:
            return math.hypot(xy[0] - self.centre_m[0], xy[1] - self.centre_m[1]) <= self.radius_m
        poly = self.polygon_m
        inside = False
        j = len(poly) - 1
        for i in range(len(poly)):
            (xi, yi), (xj, yj) = poly[i], poly[j]
            if (yi > xy[1]) != (yj > xy[1]) and xy[0] < (xj - xi) * (xy[1] - yi) / (yj - yi) + xi:
                inside = not inside
            j = i
        return inside


def fence_shapes(fence_items: Sequence, origin: GeoOrigin) -> tuple[FenceShape, ...]:
    """Circles 5003 / 5004 and polygons 5001 / 5002 (param1 vertices) of a held fence, in ENU."""
    out: list[FenceShape] = []
    i = 0
    items = list(fence_items)
    while i < len(items):
        it = items[i]
        xy = geodetic_to_enu(np.array([it.lat_deg, it.lon_deg, 0.0]), origin).reshape(3)[:2]
        if it.command in (5003, 5004):
            out.append(FenceShape(inclusion=it.command == 5003, centre_m=(float(xy[0]), float(xy[1])),
                                  radius_m=float(it.param1)))
            i += 1
        elif it.command in (5001, 5002):
            n = max(int(it.param1), 1)
            verts = items[i:i + n]
            geo = np.array([[v.lat_deg, v.lon_deg, 0.0] for v in verts])
            out.append(FenceShape(inclusion=it.command == 5001,
                                  polygon_m=geodetic_to_enu(geo, origin).reshape(-1, 3)[:, :2]))
            i += n
        else:
            i += 1
    return tuple(out)


def fence_breach(shapes: Sequence[FenceShape], pos_m: np.ndarray) -> str:
    """"" when ``pos_m`` keeps the fence (inside every inclusion, outside every exclusion), else
    which part it breaks ("exclusion 2", "inclusion 0")."""
    xy = np.asarray(pos_m, dtype=float)[:2]
    for k, sh in enumerate(shapes):
        if sh.contains(xy) != sh.inclusion:
            return f"{'inclusion' if sh.inclusion else 'exclusion'} {k}"
    return ""
