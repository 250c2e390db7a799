"""``gcs-planner fly``: fly a planned result over MAVLink with the live DWA loop.

Thin: parse options, open the links, run :class:`gcs_planner.live.loop.LiveLoop`, render, map errors.
"""

from __future__ import annotations

import asyncio
from pathlib import Path
from typing import List, Optional

import typer

from gcs_planner.cli.common import (allow_unsigned_option, end_of_flight, print_signing_counts, run_stoppable,
                                    signing_key_option, signing_options, user_errors)


def fly(
    result: Path = typer.Argument(..., help="Result JSON written by `gcs-planner plan` (out/result.json)."),
    connect: List[str] = typer.Option(..., "--connect", "-c", metavar="URL",
                                      help="MAVLink connection (repeatable): one link for all vehicles or one each, "
                                           "e.g. udpin://0.0.0.0:14540; traffic (ADSB_VEHICLE) is read "
                                           "from every link, also one no vehicle is on (a ground ADS-B receiver)."),
    backend: str = typer.Option("pymavlink", "--backend", help="Link backend: pymavlink or mavsdk."),
    flavour: str = typer.Option("auto", "--flavour", help="Autopilot: auto (from the heartbeat), px4, ardupilot."),
    on_arrival: str = typer.Option("hold", "--on-arrival", help="At the goal: hold or land."),
    on_stop: str = typer.Option("hold", "--on-stop", help="On Ctrl-C or abort: hold or land every vehicle."),
    onboard_avoidance: str = typer.Option("keep", "--onboard-avoidance",
                                          help="AVD_ENABLE / NAV_TRAFF_AVOID: keep (warn if on) or disable (set 0)."),
    rate_hz: float = typer.Option(15.0, "--rate-hz", help="Setpoint rate per vehicle (Hz), 10 .. 100."),
    traffic_radius_m: float = typer.Option(0.0, "--traffic-radius", help="Radius of an ADS-B track (m) "
                                           "(0: the plan's safety distance)."),
    timeout_s: float = typer.Option(0.0, "--timeout", help="Flight timeout after the start (s) (0: 2 x plan + 60)."),
    connect_timeout_s: float = typer.Option(15.0, "--connect-timeout", help="Wait for every heartbeat (s)."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No status table / lines."),
    zones_updates: Optional[Path] = typer.Option(None, "--zones-updates", metavar="FILE",
                                       help="Watch FILE for new no-fly zones ([[nfz]] tables as in the scenario TOML, "
                                            "plan frame, appended while flying): the DWA avoids each at once and the "
                                            "remaining formation is replanned; each new plan is written into the "
                                            "flight record (or next to the result with --no-record) as replan-<n>.json."),
    record: Optional[Path] = typer.Option(None, "--record", metavar="DIR",
                                          help="Write the flight record to a new folder DIR/<UTC time>/ "
                                               "(default: flights/ next to the result)."),
    no_record: bool = typer.Option(False, "--no-record", help="Write no flight record."),
    signing_key: Optional[Path] = signing_key_option(),
    allow_unsigned: bool = allow_unsigned_option(),
) -> None:
    """Connect, arm, take off, switch to OFFBOARD (PX4) / GUIDED (ArduPilot) and fly the plan with DWA
    velocity setpoints around traffic (ADSB_VEHICLE) and the other vehicles, until each reaches its goal."""
    with user_errors():
        from gcs_planner.live.loop import (ArrivalAction, FlavourChoice, LiveConfig, OnboardAvoidance)
        from gcs_planner.plan_file import read_plan

        cfg = LiveConfig(
            rate_hz=rate_hz, on_arrival=_enum(ArrivalAction, on_arrival, "on-arrival"),
            on_stop=_enum(ArrivalAction, on_stop, "on-stop"),
            onboard_avoidance=_enum(OnboardAvoidance, onboard_avoidance, "onboard-avoidance"),
            flavour=_enum(FlavourChoice, flavour, "flavour"), traffic_radius_m=traffic_radius_m,
            flight_timeout_s=timeout_s, heartbeat_timeout_s=connect_timeout_s)
        if backend not in ("pymavlink", "mavsdk"):
            from gcs_planner.errors import ConfigError

            raise ConfigError(f"unknown backend {backend!r} (mavsdk, pymavlink)", field="backend")
        from gcs_planner.live.record import report_summary, summary_line

        signing = signing_options(signing_key, allow_unsigned, backend=backend)
        plan = read_plan(result)
        rec = None
        if not no_record:
            rec = _open_record(record if record is not None else result.parent / "flights", plan, result,
                               list(connect), backend)
        held: dict = {}
        replans: list[dict] = []
        replan_dir = rec.folder if rec is not None else result.parent
        try:
            report = asyncio.run(_fly(plan, list(connect), backend, cfg, quiet, rec, held, zones_updates,
                                      replan_dir, replans, signing))
        except BaseException as exc:
            if rec is not None:
                _close_record(rec, plan, held.get("loop"), None, exc)
            raise
        if rec is not None:
            _close_record(rec, plan, None, report, None)
        for r in replans:
            typer.echo(f"replan {r['n']} ({r['reason']}) at t = {r.get('t_start_s', 0.0):.1f} s: "
                       + (f"failed: {r['error']}" if r.get("error") else
                          f"{r['runtime_s']:.3f} s, fitness {r['fitness']:.4g}, "
                          f"{'feasible' if r['feasible'] else 'INFEASIBLE'}, wrote {r['plan_file']}"))
        for v, line in zip(report.vehicles, report_summary(report)["vehicles"]):
            typer.echo(summary_line(line))
        end_of_flight(report, lambda v: v.warnings, cfg.on_stop.value, "goal")


def _open_record(parent: Path, plan, result: Path, urls: list[str], backend: str):
    from gcs_planner.errors import PlanFileError
    from gcs_planner.live.record import open_recorder

    meta = {"result": str(result), "backend": backend, "links": {f"link{k + 1}": u for k, u in enumerate(urls)}}
    try:
        return open_recorder(parent, plan, meta=meta)
    except OSError as exc:
        raise PlanFileError(f"cannot create the flight record folder ({exc.strerror or exc})", path=parent) from None


def _close_record(rec, plan, loop, report, exc: BaseException | None) -> None:
    """End the record: summary.json (from the report, else from the loop's vehicles and the error),
    then flight.png.  A failure here is a warning: the flight's outcome stands."""
    from gcs_planner.live.record import read_tracks, read_traffic, report_summary

    try:
        if report is None and loop is not None:
            report = loop._report(interrupted=isinstance(exc, KeyboardInterrupt))
        extra = {"error": str(exc) if exc is not None else ""}
        if report is not None:
            rec.event("end", report.duration_s, None, all_arrived=report.all_arrived,
                      interrupted=report.interrupted, **extra)
            s = report_summary(report)
            rec.close(vehicles=s.pop("vehicles"), **s, **extra)
        else:
            rec.close(vehicles=[], **extra)
        from gcs_planner.figures.flight import draw_flight

        draw_flight(plan, read_tracks(rec.folder), read_traffic(rec.folder), rec.folder / "flight.png")
        typer.echo(f"flight record: {rec.folder}" + (f" ({rec.dropped} items dropped)" if rec.dropped else ""),
                   err=True)
    except (OSError, ValueError) as err:
        rec.close()
        typer.echo(f"warning: flight record {rec.folder}: {err}", err=True)


async def _fly(plan, urls: list[str], backend: str, cfg, quiet: bool, rec=None, held: dict | None = None,
               zones_file=None, replan_dir=None, replans: list | None = None, signing=None):
    from gcs_planner.link import open_link
    from gcs_planner.live.loop import LiveLoop, assign_links
    from gcs_planner.live.status import StatusDisplay

    links = [open_link(u, backend, signing=signing) for u in urls]
    if rec is not None:
        for k, link in enumerate(links):
            link.set_raw_tap(rec.tlog_tap(f"link{k + 1}"))
    opened = []
    try:
        for link in links:
            await link.open(timeout_s=cfg.heartbeat_timeout_s)
            opened.append(link)
        mapping = await assign_links(links, plan.vehicle_sysids, cfg.heartbeat_timeout_s)
        with StatusDisplay(quiet=quiet) as display:
            # traffic is read from every link opened, also those no vehicle is on (a ground ADS-B receiver)
            loop = LiveLoop(plan, mapping, cfg, status=display, traffic_links=opened, recorder=rec,
                            zones_file=zones_file, replan_dir=replan_dir)
            if held is not None:
                held["loop"] = loop
            try:
                return await run_stoppable(loop)
            finally:
                if replans is not None:
                    replans.extend(loop.replanner.replans)
    finally:
        for link in opened:
            await link.close()
        print_signing_counts(opened)


def _enum(cls, value: str, option: str):
    try:
        return cls(value.strip().lower())
    except ValueError:
        from gcs_planner.errors import ConfigError

        raise ConfigError(f"{value!r}: expected one of {', '.join(m.value for m in cls)}", field=option) from None


def register(app: typer.Typer) -> None:
    """Add the ``fly`` command to ``app``."""
    app.command("fly")(fly)
