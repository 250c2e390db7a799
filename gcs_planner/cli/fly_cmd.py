"""``gcs-planner fly``: fly a planned result over MAVLink with the live DWA loop.

Thin: parse options, open the links, run :class:`gcs_planner.live.loop.LiveLoop`, render, map errors.
"""

from __future__ import annotations

import asyncio
from pathlib import Path
from typing import List

import typer

from gcs_planner.cli.common import end_of_flight, run_stoppable, user_errors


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
        plan = read_plan(result)
        report = asyncio.run(_fly(plan, list(connect), backend, cfg, quiet))
        for v in report.vehicles:
            typer.echo(f"sysid {v.sysid}: {v.state.value}, goal {'reached' if v.reached_goal else 'NOT reached'} "
                       f"({v.dist_goal_m:.1f} m), min separation traffic {v.min_sep_traffic_m:.1f} m / fleet "
                       f"{v.min_sep_fleet_m:.1f} m, {v.setpoints_sent} setpoints, failsafes {len(v.failsafes)}"
                       + (f", error: {v.error}" if v.error else ""))
        end_of_flight(report, lambda v: v.warnings, cfg.on_stop.value, "goal")


async def _fly(plan, urls: list[str], backend: str, cfg, quiet: bool):
    from gcs_planner.link.base import open_link
    from gcs_planner.live.loop import LiveLoop, assign_links
    from gcs_planner.live.status import StatusDisplay

    links = [open_link(u, backend) for u in urls]
    opened = []
    try:
        for link in links:
            await link.open(timeout_s=cfg.heartbeat_timeout_s)
            opened.append(link)
        mapping = await assign_links(links, plan.vehicle_sysids, cfg.heartbeat_timeout_s)
        with StatusDisplay(quiet=quiet) as display:
            # traffic is read from every link opened, also those no vehicle is on (a ground ADS-B receiver)
            loop = LiveLoop(plan, mapping, cfg, status=display, traffic_links=opened)
            return await run_stoppable(loop)
    finally:
        for link in opened:
            await link.close()


def _enum(cls, value: str, option: str):
    try:
        return cls(value.strip().lower())
    except ValueError:
        from gcs_planner.errors import ConfigError

        raise ConfigError(f"{value!r}: expected one of {', '.join(m.value for m in cls)}", field=option) from None


def register(app: typer.Typer) -> None:
    """Add the ``fly`` command to ``app``."""
    app.command("fly")(fly)
