"""``gcs-planner mock``: run a fleet of mock autopilots (sitl_mock) on 127.0.0.1 until Ctrl-C."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Optional

import typer

from gcs_planner.cli.common import (allow_unsigned_option, clock_of_rate, clock_rate_option, signing_key_option,
                                    signing_options, user_errors)


def mock(
    vehicles: Optional[int] = typer.Option(None, "--vehicles", "-n", help="Number of vehicles (sysids from --sysid-base; default 5, or the plan's with --plan)."),
    flavour: str = typer.Option("px4", "--flavour", help="px4 or ardupilot."),
    base_port: int = typer.Option(14540, "--base-port", help="Vehicle i sends to 127.0.0.1:BASE+i (client listens: udpin)."),
    gcs_port: Optional[int] = typer.Option(None, "--gcs-port", help="Also one shared GCS link carrying all sysids (like 14550)."),
    traffic: Optional[Path] = typer.Option(None, "--traffic", help="Traffic TOML: moving obstacles broadcast as ADSB_VEHICLE."),
    traffic_clock: str = typer.Option("start", "--traffic-clock",
                                      help="Traffic time 0: 'start' (the mock's start) or 'motion' (the first vehicle flying horizontally, i.e. the mission's start)."),
    arm_delay: Optional[float] = typer.Option(None, "--arm-delay", help="Arming refused this long after boot, seconds (default PX4 0, ArduPilot 3)."),
    speedup: float = typer.Option(1.0, "--speedup", help="Simulated seconds of motion per wall second."),
    rate_hz: Optional[float] = typer.Option(None, "--rate-hz", help="Fast telemetry rate in Hz (default 20)."),
    sysid_base: Optional[int] = typer.Option(None, "--sysid-base", help="System id of the first vehicle (default 1, or the plan's with --plan)."),
    duration: float = typer.Option(0.0, "--duration", help="Stop after this many seconds (0: run until Ctrl-C)."),
    no_relay: bool = typer.Option(False, "--no-relay", help="Do not forward each vehicle's position to the others' links."),
    plan: Optional[Path] = typer.Option(None, "--plan", help="A result.json or an export's fleet.json: vehicle i stands under the plan's start slot i, with the plan's sysid."),
    adsb_rate: float = typer.Option(1.0, "--adsb-rate", help="Traffic reports per aircraft and second, Hz (real receivers: about 1)."),
    adsb_tslc: float = typer.Option(1.0, "--adsb-tslc", help="Age of each traffic report when sent, seconds (ADSB_VEHICLE.tslc; real: commonly 1)."),
    adsb_loss: float = typer.Option(0.0, "--adsb-loss", help="Fraction of traffic reports dropped at random (seeded), 0 .. <1."),
    adsb_port: Optional[int] = typer.Option(None, "--adsb-port", help="A separate ground ADS-B receiver (own sysid, traffic only) sending to 127.0.0.1:PORT; the vehicles then forward no traffic."),
    adsb_no_heartbeat: bool = typer.Option(False, "--adsb-no-heartbeat", help="The ground receiver sends no HEARTBEAT, only ADSB_VEHICLE (a hand-made bridge)."),
    adsb_compid: int = typer.Option(156, "--adsb-compid", help="Component id the ground receiver sends from (156 MAV_COMP_ID_ADSB; a bridge may use 1)."),
    airborne: Optional[float] = typer.Option(None, "--airborne", metavar="M", help="Every vehicle starts flying, armed, M metres above its home, holding (as after a flight that ended in a hold)."),
    signing_key: Optional[Path] = signing_key_option(),
    allow_unsigned: bool = allow_unsigned_option(),
    clock_rate: float = clock_rate_option(),
) -> None:
    """Start simulated PX4 / ArduCopter autopilots and print where each one sends (clients listen
    there with udpin, as for PX4 SITL: MAVSDK ``udpin://127.0.0.1:14540``)."""
    with user_errors():
        from gcs_planner.errors import ConfigError
        from sitl_mock import MockFleet

        signing = signing_options(signing_key, allow_unsigned)
        homes = None
        if plan is not None:
            from sitl_mock.placement import placement_from_file

            placed = placement_from_file(plan)
            if vehicles is not None and vehicles != placed.n_vehicles:
                raise ConfigError(f"--vehicles {vehicles} but the plan has {placed.n_vehicles} vehicles", field="vehicles")
            if sysid_base is not None and sysid_base != placed.sysid_base:
                raise ConfigError(f"--sysid-base {sysid_base} but the plan's first sysid is {placed.sysid_base}",
                                  field="sysid_base")
            homes, vehicles, sysid_base = list(placed.homes), placed.n_vehicles, placed.sysid_base
        fleet = MockFleet(n_vehicles=5 if vehicles is None else vehicles, flavour=flavour, base_port=base_port,
                          gcs_port=gcs_port, traffic=traffic, arm_delay_s=arm_delay, homes=homes,
                          speedup=speedup, rate_hz=rate_hz, sysid_base=1 if sysid_base is None else sysid_base,
                          relay_peers=not no_relay, traffic_clock=traffic_clock, adsb_rate_hz=adsb_rate,
                          adsb_tslc_s=adsb_tslc, adsb_loss=adsb_loss, adsb_port=adsb_port,
                          adsb_heartbeat=not adsb_no_heartbeat, adsb_compid=adsb_compid, airborne_m=airborne,
                          signing_key=signing.key if signing else None, allow_unsigned=allow_unsigned,
                          clock=clock_of_rate(clock_rate))
        with fleet:
            if plan is not None:
                typer.echo(f"vehicles at the start slots of {plan}")
            for line in fleet.describe():
                typer.echo(line)
            if fleet.traffic is not None:
                when = "now" if traffic_clock == "start" else "when the first vehicle moves horizontally"
                typer.echo(f"traffic: {fleet.traffic.n_obstacles} obstacles as ADSB_VEHICLE, clock starts {when}; "
                           f"{adsb_rate:g} report/s each, tslc {adsb_tslc:g} s, {adsb_loss:.0%} lost, "
                           + (f"from the ground receiver on {fleet.adsb_url()}" if adsb_port else "from every vehicle"))
            if signing is not None:
                typer.echo(f"signing: every vehicle signs with {signing.source}; unsigned messages "
                           + ("accepted (counted)" if allow_unsigned else "dropped")
                           + ", wrongly signed and replayed ones dropped")
            typer.echo("running; Ctrl-C to stop" if duration <= 0 else f"running for {duration:g} s")
            deadline = time.monotonic() + duration if duration > 0 else None
            try:
                while deadline is None or time.monotonic() < deadline:
                    time.sleep(0.1 if deadline is None else max(0.0, min(0.1, deadline - time.monotonic())))
                    if fleet.loop_error is not None:
                        raise fleet.loop_error
            finally:
                for sid in fleet.sysids:  # what each vehicle's signing check dropped
                    counts = fleet.signing_counts(sid)
                    if counts is not None and counts.describe():
                        typer.echo(f"signing: sysid {sid}: {counts.describe()}", err=True)


def register(app: typer.Typer) -> None:
    """Add the ``mock`` command to ``app``."""
    app.command("mock")(mock)
