"""``export_fleet``: a Plan -> per-vehicle mission files + ``fleet.json`` in one call.

Files per vehicle ``uav<sysid>``: ``.plan`` (mission + geoFence + rallyPoints) for format
``plan``; ``.waypoints``, ``.fence.waypoints`` (when it has fence items) and ``.rally.waypoints``
(when it has rally points) for format ``waypoints``; then ``fleet.json`` (written last).

Every text is built and validated in memory first (QGC rules, :mod:`mission_io.validate`), so a
validation failure writes nothing; then each file is written atomically.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any, Iterable, Sequence

from gcs_planner.errors import ConfigError
from gcs_planner.plan import Plan
from gcs_planner.plan_file import atomic_write_text, json_ready
from mission_io.convert import ConvertOptions, OverZonePolicy, VehicleExport, convert_plan
from mission_io.fleet import FleetManifest, FleetVehicle, manifest_to_text, manifest_from_dict
from mission_io.items import Autopilot
from mission_io.mission import AltitudeFrame, EndAction, flavour_name
from mission_io.plan_json import mission_to_plan_text
from mission_io.validate import validate_plan_text, validate_wpl_text
from mission_io.wpl import items_to_wpl, mission_to_wpl

log = logging.getLogger(__name__)

FORMATS = ("plan", "waypoints")
SOURCE_KEYS = ("algorithm", "algorithm_params", "seed", "fitness", "success", "message", "n_agents", "n_iter",
               "nfev", "runtime_s", "costs", "metrics", "safety_distance_m", "speed_min_mps", "speed_max_mps")


def parse_formats(formats: str | Iterable[str]) -> tuple[str, ...]:
    """``"plan,waypoints"`` or an iterable -> a tuple of known formats (order kept, no repeats)."""
    items = formats.split(",") if isinstance(formats, str) else list(formats)
    out: list[str] = []
    for f in (s.strip().lower() for s in items):
        if f in ("wpl", "waypoint"):
            f = "waypoints"
        if f not in FORMATS:
            raise ConfigError(f"unknown format {f!r} (plan, waypoints)", field="format")
        if f not in out:
            out.append(f)
    if not out:
        raise ConfigError("no export format given (plan, waypoints)", field="format")
    return tuple(out)


def render_vehicle(ve: VehicleExport, formats: Sequence[str]) -> dict[str, tuple[str, str]]:
    """kind -> (file name, validated text) for one vehicle."""
    m = ve.mission
    out: dict[str, tuple[str, str]] = {}
    if "plan" in formats:
        name = f"{m.name}.plan"
        text = mission_to_plan_text(m)
        validate_plan_text(text, name)
        out["plan"] = (name, text)
    if "waypoints" in formats:
        for kind, name, text in (
            ("waypoints", f"{m.name}.waypoints", mission_to_wpl(m)),
            ("fence", f"{m.name}.fence.waypoints", items_to_wpl(m.fence_items) if m.fence_items else None),
            ("rally", f"{m.name}.rally.waypoints", items_to_wpl(m.rally_items) if m.rally_items else None),
        ):
            if text is not None:
                validate_wpl_text(text, name)
                out[kind] = (name, text)
    return out


def export_fleet(
    plan: Plan,
    out_dir: str | Path,
    *,
    formats: str | Sequence[str] = FORMATS,
    flavour: Autopilot | str = Autopilot.PX4,
    end_action: EndAction | str = EndAction.LAND,
    frame: AltitudeFrame | str = AltitudeFrame.RELATIVE,
    over_zone_policy: OverZonePolicy | str = OverZonePolicy.ERROR,
    rally_at_goal: bool = False,
    home_ground_m: float | Sequence[float] | None = None,
    acceptance_radius_m: float | None = None,
    speed_tolerance: float = 0.01,
    source_path: str | Path | None = None,
) -> FleetManifest:
    """Write every vehicle's mission files and ``fleet.json`` into ``out_dir``; returns the manifest.

    ``formats``: "plan" and/or "waypoints" (or "plan,waypoints").  ``flavour``: px4 | ardupilot |
    generic.  ``end_action``: land | rtl | loiter.  ``frame``: relative | amsl.
    ``over_zone_policy``: error | exclude | include (see :class:`OverZonePolicy`).
    ``home_ground_m``: ground height under each start above the plan frame's z = 0 [m] (one value or
    one per vehicle); None: the plan's scenario terrain under each start (0 without terrain).
    ``source_path`` (the result JSON, as a path from the working directory) is recorded in the
    manifest relative to ``out_dir`` (:func:`mission_io.fleet.source_path_for`).

    Raises :class:`ConfigError` for bad options or an over-zone conflict under ``error`` and
    :class:`MissionFormatError` if a file fails validation; in both cases nothing is written.
    """
    fmts = parse_formats(formats)
    options = ConvertOptions(
        flavour=flavour, end_action=end_action, frame=frame, over_zone=over_zone_policy,
        rally_at_goal=rally_at_goal, acceptance_radius_m=acceptance_radius_m, speed_tolerance=speed_tolerance,
        home_ground_m=home_ground_m if home_ground_m is None or isinstance(home_ground_m, (int, float))
        else tuple(home_ground_m),
    )
    exports = convert_plan(plan, options)
    out = Path(out_dir)
    rendered = [render_vehicle(ve, fmts) for ve in exports]
    from mission_io.fleet import source_path_for

    src = source_path_for(source_path, out) if source_path is not None else None
    manifest = build_manifest(plan, exports, rendered, options, fmts, src)
    fleet_text = manifest_to_text(manifest)
    manifest_from_dict(json.loads(fleet_text), out / "fleet.json")
    for files in rendered:
        for name, text in files.values():
            atomic_write_text(out / name, text)
    atomic_write_text(out / "fleet.json", fleet_text)
    log.info("exported %d vehicle(s) to %s", len(exports), out)
    return manifest


def build_manifest(
    plan: Plan,
    exports: Sequence[VehicleExport],
    rendered: Sequence[dict[str, tuple[str, str]]],
    options: ConvertOptions,
    formats: Sequence[str],
    source_path: str | Path | None,
) -> FleetManifest:
    source: dict[str, Any] = {"path": str(source_path) if source_path is not None else None}
    source.update({k: getattr(plan, k) for k in SOURCE_KEYS})
    source = json_ready(source)
    vehicles = []
    for ve, files in zip(exports, rendered):
        m = ve.mission
        vehicles.append(FleetVehicle(
            index=ve.index, sysid=m.sysid, name=m.name, flavour=flavour_name(m.flavour), home=m.home,
            files={kind: name for kind, (name, _) in files.items()}, takeoff_offset_s=0.0,
            arrival_time_s=plan.arrival_time_s, n_items=len(m.items), n_fence_items=len(m.fence_items),
            n_rally_items=len(m.rally_items), legs=ve.legs, excluded_zones=ve.excluded_zones,
            breached_zones=ve.breached_zones, warnings=ve.warnings,
        ))
    return FleetManifest(
        scenario_name=plan.scenario_name,
        origin={"lat_deg": plan.origin.lat_deg, "lon_deg": plan.origin.lon_deg, "alt_m": plan.origin.alt_m},
        options={
            "flavour": flavour_name(options.flavour), "end_action": options.end_action.value,
            "frame": options.frame.value, "over_zone": options.over_zone.value, "formats": list(formats),
            "rally_at_goal": options.rally_at_goal, "speed_tolerance": options.speed_tolerance,
            "synchronized_takeoff": True,
            "home_ground": exports[0].ground_source if exports else "zero",
        },
        times_s=tuple(float(t) for t in plan.times_s),
        arrival_time_s=plan.arrival_time_s,
        source=source,
        vehicles=tuple(vehicles),
    )
