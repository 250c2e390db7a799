"""``gcs-planner start``: fly the exported missions in AUTO, started together, on the plan's clock.

Thin: read ``fleet.json`` and the missions, check (``--upload``: upload first) that every vehicle
holds them over the mission protocol (pymavlink, :mod:`mission_io.verified`), then open the live
links and run :class:`gcs_planner.live.mission_run.MissionStart`; render, map errors (6 a vehicle
holds something else, 7 flight, 130 interrupted).
"""

from __future__ import annotations

import asyncio
from pathlib import Path
from typing import List, Optional

import typer

from gcs_planner.cli.common import (allow_unsigned_option, clock_of_rate, clock_rate_option, end_of_flight,
                                    print_signing_counts, run_stoppable, signing_key_option, signing_options,
                                    user_errors)
from gcs_planner.cli.fly_cmd import _enum


def start(
    missions: Path = typer.Argument(..., help="Export folder (or its fleet.json) written by `gcs-planner export`."),
    connect: List[str] = typer.Option(..., "--connect", "-c", metavar="URL",
                                      help="MAVLink connection (repeatable): one link for all vehicles or one each."),
    upload: bool = typer.Option(False, "--upload", help="Upload mission, fence and rally first (verified)."),
    keep_time: bool = typer.Option(False, "--keep-time", help="Adjust each vehicle's speed in flight "
                                   "(DO_CHANGE_SPEED) so it stays on the plan's timestamps."),
    wait_for_slowest: bool = typer.Option(False, "--wait-for-slowest", help="With --keep-time: a vehicle that "
                                          "cannot keep up holds the formation's clock back (the others slow down)."),
    time_tol_s: float = typer.Option(1.0, "--time-tol", help="Lag behind the plan's clock reported beyond (s)."),
    speed_max_mps: float = typer.Option(0.0, "--speed-max", help="Keep-time speed limit (m/s) (0: the plan's "
                                        "maximum leg speed x 1.5, at most 12)."),
    start_tol_m: float = typer.Option(3.0, "--start-tol", help="Over the start node within (m) before the start."),
    separation_guard: bool = typer.Option(True, "--separation-guard/--no-separation-guard",
                                          help="Hold a vehicle that closes on another inside the plan's safety "
                                               "distance plus a braking margin, resume when clear."),
    guard_margin_m: float = typer.Option(1.5, "--guard-margin", help="Separation guard: least margin beyond the "
                                         "safety distance (m); the closing speed adds its braking distance."),
    backend: str = typer.Option("pymavlink", "--backend", help="Link backend: pymavlink or mavsdk."),
    flavour: str = typer.Option("auto", "--flavour", help="Autopilot: auto (from the heartbeat), px4, ardupilot."),
    on_stop: str = typer.Option("hold", "--on-stop", help="On Ctrl-C or a failure: hold or land every vehicle."),
    timeout_s: float = typer.Option(0.0, "--timeout", help="Flight timeout after the start (s) (0: 2 x plan + 60)."),
    connect_timeout_s: float = typer.Option(15.0, "--connect-timeout", help="Wait for every heartbeat (s)."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No status table / lines."),
    signing_key: Optional[Path] = signing_key_option(),
    allow_unsigned: bool = allow_unsigned_option(),
    record: Optional[Path] = typer.Option(None, "--record", metavar="DIR",
                                          help="Write the flight record to a new folder DIR/<UTC time>/ "
                                               "(default: flights/ next to the export folder)."),
    no_record: bool = typer.Option(False, "--no-record", help="Write no flight record."),
    clock_rate: float = clock_rate_option(),
) -> None:
    """Check every vehicle holds its mission, fence and rally; arm, take off to the first node and hold;
    start every mission at one instant (the plan's t = 0) and watch lag, separation and fences."""
    with user_errors():
        from gcs_planner.errors import ConfigError
        from gcs_planner.live.config import ArrivalAction, FlavourChoice, LiveConfig
        from gcs_planner.live.mission_run import StartConfig
        from mission_io.fleet import load_fleet_missions

        if backend not in ("pymavlink", "mavsdk"):
            raise ConfigError(f"unknown backend {backend!r} (mavsdk, pymavlink)", field="backend")
        if wait_for_slowest and not keep_time:
            raise ConfigError("--wait-for-slowest needs --keep-time", field="wait-for-slowest")
        live = LiveConfig(on_stop=_enum(ArrivalAction, on_stop, "on-stop"), flavour=_enum(FlavourChoice, flavour, "flavour"),
                          heartbeat_timeout_s=connect_timeout_s)
        manifest, vms = load_fleet_missions(missions)
        legs_max = max((leg.ground_speed_mps for v in manifest.vehicles for leg in v.legs), default=5.0)
        safety = float((manifest.source or {}).get("safety_distance_m") or 0.0)
        cfg = StartConfig(live=live, keep_time=keep_time, wait_for_slowest=wait_for_slowest, time_tol_s=time_tol_s,
                          speed_max_mps=speed_max_mps or min(12.0, 1.5 * legs_max), start_tol_m=start_tol_m,
                          flight_timeout_s=timeout_s, safety_distance_m=safety if separation_guard else 0.0,
                          guard_margin_m=guard_margin_m)
        signing = signing_options(signing_key, allow_unsigned, backend=backend)
        clock = clock_of_rate(clock_rate)
        _check_held(missions, manifest, vms, list(connect), upload, connect_timeout_s, signing)
        folder = missions if missions.is_dir() else missions.parent
        rec = None if no_record else _open_record(record if record is not None else folder.parent / "flights",
                                                  manifest, folder, list(connect), backend, clock)
        try:
            report = asyncio.run(_start(manifest, vms, list(connect), backend, cfg, quiet, signing, rec, clock))
        except BaseException as exc:
            if rec is not None:
                rec.event("end", None, None, error=str(exc))
                rec.close(vehicles=[], error=str(exc))
            raise
        if rec is not None:
            _close_record(rec, report)
        typer.echo(f"missions started within {report.start_spread_s:.2f} s of each other"
                   + (f"; formation clock held back {report.formation_delay_s:.1f} s" if report.formation_delay_s else ""))
        for v in report.vehicles:
            lags = ", ".join(f"{k}: {lag:+.1f}" for k, lag in v.node_lag_s)
            typer.echo(f"sysid {v.sysid}: {v.phase}, last node {'reached' if v.reached_last else 'NOT reached'}, "
                       f"lag at nodes [s] {{{lags}}}, min separation fleet {v.min_sep_fleet_m:.1f} m / traffic "
                       f"{v.min_sep_traffic_m:.1f} m, fence breaches {len(v.fence_breaches)}"
                       + (f", separation holds {v.separation_holds} ({v.separation_hold_s:.1f} s)"
                          if v.separation_holds else "")
                       + (", cannot keep up" if v.cannot_keep_up else "") + (f", error: {v.error}" if v.error else ""))
        end_of_flight(report, lambda v: v.warnings, live.on_stop.value, "last node")


def _check_held(missions: Path, manifest, vms, urls: list[str], upload: bool, timeout_s: float,
                signing=None) -> None:
    """Every vehicle holds the mission, fence and rally of the files (after uploading them with
    ``upload``); MissionTransferError / LinkTimeout naming the vehicle and the difference otherwise."""
    from gcs_planner.cli.transfer_cmd import _discover, _heard, _open_links
    from gcs_planner.errors import LinkError, LinkTimeout, MissionTransferError
    from mission_io.transfer import Timeouts
    from mission_io.verified import VehicleUpload, upload_fleet, verify_fleet

    links = _open_links(urls, signing)
    try:
        where = _discover(links, [vm.sysid for vm in vms], timeout_s)
        missing = [vm.sysid for vm in vms if vm.sysid not in where]
        if missing:
            raise LinkTimeout(f"vehicle sysid(s) {missing}: no heartbeat within {timeout_s:.1f} s on any link "
                              f"(heard: {_heard(links)})")
        jobs = [(where[vm.sysid], VehicleUpload.from_mission(vm)) for vm in vms]
        timeouts = Timeouts(heartbeat_s=timeout_s)
        results = upload_fleet(jobs, timeouts=timeouts) if upload else verify_fleet(jobs, timeouts=timeouts)
    finally:
        for link in links:
            link.close()
    bad = [r for r in results if not r.ok]
    if bad:
        worst = max(bad, key=lambda r: r.exit_code)
        others = "; ".join(r.detail for r in bad if r is not worst)
        msg = (f"{'upload failed' if upload else 'refusing to start: a vehicle does not hold its files'} ({missions}): "
               f"{worst.detail}" + (f"; also {others}" if others else ""))
        raise (MissionTransferError if worst.exit_code == MissionTransferError.exit_code else LinkError)(msg)
    for r in results:
        typer.echo(f"sysid {r.sysid}: {r.detail}")


def _open_record(parent: Path, manifest, folder: Path, urls: list[str], backend: str, clock):
    """The flight record of a ``start`` (the same folder layout as ``fly``'s, docs/live.md), on the
    plan the missions were exported from (``fleet.json`` ``source.path``); None with a warning when
    that plan cannot be read (the record needs its frame and timestamps)."""
    from gcs_planner.errors import GcsPlannerError, PlanFileError
    from gcs_planner.live.record import open_recorder
    from gcs_planner.plan_file import read_plan

    from mission_io.fleet import source_plan_path

    path = source_plan_path(manifest, folder / "fleet.json")
    try:
        if path is None:
            raise PlanFileError("fleet.json names no source plan", key="source.path")
        plan = read_plan(path)
    except GcsPlannerError as exc:
        typer.echo(f"warning: no flight record: {exc}", err=True)
        return None
    meta = {"command": "start", "missions": str(folder), "result": str(path), "backend": backend,
            "links": {f"link{k + 1}": u for k, u in enumerate(urls)}}
    try:
        return open_recorder(parent, plan, meta=meta, clock=clock)
    except OSError as exc:
        raise PlanFileError(f"cannot create the flight record folder ({exc.strerror or exc})", path=parent) from None


def _recorder_hooks(rec, mapping, origin):
    """``on_event`` / ``on_sample`` of :class:`MissionStart` feeding the flight record: events as they
    come, and one track row per vehicle and monitor tick (position from the monitor, the rest from
    the link's telemetry snapshot)."""
    import math

    import numpy as np

    from gcs_planner.geo import enu_to_geodetic
    from gcs_planner.live.record import TrackSample

    def on_event(kind, t_plan_s, sysid, **fields):
        rec.event(kind, t_plan_s, sysid or None, **fields)

    def on_sample(t_plan_s, sysid, *, pos_m, leg, lag_s, speed_cmd_mps, sep_fleet_m, sep_traffic_m):
        tel = mapping[sysid].telemetry(sysid)
        lat, lon, alt = (float(v) for v in enu_to_geodetic(np.asarray(pos_m, float), origin).reshape(3))
        rec.track(TrackSample(
            sysid=sysid, t_mono_s=rec.clock.now_s(), plan_t_s=float(t_plan_s), lat_deg=lat, lon_deg=lon,
            alt_amsl_m=alt, rel_alt_m=tel.rel_alt_m if tel else math.nan,
            vel_ned_mps=tuple(tel.vel_ned_mps) if tel else (math.nan,) * 3,
            mode=tel.mode.value if tel else "", armed=bool(tel.armed) if tel else False,
            state=f"mission leg {leg}", dwa_mode="", nearest_m=float(sep_fleet_m)))

    return on_event, on_sample


def _close_record(rec, report) -> None:
    """summary.json from the start report, then flight.png; a failure here is a warning."""
    from gcs_planner.figures.flight import draw_flight
    from gcs_planner.live.record import read_tracks, read_traffic

    try:
        vehicles = [{"sysid": v.sysid, "state": v.phase, "reached_goal": v.reached_last,
                     "min_sep_fleet_m": v.min_sep_fleet_m, "min_sep_traffic_m": v.min_sep_traffic_m,
                     "fence_breaches": len(v.fence_breaches), "cannot_keep_up": v.cannot_keep_up,
                     "separation_holds": v.separation_holds, "separation_hold_s": v.separation_hold_s,
                     "error": v.error} for v in report.vehicles]
        rec.event("end", None, None, all_arrived=report.all_arrived)
        rec.close(vehicles=vehicles, start_spread_s=report.start_spread_s)
        draw_flight(rec.plan, read_tracks(rec.folder), read_traffic(rec.folder), rec.folder / "flight.png")
        typer.echo(f"flight record: {rec.folder}", err=True)
    except (OSError, ValueError) as err:
        rec.close()
        typer.echo(f"warning: flight record {rec.folder}: {err}", err=True)


async def _start(manifest, vms, urls: list[str], backend: str, cfg, quiet: bool, signing=None, rec=None, clock=None):
    from gcs_planner.errors import PlanFileError
    from gcs_planner.link import open_link
    from gcs_planner.live.loop import assign_links
    from gcs_planner.live.mission_run import MissionStart
    from gcs_planner.live.route import fence_shapes, route_of
    from gcs_planner.live.status import StatusDisplay
    from gcs_planner.plan import GeoOrigin
    from mission_io.mission import has_home_item

    origin = GeoOrigin(**{k: float(manifest.origin[k]) for k in ("lat_deg", "lon_deg", "alt_m")})
    routes, fences = [], {}
    for fv, vm in zip(manifest.vehicles, vms):
        try:
            routes.append(route_of(vm.sysid, vm.items, fv.legs, vm.home.alt_amsl_m, origin,
                                   home_at_seq0=has_home_item(vm.flavour)))
        except ValueError as exc:
            raise PlanFileError(str(exc), key=f"vehicles[{fv.index}].legs") from None
        fences[vm.sysid] = fence_shapes(vm.fence_items, origin)
    from gcs_planner.clock import REAL_CLOCK

    clock = clock or REAL_CLOCK
    links = [open_link(u, backend, signing=signing, clock=clock) for u in urls]
    if rec is not None:
        for k, link in enumerate(links):
            link.set_raw_tap(rec.tlog_tap(f"link{k + 1}"))
    opened = []
    try:
        for link in links:
            await link.open(timeout_s=cfg.live.heartbeat_timeout_s)
            opened.append(link)
        mapping = await assign_links(links, tuple(r.sysid for r in routes), cfg.live.heartbeat_timeout_s)
        with StatusDisplay(quiet=quiet, kind="start") as display:
            on_event, on_sample = _recorder_hooks(rec, mapping, origin) if rec is not None else (None, None)
            flight = MissionStart(routes, mapping, origin, cfg, fences=fences, status=display, traffic_links=opened,
                                  on_event=on_event, on_sample=on_sample, clock=clock)
            return await run_stoppable(flight)
    finally:
        for link in opened:
            await link.close()
        print_signing_counts(opened)


def register(app: typer.Typer) -> None:
    """Add the ``start`` command to ``app``."""
    app.command("start")(start)
