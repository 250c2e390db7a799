"""QGroundControl ``.plan`` (JSON) for one vehicle: write, read, validate.

Written as QGC writes it (``/work/shared/reference/mission-formats.md``, ``docs/formats.md``):
file version 1, mission version 2 with ``firmwareType`` / ``vehicleType`` / speeds /
``plannedHomePosition`` [lat, lon, amsl], SimpleItems only (7 params, NaN -> null, boolean
``autoContinue``, doJumpId 1..n, the AltitudeMode / Altitude / AMSLAltAboveTerrain triple on frames
0, 3 and 10), ``geoFence`` version 2 (exclusion / inclusion circles version 1, polygons version 1)
and ``rallyPoints`` version 2 ([lat, lon, rel_alt]).

The ArduPilot home item (seq 0 of :attr:`VehicleMission.items`) is not an item in a ``.plan``:
it is ``plannedHomePosition``; reading a file whose firmwareType is ArduPilot puts it back.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from gcs_planner.errors import MissionFormatError
from gcs_planner.plan_file import atomic_write_text
from mission_io.items import Autopilot, Cmd, Frame, MissionItem, MissionType, deg_to_e7
from mission_io.mission import (
    HomePosition, VehicleMission, build_items, params_to_xy, parse_flavour, renumber, xy_to_params,
)
from mission_io.validate import load_plan_json, validate_plan_text, validate_plan_tree
from mission_io.wpl import read_text

GROUND_STATION = "gcs-planner"
# MAV_FRAME -> QGC item AltitudeMode (frames that carry the triple)
FRAME_ALTITUDE_MODE = {int(Frame.GLOBAL_RELATIVE_ALT): 1, int(Frame.GLOBAL): 2, int(Frame.GLOBAL_TERRAIN_ALT): 4}
CIRCLE_CMDS = {int(Cmd.NAV_FENCE_CIRCLE_INCLUSION): True, int(Cmd.NAV_FENCE_CIRCLE_EXCLUSION): False}
POLYGON_CMDS = {int(Cmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION): True, int(Cmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION): False}


def _j(v: float) -> float | int | None:
    """A float for JSON: NaN -> null, integral values stay floats (json writes 50.0)."""
    v = float(v)
    return None if math.isnan(v) else v


def _item_tree(it: MissionItem, jump_id: int) -> dict[str, Any]:
    tree: dict[str, Any] = {}
    if it.frame in FRAME_ALTITUDE_MODE:
        tree["AMSLAltAboveTerrain"] = None
        tree["Altitude"] = _j(it.z)
        tree["AltitudeMode"] = FRAME_ALTITUDE_MODE[it.frame]
    tree.update(
        autoContinue=bool(it.autocontinue),
        command=int(it.command),
        doJumpId=jump_id,
        frame=int(it.frame),
        params=[_j(it.param1), _j(it.param2), _j(it.param3), _j(it.param4), *xy_to_params(it.frame, it.x, it.y),
                _j(it.z)],
        type="SimpleItem",
    )
    return tree


def _fence_tree(items: tuple[MissionItem, ...], name: str) -> dict[str, Any]:
    circles, polygons = [], []
    k = 0
    while k < len(items):
        it = items[k]
        if it.command in CIRCLE_CMDS:
            circles.append({"circle": {"center": [it.x / 1e7, it.y / 1e7], "radius": float(it.param1)},
                            "inclusion": CIRCLE_CMDS[it.command], "version": 1})
            k += 1
        elif it.command in POLYGON_CMDS:
            n = int(it.param1)
            verts = items[k:k + n]
            if n < 3 or len(verts) != n or any(v.command != it.command for v in verts):
                raise MissionFormatError(f"fence polygon at item {k}: {n} vertices announced, inconsistent",
                                         path=name, key=f"fence_items[{k}]")
            polygons.append({"inclusion": POLYGON_CMDS[it.command], "polygon": [[v.x / 1e7, v.y / 1e7] for v in verts],
                             "version": 1})
            k += n
        else:
            raise MissionFormatError(f"command {it.command} cannot be written to a .plan geoFence",
                                     path=name, key=f"fence_items[{k}]")
    return {"circles": circles, "polygons": polygons, "version": 2}


def mission_to_tree(m: VehicleMission) -> dict[str, Any]:
    """The ``.plan`` JSON tree of one vehicle's mission, fence and rally points."""
    body = m.body_items
    rel = [it for it in body if it.frame in FRAME_ALTITUDE_MODE]
    global_mode = 2 if rel and all(it.frame == Frame.GLOBAL for it in rel) else 1
    return {
        "fileType": "Plan",
        "geoFence": _fence_tree(m.fence_items, m.name),
        "groundStation": GROUND_STATION,
        "mission": {
            "cruiseSpeed": float(m.cruise_speed_mps),
            "firmwareType": int(m.flavour),
            "globalPlanAltitudeMode": global_mode,
            "hoverSpeed": float(m.hover_speed_mps),
            "items": [_item_tree(it, k) for k, it in enumerate(body, start=1)],
            "plannedHomePosition": [float(m.home.lat_deg), float(m.home.lon_deg), float(m.home.alt_amsl_m)],
            "vehicleType": int(m.vehicle_type),
            "version": 2,
        },
        "rallyPoints": {"points": [[it.x / 1e7, it.y / 1e7, float(it.z)] for it in m.rally_items], "version": 2},
        "version": 1,
    }


def mission_to_plan_text(m: VehicleMission) -> str:
    """The ``.plan`` text (JSON, indent 4, no NaN, LF, trailing newline)."""
    return json.dumps(mission_to_tree(m), indent=4, allow_nan=False) + "\n"


def write_plan_file(m: VehicleMission, path: str | Path) -> Path:
    """Validate and write ``path`` atomically; on a validation error nothing is written."""
    text = mission_to_plan_text(m)
    validate_plan_text(text, path)
    atomic_write_text(path, text)
    return Path(path)


def _num(v: Any) -> float:
    return float("nan") if v is None else float(v)


def _flavour_of(firmware: int) -> Autopilot:
    try:
        return Autopilot(firmware)
    except ValueError:
        return Autopilot.GENERIC


def tree_to_mission(
    tree: Any,
    path: str | Path | None = None,
    *,
    sysid: int = 1,
    flavour: Autopilot | str | None = None,
    name: str = "",
) -> VehicleMission:
    """A parsed ``.plan`` tree -> :class:`VehicleMission` (lenient QGC rules, see validate)."""
    validate_plan_tree(tree, path, strict=False)
    mission = tree["mission"]
    flav = _flavour_of(mission["firmwareType"]) if flavour is None else parse_flavour(flavour)
    h = mission["plannedHomePosition"]
    home = HomePosition(lat_deg=float(h[0]), lon_deg=float(h[1]), alt_amsl_m=float(h[2]))
    body = []
    for it in mission["items"]:
        p = it["params"]
        x, y = params_to_xy(it["frame"], _num(p[4]), _num(p[5]))
        body.append(MissionItem(
            seq=0, frame=it["frame"], command=it["command"], autocontinue=int(it["autoContinue"]),
            param1=_num(p[0]), param2=_num(p[1]), param3=_num(p[2]), param4=_num(p[3]),
            x=x, y=y, z=0.0 if p[6] is None else float(p[6]),
        ))
    fence = []
    geo = tree["geoFence"]
    # polygons first, then circles: the order MAVSDK's QGC importer gives
    for poly in geo["polygons"]:
        cmd = Cmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION if poly["inclusion"] else Cmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION
        fence.extend(_fence_item(cmd, pt, param1=float(len(poly["polygon"]))) for pt in poly["polygon"])
    for circ in geo["circles"]:
        c = circ["circle"]
        cmd = Cmd.NAV_FENCE_CIRCLE_INCLUSION if circ["inclusion"] else Cmd.NAV_FENCE_CIRCLE_EXCLUSION
        fence.append(_fence_item(cmd, c["center"], param1=float(c["radius"])))
    rally = [
        MissionItem(seq=0, frame=int(Frame.GLOBAL_RELATIVE_ALT), command=int(Cmd.NAV_RALLY_POINT), autocontinue=0,
                    x=deg_to_e7(pt[0]), y=deg_to_e7(pt[1]), z=float(pt[2]), mission_type=int(MissionType.RALLY))
        for pt in tree["rallyPoints"]["points"]
    ]
    speeds = {}
    for key, attr in (("cruiseSpeed", "cruise_speed_mps"), ("hoverSpeed", "hover_speed_mps")):
        if mission[key] > 0:
            speeds[attr] = float(mission[key])
    return VehicleMission(
        sysid=sysid, flavour=flav, home=home, items=build_items(body, flav, home),
        fence_items=renumber(fence, MissionType.FENCE), rally_items=renumber(rally, MissionType.RALLY),
        vehicle_type=int(mission["vehicleType"]), name=name, **speeds,
    )


def fence_item(cmd: int, lat_deg: float, lon_deg: float, *, param1: float) -> MissionItem:
    """A fence item as QGC uploads it: frame GLOBAL, autocontinue 0, z 0, mission_type FENCE."""
    return MissionItem(seq=0, frame=int(Frame.GLOBAL), command=int(cmd), autocontinue=0, param1=float(param1),
                       x=deg_to_e7(lat_deg), y=deg_to_e7(lon_deg), z=0.0, mission_type=int(MissionType.FENCE))


def _fence_item(cmd: int, latlon, *, param1: float) -> MissionItem:
    return fence_item(cmd, float(latlon[0]), float(latlon[1]), param1=param1)


def parse_plan(text: str, path: str | Path | None = None, **kw) -> VehicleMission:
    """``.plan`` text -> :class:`VehicleMission` (``sysid``, ``flavour``, ``name`` as keywords)."""
    return tree_to_mission(load_plan_json(text, path), path, **kw)


def read_plan_file(path: str | Path, **kw) -> VehicleMission:
    """Read a ``.plan`` written by QGC, MAVSDK or us; MissionFormatError names file and key."""
    return parse_plan(read_text(path), path, **kw)
