"""``gcs-planner scenario``: build a scenario TOML (geographic form) from zone files and lat/lon.

Thin: the readers (``mission_io.fence_zones.read_zone_file``: GeoJSON, KML / KMZ, a QGC
``.plan``'s geoFence), the geographic form (``gcs_planner.scenario.geographic``) and the scenario
validation do the work; this module assembles the tree, prints what it read, refuses a zone that
covers a start or goal slot (one line naming the file and the feature) and writes the TOML
atomically.  docs/scenarios.md "The scenario command".
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any, Optional

import typer

from gcs_planner.cli.common import user_errors

DEFAULT_BASE = "copter-3uav-v"


def _latlon(text: str, option: str) -> tuple[float, float]:
    from gcs_planner.errors import ConfigError

    parts = text.replace(" ", "").split(",")
    try:
        lat, lon = (float(p) for p in parts)
    except ValueError:
        raise ConfigError(f"want LAT,LON in degrees (e.g. 47.3977,8.5456), got {text!r}", field=option) from None
    if not (math.isfinite(lat) and math.isfinite(lon) and -90 < lat < 90 and -180 <= lon <= 180):
        raise ConfigError(f"latitude in (-90, 90), longitude in [-180, 180]; got {text!r}", field=option)
    return lat, lon


def _formation(text: str, base: dict[str, Any]) -> tuple[str, int]:
    """``v:5`` / ``echelon:7`` / ``diamond`` -> (kind, n_uav); n defaults to the base's."""
    from gcs_planner.errors import ConfigError
    from gcs_planner.scenario.formation import FormationKind

    kind, _, n = text.strip().lower().partition(":")
    kinds = [k.value for k in FormationKind]
    if kind not in kinds:
        raise ConfigError(f"unknown formation {kind!r} (one of {', '.join(kinds)}, e.g. v:5)", field="formation")
    if not n:
        return kind, int(base["formation"]["n_uav"])
    try:
        count = int(n)
    except ValueError:
        raise ConfigError(f"want KIND:N with N a number of vehicles (e.g. v:5), got {text!r}",
                          field="formation") from None
    if not 1 <= count <= 254:
        raise ConfigError(f"the number of vehicles must be in 1..254, got {count}", field="formation")
    return kind, count


def _describe(z, kind: str) -> str:
    from gcs_planner.scenario.sources import GeoCircle

    name = f" {z.name!r}" if z.name else ""
    if isinstance(z, GeoCircle):
        shape = f"cylinder r {z.radius_m:g} m"
    else:
        holes = f", {len(z.holes_deg)} hole{'s' if len(z.holes_deg) != 1 else ''}" if z.holes_deg else ""
        shape = f"polygon {len(z.outer_deg)} vertices{holes}"
    if kind == "area":
        return f"  area{name}: {shape}"
    floor = "the ground" if z.floor is None else str(z.floor)
    ceiling = "the ceiling (limits.alt_max_m)" if z.ceiling is None else str(z.ceiling)
    return f"  zone{name}: {shape}, from {floor} to {ceiling} ({z.where})"


def _covers(enu: dict[str, Any], sources: list[tuple[str, Any]], scenario0) -> None:
    """ConfigError naming the file and feature of the first zone that covers a start / goal slot,
    or the area a slot is outside of."""
    import numpy as np

    from gcs_planner.errors import ConfigError
    from gcs_planner.plan import points_in_ring
    from gcs_planner.scenario import NoFlyZone
    from gcs_planner.scenario.schema import PolygonZone

    alt_max = scenario0.limits.alt_max_m
    built = []
    for k, t in enumerate(enu.get("nfz", [])):
        built.append(("nfz", k, NoFlyZone(x_m=t["x_m"], y_m=t["y_m"], radius_m=t["radius_m"],
                                          height_m=t.get("height_m", alt_max))))
    for k, t in enumerate(enu.get("nfz_polygon", [])):
        built.append(("nfz_polygon", k, PolygonZone(outer_m=t["points_m"], holes_m=t.get("holes_m", ()),
                                                    floor_m=t.get("floor_m"), ceiling_m=t.get("ceiling_m", alt_max),
                                                    name=t.get("name", ""))))
    labels = dict(sources)
    for which, slots in (("start", scenario0.starts_m()), ("goal", scenario0.goals_m())):
        for section, k, z in built:
            if isinstance(z, NoFlyZone):
                hit = (np.hypot(slots[:, 0] - z.x_m, slots[:, 1] - z.y_m) < z.radius_m) & (slots[:, 2] < z.height_m)
            else:
                hit = z.contains(slots)
            if hit.any():
                i = int(np.argmax(hit))
                raise ConfigError(
                    f"zone {labels[f'{section}[{k}]']} covers {which} slot {i} (sysid {i + 1}) at "
                    f"({slots[i, 0]:.1f}, {slots[i, 1]:.1f}, {slots[i, 2]:.1f}) m: move the {which} "
                    f"(--{which}) or leave that zone out", field=which)
        area = enu.get("area", {}).get("points_m")
        if area:
            out = ~points_in_ring(slots[:, :2], area)
            if out.any():
                i = int(np.argmax(out))
                raise ConfigError(f"{which} slot {i} (sysid {i + 1}) at ({slots[i, 0]:.1f}, {slots[i, 1]:.1f}) m is "
                                  f"outside the operating area {labels['area']}", field=which)


def scenario_command(
    out: Path = typer.Option(..., "--out", "-o", help="The scenario TOML to write (geographic form)."),
    start: str = typer.Option(..., "--start", metavar="LAT,LON", help="Start formation centre [deg]."),
    goal: str = typer.Option(..., "--goal", metavar="LAT,LON", help="Goal formation centre [deg]."),
    zones: list[Path] = typer.Option([], "--zones", metavar="FILE",
                                     help="No-fly zones: GeoJSON, KML/KMZ or a QGC .plan's geoFence (repeatable; "
                                          "a .plan's inclusion fence becomes the area)."),
    area: Optional[Path] = typer.Option(None, "--area", metavar="FILE",
                                        help="Operating area: a file holding one polygon (GeoJSON, KML, .plan)."),
    formation: Optional[str] = typer.Option(None, "--formation", metavar="KIND[:N]",
                                            help="v, echelon or diamond, with the number of vehicles (v:5); "
                                                 "default: the base's."),
    spacing_m: Optional[float] = typer.Option(None, "--spacing", help="Slot spacing [m] (default: the base's)."),
    alt_m: Optional[float] = typer.Option(None, "--alt",
                                          help="Start and goal altitude above the ground [m] (default: the base's "
                                               "start height above its terrain)."),
    alt_amsl_m: Optional[float] = typer.Option(None, "--alt-amsl", help="Start and goal altitude AMSL [m] "
                                                                         "(instead of --alt)."),
    ceiling_m: Optional[float] = typer.Option(None, "--ceiling",
                                              help="limits.alt_max_m above the origin's ground [m] (default: the "
                                                   "base's, raised by the highest DEM terrain in the bounds)."),
    dem: Optional[Path] = typer.Option(None, "--dem", metavar="FILE",
                                       help="Terrain: a geographic GeoTIFF DEM (default: flat)."),
    ground_amsl_m: Optional[float] = typer.Option(None, "--ground-amsl",
                                                  help="Without --dem: the flat ground's altitude AMSL [m] (default 0)."),
    origin: Optional[str] = typer.Option(None, "--origin", metavar="LAT,LON",
                                         help="The ENU frame's origin (default: the centre of the inputs)."),
    base: str = typer.Option(DEFAULT_BASE, "--base", metavar="SCENARIO",
                             help="Embedded scenario or .toml whose limits, weights, waypoints and formation "
                                  "spacing the new one takes."),
    waypoints: Optional[int] = typer.Option(None, "--waypoints", help="D, intermediate nodes per UAV (default: "
                                                                      "the base's)."),
    speed_min: Optional[float] = typer.Option(None, "--speed-min", help="limits.speed_min_mps (default: the base's)."),
    speed_max: Optional[float] = typer.Option(None, "--speed-max", help="limits.speed_max_mps (default: the base's)."),
    safety_m: Optional[float] = typer.Option(None, "--safety", help="limits.safety_distance_m, the separation to "
                                                                    "keep between vehicles (default: the base's)."),
    name: Optional[str] = typer.Option(None, "--name", help="Scenario name (default: the output file's stem)."),
    description: Optional[str] = typer.Option(None, "--description", help="One line (default: what it holds)."),
) -> None:
    """Build a scenario from zone files (GeoJSON, KML, a QGC .plan's fence) and lat/lon start and goal."""
    with user_errors():
        import numpy as np

        from gcs_planner.errors import ConfigError
        from gcs_planner.plan_file import atomic_write_text
        from gcs_planner.scenario import Scenario, load_scenario, to_toml
        from gcs_planner.scenario.reader import geographic_tree
        from mission_io.fence_zones import read_zone_file

        if alt_m is not None and alt_amsl_m is not None:
            raise ConfigError("give --alt (above the ground) or --alt-amsl, not both", field="alt")
        if dem is not None and ground_amsl_m is not None:
            raise ConfigError("--ground-amsl is for flat terrain: the DEM gives the ground", field="ground-amsl")
        b = load_scenario(base).to_dict()
        s_lat, s_lon = _latlon(start, "start")
        g_lat, g_lon = _latlon(goal, "goal")
        kind, n_uav = _formation(formation, b) if formation else (b["formation"]["kind"], b["formation"]["n_uav"])
        base_sc = load_scenario(base)
        base_agl = float(base_sc.start_m[2] - base_sc.terrain.height_m(base_sc.start_m[0], base_sc.start_m[1]))
        height = {"alt_amsl_m": float(alt_amsl_m)} if alt_amsl_m is not None else {
            "alt_agl_m": float(alt_m if alt_m is not None else round(base_agl))}

        zone_items: list[tuple[Any, str]] = []  # (GeoPolygon | GeoCircle, file)
        areas: list[tuple[Any, str]] = []
        for path in zones:
            zf = read_zone_file(path)
            typer.echo(f"{path}: {len(zf.zones)} zone{'s' if len(zf.zones) != 1 else ''}"
                       + (f", {len(zf.areas)} area" if zf.areas else ""))
            for z in zf.zones:
                typer.echo(_describe(z, "zone"))
                zone_items.append((z, str(path)))
            for a in zf.areas:
                typer.echo(_describe(a, "area"))
                areas.append((a, str(path)))
        if area is not None:
            af = read_zone_file(area)
            polys = list(af.zones) + list(af.areas)
            if len(polys) != 1:
                raise ConfigError(f"{area} holds {len(polys)} shapes: an operating area is one polygon", field="area")
            a = polys[0]
            a = a.as_inscribed_polygon() if not hasattr(a, "outer_deg") else a
            typer.echo(f"{area}: operating area")
            typer.echo(_describe(a, "area"))
            areas.append((a, str(area)))
        if len(areas) > 1:
            raise ConfigError(f"{len(areas)} operating areas ({', '.join(f for _, f in areas)}): give one",
                              field="area")

        tree: dict[str, Any] = {
            "name": name or out.stem,
            "description": description or (f"{n_uav} UAVs in {kind} formation around {len(zone_items)} zone(s) from "
                                           + (", ".join(p.name for p in zones) or "no file")),
            "n_waypoints": int(waypoints if waypoints is not None else b["n_waypoints"]),
            "cell_size_m": b["cell_size_m"],
            "start": {"lat_deg": s_lat, "lon_deg": s_lon, **height},
            "goal": {"lat_deg": g_lat, "lon_deg": g_lon, **height},
        }
        if origin is not None:
            o_lat, o_lon = _latlon(origin, "origin")
            tree["origin"] = {"lat_deg": o_lat, "lon_deg": o_lon}
        if ground_amsl_m is not None:
            tree.setdefault("origin", {})["alt_m"] = float(ground_amsl_m)
        f = {"kind": kind, "n_uav": n_uav, "spacing_m": float(spacing_m if spacing_m is not None
                                                              else b["formation"]["spacing_m"])}
        tree["formation"] = f
        limits = dict(b["limits"])
        if speed_min is not None:
            limits["speed_min_mps"] = float(speed_min)
        if speed_max is not None:
            limits["speed_max_mps"] = float(speed_max)
        if safety_m is not None:
            limits["safety_distance_m"] = float(safety_m)
        tree["limits"] = limits
        tree["weights"] = dict(b["weights"])
        here = out.resolve().parent  # relative paths in the TOML resolve against its folder
        tree["terrain"] = ({"kind": "geotiff", "file": os.path.relpath(dem.resolve(), here)} if dem is not None
                           else {"kind": "analytic", "base_m": 0.0, "hills": []})
        sources: list[tuple[str, str]] = []
        for z, path in zone_items:
            sec = z.toml_section() if hasattr(z, "toml_section") else "nfz_polygon"
            tree.setdefault(sec, []).append(z.toml_table())
            sources.append((f"{sec}[{len(tree[sec]) - 1}]",
                            f"{z.name!r} ({Path(path).name} {z.where})" if z.name else f"({Path(path).name} {z.where})"))
        if areas:
            a, path = areas[0]
            tree["area"] = {"points_deg": [[lat, lon] for lat, lon in a.outer_deg]}
            sources.append(("area", f"({Path(path).name} {a.where})"))

        src = str(out)
        enu, terrain = geographic_tree(tree, src, base_dir=here)
        origin_t = dict(enu["origin"])
        tree["origin"] = origin_t  # pinned: the file keeps its frame when it is edited later
        if ceiling_m is not None:
            limits["alt_max_m"] = float(ceiling_m)
        elif dem is not None and terrain is not None:
            bx = enu["bounds"]
            xs = np.linspace(bx["x_min_m"], bx["x_max_m"], 65)
            ys = np.linspace(bx["y_min_m"], bx["y_max_m"], 65)
            gx, gy = np.meshgrid(xs, ys)
            limits["alt_max_m"] = round(float(b["limits"]["alt_max_m"])
                                        + max(0.0, float(np.max(terrain.height_m(gx, gy)))), 3)
        enu, _ = geographic_tree(tree, src, base_dir=here)
        bare = {k: v for k, v in enu.items() if k not in ("nfz", "nfz_polygon", "area")}
        sc0 = Scenario.from_dict(bare, src, base_dir=here)
        _covers(dict(enu), sources, sc0)
        sc = Scenario.from_dict(tree, src, base_dir=here)

        head = (f"# {sc.name}: written by gcs-planner scenario (geographic form, docs/scenarios.md)\n"
                f"# zones from {', '.join(p.name for p in zones) or 'no file'}"
                + (f"; area from {area.name}" if area is not None else "") + "\n")
        atomic_write_text(out, head + to_toml(tree))
        bx = sc.bounds
        typer.echo(f"origin {sc.origin.lat_deg:.7f}, {sc.origin.lon_deg:.7f}, {sc.origin.alt_m:g} m AMSL; bounds "
                   f"{bx.x_max_m - bx.x_min_m:.0f} x {bx.y_max_m - bx.y_min_m:.0f} m; terrain "
                   f"{'DEM ' + str(dem) if dem is not None else 'flat'}")
        typer.echo(f"{sc.n_uav} UAVs in {kind} formation, start ({sc.start_m[0]:.1f}, {sc.start_m[1]:.1f}, "
                   f"{sc.start_m[2]:.1f}) m, goal ({sc.goal_m[0]:.1f}, {sc.goal_m[1]:.1f}, {sc.goal_m[2]:.1f}) m; "
                   f"{len(sc.nfz)} cylinder(s), {len(sc.polygons)} polygon zone(s)"
                   + (", an operating area" if sc.area_m else ""))
        typer.echo(f"wrote {out}")


def register(app: typer.Typer) -> None:
    """Add the ``scenario`` command to ``app``."""
    app.command("scenario")(scenario_command)
