"""``export`` (Plan -> per-vehicle mission files + fleet.json) and ``show`` (print / draw a file)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from gcs_planner.cli.common import user_errors

CMD_NAMES = {
    16: "WAYPOINT", 17: "LOITER_UNLIM", 20: "RETURN_TO_LAUNCH", 21: "LAND", 22: "TAKEOFF", 177: "DO_JUMP",
    178: "DO_CHANGE_SPEED", 5001: "FENCE_POLY_INCL", 5002: "FENCE_POLY_EXCL", 5003: "FENCE_CIRCLE_INCL",
    5004: "FENCE_CIRCLE_EXCL", 5100: "RALLY_POINT",
}
FRAME_NAMES = {0: "GLOBAL", 1: "LOCAL_NED", 2: "MISSION", 3: "REL_ALT", 5: "GLOBAL_INT", 6: "REL_ALT_INT",
               10: "TERRAIN", 11: "TERRAIN_INT"}


def _p(v: float) -> str:
    return "nan" if v != v else f"{v:g}"


def items_table(items, title: str):
    """A rich table of mission items: seq, command, frame, params, lat, lon, alt."""
    from rich.table import Table

    t = Table(title=title, show_lines=False)
    from mission_io.mission import xy_to_params

    for col in ("seq", "command", "frame", "p1", "p2", "p3", "p4", "lat / x", "lon / y", "alt [m]"):
        t.add_column(col, justify="left" if col in ("command", "frame") else "right")
    for it in items:
        p5, p6 = xy_to_params(it.frame, it.x, it.y)
        t.add_row(str(it.seq), f"{CMD_NAMES.get(it.command, '')} ({it.command})".strip(),
                  f"{FRAME_NAMES.get(it.frame, '')} ({it.frame})", _p(it.param1), _p(it.param2), _p(it.param3),
                  _p(it.param4), f"{p5:.7f}", f"{p6:.7f}", f"{it.z:.3f}")
    return t


def _load_for_show(path: Path, flavour: str | None):
    """(title, [(label, items)], missions to draw) of a .plan, .waypoints, fleet.json or export folder."""
    from mission_io.fleet import load_fleet_missions
    from mission_io.items import MissionType
    from mission_io.mission import HomePosition, VehicleMission
    from mission_io.plan_json import read_plan_file
    from mission_io.wpl import parse_wpl, parse_wpl_rows, read_text, wpl_to_mission

    if path.is_dir() or path.suffix == ".json":
        manifest, missions = load_fleet_missions(path)
        sections = [(f"{m.name} (sysid {m.sysid}, {v.flavour}) mission", m.items)
                    for m, v in zip(missions, manifest.vehicles)]
        return f"{path}: fleet of {len(missions)}", sections, list(missions)
    if path.suffix == ".plan":
        m = read_plan_file(path, flavour=flavour)
        sections = [(f"{path.name}: mission ({m.flavour.name})", m.items)]
        sections += [(f"{path.name}: {label}", items) for label, items in
                     (("fence", m.fence_items), ("rally", m.rally_items)) if items]
        return str(path), sections, [m]
    text = read_text(path)
    w = parse_wpl(text, path)
    rows = [r.item for r in parse_wpl_rows(text, path)]  # the rows as written, home row included
    home_note = ", row 0 = home" if w.home else ""
    sections = [(f"{path.name}: {w.mission_type.label} (QGC WPL 110{home_note})", rows)]
    if w.mission_type is MissionType.MISSION:
        return str(path), sections, [wpl_to_mission(w, flavour=flavour or "px4", path=path)]
    if not w.items:
        return str(path), sections, []
    first = w.items[0]
    home = HomePosition(lat_deg=first.lat_deg, lon_deg=first.lon_deg, alt_amsl_m=0.0)
    kind = "fence_items" if w.mission_type is MissionType.FENCE else "rally_items"
    return str(path), sections, [VehicleMission(sysid=1, flavour="px4", home=home, items=(), **{kind: w.items})]


def kept_warnings(out_dir: Path) -> list[str]:
    """One line per kind of field the exported files set and their autopilot will not keep
    (:mod:`mission_io.storage`; none for PX4), over every vehicle, read back from the files as
    written: "ArduCopter does not keep the acceptance radius (param2) of NAV_WAYPOINT: WPNAV_RADIUS
    applies (93 items in uav1, uav2, uav3, e.g. ...)"."""
    from mission_io.fleet import load_fleet_missions
    from mission_io.mission import has_home_item
    from mission_io.storage import storage_notes

    _m, vms = load_fleet_missions(out_dir)
    by_kind: dict[str, list] = {}
    for vm in vms:
        items = list(vm.items) + list(vm.fence_items) + list(vm.rally_items)
        for n in storage_notes(items, vm.flavour, home_at_seq0=has_home_item(vm.flavour)):
            entry = by_kind.setdefault(n.kind, [n, 0, []])
            entry[1] += n.n_items
            entry[2].append(vm.name)
    return [f"{n.text} ({k} item{'s' if k != 1 else ''} in {', '.join(names)}, e.g. {names[0]} {n.example})"
            for n, k, names in by_kind.values()]


def _show_record(folder: Path, draw: Path | None) -> None:
    """Print a flight record's summary and draw its picture again (``folder/flight.png`` or ``draw``)."""
    from gcs_planner.figures.flight import draw_flight
    from gcs_planner.live.record import load_record, summary_lines

    rec = load_record(folder)
    for line in summary_lines(rec):
        typer.echo(line)
    out = draw if draw is not None else folder / "flight.png"
    draw_flight(rec.plan, rec.tracks, rec.traffic, out)
    typer.echo(f"drew {out}")


def register(app: typer.Typer) -> None:
    """Add ``export`` and ``show`` to ``app``."""

    @app.command("export")
    def export(
        result: Path = typer.Argument(..., help="result JSON written by `gcs-planner plan` (out/result.json)"),
        format: str = typer.Option("plan,waypoints", "--format", "-f", help="comma list: plan, waypoints"),
        out_dir: Path = typer.Option(Path("missions"), "--dir", "-d", help="output folder"),
        flavour: str = typer.Option("px4", "--flavour",
                                    help="px4 (no home item) | ardupilot (home at seq 0) | generic"),
        end_action: str = typer.Option("land", "--end-action", help="land | rtl | loiter"),
        frame: str = typer.Option("relative", "--frame", help="relative (frame 3, above home) | amsl (frame 0)"),
        over_zone: str = typer.Option(
            "error", "--over-zone",
            help="a path crossing a no-fly zone's disc (e.g. over its top) would breach the onboard fence, "
                 "which has no height: error (refuse) | exclude (leave the zone out of that vehicle's fence) | "
                 "include (keep it, accept the breach)"),
        rally_at_goal: bool = typer.Option(False, "--rally-at-goal", help="add a rally point at each goal"),
        home_ground_m: Optional[float] = typer.Option(
            None, "--home-ground",
            help="ground height in m under the starts above the plan's z=0 (default: the plan's terrain, else 0)"),
    ) -> None:
        """Write uavN.plan / uavN.waypoints / uavN.fence.waypoints per vehicle and fleet.json."""
        with user_errors():
            from gcs_planner.plan_file import read_plan
            from mission_io.export import export_fleet

            plan = read_plan(result)
            manifest = export_fleet(
                plan, out_dir, formats=format, flavour=flavour, end_action=end_action, frame=frame,
                over_zone_policy=over_zone, rally_at_goal=rally_at_goal, home_ground_m=home_ground_m,
                source_path=result,
            )
            for v in manifest.vehicles:
                for w in v.warnings:
                    typer.echo(f"warning: {w}", err=True)
                files = ", ".join(v.files.values())
                typer.echo(f"{v.name} sysid {v.sysid}: {v.n_items} items, {v.n_fence_items} fence, "
                           f"{v.n_rally_items} rally -> {files}")
            for note in kept_warnings(out_dir):
                typer.echo(f"warning: {note}", err=True)
            typer.echo(f"wrote {out_dir / 'fleet.json'} ({len(manifest.vehicles)} vehicles, "
                       f"arrival {manifest.arrival_time_s:.1f} s)")

    @app.command("show")
    def show(
        path: Path = typer.Argument(..., help=".plan, .waypoints, fleet.json, an export folder or a flight record "
                                              "folder (`fly` writes one per flight)"),
        draw: Optional[Path] = typer.Option(None, "--draw", help="also write a top-view PNG here"),
        flavour: Optional[str] = typer.Option(None, "--flavour",
                                              help="read as px4 | ardupilot (default: from the file)"),
    ) -> None:
        """Print the items of a mission file as a table (and draw them); of a flight record, its summary
        (and draw its flight.png again, or to --draw)."""
        with user_errors():
            from rich.console import Console

            from gcs_planner.live.record import is_record_dir

            if path.is_dir() and is_record_dir(path):
                _show_record(path, draw)
                return

            title, sections, missions = _load_for_show(path, flavour)
            console = Console(width=160)
            console.print(title)
            for label, items in sections:
                console.print(items_table(items, label))
            if draw is not None:
                from mission_io.draw import draw_missions

                draw_missions(missions, draw, title=path.name)
                typer.echo(f"drew {draw}")
