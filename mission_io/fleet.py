"""``fleet.json``: the manifest that groups the per-vehicle mission files of one export.

A ``.plan`` or ``.waypoints`` holds one vehicle and no timing; the manifest keeps what the fleet
needs: each vehicle's system id, flavour, home and files, the synchronized take-off (offset 0 s
for every vehicle), per-leg start / end times and speeds, the arrival time, the zones left out of
(or knowingly kept in) a fence, and the source plan with its metrics.

Layout (format ``gcs-planner/fleet`` version 1)::

    {"format": "gcs-planner/fleet", "version": 1, "scenario_name": ..., "origin": {lat_deg, lon_deg, alt_m},
     "options": {"flavour", "end_action", "frame", "over_zone", "formats": [...]},
     "times_s": [...], "arrival_time_s": ...,
     "source": {"path", "algorithm", "seed", "fitness", "success", "message", "costs", "metrics", ...},
     # source.path: the result JSON, relative to this file's folder (or absolute); files written
     # before issue 20 hold it relative to where the export ran: source_plan_path() tries both
     "vehicles": [{"index", "sysid", "name", "flavour", "home": {lat_deg, lon_deg, alt_amsl_m},
                   "files": {"plan": "uav1.plan", "waypoints": ..., "fence": ..., "rally": ...},
                   "takeoff_offset_s": 0.0, "arrival_time_s", "n_items", "n_fence_items", "n_rally_items",
                   "legs": [{index, from_node, to_node, start_s, end_s, length_m, horizontal_length_m,
                             climb_rate_mps, planned_speed_mps, ground_speed_mps, commanded_speed_mps,
                             hold_s, waypoint_seq}],
                   "excluded_zones": [k, ...], "breached_zones": [k, ...], "warnings": [...]}]}
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gcs_planner.errors import ConfigError, MissionFormatError, PlanFileError
from gcs_planner.plan_file import atomic_write_text, json_ready
from mission_io.mission import HomePosition, VehicleMission, parse_flavour

FORMAT = "gcs-planner/fleet"
VERSION = 1
FILE_KINDS = ("plan", "waypoints", "fence", "rally")


@dataclass(frozen=True, slots=True, kw_only=True)
class LegTiming:
    """One leg (node k -> node k+1) of one vehicle, on the plan's shared clock."""

    index: int  # leg index k
    from_node: int  # k
    to_node: int  # k + 1
    start_s: float  # plan time at node k [s] (from the synchronized take-off)
    end_s: float  # plan time at node k + 1 [s]
    length_m: float  # 3-D leg length [m]
    horizontal_length_m: float  # horizontal leg length [m]
    climb_rate_mps: float  # vertical speed needed on this leg, + up [m/s]
    planned_speed_mps: float  # 3-D length / duration [m/s] (0 for a hold)
    ground_speed_mps: float  # horizontal length / duration [m/s]: what keeps the timestamps
    commanded_speed_mps: float  # ground speed in force on this leg (DO_CHANGE_SPEED de-duplicated) [m/s]
    hold_s: float = 0.0  # wait at node k instead of flying (zero-length leg) [s]
    waypoint_seq: int = -1  # seq (in the uploaded items) of the waypoint of node k + 1


@dataclass(frozen=True, slots=True, kw_only=True)
class FleetVehicle:
    index: int  # vehicle index in the plan (0-based)
    sysid: int  # MAVLink system id
    name: str  # file stem ("uav1")
    flavour: str  # "px4" / "ardupilot" / "generic"
    home: HomePosition  # launch position and ground AMSL
    files: dict[str, str] = field(default_factory=dict)  # kind ("plan", "waypoints", "fence", "rally") -> file name
    takeoff_offset_s: float = 0.0  # take-off time relative to the fleet's take-off [s]
    arrival_time_s: float = 0.0  # plan time at the goal [s]
    n_items: int = 0  # mission items as uploaded (incl. the ArduPilot home item)
    n_fence_items: int = 0
    n_rally_items: int = 0
    legs: tuple[LegTiming, ...] = ()
    excluded_zones: tuple[int, ...] = ()  # plan NFZ indices left out of this vehicle's fence
    breached_zones: tuple[int, ...] = ()  # plan NFZ indices kept although the path crosses them
    warnings: tuple[str, ...] = ()


@dataclass(frozen=True, slots=True, kw_only=True)
class FleetManifest:
    scenario_name: str
    origin: dict[str, float]  # {"lat_deg", "lon_deg", "alt_m"}
    options: dict[str, Any]  # flavour, end_action, frame, over_zone, formats, ...
    times_s: tuple[float, ...]  # shared node times [s]
    arrival_time_s: float  # [s]
    source: dict[str, Any]  # source plan: path, algorithm, seed, fitness, metrics, costs, ...
    vehicles: tuple[FleetVehicle, ...]

    def vehicle(self, sysid: int) -> FleetVehicle:
        for v in self.vehicles:
            if v.sysid == sysid:
                return v
        raise PlanFileError(f"no vehicle with sysid {sysid} in the manifest", key="vehicles")


def manifest_to_dict(m: FleetManifest) -> dict[str, Any]:
    vehicles = []
    for v in m.vehicles:
        vehicles.append({
            "index": v.index, "sysid": v.sysid, "name": v.name, "flavour": v.flavour,
            "home": {"lat_deg": v.home.lat_deg, "lon_deg": v.home.lon_deg, "alt_amsl_m": v.home.alt_amsl_m},
            "files": dict(v.files), "takeoff_offset_s": v.takeoff_offset_s, "arrival_time_s": v.arrival_time_s,
            "n_items": v.n_items, "n_fence_items": v.n_fence_items, "n_rally_items": v.n_rally_items,
            "legs": [{k: getattr(leg, k) for k in LegTiming.__slots__} for leg in v.legs],
            "excluded_zones": list(v.excluded_zones), "breached_zones": list(v.breached_zones),
            "warnings": list(v.warnings),
        })
    return json_ready({
        "format": FORMAT, "version": VERSION, "scenario_name": m.scenario_name, "origin": m.origin,
        "options": m.options, "times_s": list(m.times_s), "arrival_time_s": m.arrival_time_s,
        "source": m.source, "vehicles": vehicles,
    })


def manifest_to_text(m: FleetManifest) -> str:
    return json.dumps(manifest_to_dict(m), indent=1, allow_nan=False) + "\n"


def write_fleet(m: FleetManifest, path: str | Path) -> Path:
    """Write ``fleet.json`` atomically (checked by reading it back first)."""
    text = manifest_to_text(m)
    manifest_from_dict(json.loads(text), path)
    atomic_write_text(path, text)
    return Path(path)


def _req(tree: dict, key: str, kind, path, where: str):
    if not isinstance(tree, dict) or key not in tree:
        raise PlanFileError("missing", path=path, key=f"{where}{key}")
    v = tree[key]
    if kind is float and isinstance(v, int) and not isinstance(v, bool):
        try:
            v = float(v)
        except OverflowError:
            raise PlanFileError(f"an integer of {len(str(abs(v)))} digits is too large", path=path, key=f"{where}{key}") from None
    if not isinstance(v, kind) or (kind in (int, float) and isinstance(v, bool)):
        raise PlanFileError(f"expected {kind.__name__}, got {type(v).__name__}", path=path, key=f"{where}{key}")
    return v


def manifest_from_dict(tree: Any, path: str | Path = "<dict>") -> FleetManifest:
    if not isinstance(tree, dict):
        raise PlanFileError("top level must be a JSON object", path=path)
    if tree.get("format") != FORMAT:
        raise PlanFileError(f"not a fleet manifest (format != {FORMAT!r})", path=path, key="format")
    if tree.get("version") != VERSION:
        raise PlanFileError(f"unsupported version {tree.get('version')!r} (want {VERSION})", path=path, key="version")
    vehicles = []
    for i, v in enumerate(_req(tree, "vehicles", list, path, "")):
        w = f"vehicles[{i}]."
        h = _req(v, "home", dict, path, w)
        try:
            home = HomePosition(lat_deg=_req(h, "lat_deg", float, path, f"{w}home."),
                                lon_deg=_req(h, "lon_deg", float, path, f"{w}home."),
                                alt_amsl_m=_req(h, "alt_amsl_m", float, path, f"{w}home."))
            flavour = _req(v, "flavour", str, path, w)
            parse_flavour(flavour)
        except (MissionFormatError, ConfigError) as exc:
            raise PlanFileError(str(exc), path=path, key=f"{w}home") from None
        files = _req(v, "files", dict, path, w)
        for kind, name in files.items():
            if kind not in FILE_KINDS or not isinstance(name, str) or "/" in name or name.startswith("."):
                raise PlanFileError(f"bad file entry {kind!r}: {name!r}", path=path, key=f"{w}files")
        legs = []
        for k, leg in enumerate(_req(v, "legs", list, path, w)):
            lw = f"{w}legs[{k}]."
            legs.append(LegTiming(**{
                name: (_req(leg, name, int, path, lw) if name in ("index", "from_node", "to_node", "waypoint_seq")
                       else _req(leg, name, float, path, lw))
                for name in LegTiming.__slots__
            }))
        sysid = _req(v, "sysid", int, path, w)
        if not 1 <= sysid <= 255:
            raise PlanFileError(f"must be 1..255, got {sysid}" if sysid < 10 ** 6 else "must be 1..255",
                                path=path, key=f"{w}sysid")
        vehicles.append(FleetVehicle(
            index=_req(v, "index", int, path, w), sysid=sysid,
            name=_req(v, "name", str, path, w), flavour=flavour, home=home, files=dict(files),
            takeoff_offset_s=_req(v, "takeoff_offset_s", float, path, w),
            arrival_time_s=_req(v, "arrival_time_s", float, path, w),
            n_items=_req(v, "n_items", int, path, w), n_fence_items=_req(v, "n_fence_items", int, path, w),
            n_rally_items=_req(v, "n_rally_items", int, path, w), legs=tuple(legs),
            excluded_zones=tuple(_req(v, "excluded_zones", list, path, w)),
            breached_zones=tuple(_req(v, "breached_zones", list, path, w)),
            warnings=tuple(_req(v, "warnings", list, path, w)),
        ))
    return FleetManifest(
        scenario_name=_req(tree, "scenario_name", str, path, ""),
        origin=_req(tree, "origin", dict, path, ""),
        options=_req(tree, "options", dict, path, ""),
        times_s=tuple(_req({"t": t}, "t", float, path, f"times_s[{k}].")
                      for k, t in enumerate(_req(tree, "times_s", list, path, ""))),
        arrival_time_s=_req(tree, "arrival_time_s", float, path, ""),
        source=_req(tree, "source", dict, path, ""),
        vehicles=tuple(vehicles),
    )


def read_fleet(path: str | Path) -> FleetManifest:
    """Read ``fleet.json``; :class:`PlanFileError` names the file and key."""
    path = Path(path)
    if path.is_dir():
        path = path / "fleet.json"
    from gcs_planner.plan_file import read_json_file

    tree = read_json_file(path)
    return manifest_from_dict(tree, path)


def source_path_for(source: str | Path, out_dir: str | Path) -> str:
    """How ``fleet.json`` in ``out_dir`` records the result JSON ``source`` (a path as the user gave
    it, relative to the working directory): relative to ``out_dir``, so that the folders can move
    together and any command finds it from the manifest alone; absolute when no relative path
    exists (another drive)."""
    import os

    src, out = Path(source).absolute(), Path(out_dir).absolute()
    try:
        return Path(os.path.relpath(src, out)).as_posix()
    except ValueError:
        return str(src)


def source_plan_path(manifest: FleetManifest, manifest_path: str | Path) -> Path | None:
    """The source plan (``source.path``) of the manifest at ``manifest_path``, resolved: absolute as
    it is; relative against the manifest's folder (how exports write it) and, for manifests written
    before that, against the working directory.  The first that exists, else the folder-relative
    one (for the message); None when the manifest names none."""
    src = (manifest.source or {}).get("path")
    if not isinstance(src, str) or not src:
        return None
    p = Path(src)
    if p.is_absolute():
        return p
    folder = Path(manifest_path).parent if Path(manifest_path).suffix == ".json" else Path(manifest_path)
    for cand in (folder / p, Path.cwd() / p):
        if cand.is_file():
            return cand
    return folder / p


def load_vehicle_mission(v: FleetVehicle, base_dir: str | Path, *, manifest: str | Path | None = None) -> VehicleMission:
    """The :class:`VehicleMission` of one manifest entry, from its ``.plan`` if there is one,
    else from its ``.waypoints`` (+ fence / rally files); sysid and flavour from the manifest."""
    base = Path(base_dir)
    if "plan" in v.files:
        from mission_io.plan_json import read_plan_file

        return read_plan_file(base / v.files["plan"], sysid=v.sysid, flavour=v.flavour, name=v.name)
    if "waypoints" in v.files:
        from mission_io.wpl import read_wpl_mission

        return read_wpl_mission(
            base / v.files["waypoints"], flavour=v.flavour, sysid=v.sysid, name=v.name,
            fence_path=base / v.files["fence"] if "fence" in v.files else None,
            rally_path=base / v.files["rally"] if "rally" in v.files else None,
        )
    raise PlanFileError(f"vehicle {v.name} has no mission file", path=manifest, key=f"vehicles[{v.index}].files")


def load_fleet_missions(path: str | Path) -> tuple[FleetManifest, tuple[VehicleMission, ...]]:
    """Read ``fleet.json`` (or the folder holding it) and every vehicle's mission."""
    path = Path(path)
    manifest_path = path / "fleet.json" if path.is_dir() else path
    manifest = read_fleet(manifest_path)
    return manifest, tuple(load_vehicle_mission(v, manifest_path.parent, manifest=manifest_path) for v in manifest.vehicles)
